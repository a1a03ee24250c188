"""LQR design of the balance controller on the 8-state model (paper Sec. IV-V).

State ``X = [gamma, theta, x, gamma', theta', x', int(gamma - gamma_d), int(x - x_d)]``
(deviations from the trim), input ``u = [tau_H, tau_w]``. The continuous model is the 2D
linearisation plus two integrators; it is discretised by zero-order hold at the controller
period and the DARE is solved with Drake. The control law is the paper's
``u = u_trim + K (X_d - X)``: the trim torque (hip holding the head) is our addition, it
spares the integrators from winding up to it.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import scipy.linalg

from diablo_drake.errors import InputError
from diablo_drake.model import planar
from diablo_drake.params import DiabloParams

STATE_NAMES = [*planar.STATE_NAMES, "int_gamma", "int_x"]
INPUT_NAMES = list(planar.INPUT_NAMES)


class DesignError(InputError):
    """A design input is out of range or the design is impossible; the message says why."""


def balance_state_space(p: planar.PlanarParameters, pitch_rad: float = 0.0):
    """Continuous (A, B) of the 8-state model, and the trim it is taken about."""
    A6, B6, eq = planar.linearize_first_order(p, pitch_rad)
    A = np.zeros((8, 8))
    A[:6, :6] = A6
    A[6, 0] = 1.0  # d/dt int(gamma) = gamma
    A[7, 2] = 1.0  # d/dt int(x) = x
    B = np.vstack([B6, np.zeros((2, 2))])
    return A, B, eq


def discretize_zoh(A: np.ndarray, B: np.ndarray, dt: float):
    """Exact zero-order-hold discretisation via the block matrix exponential."""
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    E = scipy.linalg.expm(block * dt)
    return E[:n, :n], E[:n, n:]


def _check_weights(Q: np.ndarray, R: np.ndarray) -> None:
    if Q.shape != (8, 8) or R.shape != (2, 2):
        raise DesignError(f"Q must be 8x8 and R 2x2, got {Q.shape} and {R.shape}")
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(R))):
        raise DesignError("Q and R must be finite")
    if not np.allclose(Q, Q.T) or np.linalg.eigvalsh(Q).min() < -1e-12:
        raise DesignError(
            f"Q must be symmetric positive semidefinite; smallest eigenvalue "
            f"{np.linalg.eigvalsh((Q + Q.T) / 2).min():.3g}"
        )
    if not np.allclose(R, R.T) or np.linalg.eigvalsh(R).min() <= 0:
        raise DesignError(
            f"R must be symmetric positive definite; smallest eigenvalue "
            f"{np.linalg.eigvalsh((R + R.T) / 2).min():.3g}"
        )


def controllability_rank(A: np.ndarray, B: np.ndarray) -> int:
    from pydrake.systems.primitives import ControllabilityMatrix, LinearSystem

    sys = LinearSystem(A, B, np.zeros((0, A.shape[0])), np.zeros((0, B.shape[1])))
    return int(np.linalg.matrix_rank(ControllabilityMatrix(sys)))


def observability_rank(A: np.ndarray, C: np.ndarray) -> int:
    from pydrake.systems.primitives import LinearSystem, ObservabilityMatrix

    sys = LinearSystem(A, np.zeros((A.shape[0], 0)), C, np.zeros((C.shape[0], 0)))
    return int(np.linalg.matrix_rank(ObservabilityMatrix(sys)))


def dlqr(Ad: np.ndarray, Bd: np.ndarray, Q: np.ndarray, R: np.ndarray):
    """K and P of the discrete LQR, via Drake's DARE; K = (R + B'PB)^-1 B'PA."""
    from pydrake.math import DiscreteAlgebraicRiccatiEquation

    P = DiscreteAlgebraicRiccatiEquation(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    return K, P


@dc.dataclass
class BalanceDesignResult:
    leg_length_m: float
    dt_s: float
    parameters: planar.PlanarParameters
    trim: planar.Trim
    A: np.ndarray
    B: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    K: np.ndarray
    P: np.ndarray

    @property
    def closed_loop_eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.Ad - self.Bd @ self.K)


def check_leg_length(leg_length_m: float, params: DiabloParams) -> None:
    lo, hi = params.balance.leg_length_min_m, params.balance.leg_length_max_m
    if not np.isfinite(leg_length_m) or not lo <= leg_length_m <= hi:
        raise DesignError(
            f"leg_length_m={leg_length_m} is outside the balance range [{lo}, {hi}] m "
            "(balance.leg_length_min_m .. balance.leg_length_max_m)"
        )


def design_balance(
    leg_length_m: float,
    params: DiabloParams | None = None,
    *,
    pitch_rad: float = 0.0,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
    dt_s: float | None = None,
) -> BalanceDesignResult:
    """The LQR balance design at one leg length; Q, R and dt default to ``params.balance``."""
    params = params or DiabloParams()
    check_leg_length(leg_length_m, params)
    Q = np.diag(params.balance.Q_diag) if Q is None else np.asarray(Q, dtype=float)
    R = np.diag(params.balance.R_diag) if R is None else np.asarray(R, dtype=float)
    dt = params.balance.dt_s if dt_s is None else float(dt_s)
    if not np.isfinite(dt) or not 0 < dt <= 0.02:
        raise DesignError(f"dt_s={dt} is outside (0, 0.02] s")
    _check_weights(Q, R)
    p = planar.lumped_parameters(leg_length_m)
    A, B, eq = balance_state_space(p, pitch_rad)
    Ad, Bd = discretize_zoh(A, B, dt)
    # The delta form ((Ad - I) / dt, Bd / dt) has the same controllable space as (Ad, Bd)
    # (powers of Ad - I are polynomials in Ad) and stays well scaled as dt -> 0, where the
    # plain pair's Krylov columns become nearly parallel and the rank test fails numerically.
    rank = controllability_rank((Ad - np.eye(len(Ad))) / dt, Bd / dt)
    if rank < 8:
        raise DesignError(f"the pair (Ad, Bd) is not controllable (rank {rank} of 8)")
    try:
        K, P = dlqr(Ad, Bd, Q, R)
    except (RuntimeError, SystemExit) as err:  # Drake's checks arrive as SystemExit
        raise DesignError(f"the DARE has no stabilising solution: {err}") from None
    return BalanceDesignResult(leg_length_m, dt, p, eq, A, B, Ad, Bd, Q, R, K, P)


