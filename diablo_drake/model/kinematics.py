"""Sagittal kinematics of DIABLO's parallelogram leg, valid for any scalar type.

Angles follow the package convention (see :mod:`diablo_drake.params`): all about the
robot's +y axis. Joint angles as the encoders read them:

* ``hip`` (sigma_1): head -> hip-motor link. The parallelogram keeps the shin parallel to
  that link's arm, so the shin's absolute angle is ``pitch + hip``; hip = 0 puts the shin
  straight down when the head is level.
* ``knee`` (sigma_2): hip-motor link -> thigh, zero with thigh and shin in line. DIABLO's
  knee points forward, so the thigh is rotated negatively from the shin: knee < 0, from
  -0.588 rad (standing) to -2.873 rad (folded, crawling).
* ``wheel`` (sigma_3): shin -> wheel.

The paper's transform (its eq. for [gamma, theta, x]) prints x = R (gamma + s1 + s2 + s3).
With the wheel motor flanged to the shin, whose direction the parallelogram ties to the hip
motor's arm, rolling gives x = R (gamma + s1 + s3): the knee column of that row is zero.
``JOINT_TO_CONTROLLER`` is the derived matrix; the tests check it against the plant.

Functions take ``np.sin``-compatible scalars (float, AutoDiffXd, symbolic Expression).
"""

from __future__ import annotations

import numpy as np

from diablo_drake.params import Geometry

_GEOMETRY = Geometry()


def joint_to_controller_matrix(wheel_radius: float = _GEOMETRY.wheel_radius_m) -> np.ndarray:
    """The 3x4 map [pitch, hip, knee, wheel] -> [gamma, theta, x] (leg's own wheel)."""
    R = wheel_radius
    return np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.5, 0.0], [R, R, 0.0, R]])


def joint_to_controller_state(pitch, hip, knee, wheel, wheel_radius=_GEOMETRY.wheel_radius_m):
    """[gamma, theta, x]: head pitch, rod (pendulum) angle, wheel travel."""
    return (
        pitch,
        pitch + hip + 0.5 * knee,
        wheel_radius * (pitch + hip + wheel),
    )


def leg_length(knee, link_length=_GEOMETRY.thigh_length_m):
    """Hip-axis-to-wheel-axis distance, L_leg = 2 L cos(sigma_2 / 2) (paper)."""
    return 2.0 * link_length * np.cos(0.5 * knee)


def hip_height_over_wheel(leg_len, rod_angle):
    """Vertical hip-over-wheel-axis height, H = L_leg cos(theta) (paper)."""
    return leg_len * np.cos(rod_angle)


def knee_from_leg_length(leg_len, link_length=_GEOMETRY.thigh_length_m):
    """Inverse of :func:`leg_length` on the knee-forward branch (knee <= 0)."""
    ratio = np.asarray(leg_len, dtype=float) / (2.0 * link_length)
    if np.any(ratio > 1.0) or np.any(ratio <= 0.0):
        raise ValueError(
            f"leg_length_m={leg_len} is outside (0, {2.0 * link_length}] m, the legs' reach"
        )
    return -2.0 * np.arccos(ratio)


def controller_to_joint_state(gamma, theta, x, leg_len, wheel_radius=_GEOMETRY.wheel_radius_m,
                              link_length=_GEOMETRY.thigh_length_m):
    """Inverse transform: [pitch, hip, knee, wheel] from [gamma, theta, x] and leg length."""
    knee = knee_from_leg_length(leg_len, link_length)
    hip = theta - gamma - 0.5 * knee
    wheel = x / wheel_radius - gamma - hip
    return gamma, hip, knee, wheel


def _down(angle):
    """Unit vector (x, z) of a link pointing straight down, turned by ``angle`` about +y."""
    return np.array([-np.sin(angle), -np.cos(angle)])


def leg_points(pitch, hip, knee, geometry: Geometry = _GEOMETRY) -> dict[str, np.ndarray]:
    """Sagittal (x, z) positions of the leg's joints relative to the hip axis, world axes.

    Keys: ``knee`` (thigh/shin joint), ``wheel`` (wheel axis), ``arm_pin`` (arm/coupler
    joint), ``shin_pin`` (coupler/shin joint, L1 from the knee along the shin).
    """
    shin_angle = pitch + hip
    thigh_angle = shin_angle + knee
    knee_point = geometry.thigh_length_m * _down(thigh_angle)
    return {
        "knee": knee_point,
        "wheel": knee_point + geometry.shin_length_m * _down(shin_angle),
        "arm_pin": geometry.arm_length_m * _down(shin_angle),
        "shin_pin": knee_point + geometry.arm_length_m * _down(shin_angle),
    }


def leg_jacobian(knee, link_length=_GEOMETRY.thigh_length_m) -> np.ndarray:
    """J = d(L_leg, theta) / d(hip, knee) at fixed head pitch.

    Virtual work gives the virtual-model-control map ``[tau_hip, tau_knee] = J.T @ [F, T]``
    for a leg force F (N, positive extends the leg) and a rod torque T (N m, generalised
    force on theta at fixed pitch; the 2D model's hip torque on the head is tau_H = -T).
    """
    return np.array([[0.0 * knee, -link_length * np.sin(0.5 * knee)], [1.0 + 0.0 * knee, 0.5]])
