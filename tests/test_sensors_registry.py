"""Registered sensors: a compass added with one registration reads the true heading (Drake's
RollPitchYaw as the oracle), feeds the estimator's heading correction (against the
complementary filter's closed form), and the faults, the delay and ``reset(seed=)`` reach it
with no other edit; so do they a sensor defined here, in this file."""

import dataclasses as dc
import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

import diablo_drake as dd
from diablo_drake.estimation.complementary import EstimatorConfig, StateEstimator
from diablo_drake.hardware.compass import COMPASS_NOISE_STREAM, CompassNoise, compass
from diablo_drake.hardware.faults import FaultError
from diablo_drake.hardware.noise import NoiseStream
from diablo_drake.hardware.registry import (
    SYMMETRIES,
    SensorError,
    SensorSpec,
    check_sensors,
    default_sensors,
)
from diablo_drake.scenarios.metrics import heading_drift
from diablo_drake.signals import COMMAND, ESTIMATE, IMU, JOINTS, Layout
from diablo_drake.yaml_io import ConfigError

DT = 0.001


def _with(**extra):
    """The default sensors plus ``extra``: the one registration line a user writes."""
    return {**default_sensors(), **extra}


def _config(**overrides):
    return dd.load_config("balance", overrides, warn=False)


def _port(sim, system_name, port):
    system = sim.built.systems[system_name]
    return system.GetOutputPort(port).Eval(system.GetMyContextFromRoot(sim.context))


def _station_output(sim, port):
    station = sim.built.station
    return station.GetOutputPort(port).Eval(station.GetMyContextFromRoot(sim.context))


# --------------------------------------------------------------------------------------------
# A sensor of this file: the head's height, with its own noise stream
# --------------------------------------------------------------------------------------------
@dc.dataclass(frozen=True)
class HeightLaw:
    z_index: int
    sigma_m: float = 0.002
    noise_size: int = 1

    def reading(self, state, noise, bias):
        z = state[self.z_index]
        return [z if noise is None else z + self.sigma_m * noise[0]]


def _height_spec():
    def make_law(build):
        return HeightLaw(build.robot.base_joint.position_start() + 6)  # after qw qx qy qz x y

    return SensorSpec(make_law, Layout("head_z"), "head_height", noise_stream=7)


def test_a_sensor_of_this_file_is_built_faulted_delayed_and_reseeded():
    sim = dd.DiabloSimulation(_config(
        sensors={"delay_s": 0.002},
        faults=[{"t": 0.1, "duration_s": 0.05, "kind": "stuck", "sensor": "altimeter"}]),
        sensors=_with(altimeter=_height_spec()))
    built = sim.built
    assert built.station.HasOutputPort("head_height")
    for stage in ("sensor_faults", "sensor_delay"):
        assert built.systems[stage].HasInputPort("head_height")
    head = built.plant.GetBodyByName("head")
    z = built.plant.EvalBodyPoseInWorld(built.plant.GetMyContextFromRoot(sim.context),
                                        head).translation()[2]
    e = NoiseStream(1, DT, 7).sample(0, 0)[0]  # the config's seed, sample 0
    assert _port(sim, "altimeter", "head_height")[0] == pytest.approx(z + 0.002 * e, abs=1e-12)
    first = _port(sim, "altimeter", "head_height")[0]
    sim.reset(seed=4)
    assert _port(sim, "altimeter", "head_height")[0] != first
    sim.reset(seed=0)
    assert _port(sim, "altimeter", "head_height")[0] == first
    # stuck from 0.1 s: the station's (faulted, then delayed by 2 ms) output holds still
    sim.simulator.AdvanceTo(0.12)
    held = _station_output(sim, "head_height")[0]
    sim.simulator.AdvanceTo(0.14)
    assert _station_output(sim, "head_height")[0] == held
    assert _port(sim, "altimeter", "head_height")[0] != held  # the sensor itself moves on


