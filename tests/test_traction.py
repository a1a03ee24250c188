"""The estimator's traction test (wheels_grip) and what it gates: the gyro's z bias refined
against the wheels' differential odometry while driving, and the accelerometer's
compensation, which a wheel spinning in the air or slipping no longer feeds. Synthetic
readings, checked against the recursions written out here and scipy's rotations."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from diablo_drake.estimation.complementary import (
    FILTER_FIELDS,
    ComplementaryFilter,
    EstimatorConfig,
    wheels_grip,
)
from diablo_drake.params import GRAVITY, Geometry
from diablo_drake.signals import ESTIMATE, IMU, JOINTS

DT = 0.001
BIAS = FILTER_FIELDS.index("gyro_bias_z")


def _reading(pitch, roll, forward_accel=0.0, gyro=(0.0, 0.0, 0.0)):
    """The IMU's reading for a head at (yaw 0, pitch, roll) accelerating forward along world
    +x: the specific force (a, 0, g) in the IMU frame (scipy's rotation), and the gyro."""
    r = Rotation.from_euler("ZYX", [0.0, pitch, roll])
    accel = r.inv().apply([forward_accel, 0.0, GRAVITY])
    reading = [0.0] * IMU.size
    reading[0:3], reading[3:6] = list(gyro), list(accel)
    return reading


def _joints(wheel_angle, wheel_rate, knee=-1.2):
    """Both legs alike at hip 0 and ``knee``, the wheels at ``wheel_angle``, ``wheel_rate``:
    ``wheel_angle``/``wheel_rate`` are (left, right)."""
    j = [0.0] * JOINTS.size
    for k, side in enumerate(("left", "right")):
        j[JOINTS[f"{side}_knee_angle"]] = knee
        j[JOINTS[f"{side}_wheel_angle"]] = wheel_angle[k]
        j[JOINTS[f"{side}_wheel_rate"]] = wheel_rate[k]
    return j


def _tilt(pitch, roll):
    return math.sin(pitch), math.cos(pitch), math.sin(roll), math.cos(roll)


# --------------------------------------------------------------------------------------------
# The slip test on synthetic signals
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("pitch, roll", [(0.0, 0.0), (0.3, 0.0), (-0.2, 0.1), (1.0, -0.05)])
def test_the_imu_forward_acceleration_is_the_heads(pitch, roll):
    """The gate compares the wheels' implied acceleration with the reading's component along
    the head's forward horizontal direction, which is the head's forward acceleration at any
    attitude (gravity has none along it): the gate's edge sits at slip_accel_mps2 exactly."""
    cfg = EstimatorConfig()
    a = 1.5
    reading = _reading(pitch, roll, a)[3:6]
    tilt = _tilt(pitch, roll)
    edge = cfg.slip_accel_mps2
    assert wheels_grip(reading, a, tilt, cfg)
    assert wheels_grip(reading, a + 0.99 * edge, tilt, cfg)
    assert wheels_grip(reading, a - 0.99 * edge, tilt, cfg)
    assert not wheels_grip(reading, a + 1.01 * edge, tilt, cfg)
    assert not wheels_grip(reading, a - 1.01 * edge, tilt, cfg)


@pytest.mark.parametrize("g_fraction", [0.0, 0.15, 0.69, 1.31, 2.5])
def test_a_reading_far_from_one_g_is_not_traction(g_fraction):
    """In the air (near 0 g) or in an impact (several g) the wheels carry nothing, whatever
    they imply: outside accel_trust_band (0.3) no grip, even with the accelerations equal."""
    cfg = EstimatorConfig()
    reading = [0.0, 0.0, g_fraction * GRAVITY]
    assert not wheels_grip(reading, 0.0, _tilt(0.0, 0.0), cfg)
    assert wheels_grip([0.0, 0.0, GRAVITY], 0.0, _tilt(0.0, 0.0), cfg)


# --------------------------------------------------------------------------------------------
# The z bias while driving
# --------------------------------------------------------------------------------------------
def _drive(cfg, b, pitch, ticks, speed=1.0, gyro_noise=None):
    """Drive straight at ``speed`` with the head held at ``pitch``, the gyro's z reading
    b (+ noise): the bias estimate after each update."""
    law = ComplementaryFilter(cfg)
    R = cfg.rolling_radius(Geometry())
    rate = speed / R
    biases = []
    e, f = law.start(_reading(pitch, 0.0, gyro=(0.0, 0.0, b)), _joints((0.0, 0.0), (rate, rate)))
    for n in range(1, ticks + 1):
        z = b + (0.0 if gyro_noise is None else gyro_noise[n - 1])
        angle = rate * n * DT
        e, f = law.step(_reading(pitch, 0.0, gyro=(0.0, 0.0, z)),
                        _joints((angle, angle), (rate, rate)), f, e, False)
        biases.append(f[BIAS])
    return np.array(biases), e


@pytest.mark.parametrize("pitch", [0.0, 1.0])
def test_the_z_bias_converges_while_driving_as_its_recursion_says(pitch):
    """Driving straight at 1 m/s, the odometry reads no turn and the gyro b: the estimate
    is the running mean of b (b at once) and stays there; with a gyro noise e_n, the running
    mean of b + e_n for tau / dt updates, then b_n+1 = b_n + (dt / tau)(b + e_n - b_n). The
    head held at 1 rad reads the bias as b / cos(pitch) in the yaw rate; the innovation's
    scaling by cos(pitch) keeps the recursion that of b."""
    cfg = EstimatorConfig(dt_s=DT, gyro_bias_time_constant_s=0.05)
    b = 0.004
    biases, estimate = _drive(cfg, b, pitch, 200)
    np.testing.assert_allclose(biases, b, rtol=1e-9)
    assert estimate[ESTIMATE["speed"]] == pytest.approx(1.0, rel=1e-12)

    noise = np.random.default_rng(3).normal(0.0, 0.01, 200)
    biases, _ = _drive(cfg, b, pitch, 200, gyro_noise=noise)
    n_mean = round(cfg.gyro_bias_time_constant_s / DT)
    expected, k = [], DT / cfg.gyro_bias_time_constant_s
    for n, z in enumerate(b + noise):
        if n < n_mean:
            expected.append(np.mean(b + noise[:n + 1]))
        else:
            expected.append(expected[-1] + k * (z - expected[-1]))
    np.testing.assert_allclose(biases, expected, rtol=1e-6, atol=1e-12)


def test_standing_only_refinement_leaves_the_bias_while_driving():
    """gyro_bias_while_driving false: the robot moves, the bias estimate stays at zero."""
    cfg = EstimatorConfig(dt_s=DT, gyro_bias_while_driving=False)
    biases, _ = _drive(cfg, 0.004, 0.0, 100)
    assert np.all(biases == 0.0)


def test_a_wheel_slipping_alone_is_not_read_as_a_bias():
    """One wheel spinning 1 m/s faster than the other (an odometry turn of 2 rad/s), the gyro
    reading no turn: the yaw gate (and the odometry's turn rate) keep the bias at zero."""
    cfg = EstimatorConfig(dt_s=DT)
    law = ComplementaryFilter(cfg)
    R = cfg.rolling_radius(Geometry())
    rates = (1.0 / R, 2.0 / R)
    e, f = law.start(_reading(0.0, 0.0), _joints((0.0, 0.0), rates))
    for n in range(1, 101):
        e, f = law.step(_reading(0.0, 0.0), _joints((rates[0] * n * DT, rates[1] * n * DT),
                                                    rates), f, e, False)
    assert f[BIAS] == 0.0


# --------------------------------------------------------------------------------------------
# The attitude while the wheels spin in the air
# --------------------------------------------------------------------------------------------
def _spin_up(law, reading, ticks, alpha):
    """The wheels accelerate at ``alpha`` rad/s^2 (from rest) under a constant reading; the
    last estimate."""
    e, f = law.start(_reading(0.0, 0.0), _joints((0.0, 0.0), (0.0, 0.0)))
    for n in range(1, ticks + 1):
        t = n * DT
        w = alpha * t
        e, f = law.step(reading, _joints((0.5 * alpha * t * t,) * 2, (w, w)), f, e, False)
    return e


def test_wheels_spinning_up_in_free_fall_leave_the_pitch_alone():
    """In free fall (the accelerometer reads 0.15 g) the wheels spin up at 110 rad/s^2, so
    they imply 10 m/s^2 forward: taken off the reading, that made it about 1 g pointing
    forward, inside the trust band, and the pitch was pulled toward it. Without traction
    the reading is not compensated, and 0.15 g is refused: with the gyro at zero the pitch
    stays exactly zero."""
    law = ComplementaryFilter(EstimatorConfig(dt_s=DT))
    free_fall = [0.0, 0.0, 0.0, 0.0, 0.0, 0.15 * GRAVITY]
    e = _spin_up(law, free_fall, 120, 110.0)
    assert e[ESTIMATE["pitch"]] == 0.0


def test_held_up_with_spinning_wheels_the_accelerometer_still_pulls():
    """A robot held up at rest with its wheels spinning up reads 1 g: no traction, but the
    reading is within slip_trust_band and is where up is. Read at a pitch of 0.1 rad
    against an estimate at zero (the gyro at zero), the estimate goes to it as the
    complementary filter's small-angle recursion p <- p + (dt / tau)(0.1 - p) says."""
    cfg = EstimatorConfig(dt_s=DT)
    law = ComplementaryFilter(cfg)
    ticks = 300
    e = _spin_up(law, _reading(0.1, 0.0), ticks, 110.0)
    k = DT / cfg.attitude_time_constant_s
    assert e[ESTIMATE["pitch"]] == pytest.approx(0.1 * (1.0 - (1.0 - k) ** ticks), rel=0.01)


# --------------------------------------------------------------------------------------------
# Closed loop: the figures docs/estimation.md gives
# --------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_straight_2ms_holds_its_heading_on_both_engines():
    """straight-2ms under 0.03 rad/min of heading drift on Drake and in the MuJoCo loop,
    which call the same law; the bias refined only while standing drifts 0.145."""
    pytest.importorskip("mujoco")
    from diablo_drake.mujoco.crosscheck import resolve
    from diablo_drake.mujoco.loop import MujocoLoop
    from diablo_drake.scenarios.run import run_scenario

    config = resolve("straight-2ms")
    for result in (run_scenario(config, duration=config.duration_s),
                   MujocoLoop(config).run(config.duration_s)):
        assert not result.metrics["fell"]
        assert abs(result.metrics["heading_drift_radpm"]) < 0.03


@pytest.mark.slow
def test_pitch_estimate_through_the_step_and_the_drop():
    """obstacle: the 8 cm step at 1 m/s, then the 8 cm drop off its far side (its top is
    0.5 m long). The robot turned 5 mrad before the ramp (a square hit defeats the step
    reflex: docs/estimation.md): it crosses, and the pitch estimate stays within 0.03 rad
    of the truth through the impact, the hop, the drop and the landings."""
    import diablo_drake as dd

    command = {"leg_length_m": 0.20, "pitch_rad": 0.0, "roll_rad": 0.0, "split_rad": 0.0}
    config = dd.load_config("obstacle", {"commands": [
        {"t": 0.0, "speed_mps": 0.0, "yaw_rate_radps": 0.0, **command},
        {"t": 0.2, "speed_mps": 0.0, "yaw_rate_radps": 0.005},
        {"t": 1.2, "yaw_rate_radps": 0.0}, {"t": 1.7, "speed_mps": 1.0}]}, warn=False)
    result = dd.DiabloSimulation(config).run()
    m = result.metrics
    assert not m["fell"]
    terrain = config.terrain
    assert result.truth["x"][-1] > terrain.start_x_m + terrain.length + 0.3  # off the drop
    assert m["max_estimation_error_pitch_rad"] < 0.03
