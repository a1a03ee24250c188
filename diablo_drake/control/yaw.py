"""Yaw controller (paper: "devised utilizing LQR"): a differential wheel torque.

Model: I_z psi'' = (w / R) dtau with dtau added to the right wheel and taken from the left,
w the track width, I_z the robot's yaw inertia including the wheels' spin (both from the
3D plant). State [psi - psi_d, psi' - psi'_d], with psi_d the integral of the yaw-rate
command; discrete LQR at the controller period.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from diablo_drake.signals import COMMAND, ESTIMATE
from diablo_drake.systems import clamp, held_controller_system, value_of


def yaw_gain(yaw_inertia: float, track_width: float, wheel_radius: float, dt: float,
             max_angle_error: float = 0.1, max_rate_error: float = 0.3,
             torque_budget: float = 8.0) -> np.ndarray:
    """K (1x2) of the discrete yaw LQR; Bryson weights from the bounds given [est]."""
    from diablo_drake.control.design import discretize_zoh, dlqr

    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [track_width / (wheel_radius * yaw_inertia)]])
    Ad, Bd = discretize_zoh(A, B, dt)
    Q = np.diag([1 / max_angle_error**2, 1 / max_rate_error**2])
    R = np.array([[1 / torque_budget**2]])
    K, _ = dlqr(Ad, Bd, Q, R)
    return K


@dc.dataclass(frozen=True)
class YawLaw:
    """``wheel_torque_delta`` = [dtau] (N m): added to the right wheel, taken from the left."""

    gain: tuple[float, float]
    dt_s: float = 0.001
    max_angle_error_rad: float = 0.3  # the yaw reference waits for a robot that lags
    output_name: str = "wheel_torque_delta"
    output_size: int = 1
    memory_size: int = 1  # psi_d

    def step(self, estimate, command, memory):
        yaw = estimate[ESTIMATE["yaw"]]
        rate_d = command[COMMAND["yaw_rate"]]
        yaw_d = memory[0] + self.dt_s * rate_d
        lim = self.max_angle_error_rad
        yaw_d = clamp(yaw_d, value_of(yaw) - lim, value_of(yaw) + lim)
        error = np.array([yaw_d - yaw, rate_d - estimate[ESTIMATE["yaw_rate"]]])
        return [self.gain[0] * error[0] + self.gain[1] * error[1]], [yaw_d]


YawController_ = held_controller_system("YawController")
YawController = YawController_[None]
