"""The paper's complementary-filter state estimator.

Attitude: the world's "up" direction seen in the IMU frame, u, is propagated with the gyro
(u' = -w x u) and pulled toward the accelerometer's direction with gain dt / tau (the
complementary filter's crossover at 1 / tau). Before that pull the accelerometer reading is
corrected by the head's horizontal acceleration, which the wheels and leg encoders measure
(the derivative of the hip's forward speed, and v * yaw rate sideways), so that speeding up
to 2 m/s does not read as a pitch. Pitch and roll follow from u (yaw-pitch-roll angles),
their rates from the gyro by the Euler-angle kinematics; yaw integrates the yaw rate.

Heading (optional ``heading`` input, a compass: :mod:`diablo_drake.hardware.compass`): the
estimate's yaw still reads zero at start. The heading at boot (``heading0``) is the mean of
the compass's reading less the gyro's yaw over the first ``heading_reference_s``; from then
the gyro's yaw is pulled toward the reading less ``heading0`` with gain dt / tau_h
(``heading_time_constant_s``). A constant compass bias cancels.

Legs: rod angle theta = pitch + hip + knee / 2, leg length 2 L cos(knee / 2); position and
speed from the wheels, x = R (pitch + hip + wheel), averaged over the two legs (see
:mod:`diablo_drake.model.kinematics`).
"""

# No `from __future__ import annotations`: the config loader (diablo_drake.loader.load)
# reads this module's config dataclasses' real types.

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.fields import at, spec
from diablo_drake.params import GRAVITY, Geometry
from diablo_drake.signals import ACCEL, ESTIMATE, GYRO, HEADING, IMU, JOINTS, SIDES
from diablo_drake.systems import (
    SCALARS,
    Coordinate,
    SidePair,
    StateGroup,
    as_array,
    value_of,
    wrap_angle,
)

# Internal filter state: up vector (3), yaw, x offset (x reads 0 at start), the hip's
# previous forward speed, filtered forward acceleration, the gyro's z bias, the number of
# its refinements so far (capped where the gain reaches dt / tau); with a heading input,
# the heading read at boot (what the estimate's zero yaw is).
_UP, _YAW, _X0, _V_PREV, _A_FWD, _BIAS_Z, _BIAS_N, _HEADING0 = slice(0, 3), 3, 4, 5, 6, 7, 8, 9
FILTER_FIELDS = ("up_x", "up_y", "up_z", "yaw", "x0", "v_prev", "a_fwd", "gyro_bias_z",
                 "gyro_bias_samples")
HEADING_FILTER_FIELDS = (*FILTER_FIELDS, "heading0")
#: The estimator's optional inputs (a registered sensor with that output feeds one), with
#: their layouts.
OPTIONAL_INPUTS = {"heading": HEADING}

# The held states as the closed-loop analysis names them (systems.StateGroup): what mode
# labels say, and the parity under the robot's left/right mirror.
FILTER_GROUP = StateGroup("filter", FILTER_FIELDS, {
    "up_x": Coordinate("estimator pitch", 1), "up_y": Coordinate("estimator roll", -1),
    "up_z": Coordinate("estimator pitch", 1), "yaw": Coordinate("estimator yaw", -1),
    "x0": Coordinate("estimator x offset", 1),
    "v_prev": Coordinate("estimator accel filter", 1),
    "a_fwd": Coordinate("estimator accel filter", 1),
    "gyro_bias_z": Coordinate("estimator gyro bias", -1),
    "gyro_bias_samples": Coordinate("estimator gyro bias", 1)})
# With a heading input: heading0 is constant after boot; turning the robot with it is the
# heading symmetry the compass leaves (docs/sensors.md).
HEADING_FILTER_GROUP = StateGroup("filter", HEADING_FILTER_FIELDS, {
    **FILTER_GROUP.coordinates, "heading0": Coordinate("estimator heading reference", -1)})
_SIGNAL_GROUPS = {"pitch": ("pitch", "pitch_rate"), "mean pendulum": ("pendulum", "pendulum_rate"),
                  "x": ("x", "speed"), "roll": ("roll", "roll_rate"),
                  "yaw": ("yaw", "yaw_rate"), "split": ("split", "split_rate")}
