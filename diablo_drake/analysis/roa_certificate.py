"""The region of attraction certified on the 2D model (:func:`certify`).

The 2D closed loop ``z' = f(z) + G(z) du`` in deviations
``z = X - X_trim`` of the 8-state design model, with the deployed LQR ``du = -K z`` and the
motors' torque envelope. Its pieces:

* the dynamics: the Kane EoM of :mod:`diablo_drake.model.planar` (affine in u), Taylor-expanded
  in Drake's symbolic engine about the trim, ``f`` to degree 3 and ``G`` to degree 2, so the
  closed-loop field is a cubic polynomial. The certificate is for that polynomial (the
  Taylor remainder of sin/cos at 0.3 rad is below 2e-4 rad); the tests check the true model
  by simulation from the certified boundary;
* the Lyapunov function ``V = z' S z``, S from the continuous Lyapunov equation of the deployed
  gain, ``(A - BK)' S + S (A - BK) = -(Q + K' R K)`` (the CARE solution if K were the
  continuous LQR gain; ours is the 1 ms DARE gain, so this is its continuous-time cost);
* saturation, honestly: the envelope leaves at least ``c_i = 34 (1 - w_i / w_0) - |u_trim_i|``
  N m of deviation torque when every state of the set ``{V <= rho}`` has joint speed below
  ``w_i``. Inside the polytope ``|h_i' z| <= c_i`` of an auxiliary gain H (a decision variable)
  the saturated input lies in the convex hull of the four mixes of ``-K z`` and ``H z``
  (Hu and Lin's generalised sector), so V must decrease for each of the four vertex fields;
* the S-procedure: ``-V'_j - lambda_j (rho - V) - eps |y|^2`` is SOS with ``lambda_j`` SOS (degree 4
  in 8 scaled variables), and the ellipsoid must lie inside the polytope of H (an LMI) and inside
  the controller's own clamps (integrals, position error). For a fixed rho that is one convex
  program (Clarabel); rho is bisected.

The certified pendulum range is the set's extent along theta with the other states at trim:
``theta_trim +- sqrt(rho / S_theta,theta)``.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import math
import time

import numpy as np
import scipy.linalg

from diablo_drake.control import design
from diablo_drake.hardware.motor import TorqueEnvelope
from diablo_drake.model import planar
from diablo_drake.params import DiabloParams

#: Scaling of the 8 states for the SOS program (Bryson bounds of the design, params.py): keeps
#: the Gram matrices well conditioned; rho does not depend on it.
STATE_SCALE = np.array([0.05, 0.5, 0.5, 1.0, 2.0, 1.0, 0.1, 1.0])
TAYLOR_DEGREE = 3  # cubic: sin/cos to their first neglected term, theta^5/120
EPSILON = 1e-6  # strictness of V' < 0, in the scaled variables
RHO_BISECTION_STEPS = 5  # log-bisection between bounds ~10x apart: 8 % in rho, 4 % in width
#: For the estimate of the time left: one SOS program of the bisection costs about this many
#: 3D runs [est: ~15 s against ~1.8 s per 2.5 s run, `roa --leg-length 0.2` on 2 cores].
SOS_COST_RUNS = 8.0


# --------------------------------------------------------------------------------------------
# The polynomial closed loop
# --------------------------------------------------------------------------------------------
@dc.dataclass
class PolynomialModel:
    """Closed-loop pieces in the scaled variables y (z = diag(STATE_SCALE) y)."""

    y: np.ndarray  # 8 indeterminates
    drift: list  # f(z) / scale as Polynomials in y (input at trim)
    input_columns: list  # per input j: G(z) e_j / scale as Polynomials in y
    S: np.ndarray  # Lyapunov matrix in z
    K: np.ndarray
    u_trim: np.ndarray
    design: design.BalanceDesignResult


def lyapunov_matrix(result: design.BalanceDesignResult) -> np.ndarray:
    """S of ``V = z' S z``: continuous Lyapunov equation of the deployed gain and LQR cost."""
    Acl = result.A - result.B @ result.K
    if np.max(np.linalg.eigvals(Acl).real) >= 0:
        raise ValueError("the continuous-time closed loop A - BK is not stable")
    S = scipy.linalg.solve_continuous_lyapunov(Acl.T, -(result.Q + result.K.T @ result.R
                                                        @ result.K))
    return 0.5 * (S + S.T)


def polynomial_model(result: design.BalanceDesignResult) -> PolynomialModel:
    with np.errstate(all="ignore"):  # numpy's object loops flag symbolic entries "invalid"
        return _polynomial_model(result)


