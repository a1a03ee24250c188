"""The paper's complementary-filter state estimator.

Attitude: the world's "up" direction seen in the IMU frame, u, is propagated with the gyro
(u' = -w x u) and pulled toward the accelerometer's direction with gain dt / tau (the
complementary filter's crossover at 1 / tau). Before that pull the accelerometer reading is
corrected by the head's horizontal acceleration, which the wheels and leg encoders measure
(the derivative of the hip's forward speed, and v * yaw rate sideways), so that speeding up
to 2 m/s does not read as a pitch. Pitch and roll follow from u (yaw-pitch-roll angles),
their rates from the gyro by the Euler-angle kinematics; yaw integrates the yaw rate.

Legs: rod angle theta = pitch + hip + knee / 2, leg length 2 L cos(knee / 2); position and
speed from the wheels, x = R (pitch + hip + wheel), averaged over the two legs (see
:mod:`diablo_drake.model.kinematics`).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.params import Geometry
from diablo_drake.signals import ESTIMATE, IMU, JOINTS, SIDES
from diablo_drake.systems import SCALARS, as_array, value_of

# Internal filter state: up vector (3), yaw, x offset (x reads 0 at start), the hip's
# previous forward speed, filtered forward acceleration.
_UP, _YAW, _X0, _V_PREV, _A_FWD = slice(0, 3), 3, 4, 5, 6
_FILTER_SIZE = 7
GRAVITY = 9.81


@dc.dataclass
class EstimatorConfig:
    dt_s: float = 0.001
    # Attitude crossover [est]: 0.5 s trusts the gyro over the accelerometer for motions
    # faster than ~0.3 Hz; a 0.005 rad/s gyro bias then costs 0.0025 rad of pitch.
    attitude_time_constant_s: float = 0.5
    # Low-pass on the differentiated hip speed used to correct the accelerometer [est].
    accel_filter_time_constant_s: float = 0.02
    # Accelerometer readings this far from 1 g are ignored (impacts, free fall).
    accel_trust_band: float = 0.3
    accel_compensation: bool = True
    # Wheel odometry uses the rolling radius, not the nominal one: a tyre (here the point
    # contact's 1e5 N/m, models/diablo.urdf) deflects under half the robot's weight by
    # 22.9 kg * 9.81 / 2 / 1e5 N/m = 1.1 mm, and rolls on R - 1.1 mm. With the nominal R
    # the odometry read 1.2 % fast (measured: estimated vs true speed at 2 m/s, 0.025 m/s)
    # and the robot tracked its speed command that much slow. A real robot calibrates the
    # same number from a measured run.
    tyre_deflection_m: float = 0.0011

    def rolling_radius(self, geometry: Geometry) -> float:
        return geometry.wheel_radius_m - self.tyre_deflection_m


def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


@TemplateSystem.define("StateEstimator_", T_list=SCALARS)
def StateEstimator_(T):
    class Impl(LeafSystem_[T]):
        """Complementary-filter estimator, updated at the controller period.

        .. pydrake_system::

            name: StateEstimator
            input_ports:
            - imu
            - joints
            output_ports:
            - estimate

        ``imu``: ``IMU`` layout; ``joints``: ``JOINTS`` layout; ``estimate``: ``ESTIMATE``
        layout, held between updates. Start it with :meth:`prime` (a reading at rest).
        """

        def _construct(self, config: EstimatorConfig = None, geometry: Geometry = None,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.config = config or EstimatorConfig()
            self.geometry = geometry or Geometry()
            self.imu_port = self.DeclareVectorInputPort("imu", IMU.size)
            self.joints_port = self.DeclareVectorInputPort("joints", JOINTS.size)
            self.filter_state = self.DeclareDiscreteState(_FILTER_SIZE)
            self.estimate_state = self.DeclareDiscreteState(ESTIMATE.size)
            self.DeclarePeriodicDiscreteUpdateEvent(self.config.dt_s, 0.0, self._update)
            self.DeclareStateOutputPort("estimate", self.estimate_state)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.config, other.geometry, converter=converter)

        def prime(self, context, imu, joints):
            """Start the filter from one set of readings taken at rest (its boot-time
            calibration): attitude from the accelerometer alone, yaw and x at zero."""
            scratch = self.CreateDefaultContext()
            self.imu_port.FixValue(scratch, imu)
            self.joints_port.FixValue(scratch, joints)
            values = scratch.get_discrete_state().Clone()
            self._step(scratch, values, initializing=True)
            context.SetDiscreteState(values)

        def _update(self, context, discrete_state):
            self._step(context, discrete_state, initializing=False)

        def _legs(self, pitch, pitch_rate, joints):
            """Per side: rod angle and rate, leg length and rate, knee, wheel travel, speed."""
            geo = self.geometry
            L, R = geo.thigh_length_m, self.config.rolling_radius(geo)
            out = {}
            for k, side in enumerate(SIDES):
                hip = joints[JOINTS[f"{side}_hip_angle"]]
                knee = joints[JOINTS[f"{side}_knee_angle"]]
                wheel = joints[JOINTS[f"{side}_wheel_angle"]]
                hip_rate = joints[JOINTS[f"{side}_hip_rate"]]
                knee_rate = joints[JOINTS[f"{side}_knee_rate"]]
                wheel_rate = joints[JOINTS[f"{side}_wheel_rate"]]
                out[k] = dict(
                    pendulum=pitch + hip + 0.5 * knee,
                    pendulum_rate=pitch_rate + hip_rate + 0.5 * knee_rate,
                    leg_length=2.0 * L * np.cos(0.5 * knee),
                    leg_rate=-L * np.sin(0.5 * knee) * knee_rate,
                    knee=knee,
                    x=R * (pitch + hip + wheel),
                    speed=R * (pitch_rate + hip_rate + wheel_rate),
                )
            return out[0], out[1]

        def _step(self, context, discrete_state, initializing: bool):
            cfg = self.config
            dt = cfg.dt_s
            imu = self.imu_port.Eval(context)
            joints = self.joints_port.Eval(context)
            f = context.get_discrete_state(self.filter_state).CopyToVector()
            prev = context.get_discrete_state(self.estimate_state).CopyToVector()
            gyro, accel = imu[0:3], imu[3:6]

            if initializing:
                up_pred = accel / np.sqrt(accel @ accel) if value_of(accel @ accel) > 1.0 \
                    else np.array([0.0 * accel[0], 0.0 * accel[0], 1.0 + 0.0 * accel[0]])
                a_fwd = 0.0 * accel[0]
                pitch0, roll0 = _tilt(up_pred)
            else:
                up_pred = f[_UP] - dt * _cross(gyro, f[_UP])
                a_fwd = f[_A_FWD]
                pitch0, roll0 = prev[ESTIMATE["pitch"]], prev[ESTIMATE["roll"]]

            # Accelerometer, less the head's horizontal acceleration (in the IMU frame).
            if cfg.accel_compensation and not initializing:
                a_lat = prev[ESTIMATE["speed"]] * prev[ESTIMATE["yaw_rate"]]
                sp, cp = np.sin(pitch0), np.cos(pitch0)
                sr, cr = np.sin(roll0), np.cos(roll0)
                forward_in_imu = np.array([cp, sp * sr, sp * cr])
                lateral_in_imu = np.array([0.0 * cr, cr, -sr])
                accel = accel - a_fwd * forward_in_imu - a_lat * lateral_in_imu
            norm = np.sqrt(accel @ accel)
            up = up_pred
            if not initializing and abs(value_of(norm) / GRAVITY - 1.0) < cfg.accel_trust_band:
                up = up_pred + (dt / cfg.attitude_time_constant_s) * (accel / norm - up_pred)
            up = up / np.sqrt(up @ up)
            pitch, roll = _tilt(up)

            # Euler-angle (yaw-pitch-roll) rates from the body rates.
            sr, cr = np.sin(roll), np.cos(roll)
            cp = np.cos(pitch)
            pitch_rate = cr * gyro[1] - sr * gyro[2]
            roll_rate = gyro[0] + np.tan(pitch) * (sr * gyro[1] + cr * gyro[2])
            yaw_rate = (sr * gyro[1] + cr * gyro[2]) / cp
            yaw = 0.0 * yaw_rate if initializing else f[_YAW] + dt * yaw_rate

            left, right = self._legs(pitch, pitch_rate, joints)
            x_raw = 0.5 * (left["x"] + right["x"])
            x0 = x_raw if initializing else f[_X0]
            speed = 0.5 * (left["speed"] + right["speed"])
            # Forward speed of the hips (the IMU): wheels plus the legs' swing.
            v_hip = speed + sum(
                leg["leg_rate"] * np.sin(leg["pendulum"])
                + leg["leg_length"] * np.cos(leg["pendulum"]) * leg["pendulum_rate"]
                for leg in (left, right)) * 0.5
            if initializing:
                a_fwd_new = a_fwd
            else:
                k = dt / (cfg.accel_filter_time_constant_s + dt)
                a_fwd_new = a_fwd + k * ((v_hip - f[_V_PREV]) / dt - a_fwd)

            estimate = {
                "pitch": pitch,
                "pendulum": 0.5 * (left["pendulum"] + right["pendulum"]),
                "x": x_raw - x0,
                "pitch_rate": pitch_rate,
                "pendulum_rate": 0.5 * (left["pendulum_rate"] + right["pendulum_rate"]),
                "speed": speed,
                "roll": roll,
                "roll_rate": roll_rate,
                "yaw": yaw,
                "yaw_rate": yaw_rate,
                "split": right["pendulum"] - left["pendulum"],
                "split_rate": right["pendulum_rate"] - left["pendulum_rate"],
            }
            for side, leg in zip(SIDES, (left, right), strict=True):
                for key in ("pendulum", "pendulum_rate", "leg_length", "knee"):
                    estimate[f"{key}_{side}"] = leg[key]
                estimate[f"leg_rate_{side}"] = leg["leg_rate"]
            discrete_state.set_value(
                self.estimate_state, as_array(estimate[name] for name in ESTIMATE.names))
            discrete_state.set_value(
                self.filter_state,
                as_array([up[0], up[1], up[2], yaw, x0, v_hip, a_fwd_new]))

    return Impl


def _tilt(up):
    """Pitch and roll (yaw-pitch-roll convention) from the up vector in the IMU frame:
    up = (-sin(pitch), cos(pitch) sin(roll), cos(pitch) cos(roll))."""
    pitch = np.arctan2(-up[0], np.sqrt(up[1] * up[1] + up[2] * up[2]))
    roll = np.arctan2(up[1], up[2])
    return pitch, roll


StateEstimator = StateEstimator_[None]