ESTIMATE_GROUP = StateGroup("estimate", tuple(ESTIMATE.names), {
    **{name: Coordinate(group, -1 if group in ("roll", "yaw", "split") else 1)
       for group, names in _SIGNAL_GROUPS.items() for name in names},
    **{(f"{name}_left", f"{name}_right"): SidePair("mean pendulum", "split")
       for name in ("pendulum", "pendulum_rate")},
    **{(f"{name}_left", f"{name}_right"): SidePair("leg length", "leg length difference")
       for name in ("leg_length", "leg_rate", "knee")}})


_ONE_TICK = at("controllers.balance.dt_s", label="controllers.balance.dt_s")


@dc.dataclass
class EstimatorConfig:
    # The controller period, set by the builder (controllers.balance.dt_s); not a YAML field.
    dt_s: float = dc.field(default=0.001, metadata={"yaml": False})
    # Attitude crossover [est]: 0.5 s trusts the gyro over the accelerometer for motions
    # faster than ~0.3 Hz; a 0.005 rad/s gyro bias then costs 0.0025 rad of pitch.
    # Each correction below is an Euler step x += (dt / tau) (u - x): at least one
    # controller period keeps dt / tau <= 1 (no overshoot; beyond 2 it diverges).
    attitude_time_constant_s: float = spec(0.5, lo=_ONE_TICK, hi=1e12)
    # Low-pass on the differentiated hip speed used to correct the accelerometer [est].
    accel_filter_time_constant_s: float = spec(0.02, lo=0.0, hi=10.0, lo_open=True)
    # Accelerometer readings this far from 1 g are ignored (impacts, free fall).
    accel_trust_band: float = spec(0.3, lo=0.0, hi=10.0)
    accel_compensation: bool = True
    # Wheel odometry uses the rolling radius, not the nominal one: a tyre (here the point
    # contact's 1e5 N/m, models/diablo.urdf) deflects under half the robot's weight by
    # 22.9 kg * 9.81 / 2 / 1e5 N/m = 1.1 mm, and rolls on R - 1.1 mm. With the nominal R
    # the odometry read 1.2 % fast (measured: estimated vs true speed at 2 m/s, 0.025 m/s)
    # and the robot tracked its speed command that much slow. A real robot calibrates the
    # same number from a measured run.
    tyre_deflection_m: float = spec(0.0011, lo=0.0, hi=0.05)
    # The gyro's z bias [est], refined against the wheels' differential odometry while the
    # wheels grip (the traction test below, `wheels_grip`), standing or driving: the yaw
    # loop turns the robot until the gyro (less its estimated bias) reads zero, so the gyro
    # alone cannot see its own z bias, but the wheels see the turn. Left uncorrected, the
    # 0.003 rad/s z bias of `balance` turned the robot 0.19 rad a minute, and refined only
    # while standing, straight-2ms drifted 0.147 rad/min once it drove. The time constant
    # 2 s averages the odometry's noise (0.01 rad/s at 1 kHz) to about 2e-4 rad/s. The x
    # and y biases are left to the attitude filter's accelerometer pull (refining them
    # against a zero rate slowed the balance's position modes by 25 %). 0 turns it off.
    gyro_bias_time_constant_s: float = spec(2.0, lo=0.0, hi=1e6,
                                            note="0 (off) or at least controllers.balance.dt_s")
    # false: refine the z bias only while the robot stands still (wheels, legs and body all
    # but at rest: the two `still_` fields), against the wheels' own speeds; true: whenever
    # the wheels grip and turn slower than `still_rate_radps`.
    gyro_bias_while_driving: bool = True
    # |each wheel's ground speed| below this is "still"
    still_speed_mps: float = spec(0.05, lo=0.0, hi=10.0, lo_open=True)
    # |each body rate (less bias)| and the odometry yaw rate. Driving, the odometry's yaw
    # rate must stay under it for the bias to be refined: the odometry's scale (the rolling
    # radius over the track) is known to about 1 %, which at 0.1 rad/s is 0.001 rad/s of
    # bias, a fifth of its 1-sigma; in a 3 rad/s turn it would be 0.03 rad/s.
    still_rate_radps: float = spec(0.1, lo=0.0, hi=10.0, lo_open=True)
    # The traction test's forward-acceleration gate (`wheels_grip`): the wheels grip while
    # the forward acceleration they imply (the accelerometer compensation's `a_fwd`) and
    # the IMU's own forward acceleration differ by less than this. Measured at 1 kHz with
    # the noise on, balance and straight-2ms: 99.9 % of ticks under 1.1 m/s^2, all under
    # 1.2 (the differentiated wheel rates' noise through the 20 ms filter, and the head's
    # own rotation about the hips); wheels spinning up in the air read 8 to 13 m/s^2, and
    # a wheel stopped by a step's edge more. A pitch error e adds g e, so the gate is
    # also open until the estimate is 0.2 rad off; beyond that the accelerometer is still
    # used, uncompensated, and pulls the estimate back in.
    slip_accel_mps2: float = spec(2.0, lo=0.0, hi=1e6, lo_open=True)
    # Without traction (wheels_grip false) the accelerometer is used, uncompensated, only
    # this close to 1 g. Its norm is sqrt(g^2 + a^2) under a horizontal acceleration a, so
    # 0.02 admits at most a = g sqrt(2 * 0.02) = 0.2 g, the same 0.2 rad of pitch as the
    # forward gate: a hop's push and tuck read 0.7 to 1.4 g, a free fall 0.1 to 0.2 g, and
    # a robot held up with its wheels spinning 1 g, which is then where up is.
    slip_trust_band: float = spec(0.02, lo=0.0, hi=10.0)
    # The traction test's yaw gate, for the bias refinement: the gyro's yaw rate (less the
    # estimated bias) and the odometry's differ by less than this, which is 20 sigma of
    # the gyro's z bias (0.005 rad/s) and 10 of the odometry's noise: a wheel slipping
    # sideways or spinning alone reads more, and a bias larger than this is not learnt.
    slip_yaw_rate_radps: float = spec(0.1, lo=0.0, hi=10.0, lo_open=True)
    # The heading correction's time constant, read only with a heading input (a compass
    # registered: hardware/compass.py). The correction is a complementary filter: the gyro
    # for fast turns, the compass for the slow drift. Its error from a gyro drift d is
    # d tau, from the compass's white noise sigma sqrt(dt / (2 tau)): at straight-2ms's
    # 0.0025 rad/s (0.15 rad/min) and sigma 0.03 rad, 0.0025 rad and 0.0007 rad at 1 s.
    # The simulated optimum, tau^3 = sigma^2 dt / (4 d^2), is 0.33 s; 1 s is longer because
    # a real compass also reads slow magnetic disturbances (steel, motor currents) that the
    # model leaves out, and stays 3x slower than the yaw-split loop's slowest closed-loop
    # pole (-3.0 rad/s at 0.20 m: control/antisymmetric.py), so the loop sees the
    # correction as a slow move of its reference.
    heading_time_constant_s: float = spec(1.0, lo=_ONE_TICK, hi=1e6)
    # The heading at boot (what the estimate's zero yaw is) is averaged over this long
    # first (with a heading input): one reading would be 0.03 rad off (the compass's white
    # noise), and the robot would turn by that as the correction sets in. Over T the mean
    # is off by sigma sqrt(dt / T) from the noise and by b T / 2 from a gyro z bias b that
    # the gyro's yaw integrates meanwhile; with sigma 0.03 rad and b 0.005 rad/s (the bias's
    # 1 sigma) their root sum of squares is least near T = (2 sigma^2 dt / b^2)^(1/3)
    # = 0.42 s: 0.5 s, 0.0018 rad. 0: the boot reading alone.
    heading_reference_s: float = spec(0.5, lo=0.0, hi=60.0)

    def rolling_radius(self, geometry: Geometry) -> float:
        return geometry.wheel_radius_m - self.tyre_deflection_m