@dc.dataclass
class GainSchedule:
    """K(L) as one polynomial in leg length per gain, fitted to exact designs on a grid.

    ``max_fit_error`` is the worst |K_fit - K_exact| over the grid and over a second,
    staggered grid (mid-points), relative to the largest |K| entry.
    """

    leg_lengths_m: np.ndarray
    coefficients: np.ndarray  # (degree + 1, 2, 8), highest power first
    max_fit_error: float

    def gain(self, leg_length_m):
        """K at a leg length (clamped to the grid's range), any scalar type."""
        L = min(max(leg_length_m, self.leg_lengths_m[0]), self.leg_lengths_m[-1])
        return polyval(self.coefficients, L)


def polyval(coefficients, x):
    """Horner's rule on coefficients of any shape (highest power first), x any scalar type:
    ``np.polyval`` without its array conversions (the balance law runs it per tick)."""
    out = coefficients[0]
    for c in coefficients[1:]:
        out = out * x + c
    return out


def gain_schedule(params: DiabloParams | None = None, *, degree: int | None = None,
                  points: int | None = None, Q=None, R=None) -> GainSchedule:
    params = params or DiabloParams()
    b = params.balance
    degree = b.schedule_fit_degree if degree is None else degree
    points = b.schedule_points if points is None else points
    grid = np.linspace(b.leg_length_min_m, b.leg_length_max_m, points)
    gains = np.array([design_balance(L, params, Q=Q, R=R).K for L in grid])
    coefficients = np.polyfit(grid, gains.reshape(points, -1), degree).reshape(degree + 1, 2, 8)
    schedule = GainSchedule(grid, coefficients, 0.0)
    mids = 0.5 * (grid[1:] + grid[:-1])
    check = [(L, design_balance(L, params, Q=Q, R=R).K) for L in mids[:: max(1, points // 10)]]
    check += list(zip(grid, gains, strict=True))
    scale = np.abs(gains).max()
    schedule.max_fit_error = max(np.abs(schedule.gain(L) - K).max() for L, K in check) / scale
    return schedule


# --------------------------------------------------------------------------------------------
# Planned lean: the design model's flat output
# --------------------------------------------------------------------------------------------
@dc.dataclass(frozen=True)
class LeanPlanMap:
    """The design model's states and torques along a planned motion, from one flat output.

    With the head held at its pitch (gamma'' = 0), ``a q'' + b dq = c du`` is three equations
    in the rod's lean theta, the wheel's x and the two torques. The torques drop out of
    ``n' (a q'' + b dq) = 0`` with ``n' c = 0``: ``alpha theta'' + beta x'' + kappa theta = 0``,
    the rod's own (unstable) dynamics under the wheel's motion. Its flat output is
    ``y = x + (alpha / beta) theta`` (a point near the robot's centre of mass): any smooth
    y(t) fixes the rest,

        theta = lean_per_accel y''                 (deviation from the trim)
        x     = y + wheel_per_accel y''            (the wheel first moves back, and ends ahead)
        u     = torque_per_accel y'' + torque_per_snap y''''

    so a reference built from y and its derivatives is one the model can follow exactly
    (the LQR then sees no error from the reference itself). Under a constant acceleration
    this is the steady lean of ``balance.acceleration_feedforward``.
    """

    lean_per_accel: float  # rad per m/s^2
    wheel_per_accel: float  # m per m/s^2 (x - y)
    torque_per_accel: np.ndarray  # [tau_H, tau_w] per m/s^2
    torque_per_snap: np.ndarray  # [tau_H, tau_w] per m/s^4


def lean_plan_map(p: planar.PlanarParameters, pitch_rad: float = 0.0) -> LeanPlanMap:
    """:class:`LeanPlanMap` of the linearised design model at ``p`` and head pitch."""
    a, b, c, _ = planar.linearize_second_order(p, pitch_rad)
    n = scipy.linalg.null_space(c.T)[:, 0]  # n' c = 0: the torque-free combination
    alpha, beta, kappa = n @ a[:, 1], n @ a[:, 2], n @ b[:, 1]
    if abs(kappa) < 1e-12 or abs(beta) < 1e-12:
        raise DesignError("the design model has no lean that accelerates it")
    k_theta, k_x = -beta / kappa, alpha / kappa
    # c u = (a_theta k_theta + a_x k_x) y'''' + (a_x + b_theta k_theta) y''
    per_accel = np.linalg.lstsq(c, a[:, 2] + b[:, 1] * k_theta, rcond=None)[0]
    per_snap = np.linalg.lstsq(c, a[:, 1] * k_theta + a[:, 2] * k_x, rcond=None)[0]
    return LeanPlanMap(float(k_theta), float(k_x), per_accel, per_snap)