def _polynomial_model(result: design.BalanceDesignResult) -> PolynomialModel:
    from pydrake.symbolic import Expression, Polynomial, TaylorExpand, Variable, Variables

    p, eq = result.parameters, result.trim
    z = np.array([Variable(f"z{i}") for i in range(8)])
    q, v = eq.q + z[:3], z[3:6]
    base = planar.forward_dynamics(q, v, eq.u, p)
    at_zero = {zi: 0.0 for zi in z}
    y = np.array([Variable(f"y{i}") for i in range(8)])
    to_y = {z[i]: STATE_SCALE[i] * y[i] for i in range(8)}

    def poly(expr, i, degree):
        expr = Expression(expr) if isinstance(expr, Variable) else expr
        if degree is not None:
            expr = TaylorExpand(expr, at_zero, degree)
        return Polynomial(expr.Substitute(to_y) / STATE_SCALE[i], Variables(y))

    kinematic = [z[3], z[4], z[5]]
    drift = ([poly(e, i, None) for i, e in enumerate(kinematic)]
             + [poly(e, 3 + i, TAYLOR_DEGREE) for i, e in enumerate(base)]
             + [poly(z[0], 6, None), poly(z[2], 7, None)])  # integrals of gamma and x
    columns = []
    for j in range(2):
        # q'' is affine in u: its column for u_j is M(q)^-1 B e_j, a function of q only
        column = planar._solve3(planar.mass_matrix(q, p), planar.input_matrix(p)[:, j])
        columns.append([Polynomial(0.0)] * 3
                       + [poly(e, 3 + i, TAYLOR_DEGREE - 1) for i, e in enumerate(column)]
                       + [Polynomial(0.0)] * 2)
    return PolynomialModel(y, drift, columns, lyapunov_matrix(result), result.K,
                           np.asarray(eq.u, dtype=float), result)


# --------------------------------------------------------------------------------------------
# Limits: the motor envelope and the controller's clamps
# --------------------------------------------------------------------------------------------
@dc.dataclass(frozen=True)
class Limits:
    """The lumped envelope (two motors) as half spaces: ``|u| <= torque_nm`` (the ceiling)
    and ``|u| + slope |w| <= slope no_load_radps`` (the line), ``w`` the joints' speed."""

    torque_nm: float  # lumped: two motors' ceiling
    no_load_radps: float
    slope: float  # lumped: N m per rad/s of the line
    speed_rows: np.ndarray  # (2, 8): joint speed of each input's motors, from z
    clamp_rows: np.ndarray  # (k, 8) rows r with |r' z| <= clamp_values in the controller
    clamp_values: np.ndarray


def limits(params: DiabloParams, p: planar.PlanarParameters) -> Limits:
    from diablo_drake.control.balance import BalanceLimits

    rows = np.zeros((2, 8))
    rows[0, 3], rows[0, 4] = 1.0, -1.0  # hip: head relative to the rod
    rows[1, 5], rows[1, 4] = 1.0 / p.R, -1.0  # wheel: wheel spin relative to the rod
    lim = BalanceLimits()
    clamps = np.zeros((3, 8))
    clamps[0, 6], clamps[1, 7], clamps[2, 2] = 1.0, 1.0, 1.0
    values = np.array([lim.max_integral_pitch, lim.max_integral_x, lim.max_position_error_m])
    envelope = TorqueEnvelope.from_motor(params.motor)
    return Limits(2.0 * envelope.ceiling_nm, envelope.no_load_radps,
                  2.0 * envelope.slope_nm_per_radps, rows, clamps, values)


def ellipsoid_extent(S_inv: np.ndarray, rho: float, row: np.ndarray) -> float:
    """max of r' z over z' S z <= rho."""
    return math.sqrt(rho * float(row @ S_inv @ row))


def deviation_torque(model: PolynomialModel, lim: Limits, rho: float) -> np.ndarray:
    """The deviation torque c_i the envelope leaves everywhere in the set (<= 0: none)."""
    S_inv = np.linalg.inv(model.S)
    speeds = np.array([ellipsoid_extent(S_inv, rho, r) for r in lim.speed_rows])
    available = np.minimum(lim.torque_nm,
                           lim.slope * np.maximum(0.0, lim.no_load_radps - speeds))
    return available - np.abs(model.u_trim)