# Index constants, looked up once: the estimator runs at 1 kHz.
_E = ESTIMATE.i
_PITCH, _ROLL, _SPEED, _YAW_RATE = _E["pitch"], _E["roll"], _E["speed"], _E["yaw_rate"]
_GYRO_X, _GYRO_Y, _GYRO_Z = GYRO
_ACCEL_X, _ACCEL_Y, _ACCEL_Z = ACCEL
_JOINT_INDEX = tuple(
    tuple(JOINTS[f"{side}_{joint}"] for joint in ("hip_angle", "knee_angle", "wheel_angle",
                                                   "hip_rate", "knee_rate", "wheel_rate"))
    for side in SIDES)
_LEG_KEYS = ("pendulum", "pendulum_rate", "leg_length", "knee", "leg_rate")
_LEG_INDEX = tuple(tuple(_E[f"{key}_{side}"] for key in _LEG_KEYS) for side in SIDES)


def _dot3(a, b, c):
    """a^2 + b^2 + c^2 as numpy sums it (its dot product's rounding, so that the filter's
    numbers stay those of the vector form it was written in)."""
    v = np.array([a, b, c])
    return v @ v


class ComplementaryFilter:
    """The estimator's per-tick law, a plain object: what :class:`StateEstimator` (the
    LeafSystem) runs at each update, and what a loop outside Drake calls the same way
    (:mod:`diablo_drake.mujoco`).

    ``step(imu, joints, filter_state, previous, initializing) -> (estimate, filter_state)``:
    lists (``IMU``, ``JOINTS``, the ``FILTER_FIELDS``, ``ESTIMATE`` layouts) of Python floats,
    or AutoDiffXd objects with ``autodiff=True`` (then numpy's sin and cos). ``initializing``:
    the boot-time calibration from one set of readings taken at rest (attitude from the
    accelerometer alone, yaw and x at zero; ``filter_state`` and ``previous`` are not read).
    :meth:`start` is that step from zeros. ``heading=True``: the filter state has
    ``HEADING_FILTER_FIELDS`` and ``step`` takes a ``heading`` reading (``HEADING`` layout).
    """

    def __init__(self, config: EstimatorConfig = None, geometry: Geometry = None,
                 autodiff: bool = False, heading: bool = False):
        self.config = config or EstimatorConfig()
        self.geometry = geometry or Geometry()
        self.heading = bool(heading)
        self.filter_fields = HEADING_FILTER_FIELDS if heading else FILTER_FIELDS
        # Scalar maths: the math module's sin and cos for doubles (several times faster on
        # a Python float than numpy's, and they round the same: checked bit for bit),
        # numpy's for AutoDiffXd. tan and arctan2 stay numpy's: math's round differently.
        self._sin, self._cos = (np.sin, np.cos) if autodiff else (math.sin, math.cos)

    def start(self, imu, joints, heading=None):
        """(estimate, filter_state) of the boot-time calibration from these readings."""
        return self.step(imu, joints, [0.0] * len(self.filter_fields), [0.0] * ESTIMATE.size,
                         initializing=True, heading=heading)

    def _legs(self, pitch, pitch_rate, joints):
        """Per side: (rod angle, its rate, leg length, knee, leg rate, wheel travel,
        speed), from ``joints`` as a list."""
        sin, cos = self._sin, self._cos
        geo = self.geometry
        L, R = geo.thigh_length_m, self.config.rolling_radius(geo)
        out = []
        for i_hip, i_knee, i_wheel, i_hip_rate, i_knee_rate, i_wheel_rate in _JOINT_INDEX:
            hip, knee, wheel = joints[i_hip], joints[i_knee], joints[i_wheel]
            hip_rate, knee_rate = joints[i_hip_rate], joints[i_knee_rate]
            wheel_rate = joints[i_wheel_rate]
            out.append((
                pitch + hip + 0.5 * knee,
                pitch_rate + hip_rate + 0.5 * knee_rate,
                2.0 * L * cos(0.5 * knee),
                knee,
                -L * sin(0.5 * knee) * knee_rate,
                R * (pitch + hip + wheel),
                R * (pitch_rate + hip_rate + wheel_rate),
            ))
        return out

    def step(self, imu, joints, f, prev, initializing: bool, heading=None, sample: int = 0):
        """One update (see the class docstring): ``f`` the filter state, ``prev`` the
        previous estimate; with ``heading=True``, ``heading`` the compass's reading and
        ``sample`` the update's index (0 at t = 0, after the boot calibration). Returns the
        new estimate and filter state, as lists."""
        # Lists of Python floats (AutoDiffXd objects when T is AutoDiffXd): scalar
        # arithmetic on them is several times cheaper than on numpy scalars, and rounds
        # the same.
        sin, cos = self._sin, self._cos
        cfg = self.config
        dt = cfg.dt_s
        ax, ay, az = imu[_ACCEL_X], imu[_ACCEL_Y], imu[_ACCEL_Z]
        # the gyro, its z less its estimated bias (zero at start: the boot calibration
        # is one reading, too short to tell a bias from the body's motion)
        bias_z = 0.0 * ax if initializing else f[_BIAS_Z]
        gx, gy, gz = imu[_GYRO_X], imu[_GYRO_Y], imu[_GYRO_Z] - bias_z

        if initializing:
            a2 = _dot3(ax, ay, az)
            if value_of(a2) > 1.0:
                n = np.sqrt(a2)
                up_pred = (ax / n, ay / n, az / n)
            else:
                up_pred = (0.0 * ax, 0.0 * ax, 1.0 + 0.0 * ax)
            a_fwd = 0.0 * ax
            pitch0, roll0 = _tilt(up_pred)
        else:
            u0, u1, u2 = f[_UP]
            # u' = -w x u
            up_pred = (u0 - dt * (gy * u2 - gz * u1), u1 - dt * (gz * u0 - gx * u2),
                       u2 - dt * (gx * u1 - gy * u0))
            a_fwd = f[_A_FWD]
            pitch0, roll0 = prev[_PITCH], prev[_ROLL]

        # Traction: the wheels' speeds tell the head's acceleration only while they grip
        # (wheels_grip). Without it (in the air, slipping, in an impact) the head's
        # acceleration is unknown, and the reading is used as it is only within
        # slip_trust_band of 1 g (a robot held up with its wheels spinning, or standing with
        # a pitch estimate so far off that the gate stays shut).
        sp, cp = sin(pitch0), cos(pitch0)
        sr, cr = sin(roll0), cos(roll0)
        grip = not initializing and wheels_grip((ax, ay, az), a_fwd, (sp, cp, sr, cr), cfg)
        # Accelerometer, less the head's horizontal acceleration (in the IMU frame).
        if cfg.accel_compensation and grip:
            a_lat = prev[_SPEED] * prev[_YAW_RATE]
            # forward in the IMU frame (cp, sp sr, sp cr); lateral (0, cr, -sr)
            ax = ax - a_fwd * cp - a_lat * (0.0 * cr)
            ay = ay - a_fwd * (sp * sr) - a_lat * cr
            az = az - a_fwd * (sp * cr) - a_lat * -sr
        norm = np.sqrt(_dot3(ax, ay, az))
        up = up_pred
        band = cfg.accel_trust_band if grip else min(cfg.accel_trust_band,
                                                    cfg.slip_trust_band)
        if not initializing and abs(value_of(norm) / GRAVITY - 1.0) < band:
            k = dt / cfg.attitude_time_constant_s
            up = tuple(p + k * (a / norm - p)
                       for p, a in zip(up_pred, (ax, ay, az), strict=True))
        n_up = np.sqrt(_dot3(*up))
        up = (up[0] / n_up, up[1] / n_up, up[2] / n_up)
        pitch, roll = _tilt(up)

        # Euler-angle (yaw-pitch-roll) rates from the body rates.
        sr, cr = sin(roll), cos(roll)
        cp = cos(pitch)
        pitch_rate = cr * gy - sr * gz
        roll_rate = gx + np.tan(pitch) * (sr * gy + cr * gz)
        yaw_rate = (sr * gy + cr * gz) / cp
        yaw = 0.0 * yaw_rate if initializing else f[_YAW] + dt * yaw_rate
        if self.heading:
            yaw, heading0 = self._correct_yaw(yaw, heading[0], f, initializing, sample)

        left, right = self._legs(pitch, pitch_rate, joints)
        x_raw = 0.5 * (left[5] + right[5])
        x0 = x_raw if initializing else f[_X0]
        speed = 0.5 * (left[6] + right[6])
        # Forward speed of the head above each wheel (the wheel's, less its leg's swing
        # relative to the head), and of the hips (the IMU): their mean.
        v_left, v_right = (leg[6] + leg[4] * sin(leg[0]) + leg[2] * cos(leg[0]) * leg[1]
                           for leg in (left, right))
        v_hip = 0.5 * (v_left + v_right)
        if initializing:
            a_fwd_new = a_fwd
        else:
            k = dt / (cfg.accel_filter_time_constant_s + dt)
            a_fwd_new = a_fwd + k * ((v_hip - f[_V_PREV]) / dt - a_fwd)

        samples = 0.0 * ax if initializing else f[_BIAS_N]
        if initializing:
            pass
        elif cfg.gyro_bias_while_driving:
            bias_z, samples = self._refine_bias(bias_z, samples, yaw_rate, (v_left, v_right),
                                                cp / cr, grip)
        else:
            bias_z = self._refine_bias_standing(bias_z, (gx, gy, gz), left, right)

        estimate = [None] * ESTIMATE.size
        for name, value in (
                ("pitch", pitch), ("pendulum", 0.5 * (left[0] + right[0])),
                ("x", x_raw - x0), ("pitch_rate", pitch_rate),
                ("pendulum_rate", 0.5 * (left[1] + right[1])), ("speed", speed),
                ("roll", roll), ("roll_rate", roll_rate), ("yaw", yaw),
                ("yaw_rate", yaw_rate), ("split", right[0] - left[0]),
                ("split_rate", right[1] - left[1])):
            estimate[_E[name]] = value
        for leg, index in zip((left, right), _LEG_INDEX, strict=True):
            for k, i in enumerate(index):  # _LEG_KEYS: the first five of a leg's tuple
                estimate[i] = leg[k]
        filter_state = [up[0], up[1], up[2], yaw, x0, v_hip, a_fwd_new, bias_z, samples]
        if self.heading:
            filter_state.append(heading0)
        return estimate, filter_state

    def _correct_yaw(self, yaw, heading, f, initializing, sample):
        """(yaw, heading0): during the first ``heading_reference_s`` the gyro's yaw as it is
        and heading0 the running mean of the reading less that yaw (the boot reading the
        first sample); then the yaw pulled toward the reading less heading0 (the difference
        wrapped to [-pi, pi)), heading0 fixed."""
        if initializing:
            return yaw, heading
        cfg = self.config
        heading0 = f[_HEADING0]
        if sample * cfg.dt_s < cfg.heading_reference_s:
            return yaw, heading0 + wrap_angle(heading - yaw - heading0) / (sample + 2)
        error = wrap_angle(heading - heading0 - yaw)
        return yaw + (cfg.dt_s / cfg.heading_time_constant_s) * error, heading0

    def _refine_bias(self, bias_z, samples, yaw_rate, head_speeds, cp_over_cr, grip):
        """(bias, samples): the gyro's z bias, moved toward what makes the gyro's yaw rate
        (``yaw_rate``, less the bias) the wheels' differential odometry's, while the wheels
        grip (:func:`wheels_grip`, ``grip``), the odometry turns slower than
        ``still_rate_radps`` and the two yaw rates agree within ``slip_yaw_rate_radps``.

        The gain is 1 / (n + 1) at the n-th refinement (``samples``, from 0) until it falls
        to dt / tau (``gyro_bias_time_constant_s``), then dt / tau: the first estimates
        are the running mean of the gyro less the odometry, as a Kalman filter's gain for a
        constant whose prior (0.005 rad/s) is no tighter than one tick's odometry noise
        (0.01 rad/s), and the later ones a low-pass that follows a bias as it wanders.
        With dt / tau alone the heading turned by b tau during the convergence, 0.0064 rad
        at the 0.0032 rad/s of straight-2ms, most of its drift over its 6 s; with the
        running mean the standing start's 0.5 s bring the estimate within 0.0005 rad/s.

        The odometry's yaw rate is the difference of the head's forward speeds above the
        two wheels (``head_speeds``: each wheel's ground speed less its leg's swing, so the
        legs' split does not read as a turn) over the track, ``2 half_track``. A z bias b
        reads cos(roll) / cos(pitch) b in the Euler yaw rate, so the innovation is scaled
        back by cos(pitch) / cos(roll) (``cp_over_cr``): the estimate's error then decays
        as (1 - dt / tau)^n whatever the head's pitch (the head held at 1 rad reads the
        bias at 1.85 times in the yaw rate)."""
        cfg = self.config
        if not cfg.gyro_bias_time_constant_s > 0.0 or not grip:
            return bias_z, samples
        odometry_yaw_rate = (head_speeds[1] - head_speeds[0]) / (2.0 * self.geometry.half_track_m)
        innovation = yaw_rate - odometry_yaw_rate
        if not (abs(value_of(odometry_yaw_rate)) < cfg.still_rate_radps
                and abs(value_of(innovation)) < cfg.slip_yaw_rate_radps):
            return bias_z, samples
        floor = cfg.dt_s / cfg.gyro_bias_time_constant_s
        if value_of(samples) + 1.0 < 1.0 / floor:
            gain, samples = 1.0 / (samples + 1.0), samples + 1.0
        else:  # the cap: constant from here (an eigenvalue 0 for a linearisation)
            gain, samples = 0.0 * samples + floor, 0.0 * samples + math.ceil(1.0 / floor)
        return bias_z + gain * cp_over_cr * innovation, samples

    def _refine_bias_standing(self, bias_z, rates, left, right):
        """``gyro_bias_while_driving`` false: the gyro's z bias, moved toward the reading
        less the wheels' yaw rate while the robot stands still (``rates``: the body rates,
        z less the bias)."""
        cfg = self.config
        if not cfg.gyro_bias_time_constant_s > 0.0:
            return bias_z
        half_track = self.geometry.half_track_m
        odometry_yaw_rate = (right[6] - left[6]) / (2.0 * half_track)
        still = (max(abs(value_of(left[6])), abs(value_of(right[6])))
                 < cfg.still_speed_mps
                 and max(abs(value_of(left[4])), abs(value_of(right[4])))
                 < cfg.still_speed_mps
                 and max(abs(value_of(r)) for r in rates) < cfg.still_rate_radps
                 and abs(value_of(odometry_yaw_rate)) < cfg.still_rate_radps)
        if not still:
            return bias_z
        k = cfg.dt_s / cfg.gyro_bias_time_constant_s
        # rates[2] is the reading less the bias: reading - odometry - bias
        return bias_z + k * (rates[2] - odometry_yaw_rate)


