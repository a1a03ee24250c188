"""Sensor models: joint encoders with motor-driver velocities, and the BMI088 IMU.

The models are memoryless maps of the plant's state and of white noise held for one
controller period: the sampling happens where the estimator reads them, at its periodic
update, as the micro-controller reads its sensors at its tick. The noise is either a
``noise`` input port (any source) or, given ``noise_stream=(period_s, seed, stream)``, the
model's own seeded :class:`~diablo_drake.hardware.noise.NoiseStream` (what the station
builds: the same samples as a ``WhiteNoiseSource`` with that seed and stream, without a
system of its own in the loop).
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.hardware.noise import NoiseStream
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


def imu_sigma(noise: SensorNoise) -> list:
    """The IMU's white-noise standard deviations (gyro xyz, accel xyz), scaled."""
    s = noise.scale
    return [noise.gyro_sigma_radps * s] * 3 + [noise.accel_sigma_mps2 * s] * 3


def imu_reading(ideal, bias, sigma, noise) -> list:
    """The IMU's reading: ``(y + b) + sigma e`` per entry, in that order of operations
    (``ImuSensor`` and the MuJoCo loop both call this)."""
    return [(y + b) + k * e for y, b, k, e in zip(ideal, bias, sigma, noise, strict=True)]


def encoder_reading(angles, rates, noise: SensorNoise, samples) -> list:
    """The encoders' and drivers' reading: angles quantised to the encoder's counts, rates
    plus white noise (``JointEncoders`` and the MuJoCo loop both call this)."""
    counts = noise.encoder_counts_per_rev
    sigma = noise.joint_rate_sigma_radps * noise.scale
    return [quantize(a, counts) for a in angles] + [
        w + sigma * e for w, e in zip(rates, samples, strict=True)]


def declare_noise(system, T, size: int, enabled: bool, noise_stream):
    """The ``noise`` input port, or the system's own stream and its seed parameter (neither
    with the noise off). Returns a function ``(context) -> list`` of this tick's unit
    samples."""
    system.seed_index = None
    if not enabled:
        return None
    if noise_stream is None:
        port = system.DeclareVectorInputPort("noise", size)
        return lambda context: port.Eval(context).tolist()
    period_s, seed, stream = noise_stream
    own = NoiseStream(size, period_s, stream)
    index = system.seed_index = system.DeclareNumericParameter(BasicVector_[T]([T(seed)]))

    def draw(context):
        seed = int(value_of(context.get_numeric_parameter(index).GetAtIndex(0)))
        return own.sample(seed, own.index(value_of(context.get_time()))).tolist()

    return draw


def set_noise_seed(system, context, seed: int) -> None:
    if system.seed_index is None:
        raise ValueError(f"{system.get_name()}: it draws no noise of its own (noise off, or "
                         "its 'noise' input port: seed that port's source)")
    context.get_mutable_numeric_parameter(system.seed_index).SetAtIndex(0, float(seed))


@TemplateSystem.define("JointEncoders_", T_list=SCALARS)
def JointEncoders_(T):
    class Impl(LeafSystem_[T]):
        """Angles and rates of the six motor joints, as encoders and drivers report them.

        .. pydrake_system::

            name: JointEncoders
            input_ports:
            - plant_state
            - noise (optional)
            output_ports:
            - joints

        ``plant_state``: the plant's [q, v]; ``noise``: 6 unit white-noise samples (absent
        with ``noise_stream`` or the noise off: see the module docstring); ``joints``:
        ``JOINTS`` layout (rad, rad/s).
        """

        def _construct(self, position_indices, velocity_indices, state_size: int,
                       noise: SensorNoise = None, noise_stream=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.position_indices = list(position_indices)
            self.velocity_indices = list(velocity_indices)
            self.state_size = state_size
            self.noise = noise or SensorNoise()
            # Index arrays: one fancy-index per tick instead of a Python loop.
            self._positions = np.array(self.position_indices, dtype=int)
            self._velocities = np.array(self.velocity_indices, dtype=int)
            self.state_port = self.DeclareVectorInputPort("plant_state", state_size)
            self.noise_stream = noise_stream
            self._draw = declare_noise(self, T, ACTUATORS.size, self.noise.enabled,
                                        noise_stream)
            self.DeclareVectorOutputPort("joints", JOINTS.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.position_indices, other.velocity_indices,
                            other.state_size, other.noise, other.noise_stream,
                            converter=converter)

        def set_seed(self, context, seed: int) -> None:
            """The own noise stream's seed in this system's ``context``."""
            set_noise_seed(self, context, seed)

        def _calc(self, context, output):
            x = self.state_port.Eval(context)
            # Lists of Python floats (AutoDiffXd objects for T = AutoDiffXd): cheaper
            # scalar arithmetic than numpy scalars, the same rounding.
            q = x[self._positions].tolist()
            v = x[self._velocities].tolist()
            if self.noise.enabled:
                output.SetFromVector(as_array(encoder_reading(q, v, self.noise,
                                                              self._draw(context))))
                return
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
            - noise (optional)
            output_ports:
            - imu

        Inputs in the IMU frame (rad/s, m/s^2); ``noise``: 6 unit white-noise samples
        (absent with ``noise_stream`` or the noise off: see the module docstring); ``imu``:
        ``IMU`` layout.
        Biases are fixed per run (drawn from the run's seed).
        """

        def _construct(self, noise: SensorNoise = None, bias=None, noise_stream=None,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.noise = noise or SensorNoise()
            self.bias = np.zeros(6) if bias is None else np.asarray(bias, dtype=float)
            self._sigma_list = imu_sigma(self.noise)
            # The biases are a parameter (a new seed changes them without a rebuild).
            self.bias_index = self.DeclareNumericParameter(
                BasicVector_[T]([T(b) for b in self.bias]))
            self.gyro_port = self.DeclareVectorInputPort("angular_velocity", 3)
            self.accel_port = self.DeclareVectorInputPort("specific_force", 3)
            self.noise_stream = noise_stream
            self._draw = declare_noise(self, T, 6, self.noise.enabled, noise_stream)
            self.DeclareVectorOutputPort("imu", IMU.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.noise, other.bias, other.noise_stream,
                            converter=converter)

        def set_seed(self, context, seed: int) -> None:
            """The own noise stream's seed in this system's ``context``."""
            set_noise_seed(self, context, seed)

        def set_bias(self, context, bias) -> None:
            """The biases (gyro xyz, accel xyz) in this system's ``context``."""
            context.get_mutable_numeric_parameter(self.bias_index).SetFromVector(
                np.asarray(bias, dtype=float))

        def _calc(self, context, output):
            ideal = self.gyro_port.Eval(context).tolist() + self.accel_port.Eval(context).tolist()
            if self.noise.enabled:
                # on Python scalars (cheaper than 6-vectors; the same operations in the
                # same order as the vector form)
                bias = context.get_numeric_parameter(self.bias_index).CopyToVector().tolist()
                ideal = imu_reading(ideal, bias, self._sigma_list, self._draw(context))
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