# --------------------------------------------------------------------------------------------
# The compass
# --------------------------------------------------------------------------------------------
def _turn_the_robot(sim, rpy):
    """Put the head at roll-pitch-yaw ``rpy`` (the same position) in the context."""
    plant, head = sim.plant, sim.plant.GetBodyByName("head")
    context = sim.plant.GetMyMutableContextFromRoot(sim.context)
    X = plant.EvalBodyPoseInWorld(context, head)
    plant.SetFreeBodyPose(context, head, RigidTransform(RollPitchYaw(*rpy), X.translation()))
    imu = plant.GetFrameByName("imu")
    return RollPitchYaw(imu.CalcPoseInWorld(context).rotation()).yaw_angle()


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.7), (0.1, -0.2, -2.5), (0.05, 0.3, 3.1)])
def test_compass_reads_the_imu_frames_heading(rpy):
    """Noise off: the reading is Drake's yaw of the IMU frame; noise on: plus its bias and
    the scaled sample of its own stream, wrapped to [-pi, pi)."""
    sim = dd.DiabloSimulation(_config(sensors={"noise": False}),
                              sensors=_with(compass=compass()))
    yaw = _turn_the_robot(sim, rpy)
    assert _port(sim, "compass", "heading")[0] == pytest.approx(yaw, abs=1e-12)

    noise = CompassNoise(sigma_rad=0.03, bias_sigma_rad=0.5)  # a bias that can wrap
    sim = dd.DiabloSimulation(_config(seed=5), sensors=_with(compass=compass(noise)))
    yaw = _turn_the_robot(sim, rpy)
    bias = np.random.default_rng([5, COMPASS_NOISE_STREAM]).normal(0.0, 0.5)
    e = NoiseStream(1, DT, COMPASS_NOISE_STREAM).sample(5, 0)[0]
    expected = (yaw + bias + 0.03 * e + math.pi) % (2 * math.pi) - math.pi
    assert _port(sim, "compass", "heading")[0] == pytest.approx(expected, abs=1e-12)


def test_compass_is_off_by_default_and_leaves_the_other_sensors_as_they_are():
    plain = dd.DiabloSimulation(_config())
    assert "compass" not in plain.built.systems
    assert not plain.built.station.HasOutputPort("heading")
    assert not plain.built.controller.HasInputPort("heading")
    with_compass = dd.DiabloSimulation(_config(), sensors=_with(compass=compass()))
    assert with_compass.built.controller.HasInputPort("heading")
    for name, port in (("imu", "imu"), ("encoders", "joints")):
        np.testing.assert_array_equal(_port(plain, name, port), _port(with_compass, name, port))


def test_reset_seed_reaches_the_compass():
    sim = dd.DiabloSimulation(_config(), sensors=_with(compass=compass()))
    sim.reset(seed=11)
    first = _port(sim, "compass", "heading")[0]
    sim.reset(seed=12)
    assert _port(sim, "compass", "heading")[0] != first
    sim.reset(seed=11)
    assert _port(sim, "compass", "heading")[0] == first
    # the draw is the seed's: the same as a simulation built with that seed
    built_so = dd.DiabloSimulation(_config(seed=11), sensors=_with(compass=compass()))
    assert _port(built_so, "compass", "heading")[0] == first


@pytest.mark.parametrize("kind, expected", [("dropout", 0.0), ("nan", math.nan)])
def test_a_fault_on_the_compass_takes_effect(kind, expected):
    """At 0.7 s, after the estimator's heading reference window (0.5 s)."""
    sim = dd.DiabloSimulation(_config(
        duration_s=1.0, faults=[{"t": 0.7, "duration_s": 0.1, "kind": kind,
                                 "sensor": "compass"}]),
        sensors=_with(compass=compass()))
    sim.simulator.AdvanceTo(0.75)
    np.testing.assert_array_equal(_station_output(sim, "heading"), [expected])
    assert _port(sim, "compass", "heading")[0] not in (0.0, expected)
    if kind == "nan":  # it reaches the estimator: the supervisor trips on its estimate
        m = sim.run(0.25).metrics
        assert m["safe_mode_entered"] and m["safe_mode_reason"] == "estimate not finite"
        period = dd.load_config("balance").supervisor.check_period_s
        assert 0.7 <= m["safe_mode_time_s"] <= 0.7 + period + 2 * DT


def test_a_fault_on_an_unknown_sensor_or_target_is_one_clear_error():
    fault = {"t": 0.2, "duration_s": 0.1, "kind": "stuck", "sensor": "compass"}
    with pytest.raises(FaultError, match=r"faults\[0\]\.sensor='compass'.*\['imu', 'encoders'\]"):
        dd.DiabloSimulation(_config(faults=[fault]))
    with pytest.raises(FaultError, match=r"faults\[0\]\.target='gyro'.*\['all', 'heading'\]"):
        dd.DiabloSimulation(_config(faults=[dict(fault, target="gyro")]),
                            sensors=_with(compass=compass()))
    with pytest.raises(ConfigError, match=r"faults\[0\]\.sensor=None: stuck needs a sensor"):
        _config(faults=[dict(fault, sensor=None)])
    with pytest.raises(ConfigError, match=r"sensor='imu': only dropout, stuck and nan"):
        _config(faults=[{"t": 0.2, "kind": "imu_stuck", "sensor": "imu"}])