def unsaturated_rho(model: PolynomialModel, lim: Limits) -> float:
    """Largest rho whose set never saturates: |u_trim - k'z| <= T (the ceiling) and
    |u_trim - k'z| + s |w'z| <= s w0 (the line; 4 half spaces per input, the envelope's
    driving side taken for both signs)."""
    S_inv = np.linalg.inv(model.S)
    best = math.inf

    def half_space(a, b):
        nonlocal best
        best = min(best, b * b / float(a @ S_inv @ a))

    for i in range(2):
        for s1 in (1.0, -1.0):
            half_space(-s1 * model.K[i], lim.torque_nm - s1 * model.u_trim[i])
            for s2 in (1.0, -1.0):
                half_space(-s1 * model.K[i] + s2 * lim.slope * lim.speed_rows[i],
                           lim.slope * lim.no_load_radps - s1 * model.u_trim[i])
    return min(best, clamp_rho(model, lim))


def clamp_rho(model: PolynomialModel, lim: Limits) -> float:
    """Largest rho whose set stays inside the controller's clamps."""
    S_inv = np.linalg.inv(model.S)
    return min(c * c / float(r @ S_inv @ r)
               for r, c in zip(lim.clamp_rows, lim.clamp_values, strict=True))


# --------------------------------------------------------------------------------------------
# The SOS program
# --------------------------------------------------------------------------------------------
def _dot(a, b):
    """a . b for symbolic entries (numpy's matmul on objects warns on Expressions)."""
    return sum((ai * bi for ai, bi in zip(a, b, strict=True)), 0.0)


def _symbolic(function):
    """numpy's object loops flag symbolic entries as "invalid" (no NaN is involved)."""
    @functools.wraps(function)
    def wrapped(*args, **kwargs):
        with np.errstate(all="ignore"):
            return function(*args, **kwargs)
    return wrapped


#: The sector vertices: 0 takes the LQR's -K z for that input, 1 the auxiliary H z.
VERTICES = ((0, 0), (0, 1), (1, 0), (1, 1))


@_symbolic
def sos_feasible(model: PolynomialModel, lim: Limits, rho: float, solver=None, *,
                 fast: bool = True):
    """Is {V <= rho} certified (with saturation)? Returns (ok, H or None).

    ``fast`` (the default) solves the same certificate as two smaller programs in a reduced
    basis; ``fast=False`` is the single unreduced program (the tests' reference):

    * the basis: at y = 0 the certificate ``-V' - lambda (rho - V) - eps |y|^2`` equals
      ``-lambda(0) rho``, so SOS forces lambda(0) = 0; then lambda is a quadratic form
      (an 8x8 Gram over y instead of 9x9 over [1, y]) and the main polynomial has no constant
      or linear term (a 44x44 Gram over the monomials of degree 1 and 2, not 45x45). Exact:
      the two programs have the same feasible (lambda, H);
    * the split: the all-LQR vertex (0, 0) has no H in it, so the program is the product of
      {vertex (0, 0)} and {the other three vertices, the polytope LMIs}: feasible iff both
      are. The H block is solved first (it is the one that fails when rho is too large); the
      LQR block only when it holds.
    """
    c = deviation_torque(model, lim, rho)
    if np.any(c <= 0.0) or rho > clamp_rho(model, lim):
        return False, None
    if not fast:
        return _sos_program(model, c, rho, VERTICES, solver, reduced=False)
    ok, H = _sos_program(model, c, rho, VERTICES[1:], solver, reduced=True)
    if not ok:
        return False, None
    ok, _ = _sos_program(model, c, rho, VERTICES[:1], solver, reduced=True)
    return (True, H) if ok else (False, None)


