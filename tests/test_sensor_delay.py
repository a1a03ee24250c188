"""The sensor delay line: replays its inputs exactly delay_s late (whole and fractional
periods), converts to AutoDiff, keeps the diagram's single period, and the closed loop
still balances with a few milliseconds of delay."""

import dataclasses as dc
import math

import numpy as np
import pytest

from diablo_drake.hardware.delay import SensorDelay, delay_taps
from diablo_drake.signals import IMU, JOINTS

DT = 0.001


def _signal(t):
    """A smooth test frame: each channel its own sinusoid plus a ramp."""
    k = np.arange(IMU.size + JOINTS.size)
    return np.sin(3.0 * t + 0.4 * k) + 0.1 * k * t


def _run(system, ticks):
    """Drive the system tick by tick as a diagram does; return (times, imu, joints) out."""
    context = system.CreateDefaultContext()
    system.prime(context, _signal(-DT)[:IMU.size], _signal(-DT)[IMU.size:])
    times, outs = [], []
    for k in range(ticks):
        t = k * DT
        context.SetTime(t)
        u = _signal(t)
        system.GetInputPort("imu").FixValue(context, u[:IMU.size])
        system.GetInputPort("joints").FixValue(context, u[IMU.size:])
        out = np.concatenate([system.GetOutputPort("imu").Eval(context),
                              system.GetOutputPort("joints").Eval(context)])
        times.append(t)
        outs.append(out)
        values = system.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(values)
    return np.array(times), np.array(outs)


@pytest.mark.parametrize("delay_s", [0.001, 0.004, 0.0065, 0.0004])
def test_output_is_the_input_delay_s_late(delay_s):
    system = SensorDelay(delay_s, DT)
    times, outs = _run(system, 40)
    n, a, _ = delay_taps(delay_s, DT)
    settled = times >= (n + 1) * DT  # before that the primed buffer answers
    for t, y in zip(times[settled], outs[settled], strict=True):
        # independent: the signal evaluated at the sample instants around t - delay_s,
        # linearly interpolated (exact for whole periods)
        expected = (1 - a) * _signal(t - n * DT) + a * _signal(t - (n + 1) * DT)
        np.testing.assert_allclose(y, expected, atol=1e-12)
        if a == 0.0:
            np.testing.assert_allclose(y, _signal(t - delay_s), atol=1e-12)
        else:  # linear interpolation error: |f''| dt^2 / 8, |f''| <= 9 for sin(3 t)
            np.testing.assert_allclose(y, _signal(t - delay_s), atol=9.0 * DT**2 / 8)


def _output_for_inputs(system, context, frames):
    out = []
    for u in frames:
        system.GetInputPort("imu").FixValue(context, u[:IMU.size])
        system.GetInputPort("joints").FixValue(context, u[IMU.size:])
        out.append(np.concatenate([system.GetOutputPort("imu").Eval(context),
                                   system.GetOutputPort("joints").Eval(context)]))
    return out


def test_feedthrough_only_under_one_period():
    """Once initialised the input now reaches the output only for a delay under one period.
    (The declared structure has feedthrough throughout: before initialisation the outputs
    pass the input on.)"""
    frames = (_signal(0.0), _signal(1.0))
    for delay_s, feedthrough in ((0.002, False), (0.001, False), (0.0005, True)):
        system = SensorDelay(delay_s, DT)
        context = system.CreateDefaultContext()
        before = _output_for_inputs(system, context, frames)  # not initialised: the input
        for y, u in zip(before, frames, strict=True):
            np.testing.assert_array_equal(y, u)
        system.prime(context, _signal(-DT)[:IMU.size], _signal(-DT)[IMU.size:])
        first, second = _output_for_inputs(system, context, frames)
        assert (not np.array_equal(first, second)) == feedthrough, delay_s


def test_bad_delay_is_refused():
    for bad in (-0.001, math.nan, math.inf):
        with pytest.raises(ValueError, match="sensor_delay_s"):
            delay_taps(bad, DT)


def test_diagram_with_delay_converts_and_balances():
    from pydrake.systems.analysis import Simulator

    from diablo_drake.config import load_config
    from diablo_drake.diagram import build_diablo_diagram

    delay_s = 0.005
    # standing at 0.2 m (constant commands), leant 0.05 rad: the plant's default state
    built = build_diablo_diagram(load_config({
        "initial": {"leg_length_m": 0.2, "pendulum_rad": 0.05},
        "sensors": {"noise": False, "delay_s": delay_s}}, warn=False))
    assert "sensor_delay" in built.systems
    # the simulation build holds the (Python) push source: convert the same graph's
    # linearisation build, which keeps the delay line
    lin_config = dc.replace(built.config, linearization=True)
    lin = build_diablo_diagram(lin_config)
    assert "sensor_delay" in lin.systems
    # one shared period in the build the closed-loop tools take (the simulation build's
    # supervisor checks at its own, slower period)
    assert lin.diagram.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == DT
    lin.diagram.ToAutoDiffXd()
    sim = Simulator(built.diagram)
    context = sim.get_mutable_context()
    plant_context = built.plant.GetMyMutableContextFromRoot(context)
    sim.Initialize()
    sim.AdvanceTo(1.0)
    # what the controller reads is the frame five periods old in the buffer
    delay = built.systems["sensor_delay"]
    dctx = delay.GetMyContextFromRoot(context)
    buf = dctx.get_discrete_state(delay.buffer_state).CopyToVector()
    seen = delay.GetOutputPort("joints").Eval(dctx)
    n_frame = IMU.size + JOINTS.size
    np.testing.assert_array_equal(seen, buf[4 * n_frame + IMU.size: 5 * n_frame])
    state = built.plant.GetPositions(plant_context)
    assert np.all(np.isfinite(state))
    pitch = built.systems["estimator"].GetOutputPort("estimate").Eval(
        built.systems["estimator"].GetMyContextFromRoot(context))[0]
    assert abs(pitch) < 0.1  # still upright after 1 s with 5 ms of sensor delay


def test_scenario_field(tmp_path):
    from diablo_drake.scenarios.config import load_scenario, to_diagram_config
    from diablo_drake.yaml_io import ConfigError

    path = tmp_path / "d.yaml"
    path.write_text("sensors: {noise: false, delay_s: 0.003}\n")
    assert to_diagram_config(load_scenario(path)).sensors.delay_s == 0.003
    path.write_text("sensors: {delay_s: 0.5}\n")
    with pytest.raises(ConfigError, match=r"sensors\.delay_s=0\.5"):
        load_scenario(path)