def test_the_named_kinds_are_the_generic_ones_on_their_sensor():
    """imu_stuck on the gyro = stuck on the IMU's gyro; encoder_stuck = stuck on the
    encoders (the rate of a stuck angle reads zero)."""
    from diablo_drake.hardware.faults import Fault, SensorFaults

    frames = np.random.default_rng(3).normal(size=(20, IMU.size + JOINTS.size))
    for named, generic in (
            (Fault("imu_stuck", 0.005, 0.01, "gyro"),
             Fault("stuck", 0.005, 0.01, "gyro", sensor="imu")),
            (Fault("encoder_stuck", 0.005, 0.01, "left_knee"),
             Fault("stuck", 0.005, 0.01, "left_knee", sensor="encoders")),
            (Fault("imu_nan", 0.005, 0.01, "accel"),
             Fault("nan", 0.005, 0.01, "accel", sensor="imu"))):
        outs = []
        for fault in (named, generic):
            system = SensorFaults([fault], DT)
            ctx = system.CreateDefaultContext()
            system.prime(ctx, frames[0][:IMU.size], frames[0][IMU.size:])
            out = []
            for k, u in enumerate(frames):
                ctx.SetTime(k * DT)
                system.GetInputPort("imu").FixValue(ctx, u[:IMU.size])
                system.GetInputPort("joints").FixValue(ctx, u[IMU.size:])
                out.append(np.concatenate([system.GetOutputPort("imu").Eval(ctx),
                                           system.GetOutputPort("joints").Eval(ctx)]))
                ctx.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(ctx))
            outs.append(np.array(out))
        np.testing.assert_array_equal(outs[0], outs[1])
        assert not np.array_equal(outs[0], frames, equal_nan=True)


def test_the_delay_reaches_the_compass():
    """The station's heading is the compass's reading 3 periods late: its white noise
    (0.03 rad a sample, new each period) lines up at a shift of 3 and no other. (The reading
    after ``AdvanceTo`` and the one the delay line sampled see the plant one step apart, as
    for the encoders: the heading moves less than 1e-4 rad a step standing.)"""
    delay_s = 0.003
    sim = dd.DiabloSimulation(_config(sensors={"delay_s": delay_s}),
                              sensors=_with(compass=compass()))
    readings = []
    for k in range(40):
        sim.simulator.AdvanceTo(k * DT)
        readings.append((_port(sim, "compass", "heading")[0],
                         _station_output(sim, "heading")[0]))
    raw, out = np.array(readings).T
    for shift in (2, 3, 4):
        late = np.abs(out[5:] - raw[5 - shift:len(raw) - shift]).max()
        assert (late < 1e-4) == (shift == 3), (shift, late)


# --------------------------------------------------------------------------------------------
# The estimator's heading correction against its closed form
# --------------------------------------------------------------------------------------------
def _level_readings(gyro_z):
    imu = np.zeros(IMU.size)
    imu[IMU["gyro_z"]] = gyro_z
    imu[IMU["accel_z"]] = 9.81
    joints = np.zeros(JOINTS.size)
    for side in ("left", "right"):
        joints[JOINTS[f"{side}_knee_angle"]] = -1.4
    return imu, joints


def _run_estimator(config, gyro_z, heading_of_time, ticks):
    estimator = StateEstimator(config, inputs=("heading",))
    context = estimator.CreateDefaultContext()
    imu, joints = _level_readings(gyro_z)
    estimator.get_input_port(0).FixValue(context, imu)
    estimator.get_input_port(1).FixValue(context, joints)
    heading = estimator.GetInputPort("heading")
    estimator.prime(context, imu, joints, [heading_of_time(-DT)])
    yaws = []
    for k in range(ticks):
        context.SetTime(k * DT)
        heading.FixValue(context, [heading_of_time(k * DT)])
        context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
        yaws.append(estimator.get_output_port(0).Eval(context)[ESTIMATE["yaw"]])
    f = context.get_discrete_state(estimator.filter_state).CopyToVector()
    return np.array(yaws), f


def test_heading_correction_settles_where_the_complementary_filter_says():
    """Level, a gyro reading b, a compass reading H: over the reference window the yaw
    integrates b and heading0 is the mean of H less it; then y <- y + b dt + (dt / tau)
    (H - heading0 - y - b dt), whose fixed point is H - heading0 + (tau - dt) b."""
    b, H, tau, window = 0.01, 1.2, 0.05, 0.02
    config = EstimatorConfig(gyro_bias_time_constant_s=0.0, heading_time_constant_s=tau,
                             heading_reference_s=window)
    yaws, f = _run_estimator(config, b, lambda t: H, ticks=2000)
    n = round(window / DT)  # the window's updates, after the boot reading (yaw 0)
    gyro_yaw = DT * b * np.arange(0, n + 1)  # at boot, then after each update
    assert f[-1] == pytest.approx(H - gyro_yaw.mean(), abs=1e-12)
    assert yaws[-1] == pytest.approx(H - f[-1] + (tau - DT) * b, abs=1e-9)