def _sos_program(model: PolynomialModel, c: np.ndarray, rho: float, vertices, solver,
                 reduced: bool):
    """One SDP: the S-procedure certificate of ``vertices`` (and, if any uses H, the
    ellipsoid inside the polytope of H). Returns (ok, H or None)."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram
    from pydrake.symbolic import Monomial, MonomialBasis, Polynomial, Variables

    D = np.diag(STATE_SCALE)
    Sy = D @ model.S @ D
    prog = MathematicalProgram()
    y = model.y
    prog.AddIndeterminates(y)
    uses_H = any(any(mix) for mix in vertices)
    H = prog.NewContinuousVariables(2, 8, "H") if uses_H else -model.K
    V = Polynomial(_dot(y, Sy @ y))
    grad = [V.Differentiate(yi) for yi in y]
    margin = Polynomial(EPSILON * sum(yi * yi for yi in y))
    if reduced:
        linear = np.array([Monomial(yi) for yi in y])
        main_basis = np.array([m for m in MonomialBasis(Variables(y), 2)
                               if m.total_degree() > 0])
    for mix in vertices:
        rows = [H[i] if m else -model.K[i] for i, m in enumerate(mix)]
        du = [Polynomial(_dot(np.asarray(r) * STATE_SCALE, y), Variables(y)) for r in rows]
        field = [model.drift[k] + model.input_columns[0][k] * du[0]
                 + model.input_columns[1][k] * du[1] for k in range(8)]
        Vdot = sum((g * f for g, f in zip(grad, field, strict=True)), Polynomial(0.0))
        if reduced:
            lam, _ = prog.NewSosPolynomial(linear)
            prog.AddSosConstraint(-Vdot - lam * (Polynomial(rho) - V) - margin, main_basis)
        else:
            lam, _ = prog.NewSosPolynomial(Variables(y), 2)
            prog.AddSosConstraint(-Vdot - lam * (Polynomial(rho) - V) - margin)
    for i in range(2 if uses_H else 0):  # {V <= rho} inside |h_i' z| <= c_i
        hy = H[i] * STATE_SCALE  # c_i^2 - rho h' S^-1 h >= 0, as an LMI
        block = np.empty((9, 9), dtype=object)
        block[0, 0] = c[i] ** 2 + 0.0 * hy[0]
        block[0, 1:] = block[1:, 0] = hy
        block[1:, 1:] = Sy / rho + 0.0 * hy[0]
        prog.AddPositiveSemidefiniteConstraint(block)
    result = (solver or ClarabelSolver()).Solve(prog)
    if not result.is_success():
        return False, None
    return True, (result.GetSolution(H) if uses_H else None)


@_symbolic
def unsaturated_sos_rho(model: PolynomialModel, solver=None) -> float:
    """Largest rho of V' < 0 for the unsaturated field: one program, Lagrange form
    ``|y|^2 (V - rho) + lambda V'`` SOS (constant lambda: degrees match at 4)."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram
    from pydrake.symbolic import Polynomial, Variables

    D = np.diag(STATE_SCALE)
    Sy = D @ model.S @ D
    prog = MathematicalProgram()
    y = model.y
    prog.AddIndeterminates(y)
    V = Polynomial(_dot(y, Sy @ y))
    du = [Polynomial(_dot(-model.K[i] * STATE_SCALE, y), Variables(y)) for i in range(2)]
    field = [model.drift[k] + model.input_columns[0][k] * du[0]
             + model.input_columns[1][k] * du[1] for k in range(8)]
    Vdot = sum((V.Differentiate(yi) * f for yi, f in zip(y, field, strict=True)),
               Polynomial(0.0))
    rho = prog.NewContinuousVariables(1, "rho")[0]
    lam = prog.NewContinuousVariables(1, "lambda")[0]
    prog.AddSosConstraint(Polynomial(sum(yi * yi for yi in y)) * (V - Polynomial(rho))
                          + Polynomial(lam) * Vdot)
    prog.AddLinearCost(-rho)
    result = (solver or ClarabelSolver()).Solve(prog)
    if not result.is_success():
        raise RuntimeError(f"unsaturated SOS program failed: {result.get_solution_result()}")
    return float(result.GetSolution(rho))


@dc.dataclass
class Certificate:
    leg_length_m: float
    rho: float  # certified sublevel set {z' S z <= rho}
    rho_unsaturated: float  # set that never saturates (the floor of the bisection)
    rho_unsaturated_sos: float  # V' < 0 without any saturation (the ceiling)
    S: np.ndarray
    theta_trim_rad: float
    pendulum_half_width_rad: float
    H: np.ndarray | None
    solver: str
    solve_time_s: float
    phases_s: dict = dc.field(default_factory=dict)  # wall time per step (model, ceiling, ...)

    @property
    def pendulum_range_rad(self) -> list[float]:
        w = self.pendulum_half_width_rad
        return [self.theta_trim_rad - w, self.theta_trim_rad + w]

    def half_width(self, rho: float) -> float:
        return math.sqrt(rho / self.S[1, 1])


def certify_solves(steps: int = RHO_BISECTION_STEPS) -> int:
    """The SOS programs of one :func:`certify` (the floor holding, as it does here): the
    ceiling, the floor, then the bisection."""
    return 2 + steps


