"""Thermal derating in the loop (``robot.motor.thermal.derate``): off, the diagram has no
thermal system and the supervisor's status its three entries; on, the drivers scale the
envelope by ``derate_scale`` of the windings' temperature, which the in-loop network computes
as the post-run one does from the log, and the supervisor reports the least scale."""

import numpy as np
import pytest

from diablo_drake.config import load_config
from diablo_drake.control.supervisor import DERATE_STATUS, STATUS
from diablo_drake.hardware.motor import TorqueEnvelope
from diablo_drake.hardware.thermal import derate_scale
from diablo_drake.signals import ACTUATORS
from diablo_drake.simulation import DiabloSimulation


def test_derate_off_adds_nothing():
    sim = DiabloSimulation(load_config("balance", {"duration_s": 0.05}))
    assert "motor_thermal" not in sim.built.systems
    assert not sim.built.station.HasOutputPort("motor_derate")
    result = sim.run()
    assert result.logs["supervisor"].data.shape[0] == len(STATUS)
    assert result.metrics["derate_min_scale"] is None


@pytest.fixture(scope="module")
def hot_run():
    # a low limit and a warm room put the windings inside the derating band from the start
    config = load_config("balance", {
        "duration_s": 1.0, "world": {"ambient_c": 58.0},
        "robot": {"motor": {"thermal": {"derate": True, "limit_c": 60.0,
                                        "derate_floor": 0.3}}}})
    sim = DiabloSimulation(config)
    return sim, sim.run()


def test_derating_is_reported_and_follows_the_windings(hot_run):
    sim, result = hot_run
    status = result.logs["supervisor"].data
    assert status.shape[0] == len(STATUS) + len(DERATE_STATUS)
    thermal = sim.built.systems["motor_thermal"]
    context = thermal.GetMyContextFromRoot(sim.context)
    winding = thermal.GetOutputPort("winding_c").Eval(context)
    th = sim.config.robot.motor.thermal
    expected = min(derate_scale(w, th) for w in winding)
    assert expected < 1.0
    # the supervisor's last check (every 10 ms) saw the drivers' scales of its tick
    assert status[3, -1] == pytest.approx(expected, abs=2e-3)
    assert result.metrics["derated_time_s"] == 0.0
    # the in-loop network against the post-run one on the logged torques
    post = np.array([result.columns()[f"winding_c_{n}"][-1] for n in ACTUATORS.names])
    assert np.allclose(winding, post, atol=0.02)


def test_derated_envelope_bounds_the_applied_torque(hot_run):
    sim, result = hot_run
    th = sim.config.robot.motor.thermal
    ceiling = TorqueEnvelope.from_motor(sim.config.robot.motor).ceiling_nm
    cols = result.columns()
    torque = result.logs["torque"].data
    # each motor's derated ceiling from its winding (post-run network, within 0.02 K of the
    # in-loop one: 0.02 K x 0.07 /K x 17 N m = 0.03 N m)
    limits = np.array([[ceiling * derate_scale(w, th) for w in cols[f"winding_c_{n}"]]
                       for n in ACTUATORS.names])
    assert np.all(np.abs(torque) <= limits + 0.03)
    knees = [ACTUATORS["left_knee"], ACTUATORS["right_knee"]]
    # the standing knees need about 8.5 N m, over the derated 7.5: the derating binds
    assert np.any(np.abs(torque[knees]) >= limits[knees] - 0.03)