def test_heading_correction_wraps_at_pi():
    """Turning at 1 rad/s through +-pi: the compass's wrapped reading keeps the estimate's
    yaw on the gyro's unwrapped one (a correction toward the unwrapped difference)."""
    rate, h0 = 1.0, 3.0
    config = EstimatorConfig(gyro_bias_time_constant_s=0.0, heading_time_constant_s=0.2,
                             heading_reference_s=0.0)
    yaws, _ = _run_estimator(config, rate,
                             lambda t: (h0 + rate * (t + DT) + math.pi) % (2 * math.pi)
                             - math.pi, ticks=1000)
    np.testing.assert_allclose(yaws, rate * DT * np.arange(1, 1001), atol=1e-9)


# --------------------------------------------------------------------------------------------
# The registry's checks and the symmetry declaration
# --------------------------------------------------------------------------------------------
def test_compass_declares_the_symmetries_it_breaks():
    assert set(compass().breaks) == {"heading", "estimator yaw offset"} <= set(SYMMETRIES)
    assert all(not spec.breaks for spec in default_sensors().values())


@pytest.mark.parametrize("change, match", [
    ({"noise_stream": 2}, r"noise_stream=2: sensor 'imu' has it already"),
    ({"output": "joints"}, r"output='joints': sensor 'encoders'"),
    ({"output": "plant_state"}, r"a station output of its own"),
    ({"layout": Layout("gyro_x")}, r"channel 'gyro_x' is a channel of sensor 'imu'"),
    ({"breaks": ("roll",)}, r"breaks=\['roll'\]"),
])
def test_clashing_registrations_are_refused(change, match):
    with pytest.raises(SensorError, match=match):
        check_sensors(_with(compass=dc.replace(compass(), **change)))


def test_a_sensor_named_as_a_controller_is_refused():
    with pytest.raises(SensorError, match=r"sensors\['height'\]: a controller's system"):
        dd.DiabloSimulation(_config(), sensors=_with(height=_height_spec()))


# --------------------------------------------------------------------------------------------
# The drift it removes
# --------------------------------------------------------------------------------------------
def test_the_compass_bounds_the_heading_drift_driving_straight():
    """straight-2ms turns at a drift d without the compass. With it, the heading's change
    over the run is bounded by the filter's lag d tau plus three sigmas of its reference
    (the compass noise averaged over the window and half the window's gyro drift). The gyro's
    z bias refined only while standing, so that straight-2ms drifts without the compass."""
    config = dd.load_config("straight-2ms", {"estimator": {"gyro_bias_while_driving": False}},
                            warn=False)
    off = dd.DiabloSimulation(config).run()
    on = dd.DiabloSimulation(config, sensors=_with(compass=compass())).run()
    minutes = (off.times[-1] - off.times[0]) / 60.0
    d = abs(off.metrics["heading_drift_radpm"]) / 60.0  # rad/s
    est = config.estimator
    sigma = CompassNoise().sigma_rad
    reference = math.hypot(sigma * math.sqrt(DT / est.heading_reference_s),
                           d * est.heading_reference_s / 2)
    bound = d * est.heading_time_constant_s + 3 * reference
    turned = abs(on.metrics["heading_drift_radpm"]) * minutes
    assert turned < bound < abs(off.metrics["heading_drift_radpm"]) * minutes
    command = on.logs["command"].data[COMMAND["yaw_rate"]]
    late = on.times >= 3.5  # holding 2 m/s: the heading holds
    assert abs(heading_drift(on.times[late], on.truth["yaw"][late], command[late])) \
        < abs(heading_drift(off.times[late], off.truth["yaw"][late],
                            off.logs["command"].data[COMMAND["yaw_rate"]][late]))


def test_with_the_compass_the_closed_loop_is_stable_and_the_heading_neutral():
    """The compass makes the heading observable but not absolute: turning the robot with the
    estimator's boot reference (filter.heading0) is neutral, and nothing else is left at
    |lambda| = 1 (the linearisation reads the reference as part of the heading)."""
    sim = dd.DiabloSimulation(_config(), sensors=_with(compass=compass()))
    analysis = sim.linearize()
    heading = [m for m in analysis.neutral_modes if m.label == "heading (world yaw)"]
    assert heading and "heading0" in heading[0].reason
    assert analysis.stable, analysis