def certify_work(steps: int = RHO_BISECTION_STEPS) -> float:
    """Their cost in 3D runs (:data:`SOS_COST_RUNS`; the ceiling's program is quick)."""
    return 1.0 + (1 + steps) * SOS_COST_RUNS


def certify(leg_length_m: float, params: DiabloParams | None = None,
            steps: int = RHO_BISECTION_STEPS, progress=None, fast: bool = True) -> Certificate:
    """The certified set at one leg length: log-bisection of rho between the set that
    never saturates (certified by :func:`sos_feasible` with H = -K) and the unsaturated
    SOS bound (no saturated set can exceed it: the all-LQR vertex is one of the four).
    ``progress`` (a :class:`diablo_drake.progress.Progress`, None: silent) advances per SOS
    program.

    ``fast`` (the default): :func:`sos_feasible`'s reduced, split programs, and the floor's
    own program only when no bisection step is certified. Certification is monotone in rho
    (a certificate at rho, with the same lambda and H, is one at any rho' < rho: the
    S-procedure polynomial gains the SOS term lambda (rho - rho') and every c_i grows as the
    set shrinks), so a certified step above the floor certifies the floor too, and the
    bisection visits the same points and returns the same rho. ``fast=False``: the reference
    path (floor first, the single program)."""
    from pydrake.solvers import ClarabelSolver

    from diablo_drake.progress import silent_if_none

    p = silent_if_none(progress)
    p.expect(certify_solves(steps), certify_work(steps))
    where = f"leg {leg_length_m:.3f} m, SOS"
    params = params or DiabloParams()
    t0 = time.perf_counter()
    phases: dict[str, float] = {}
    result = design.design_balance(leg_length_m, params)
    model = polynomial_model(result)
    lim = limits(params, result.parameters)
    solver = ClarabelSolver()
    phases["model_s"] = time.perf_counter() - t0

    solved = [0]

    def feasible(rho, name):
        t1 = time.perf_counter()
        ok, H = sos_feasible(model, lim, rho, solver, fast=fast)
        phases[name] = time.perf_counter() - t1
        solved[0] += 1
        p.advance(status=f"{where} rho {rho:.3e}: {'certified' if ok else 'not certified'}",
                  work=SOS_COST_RUNS)
        return ok, H

    def floor(lo):
        """The floor's check (and its halvings if it fails): (lo, H)."""
        ok, H = feasible(lo, "floor_s")
        if not ok:  # the floor must hold: shrink until it does (polynomial field too weak)
            for k in range(steps):
                lo *= 0.5
                ok, H = feasible(lo, f"floor_halved_{k + 1}_s")
                if ok:
                    break
            else:
                lo, H = 0.0, None
        return lo, H

    def bisect(lo, hi, H):
        a, b = math.log(lo), math.log(hi)
        for k in range(steps):
            mid = 0.5 * (a + b)
            ok, H_mid = feasible(math.exp(mid), f"bisection_{k + 1}_s")
            if ok:
                a, H = mid, H_mid
            else:
                b = mid
        return math.exp(a), H, a > math.log(lo)

    lo = unsaturated_rho(model, lim)
    t1 = time.perf_counter()
    hi = min(unsaturated_sos_rho(model, solver), clamp_rho(model, lim))
    phases["ceiling_s"] = time.perf_counter() - t1
    p.advance(status=f"{where} ceiling rho {hi:.3e}")
    H = None
    if not fast:
        lo, H = floor(lo)
        rho = lo
        if lo > 0.0 and hi > lo:
            rho, H, _ = bisect(lo, hi, H)
    else:
        rho, raised = lo, False
        if lo > 0.0 and hi > lo:
            rho, H, raised = bisect(lo, hi, None)
        if not raised:  # no step above the floor certified: the floor's own program decides
            lo, H = floor(lo)
            rho = lo
            if lo > 0.0 and hi > lo and lo < unsaturated_rho(model, lim):
                rho, H, _ = bisect(lo, hi, H)  # the reference path from the halved floor
    if solved[0] < 1 + steps:  # programs announced but not needed (no bisection, or the
        skipped = 1 + steps - solved[0]  # floor implied by a certified step): done
        p.advance(skipped, status=f"{where}: {skipped} program(s) not needed",
                  work=skipped * SOS_COST_RUNS)
    S = model.S
    return Certificate(leg_length_m, rho, unsaturated_rho(model, lim), hi, S,
                       float(result.trim.q[1]), math.sqrt(rho / S[1, 1]), H,
                       solver.solver_id().name(), time.perf_counter() - t0, phases)
