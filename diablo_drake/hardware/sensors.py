"""Sensor models: joint encoders with motor-driver velocities, and the BMI088 IMU.

The models are memoryless maps of the plant's state (and of a white-noise input that a
``RandomSource`` holds for one controller period): the sampling happens where the
estimator reads them, at its periodic update, as the micro-controller reads its sensors at
its tick.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.signals import ACTUATORS, IMU, JOINTS
from diablo_drake.systems import SCALARS, as_array, value_of


@dc.dataclass
class SensorNoise:
    """Noise figures [est from the BMI088 datasheet and typical FOC drivers].

    BMI088 gyro: 0.014 deg/s/sqrt(Hz) over a ~230 Hz bandwidth -> 0.0037 rad/s RMS; zero-rate
    offset after the start-up calibration ~0.3 deg/s -> bias sigma 0.005 rad/s.
    Accelerometer: 175 ug/sqrt(Hz) over ~230 Hz -> 0.026 m/s^2 RMS; offset after
    calibration ~5 mg -> bias sigma 0.05 m/s^2.
    Encoders: 16384 counts/rev [T2] quantisation. Driver velocities: differentiated and
    filtered counts, modelled as the true rate plus 0.02 rad/s white noise.
    """

    enabled: bool = True
    gyro_sigma_radps: float = 0.0037
    accel_sigma_mps2: float = 0.026
    gyro_bias_sigma_radps: float = 0.005
    accel_bias_sigma_mps2: float = 0.05
    joint_rate_sigma_radps: float = 0.02
    encoder_counts_per_rev: int = 16384
    scale: float = 1.0  # multiplies every white-noise sigma (robustness studies)


def quantize(angle, counts_per_rev: int):
    """Round to the encoder's count; the derivative (AutoDiff) passes through unchanged."""
    step = 2.0 * math.pi / counts_per_rev
    v = value_of(angle)
    return angle + (round(v / step) * step - v)


@TemplateSystem.define("JointEncoders_", T_list=SCALARS)
def JointEncoders_(T):
    class Impl(LeafSystem_[T]):
        """Angles and rates of the six motor joints, as encoders and drivers report them.

        .. pydrake_system::

            name: JointEncoders
            input_ports:
            - plant_state
            - noise
            output_ports:
            - joints

        ``plant_state``: the plant's [q, v]; ``noise``: 6 unit white-noise samples;
        ``joints``: ``JOINTS`` layout (rad, rad/s).
        """

        def _construct(self, position_indices, velocity_indices, state_size: int,
                       noise: SensorNoise = None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.position_indices = list(position_indices)
            self.velocity_indices = list(velocity_indices)
            self.state_size = state_size
            self.noise = noise or SensorNoise()
            # Index arrays: one fancy-index per tick instead of a Python loop.
            self._positions = np.array(self.position_indices, dtype=int)
            self._velocities = np.array(self.velocity_indices, dtype=int)
            self.state_port = self.DeclareVectorInputPort("plant_state", state_size)
            self.noise_port = self.DeclareVectorInputPort("noise", ACTUATORS.size)
            self.DeclareVectorOutputPort("joints", JOINTS.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.position_indices, other.velocity_indices,
                            other.state_size, other.noise, converter=converter)

        def _calc(self, context, output):
            x = self.state_port.Eval(context)
            # Lists of Python floats (AutoDiffXd objects for T = AutoDiffXd): cheaper
            # scalar arithmetic than numpy scalars, the same rounding.
            q = x[self._positions].tolist()
            v = x[self._velocities].tolist()
            if self.noise.enabled:
                n = self.noise_port.Eval(context).tolist()
                sigma = self.noise.joint_rate_sigma_radps * self.noise.scale
                counts = self.noise.encoder_counts_per_rev
                q = [quantize(a, counts) for a in q]
                v = [w + sigma * e for w, e in zip(v, n, strict=True)]
            output.SetFromVector(as_array(q + v))

    return Impl


@TemplateSystem.define("ImuSensor_", T_list=SCALARS)
def ImuSensor_(T):
    class Impl(LeafSystem_[T]):
        """BMI088-like IMU: Drake's ideal gyro and accelerometer plus bias and white noise.

        .. pydrake_system::

            name: ImuSensor
            input_ports:
            - angular_velocity
            - specific_force
            - noise
            output_ports:
            - imu

        Inputs in the IMU frame (rad/s, m/s^2); ``noise``: 6 unit white-noise samples;
        ``imu``: ``IMU`` layout. Biases are fixed per run (drawn from the run's seed).
        """

        def _construct(self, noise: SensorNoise = None, bias=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.noise = noise or SensorNoise()
            self.bias = np.zeros(6) if bias is None else np.asarray(bias, dtype=float)
            s = self.noise.scale
            self._sigma = np.array([self.noise.gyro_sigma_radps * s] * 3
                                   + [self.noise.accel_sigma_mps2 * s] * 3)
            self._sigma_list = self._sigma.tolist()
            # The biases are a parameter (a new seed changes them without a rebuild).
            self.bias_index = self.DeclareNumericParameter(
                BasicVector_[T]([T(b) for b in self.bias]))
            self.gyro_port = self.DeclareVectorInputPort("angular_velocity", 3)
            self.accel_port = self.DeclareVectorInputPort("specific_force", 3)
            self.noise_port = self.DeclareVectorInputPort("noise", 6)
            self.DeclareVectorOutputPort("imu", IMU.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.noise, other.bias, converter=converter)

        def set_bias(self, context, bias) -> None:
            """The biases (gyro xyz, accel xyz) in this system's ``context``."""
            context.get_mutable_numeric_parameter(self.bias_index).SetFromVector(
                np.asarray(bias, dtype=float))

        def _calc(self, context, output):
            ideal = self.gyro_port.Eval(context).tolist() + self.accel_port.Eval(context).tolist()
            if self.noise.enabled:
                # (y + b) + k e per entry on Python scalars (cheaper than 6-vectors; the
                # same operations in the same order as the vector form)
                bias = context.get_numeric_parameter(self.bias_index).CopyToVector().tolist()
                ideal = [(y + b) + k * e for y, b, k, e in zip(
                    ideal, bias, self._sigma_list,
                    self.noise_port.Eval(context).tolist(), strict=True)]
            output.SetFromVector(as_array(ideal))

    return Impl


JointEncoders = JointEncoders_[None]
ImuSensor = ImuSensor_[None]


def draw_imu_bias(noise: SensorNoise, rng: np.random.Generator) -> np.ndarray:
    """Per-run IMU biases (gyro xyz, accel xyz)."""
    if not noise.enabled:
        return np.zeros(6)
    return np.concatenate([
        rng.normal(0.0, noise.gyro_bias_sigma_radps, 3),
        rng.normal(0.0, noise.accel_bias_sigma_mps2, 3),
    ])
