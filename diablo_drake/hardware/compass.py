"""A heading sensor: a tilt-compensated magnetometer (an e-compass) on the head, optional.

It reports the IMU frame's heading about world +z (world x is magnetic north here), plus a
per-run bias and white noise, wrapped to [-pi, pi). Its output port is ``heading``
(``HEADING`` layout), which the estimator reads when it is registered (the complementary
heading correction, ``estimator.heading_time_constant_s``). It is off by default; register
it with one line::

    sensors = default_sensors()
    sensors["compass"] = compass()
    DiabloSimulation(config, sensors=sensors)

The station then puts it through the faults (``{kind: stuck, sensor: compass}``) and the
sensor delay, and ``reset(seed=)`` reseeds its noise and bias, as for every registered
sensor. It breaks the heading symmetry: the closed loop is no longer invariant to turning
the robot alone.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from diablo_drake.hardware.registry import SensorError, SensorSpec
from diablo_drake.signals import HEADING
from diablo_drake.systems import wrap_angle

COMPASS_NOISE_STREAM = 3  # apart from the IMU's (2) and the encoders' (1)


@dc.dataclass(frozen=True)
class CompassNoise:
    """Noise figures [est, for a BMM150-class magnetometer with tilt compensation].

    White noise: about 0.6 uT RMS per axis against the ~20 uT horizontal field of mid
    latitudes, 0.03 rad of heading per sample (drawn at the controller period). Bias: the
    residual hard-iron and mounting error after calibration, a few degrees, 0.05 rad sigma,
    fixed per run (a hard-iron residual varies with the heading; over the few tenths of a
    radian a scenario turns it is all but constant). ``scale`` of the config's noise model
    multiplies the white noise, as for the other sensors.
    """

    sigma_rad: float = 0.03
    bias_sigma_rad: float = 0.05


@dc.dataclass(frozen=True)
class CompassLaw:
    """The reading: the IMU frame's heading from the floating base's quaternion, plus the
    bias and the scaled white noise, wrapped.

    ``quaternion_start``: index of the base's ``qw`` in the plant's state; ``imu_x_in_head``:
    the IMU frame's x axis in the head's frame (the heading is its direction about world z).
    """

    quaternion_start: int
    imu_x_in_head: tuple[float, float, float]
    sigma_rad: float
    noise_size: int = 1

    def heading(self, state):
        """The IMU frame's true heading (rad), not wrapped."""
        i = self.quaternion_start
        w, x, y, z = state[i], state[i + 1], state[i + 2], state[i + 3]
        cx, cy, cz = self.imu_x_in_head
        # the first two rows of the head's rotation R_WH (unit quaternion), times the axis
        east = 2.0 * (x * y + w * z) * cx + (1.0 - 2.0 * (x * x + z * z)) * cy \
            + 2.0 * (y * z - w * x) * cz
        north = (1.0 - 2.0 * (y * y + z * z)) * cx + 2.0 * (x * y - w * z) * cy \
            + 2.0 * (x * z + w * y) * cz
        return np.arctan2(east, north)

    def reading(self, state, noise, bias):
        value = self.heading(state) + bias[0]
        if noise is not None:
            value = value + self.sigma_rad * noise[0]
        return [wrap_angle(value)]


def _make_law(build, noise: CompassNoise) -> CompassLaw:
    handles = build.robot
    if handles.base != "floating":
        raise SensorError(f"compass: the robot's base is {handles.base!r}; the compass reads "
                          "the floating base's quaternion")
    axis = handles.imu.GetFixedPoseInBodyFrame().rotation().matrix()[:, 0]
    return CompassLaw(handles.base_joint.position_start(), tuple(float(a) for a in axis),
                      noise.sigma_rad * build.noise.scale)


def compass_bias(noise: CompassNoise):
    """``(config, seed) -> [bias]``: drawn from the seed's own generator (the IMU's draws
    stay as they are), zero with the noise off."""

    def bias(config, seed=None):
        if not config.noise.enabled:
            return [0.0]
        seed = config.seed if seed is None else seed
        return [float(np.random.default_rng([int(seed), COMPASS_NOISE_STREAM]).normal(
            0.0, noise.bias_sigma_rad))]

    return bias


def compass(noise: CompassNoise | None = None) -> SensorSpec:
    """The compass's registration (module docstring)."""
    noise = noise or CompassNoise()
    return SensorSpec(lambda build: _make_law(build, noise), HEADING, "heading",
                      noise_stream=COMPASS_NOISE_STREAM, bias=compass_bias(noise),
                      breaks=("heading", "estimator yaw offset"))


__all__ = ["CompassLaw", "CompassNoise", "compass"]