def wheels_grip(accel, a_wheels, tilt, config: EstimatorConfig) -> bool:
    """The traction test: do the wheels carry the robot without slipping?

    Named signals: ``accel``, the accelerometer's reading (IMU frame, m/s^2); ``a_wheels``,
    the head's forward acceleration that the wheel and leg encoders imply (the filter's
    ``a_fwd``: the hips' forward speed, differentiated and low-passed); ``tilt``,
    (sin, cos of pitch, sin, cos of roll) of the attitude the reading is taken at. From
    them: the IMU's forward acceleration ``a_imu``, the reading's component along the
    head's forward horizontal direction, (cp, sp sr, sp cr) in the IMU frame (gravity has
    none along it). True when both

    * the reading is within ``accel_trust_band`` of 1 g: a robot in the air reads
      nearly 0 g, an impact several g, and neither is carried by its wheels; and
    * |a_imu - a_wheels| < ``slip_accel_mps2``: wheels spinning up in the air or on
      a slipping ground, or stopped against a step's edge while the head goes on, imply
      an acceleration the head does not have.

    A slip of one wheel alone is the yaw gate's (``slip_yaw_rate_radps``, the bias
    refinement's): the wheels' speed difference against the gyro's yaw rate."""
    ax, ay, az = accel
    sp, cp, sr, cr = tilt
    norm = np.sqrt(_dot3(ax, ay, az))
    if not abs(value_of(norm) / GRAVITY - 1.0) < config.accel_trust_band:
        return False
    a_imu = ax * cp + (ay * sr + az * cr) * sp
    return abs(value_of(a_imu - a_wheels)) < config.slip_accel_mps2


