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
import math
from typing import ClassVar

import numpy as np

from diablo_drake.control import design
from diablo_drake.fields import at, spec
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
    # (4, 3): the planned lean's [wheel lead x - y, d tau_H, d tau_w per unit of y''''], in L
    # (design.lean_plan_map; the lean and torques per y'' are accel_coefficients')
    plan_coefficients: np.ndarray | None = None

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
                          schedule.accel_coefficients, schedule.plan_coefficients):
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
        plans = [design.lean_plan_map(p) for p in lumped]
        plan = [[m.wheel_per_accel, *m.torque_per_snap] for m in plans]
        return BalanceSchedule(
            gain_coefficients=schedule.coefficients,
            lever_coefficients=np.polyfit(grid, levers, 4),
            accel_coefficients=np.polyfit(grid, accel, 3),
            m_head=p0.m_head, l=p0.l, phi=p0.phi, g=p0.g,
            leg_length_range=(float(grid[0]), float(grid[-1])),
            dt_s=params.balance.dt_s,
            max_fit_error=schedule.max_fit_error,
            plan_coefficients=np.polyfit(grid, plan, 3),
        )

    def accel_feedforward(self, leg_length):
        """[d theta, d tau_H, d tau_w] per m/s^2 of commanded acceleration."""
        return design.polyval(self.accel_coefficients, self._leg(leg_length))

    def plan_feedforward(self, leg_length):
        """[x - y per m/s^2 of y'', d tau_H, d tau_w per m/s^4 of y''''] of the planned lean
        (:class:`~diablo_drake.control.design.LeanPlanMap`, the rest is accel_feedforward)."""
        return design.polyval(self.plan_coefficients, self._leg(leg_length))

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

    def torques_and_integrals(self, L, error, u_ff, memory):
        """The LQR torques (clamped) and the integrals' next values (clamped)."""
        u = self.schedule.gain(L) @ error + u_ff
        lim, dt = self.limits, self.schedule.dt_s
        u = [clamp(ui, -lim.max_torque_nm, lim.max_torque_nm) for ui in u]
        int_pitch = clamp(memory[_INT_PITCH] - dt * error[0], -lim.max_integral_pitch,
                          lim.max_integral_pitch)
        int_x = clamp(memory[_INT_X] - dt * error[2], -lim.max_integral_x, lim.max_integral_x)
        return u, int_pitch, int_x

    def step(self, estimate, command, memory):
        L, error, u_ff = self.error_vector(estimate, command, memory)
        u, int_pitch, int_x = self.torques_and_integrals(L, error, u_ff, memory)
        lim, dt = self.limits, self.schedule.dt_s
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


@dc.dataclass
class LeanPlanning:
    """The planned lean (:class:`PlannedBalanceLaw`); off by default: the paper's reference.

    The speed command is taken as the design model's flat output's speed ``y'``
    (``design.lean_plan_map``), smoothed by a tracking filter so that y has the four
    derivatives the reference needs, and kept inside what the wheel motors can do."""

    enabled: bool = False
    # The tracking filter y''' = w^2 (v_c - y') + 2 w (a_c - y'') [est]: 10 rad/s, well above
    # a ramp's content (a 1.5 s ramp: ~1 rad/s) so it barely lags the command, and a jerk
    # step of the command (a smoothstep's ends) becomes a bounded snap instead of an impulse.
    bandwidth_radps: float = spec(10.0, lo=0.0, hi=500.0, lo_open=True)
    # Torque each wheel motor keeps for the LQR's corrections: what the LQR spends holding
    # 2 m/s with the sensor noise on (straight-2ms held to 6.5 s, 4.5-6.5 s: each wheel torque
    # varies by 0.46 N m RMS, 1.1 N m at the 99th percentile). The plan's wheels never turn faster
    # than where the envelope leaves this much (Table II's line: 2.05 m/s of wheel; the
    # straight stall-to-no-load line, envelope: linear: 2.03 m/s).
    wheel_torque_reserve_nm: float = spec(
        1.0, lo=0.0, hi=at("robot.motor.stall_torque_nm", label="robot.motor.stall_torque_nm"),
        hi_open=True, note="per wheel")


