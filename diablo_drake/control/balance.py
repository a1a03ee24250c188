"""The LQR balance controller (paper Sec. V-A), gain-scheduled by the measured leg length.

    u = u_trim(L, gamma_d) + K(L) (X_d - X),
    X_d = [gamma_d, theta_trim(L, gamma_d), x_d, 0, 0, v_d, 0, 0]

where ``X = [gamma, theta, x, gamma', theta', x', int(gamma - gamma_d), int(x - x_d)]``.
Departures from the paper, each for a reason: the trim (the rod's lean that puts the CoM
over the wheel, and the hip torque that holds the head) is fed forward; the speed command
enters X_d (the paper leaves 0 there, which fights a moving x_d); x_d integrates the speed
command and its error is clamped at ``max_position_error_m`` and the integrals at
``max_integral`` so a saturated run cannot wind the position loop up.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from diablo_drake.control import design
from diablo_drake.model import planar
from diablo_drake.params import DiabloParams
from diablo_drake.signals import COMMAND, ESTIMATE
from diablo_drake.systems import as_array, clamp, held_controller_system, value_of


@dc.dataclass(frozen=True)
class BalanceSchedule:
    """Everything the controller needs, as polynomials in leg length (no design at run time)."""

    gain_coefficients: np.ndarray  # (degree + 1, 2, 8), highest power first
    lever_coefficients: np.ndarray  # m_leg (L - L_w(L)) + m_head L, polynomial in L
    m_head: float
    l: float
    phi: float
    g: float
    leg_length_range: tuple[float, float]
    dt_s: float
    max_fit_error: float

    @staticmethod
    def from_params(params: DiabloParams | None = None) -> BalanceSchedule:
        params = params or DiabloParams()
        schedule = design.gain_schedule(params)
        grid = schedule.leg_lengths_m
        lumped = [planar.lumped_parameters(L) for L in grid]
        levers = [p.m_leg * (p.L - p.L_w) + p.m_head * p.L for p in lumped]
        p0 = lumped[0]
        return BalanceSchedule(
            gain_coefficients=schedule.coefficients,
            lever_coefficients=np.polyfit(grid, levers, 4),
            m_head=p0.m_head, l=p0.l, phi=p0.phi, g=p0.g,
            leg_length_range=(float(grid[0]), float(grid[-1])),
            dt_s=params.balance.dt_s,
            max_fit_error=schedule.max_fit_error,
        )

    def _leg(self, leg_length):
        return clamp(leg_length, *self.leg_length_range)

    def gain(self, leg_length):
        L = self._leg(leg_length)
        K = self.gain_coefficients[0]
        for c in self.gain_coefficients[1:]:
            K = K * L + c
        return K

    def trim(self, leg_length, pitch):
        """theta_trim and tau_H_trim, as in :func:`diablo_drake.model.planar.trim`."""
        L = self._leg(leg_length)
        lever = self.lever_coefficients[0]
        for c in self.lever_coefficients[1:]:
            lever = lever * L + c
        head_moment = self.m_head * self.l * np.cos(pitch - self.phi)
        return np.arcsin(clamp(-head_moment / lever, -0.99, 0.99)), -self.g * head_moment


@dc.dataclass
class BalanceLimits:
    max_position_error_m: float = 0.3  # [est] beyond this, chasing x_d harder only falls
    max_integral_pitch: float = 0.5  # rad s
    max_integral_x: float = 0.5  # m s
    max_torque_nm: float = 34.0  # two motors at stall


# Memory state: int(pitch - pitch_d), int(x - x_d), x_d.
_INT_PITCH, _INT_X, _X_D = 0, 1, 2


@dc.dataclass(frozen=True)
class BalanceLaw:
    """LQR balance: lumped hip and wheel torques ``torque`` = [tau_H, tau_w] (N m)."""

    schedule: BalanceSchedule
    limits: BalanceLimits = dc.field(default_factory=BalanceLimits)
    output_name: str = "torque"
    output_size: int = 2
    memory_size: int = 3

    @property
    def dt_s(self) -> float:
        return self.schedule.dt_s

    def error_vector(self, estimate, command, memory):
        """Leg length, X_d - X and the trim hip torque."""
        e, c, lim = estimate, command, self.limits
        L = 0.5 * (e[ESTIMATE["leg_length_left"]] + e[ESTIMATE["leg_length_right"]])
        pitch_d = c[COMMAND["pitch"]]
        theta_trim, tau_trim = self.schedule.trim(L, pitch_d)
        x_error = clamp(memory[_X_D] - e[ESTIMATE["x"]],
                        -lim.max_position_error_m, lim.max_position_error_m)
        error = as_array([
            pitch_d - e[ESTIMATE["pitch"]],
            theta_trim - e[ESTIMATE["pendulum"]],
            x_error,
            -e[ESTIMATE["pitch_rate"]],
            -e[ESTIMATE["pendulum_rate"]],
            c[COMMAND["speed"]] - e[ESTIMATE["speed"]],
            -memory[_INT_PITCH],
            -memory[_INT_X],
        ])
        return L, error, tau_trim

    def step(self, estimate, command, memory):
        L, error, tau_trim = self.error_vector(estimate, command, memory)
        u = self.schedule.gain(L) @ error + np.array([tau_trim, 0.0 * tau_trim])
        lim, dt = self.limits, self.schedule.dt_s
        u = [clamp(ui, -lim.max_torque_nm, lim.max_torque_nm) for ui in u]
        int_pitch = clamp(memory[_INT_PITCH] - dt * error[0], -lim.max_integral_pitch,
                          lim.max_integral_pitch)
        int_x = clamp(memory[_INT_X] - dt * error[2], -lim.max_integral_x, lim.max_integral_x)
        # x_d follows the speed command but never runs further ahead of the robot than the
        # error clamp: a robot that cannot keep up is not pulled ever harder.
        x = value_of(estimate[ESTIMATE["x"]])
        x_d = clamp(memory[_X_D] + dt * command[COMMAND["speed"]],
                    x - lim.max_position_error_m, x + lim.max_position_error_m)
        return u, [int_pitch, int_x, x_d]


BalanceController_ = held_controller_system("BalanceController")
BalanceController = BalanceController_[None]
