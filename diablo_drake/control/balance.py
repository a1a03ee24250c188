"""The LQR balance controller (paper Sec. V-A), gain-scheduled by the measured leg length.

    u = u_trim(L, gamma_d) + K(L) (X_d - X),
    X_d = [gamma_d, theta_trim(L, gamma_d), x_d, 0, 0, v_d, 0, 0]

where ``X = [gamma, theta, x, gamma', theta', x', int(gamma - gamma_d), int(x - x_d)]``.
Departures from the paper, each for a reason: the trim (the rod's lean that puts the CoM
over the wheel, and the hip torque that holds the head) is fed forward; so is the commanded
acceleration a_d: the steady lean and torques that accelerate the design model at a_d
(``a q'' + b dq = c du`` with q'' = [0, 0, a_d] and the head held) shift theta's reference
and u, so the robot leans into a speed change instead of lagging x_d and catching up past
the command (near the wheels' no-load speed there is no torque left to undo an overshoot);
the speed command enters X_d (the paper leaves 0 there, which fights a moving x_d); x_d
integrates the speed command and its error is clamped at ``max_position_error_m`` and the
integrals at ``max_integral`` so a saturated run cannot wind the position loop up.
"""

from __future__ import annotations

import dataclasses as dc
from typing import ClassVar

import numpy as np

from diablo_drake.control import design
from diablo_drake.model import planar
from diablo_drake.params import DiabloParams
from diablo_drake.signals import COMMAND, ESTIMATE
from diablo_drake.systems import (
    Coordinate,
    as_array,
    clamp,
    held_controller_system,
    value_of,
)


@dc.dataclass(frozen=True)
class BalanceSchedule:
    """Everything the controller needs, as polynomials in leg length (no design at run time)."""

    gain_coefficients: np.ndarray  # (degree + 1, 2, 8), highest power first
    lever_coefficients: np.ndarray  # m_leg (L - L_w(L)) + m_head L, polynomial in L
    accel_coefficients: np.ndarray  # (4, 3): [d theta, d tau_H, d tau_w] per m/s^2, in L
    m_head: float
    l: float
    phi: float
    g: float
    leg_length_range: tuple[float, float]
    dt_s: float
    max_fit_error: float

    @staticmethod
    def from_params(params: DiabloParams | None = None) -> BalanceSchedule:
        """The schedule designed for ``params``, once per process: a diagram build would
        otherwise spend most of its time on the same LQR designs (Monte Carlo campaigns
        build hundreds). ``DiabloParams`` is mutable and unhashable, so its repr (every
        field, recursively) is the key."""
        params = params or DiabloParams()
        key = repr(params)
        if key not in _SCHEDULES:
            schedule = BalanceSchedule._design(params)
            for array in (schedule.gain_coefficients, schedule.lever_coefficients,
                          schedule.accel_coefficients):
                array.setflags(write=False)  # shared by every diagram of this process
            _SCHEDULES[key] = schedule
        return _SCHEDULES[key]

    @staticmethod
    def _design(params: DiabloParams) -> BalanceSchedule:
        schedule = design.gain_schedule(params)
        grid = schedule.leg_lengths_m
        lumped = [planar.lumped_parameters(L) for L in grid]
        levers = [p.m_leg * (p.L - p.L_w) + p.m_head * p.L for p in lumped]
        p0 = lumped[0]
        accel = [acceleration_feedforward(p) for p in lumped]
        return BalanceSchedule(
            gain_coefficients=schedule.coefficients,
            lever_coefficients=np.polyfit(grid, levers, 4),
            accel_coefficients=np.polyfit(grid, accel, 3),
            m_head=p0.m_head, l=p0.l, phi=p0.phi, g=p0.g,
            leg_length_range=(float(grid[0]), float(grid[-1])),
            dt_s=params.balance.dt_s,
            max_fit_error=schedule.max_fit_error,
        )

    def accel_feedforward(self, leg_length):
        """[d theta, d tau_H, d tau_w] per m/s^2 of commanded acceleration."""
        return design.polyval(self.accel_coefficients, self._leg(leg_length))

    def _leg(self, leg_length):
        return clamp(leg_length, *self.leg_length_range)

    def gain(self, leg_length):
        return design.polyval(self.gain_coefficients, self._leg(leg_length))

    def trim(self, leg_length, pitch):
        """theta_trim and tau_H_trim, as in :func:`diablo_drake.model.planar.trim`."""
        lever = design.polyval(self.lever_coefficients, self._leg(leg_length))
        head_moment = self.m_head * self.l * np.cos(pitch - self.phi)
        return np.arcsin(clamp(-head_moment / lever, -0.99, 0.99)), -self.g * head_moment


_SCHEDULES: dict[str, BalanceSchedule] = {}


def acceleration_feedforward(p: planar.PlanarParameters, pitch_rad: float = 0.0) -> np.ndarray:
    """Steady acceleration of the linearised design model: with the head held at its pitch
    and the rod at a constant lean, ``a [0, 0, 1] + b [0, dtheta, 0] = c du`` gives
    [dtheta, dtau_H, dtau_w] per m/s^2 (three equations, three unknowns)."""
    a, b, c, _ = planar.linearize_second_order(p, pitch_rad)
    # unknowns z = [dtheta, dtau_H, dtau_w]:  b[:, 1] dtheta - c dU = -a[:, 2]
    lhs = np.column_stack([b[:, 1], -c])
    return np.linalg.solve(lhs, -a[:, 2])