@dc.dataclass(frozen=True)
class PlannedBalanceLaw(BalanceLaw):
    """The balance LQR tracking a planned lean instead of the commanded speed as is.

    The commanded speed becomes the design model's flat output y (``design.LeanPlanMap``):
    the reference is ``theta = trim + k_theta y''``, ``theta' = k_theta y'''``,
    ``x = y + k_x y''``, ``x' = y' + k_x y'''`` and the torques ``u_a y'' + u_s y''''``, a
    motion the model follows exactly: the rod leans ahead while the wheels first roll back,
    instead of the LQR meeting a lean reference that no wheel motion produced.

    The wheel motors shape y near the top speed. The wheel joint turns at
    ``(x' - R theta') / R``, which is ``(y' - c y''') / R`` with ``c = -k_x + R k_theta``
    (0.047 s^2 at 0.20 m): bringing the lean back (y''' < 0) spins the wheels faster than
    the robot goes. Each wheel drives ``u_a[1] / 2`` per m/s^2 of y'' and its envelope's line
    leaves ``slope (w0 - w)``; keeping ``reserve`` of it for the LQR, the plan must hold
    ``y''/beta - c y''' <= V - y'`` (V: the wheel speed where the line leaves the reserve;
    ``beta = 2 slope / (u_a[1] R)``). So the taper is bounded,
    ``-y''' <= (V - y' - y''/beta) / c``, and the acceleration, ``y'' <= lam (top - y')``
    with ``lam`` the decay rate of the fastest allowed taper (the stable root of
    ``s^2 - s / (c beta) - 1 / c``): from there the taper still ends inside the envelope.
    ``top`` is V while the command rises and the command once it holds; a plan that still
    passes it (it learnt the top late) may spend the reserve to stop there instead of
    running on towards V. A command faster than the envelope allows is followed late,
    never past it: a 1.5 s ramp to 2 m/s arrives about on time, a 1.0 s one 0.4 s late.
    Memory adds y', y'' and the last y''' (y'''' is its difference)."""

    planning: LeanPlanning = dc.field(default_factory=LeanPlanning)
    # From the motor and the geometry, no defaults (build the law with for_motor): V, the
    # wheel speed where the envelope's line leaves the reserve; R; the line's slope.
    wheel_speed_limit_mps: float = dc.field(kw_only=True)
    wheel_radius_m: float = dc.field(kw_only=True)
    motor_slope_nm_per_radps: float = dc.field(kw_only=True)
    memory_size: int = 6
    memory_fields: ClassVar[tuple[str, ...]] = ("int_pitch", "int_x", "x_d", "plan_speed",
                                                "plan_accel", "plan_jerk")
    coordinates: ClassVar[dict] = {
        **BalanceLaw.coordinates,
        "plan_speed": Coordinate("lean plan", 1), "plan_accel": Coordinate("lean plan", 1),
        "plan_jerk": Coordinate("lean plan", 1),
    }

    @classmethod
    def for_motor(cls, schedule: BalanceSchedule, planning: LeanPlanning, motor,
                  wheel_radius_m: float) -> PlannedBalanceLaw:
        """The law with V and the slope from the motor's envelope: V is the wheel speed at
        which the driving torque left is ``planning.wheel_torque_reserve_nm``."""
        from diablo_drake.hardware.motor import TorqueEnvelope

        env = TorqueEnvelope.from_motor(motor)
        w = env.no_load_radps - planning.wheel_torque_reserve_nm / env.slope_nm_per_radps
        return cls(schedule, planning=planning, wheel_radius_m=float(wheel_radius_m),
                   wheel_speed_limit_mps=float(wheel_radius_m * max(0.0, w)),
                   motor_slope_nm_per_radps=float(env.slope_nm_per_radps))

    def wheel_limits(self, leg_length):
        """(c s^2, beta 1/s, lam 1/s) of the wheel limit at this leg length."""
        k_theta, _, tau_w_a = (float(value_of(v))
                               for v in self.schedule.accel_feedforward(leg_length))
        k_x = float(value_of(self.schedule.plan_feedforward(leg_length)[0]))
        R = self.wheel_radius_m
        c = -k_x + R * k_theta
        beta = 2.0 * self.motor_slope_nm_per_radps / (tau_w_a * R)
        b = 1.0 / (c * beta)
        return c, beta, 0.5 * (math.sqrt(b * b + 4.0 / c) - b)

    @property
    def reserve_speed_mps(self) -> float:
        """The reserve as wheel speed on the envelope's line: no-load minus V."""
        return self.wheel_radius_m * self.planning.wheel_torque_reserve_nm \
            / self.motor_slope_nm_per_radps

    def plan_step(self, L, command, memory):
        """(y', y'', y''', y'''') this tick, from the filter's memory and the command."""
        w, dt = self.planning.bandwidth_radps, self.schedule.dt_s
        y1, y2, j_last = memory[3], memory[4], memory[5]
        j = w * w * (command[_C_SPEED] - y1) + 2.0 * w * (command[_C_SPEED_ACCEL] - y2)
        # While speeding up (y' y'' > 0) the wheel limit bounds the taper and the
        # acceleration, in the direction of travel s. (Braking from speed also spins the
        # wheels up first, by the same c |y'''|; that is left to the speed shaper's limits.)
        s = 1.0 if value_of(y1) >= 0.0 else -1.0
        if s * value_of(y2) > 0.0:
            c, beta, lam = self.wheel_limits(value_of(L))
            V = self.wheel_speed_limit_mps
            # Where the taper must start: aiming at V while the command still rises, at the
            # command once it holds (a top speed under V, approached the same way).
            rising = s * value_of(command[_C_SPEED_ACCEL]) > 0.0
            top = V if rising else min(V, s * value_of(command[_C_SPEED]))
            # The fastest taper the wheels allow, within V; past the top, within the
            # no-load line (the reserve spent to stop there rather than run on to V).
            # 1 cm/s of room at least, so a plan that reached V can still taper.
            limit = V if s * value_of(y1) < top else V + self.reserve_speed_mps
            room = max(0.01, limit - s * value_of(y1) - s * value_of(y2) / beta)
            if s * value_of(y2) >= lam * (top - s * value_of(y1)) or \
                    s * value_of(j) < -room / c:
                j = 0.0 * j - s * room / c
        return y1, y2, j, (j - j_last) / dt

    def planned_error_vector(self, estimate, command, memory):
        """As the base law's :meth:`error_vector`, about the planned motion; also
        (y', y'', y''')."""
        e, lim = estimate, self.limits
        L = 0.5 * (e[_E_LEG_L] + e[_E_LEG_R])
        pitch_d = command[_C_PITCH]
        theta_trim, tau_trim = self.schedule.trim(L, pitch_d)
        y1, y2, j, snap = self.plan_step(L, command, memory)
        k_theta, tau_H_a, tau_w_a = self.schedule.accel_feedforward(L)
        k_x, tau_H_s, tau_w_s = self.schedule.plan_feedforward(L)
        x_error = clamp(memory[_X_D] + k_x * y2 - e[_E_X],
                        -lim.max_position_error_m, lim.max_position_error_m)
        error = as_array([
            pitch_d - e[_E_PITCH],
            theta_trim + k_theta * y2 - e[_E_PENDULUM],
            x_error,
            -e[_E_PITCH_RATE],
            k_theta * j - e[_E_PENDULUM_RATE],
            y1 + k_x * j - e[_E_SPEED],
            -memory[_INT_PITCH],
            -memory[_INT_X],
        ])
        u_ff = np.array([tau_trim + tau_H_a * y2 + tau_H_s * snap,
                         tau_w_a * y2 + tau_w_s * snap])
        return L, error, u_ff, (y1, y2, j)

    def step(self, estimate, command, memory):
        L, error, u_ff, (y1, y2, j) = self.planned_error_vector(estimate, command, memory)
        u, int_pitch, int_x = self.torques_and_integrals(L, error, u_ff, memory)
        lim, dt = self.limits, self.schedule.dt_s
        x = value_of(estimate[_E_X])
        if value_of(command[_C_HOLD]) > 0.5:
            # another mode drives the motors: the plan restarts at the command, at rest
            return u, [0.0 * int_pitch, 0.0 * int_x, estimate[_E_X],
                       command[_C_SPEED], 0.0 * y2, 0.0 * j]
        # x_d integrates the planned speed y' (the base law: the command's)
        x_d = clamp(memory[_X_D] + dt * y1,
                    x - lim.max_position_error_m, x + lim.max_position_error_m)
        y2_next = y2 + dt * j
        return u, [int_pitch, int_x, x_d, y1 + dt * y2_next, y2_next, j]


BalanceController_ = held_controller_system("BalanceController", BalanceLaw.output_name)
BalanceController = BalanceController_[None]
