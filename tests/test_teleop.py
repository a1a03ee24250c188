"""Teleop, headless: the same handler the Meshcat buttons call, checked on the true state."""

import warnings

import numpy as np
import pytest

from diablo_drake.config import ScenarioWarning, load_config
from diablo_drake.control.modes import MODE
from diablo_drake.teleop import Teleop


def _pose(teleop):
    sim = teleop.sim
    plant = sim.plant
    X = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(sim.context), sim.built.robot.head)
    return X.translation(), X.rotation().ToRollPitchYaw().vector()


@pytest.fixture(scope="module")
def drive():
    """W W (0.5 m/s) for 3 s, A (turn) for 2 s, X (stop), Space (jump), 2 s more."""
    teleop = Teleop(load_config("balance", {"initial": {"pendulum_rad": -0.08}}))
    marks = {}
    teleop.press("w")
    teleop.press("w")
    teleop.run(3.0, realtime_rate=0.0)
    marks["after_drive"] = _pose(teleop)
    teleop.press("a")
    teleop.run(2.0, realtime_rate=0.0)
    marks["after_turn"] = _pose(teleop)
    teleop.press("x")
    teleop.run(1.5, realtime_rate=0.0)
    teleop.press(" ")
    teleop.run(2.5, realtime_rate=0.0)
    return teleop, marks, teleop.sim.result()


def test_teleop_moves_turns_and_jumps(drive):
    teleop, marks, result = drive
    p, _ = marks["after_drive"]
    assert p[0] > 1.0, p  # 3 s toward 0.5 m/s with a 1 m/s^2 ramp: about 1.25 m
    _, rpy0 = marks["after_drive"]
    _, rpy1 = marks["after_turn"]
    assert abs(rpy1[2] - rpy0[2]) > 0.5  # 0.5 rad/s for 2 s, less the ramp
    mode = result.columns()["mode"]
    assert (mode == MODE["jump"]).any()
    assert result.truth["wheel_clearance"].max() > 0.03
    assert not result.fell


def test_teleop_clamps_like_yaml():
    teleop = Teleop("balance")
    with pytest.warns(ScenarioWarning, match="no-load"):
        teleop.set(speed_mps=5.0)
    assert teleop.targets.speed_mps == pytest.approx(teleop.v_max)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        teleop.set(leg_length_m=1.0)  # out of the leg range: clamped, no warning
    assert teleop.targets.leg_length_m == pytest.approx(teleop.leg_max)
    with pytest.raises(ValueError, match="key"):
        teleop.press("z")


def test_teleop_ramps_the_command():
    teleop = Teleop("balance")
    teleop.press("w")
    teleop.run(0.1, realtime_rate=0.0)
    source = teleop.sim.built.systems["command_source"]  # what the teleop asks for
    command = source.get_output_port().Eval(source.GetMyContextFromRoot(teleop.sim.context))
    from diablo_drake.signals import COMMAND

    # 0.1 s at 1 m/s^2: 0.1 m/s of the 0.25 asked, with the acceleration fed forward
    assert command[COMMAND["speed"]] == pytest.approx(0.1, abs=2e-3)
    assert command[COMMAND["speed_accel"]] == pytest.approx(1.0)
    assert np.isfinite(command).all()