@TemplateSystem.define("StateEstimator_", T_list=SCALARS)
def StateEstimator_(T):
    class Impl(LeafSystem_[T]):
        """Complementary-filter estimator, updated at the controller period.

        .. pydrake_system::

            name: StateEstimator
            input_ports:
            - imu
            - joints
            - heading (optional)
            output_ports:
            - estimate

        ``imu``: ``IMU`` layout; ``joints``: ``JOINTS`` layout; ``heading`` (only with
        ``inputs=("heading",)``): ``HEADING`` layout, a compass; ``estimate``: ``ESTIMATE``
        layout, held between updates. It starts itself from its first readings (an
        initialization event; :meth:`prime` does the same from given readings). The
        per-tick logic is its ``law``, a :class:`ComplementaryFilter`.
        """

        def _construct(self, config: EstimatorConfig = None, geometry: Geometry = None,
                       inputs=(), converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.config = config or EstimatorConfig()
            self.geometry = geometry or Geometry()
            self.inputs = tuple(inputs)
            unknown = sorted(set(self.inputs) - set(OPTIONAL_INPUTS))
            if unknown:
                raise ValueError(f"StateEstimator: inputs={unknown}: allowed "
                                 f"{list(OPTIONAL_INPUTS)}")
            heading = "heading" in self.inputs
            self.law = ComplementaryFilter(self.config, self.geometry,
                                           autodiff=T is not float, heading=heading)
            self.imu_port = self.DeclareVectorInputPort("imu", IMU.size)
            self.joints_port = self.DeclareVectorInputPort("joints", JOINTS.size)
            self.heading_port = (self.DeclareVectorInputPort("heading", HEADING.size)
                                 if heading else None)
            self.filter_state = self.DeclareDiscreteState(len(self.law.filter_fields))
            self.estimate_state = self.DeclareDiscreteState(ESTIMATE.size)
            self.DeclarePeriodicDiscreteUpdateEvent(self.config.dt_s, 0.0, self._update)
            # Boot-time calibration from the first readings. An unrestricted update: Drake's
            # Simulator runs those before the initialization discrete updates, in which the
            # controllers read this estimate (systems.held_controller_system).
            self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
            self.DeclareStateOutputPort("estimate", self.estimate_state)
            self.state_groups = {
                self.filter_state: HEADING_FILTER_GROUP if heading else FILTER_GROUP,
                self.estimate_state: ESTIMATE_GROUP}

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.config, other.geometry, other.inputs,
                            converter=converter)

        def prime(self, context, imu, joints, heading=None):
            """Start the filter from one set of readings taken at rest (its boot-time
            calibration): attitude from the accelerometer alone, yaw and x at zero."""
            scratch = self.CreateDefaultContext()
            self.imu_port.FixValue(scratch, imu)
            self.joints_port.FixValue(scratch, joints)
            if self.heading_port is not None:
                self.heading_port.FixValue(scratch, heading)
            values = scratch.get_discrete_state().Clone()
            self._step(scratch, values, initializing=True)
            context.SetDiscreteState(values)

        def _update(self, context, discrete_state):
            self._step(context, discrete_state, initializing=False)

        def _heading(self, context):
            """(heading reading, update index) for the law; () without a heading input."""
            if self.heading_port is None:
                return ()
            sample = round(value_of(context.get_time()) / self.config.dt_s)
            return self.heading_port.Eval(context).tolist(), sample

        def _initialize(self, context, state):
            self._step(context, state.get_mutable_discrete_state(), initializing=True)
            return EventStatus.Succeeded()

        def _step(self, context, discrete_state, initializing: bool):
            estimate, f = self.law.step(
                self.imu_port.Eval(context).tolist(), self.joints_port.Eval(context).tolist(),
                context.get_discrete_state(self.filter_state).CopyToVector().tolist(),
                context.get_discrete_state(self.estimate_state).CopyToVector().tolist(),
                initializing, *self._heading(context))
            discrete_state.set_value(self.estimate_state, as_array(estimate))
            discrete_state.set_value(self.filter_state, as_array(f))

    return Impl


def _tilt(up):
    """Pitch and roll (yaw-pitch-roll convention) from the up vector in the IMU frame:
    up = (-sin(pitch), cos(pitch) sin(roll), cos(pitch) cos(roll))."""
    pitch = np.arctan2(-up[0], np.sqrt(up[1] * up[1] + up[2] * up[2]))
    roll = np.arctan2(up[1], up[2])
    return pitch, roll


StateEstimator = StateEstimator_[None]