@dc.dataclass
class BalanceLimits:
    max_position_error_m: float = 0.3  # [est] beyond this, chasing x_d harder only falls
    max_integral_pitch: float = 0.5  # rad s
    max_integral_x: float = 0.5  # m s
    max_torque_nm: float = 34.0  # two motors at stall


# Memory state: int(pitch - pitch_d), int(x - x_d), x_d.
_INT_PITCH, _INT_X, _X_D = 0, 1, 2
# Indices looked up once (the law runs at 1 kHz).
_E_LEG_L, _E_LEG_R = ESTIMATE["leg_length_left"], ESTIMATE["leg_length_right"]
_E_PITCH, _E_PENDULUM, _E_X = ESTIMATE["pitch"], ESTIMATE["pendulum"], ESTIMATE["x"]
_E_PITCH_RATE, _E_PENDULUM_RATE = ESTIMATE["pitch_rate"], ESTIMATE["pendulum_rate"]
_E_SPEED = ESTIMATE["speed"]
_C_PITCH, _C_SPEED, _C_SPEED_ACCEL = COMMAND["pitch"], COMMAND["speed"], COMMAND["speed_accel"]
_C_HOLD = COMMAND["hold"]


@dc.dataclass(frozen=True)
class BalanceLaw:
    """LQR balance: lumped hip and wheel torques ``torque`` = [tau_H, tau_w] (N m)."""

    schedule: BalanceSchedule
    limits: BalanceLimits = dc.field(default_factory=BalanceLimits)
    output_name: str = "torque"
    output_size: int = 2
    memory_size: int = 3
    output_fields: ClassVar[tuple[str, ...]] = ("tau_H", "tau_w")
    memory_fields: ClassVar[tuple[str, ...]] = ("int_pitch", "int_x", "x_d")
    coordinates: ClassVar[dict] = {
        "tau_H": Coordinate("balance torque", 1), "tau_w": Coordinate("balance torque", 1),
        "int_pitch": Coordinate("pitch integral", 1), "int_x": Coordinate("x integral", 1),
        # read only as x_d - x (the clamps too)
        "x_d": Coordinate("x reference", 1, reference_of="x"),
    }

    @property
    def dt_s(self) -> float:
        return self.schedule.dt_s

    def error_vector(self, estimate, command, memory):
        """Leg length, X_d - X and the feed-forward torques (trim and acceleration)."""
        e, c, lim = estimate, command, self.limits
        L = 0.5 * (e[_E_LEG_L] + e[_E_LEG_R])
        pitch_d = c[_C_PITCH]
        theta_trim, tau_trim = self.schedule.trim(L, pitch_d)
        lean, tau_H_a, tau_w_a = self.schedule.accel_feedforward(L) * c[_C_SPEED_ACCEL]
        x_error = clamp(memory[_X_D] - e[_E_X],
                        -lim.max_position_error_m, lim.max_position_error_m)
        error = as_array([
            pitch_d - e[_E_PITCH],
            theta_trim + lean - e[_E_PENDULUM],
            x_error,
            -e[_E_PITCH_RATE],
            -e[_E_PENDULUM_RATE],
            c[_C_SPEED] - e[_E_SPEED],
            -memory[_INT_PITCH],
            -memory[_INT_X],
        ])
        return L, error, np.array([tau_trim + tau_H_a, 0.0 * tau_trim + tau_w_a])

    def step(self, estimate, command, memory):
        L, error, u_ff = self.error_vector(estimate, command, memory)
        u = self.schedule.gain(L) @ error + u_ff
        lim, dt = self.limits, self.schedule.dt_s
        u = [clamp(ui, -lim.max_torque_nm, lim.max_torque_nm) for ui in u]
        int_pitch = clamp(memory[_INT_PITCH] - dt * error[0], -lim.max_integral_pitch,
                          lim.max_integral_pitch)
        int_x = clamp(memory[_INT_X] - dt * error[2], -lim.max_integral_x, lim.max_integral_x)
        # x_d follows the speed command but never runs further ahead of the robot than the
        # error clamp: a robot that cannot keep up is not pulled ever harder.
        x = value_of(estimate[_E_X])
        if value_of(command[_C_HOLD]) > 0.5:
            # another mode drives the motors (control/modes.py): start afresh when balance
            # takes over, with no wound-up integrals and the robot where it is
            return u, [0.0 * int_pitch, 0.0 * int_x, estimate[_E_X]]
        x_d = clamp(memory[_X_D] + dt * command[_C_SPEED],
                    x - lim.max_position_error_m, x + lim.max_position_error_m)
        return u, [int_pitch, int_x, x_d]

    def initial_memory(self, memory):
        """Integrals and x_d start at zero (the estimate's x reads 0 at start)."""
        return [0.0 * m for m in memory]


BalanceController_ = held_controller_system("BalanceController")
BalanceController = BalanceController_[None]
