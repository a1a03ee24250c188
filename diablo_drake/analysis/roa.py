"""Region of attraction of the balance loop: certified on the 2D model, measured on the 3D one.

**Certified** (:func:`certify`). The 2D closed loop ``z' = f(z) + G(z) du`` in deviations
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

**Measured** (:func:`simulated_range`): the full 3D diagram started at rest with the rods at an
initial angle (and optionally the head pitched), noise off so the boundary is the
controller's and not a noise draw's; fell / did not fall from the scenario's ``fell`` metric;
bisection on the angle, forward (positive: hips ahead) and backward.

**Speed** (``fast``, the default; ``fast=False`` everywhere is the reference path that the
tests compare it against). The same bisection points are visited and the same figures come
out; what is cheaper: each SOS step is two smaller programs in a reduced basis
(:func:`sos_feasible`), the floor's program is skipped when a step above it is certified
(:func:`certify`), a 3D run reuses its diagram and stops when the robot has fallen
(:func:`survives`), the upright run is shared by both directions, and the certificate and
the three simulated ranges run side by side in a pool of :data:`ROA_WORKERS` processes
(:func:`roa_report`).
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
from diablo_drake.scenarios.config import TILT_LIMIT_RAD

#: Leg lengths of the default report: short, the paper's stance, and near standing.
LEG_LENGTHS_M = (0.10, 0.20, 0.26)
#: Scaling of the 8 states for the SOS program (Bryson bounds of the design, params.py): keeps
#: the Gram matrices well conditioned; rho does not depend on it.
STATE_SCALE = np.array([0.05, 0.5, 0.5, 1.0, 2.0, 1.0, 0.1, 1.0])
TAYLOR_DEGREE = 3  # cubic: sin/cos to their first neglected term, theta^5/120
EPSILON = 1e-6  # strictness of V' < 0, in the scaled variables
RHO_BISECTION_STEPS = 5  # log-bisection between bounds ~10x apart: 8 % in rho, 4 % in width
SIM_DURATION_S = 2.5  # enough for a recoverable tilt to come back or a fall to show
SIM_TOLERANCE_RAD = 0.02  # bisection stops when the bracket is this narrow
SIM_PITCH_RAD = 0.1  # the "with an initial pitch" runs: head nose-down 0.1 rad (5.7 deg)
SIM_MAX_RAD = TILT_LIMIT_RAD  # the fall bound of the metrics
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


# --------------------------------------------------------------------------------------------
# Measured on the 3D diagram
# --------------------------------------------------------------------------------------------
def survives(leg_length_m: float, pendulum_rad: float, pitch_rad: float = 0.0,
             duration_s: float = SIM_DURATION_S, noise: bool = False,
             supervisor: bool = True, fast: bool = True) -> bool:
    """One 3D run from rest at this tilt: did the robot not fall? ``supervisor=False``
    leaves the safety supervisor out (its 0.8 rad tilt trip), to see the controller's own
    limit.

    ``fast`` (the default) reuses one diagram per (leg length, supervisor, noise) in this
    process (:meth:`DiabloSimulation.reset` to the new pose: the same trajectory, bit for
    bit, as a fresh build) and stops the run as soon as the fall metric's own tests flag
    the robot (:func:`_run_until_fallen`): fallen is final, so the outcome is the full
    run's. ``fast=False`` is the reference path (a fresh diagram per run, always the whole
    ``duration_s``)."""
    from diablo_drake.config import load_config

    config = load_config({
        "name": "roa", "duration_s": float(duration_s),
        "initial": {"pendulum_rad": float(pendulum_rad), "pitch_rad": float(pitch_rad),
                    "leg_length_m": float(leg_length_m)},
        "sensors": {"noise": bool(noise)},
        **({} if supervisor else {"supervisor": None})}, warn=False)
    if not fast:
        from diablo_drake.scenarios.run import run_scenario

        return not run_scenario(config).metrics["fell"]
    return not _run_until_fallen(config, (float(leg_length_m), bool(supervisor), bool(noise)))


#: Diagrams kept for reuse by :func:`survives` (per process), keyed by what changes the
#: build: leg length, supervisor, noise.
_SIMULATIONS: dict = {}
SIM_CHECK_S = 0.05  # the early-stop check runs after every this much simulated time


def _run_until_fallen(config, key) -> bool:
    """Run ``config`` (did it fall?), stopping at the first check where the plant's true
    state fails one of the fall metric's tests (:func:`metrics.fall_check`: a clearance
    below ``CONTACT_CLEARANCE_M``, |pitch| or a rod's |angle| beyond ``FALL_ANGLE_RAD``).
    A run that ends without that is judged by the metric itself."""
    from diablo_drake.scenarios import metrics as mx
    from diablo_drake.scenarios.config import to_diagram_config
    from diablo_drake.simulation import DiabloSimulation

    end = float(config.duration_s)
    config = to_diagram_config(config, end)
    entry = _SIMULATIONS.get(key)
    if entry is None:
        sim = DiabloSimulation(config)
        truth = mx.TruthEvaluator(sim.plant, sim.built.scene_graph, sim.built.robot,
                                  config.terrain)
        entry = _SIMULATIONS[key] = (sim, truth)
    sim, truth = entry
    sim.reset(initial=dc.asdict(config.initial))
    ctx, plant = sim.context, sim.plant
    plant_context = plant.GetMyContextFromRoot(ctx)
    t0 = time.perf_counter()
    try:
        while ctx.get_time() < end - 1e-9:
            step = math.floor(ctx.get_time() / SIM_CHECK_S + 1e-6) + 1  # on the check grid
            sim.simulator.AdvanceTo(min(end, step * SIM_CHECK_S))
            now = truth.evaluate(plant.GetPositionsAndVelocities(plant_context)[:, None])
            # the fell metric's own tests on this one sample (one sample: no end-of-run
            # divergence test); fallen is final, no later sample can undo a flagged one
            if mx.fall_check(np.array([ctx.get_time()]), now)[0]:
                return True
    except (Exception, SystemExit) as err:  # as DiabloSimulation.run
        if not sim._on_the_ground():
            raise
        sim.failure = (float(ctx.get_time()), str(err).splitlines()[0] if str(err) else "")
    return bool(sim.result(end, time.perf_counter() - t0).metrics["fell"])


def bisect_tilt(holds, direction: float, tol: float = SIM_TOLERANCE_RAD,
                limit: float = SIM_MAX_RAD, progress=None) -> float:
    """Largest |tilt| along ``direction`` (+1 or -1) that ``holds(tilt)``, to ``tol``; the
    boundary is assumed to be one crossing (a star-shaped region along the line).
    ``holds`` is called :func:`bisection_runs` times (fewer if upright fails: ``progress``
    then advances past the runs skipped)."""
    good, bad = 0.0, limit
    if not holds(0.0):
        if progress is not None:
            progress.advance(bisection_runs(tol, limit) - 1, status="upright fails")
        return math.nan
    while bad - good > tol:
        mid = 0.5 * (good + bad)
        if holds(direction * mid):
            good = mid
        else:
            bad = mid
    return direction * good


def bisection_runs(tol: float = SIM_TOLERANCE_RAD, limit: float = SIM_MAX_RAD) -> int:
    """The runs of one :func:`bisect_tilt`: upright, then the bisection."""
    from diablo_drake.progress import bisection_steps

    return 1 + bisection_steps(limit, tol)


def simulated_range(leg_length_m: float, pitch_rad: float = 0.0,
                    tol: float = SIM_TOLERANCE_RAD, supervisor: bool = True,
                    progress=None, fast: bool = True) -> list[float]:
    """[lo, hi] initial pendulum angles (rad) that the 3D diagram recovers from.
    ``progress`` (a :class:`diablo_drake.progress.Progress`, None: silent) advances per run.
    ``fast``: :func:`survives`' fast path, and the upright run (both bisections start with
    it) done once."""
    from diablo_drake.progress import silent_if_none

    p = silent_if_none(progress)
    p.expect(2 * bisection_runs(tol))
    where = (f"leg {leg_length_m:.3f} m" + (f", pitch {pitch_rad:g} rad" if pitch_rad else "")
             + ("" if supervisor else ", no supervisor"))
    done: dict[float, bool] = {}

    def holds(theta):
        if fast and theta in done:
            ok, how = done[theta], " (already run)"
        else:
            ok = survives(leg_length_m, theta, pitch_rad, supervisor=supervisor, fast=fast)
            done[theta], how = ok, ""
        p.advance(status=f"{where}, tilt {theta:+.3f} rad: {'held' if ok else 'fell'}{how}")
        return ok

    return [bisect_tilt(holds, -1.0, tol, progress=p), bisect_tilt(holds, +1.0, tol, progress=p)]


# --------------------------------------------------------------------------------------------
# `diablo-drake roa`
# --------------------------------------------------------------------------------------------
def check_leg_length_flag(leg_length_m: float, params: DiabloParams) -> None:
    lo, hi = params.balance.leg_length_min_m, params.balance.leg_length_max_m
    if not (math.isfinite(leg_length_m) and lo <= leg_length_m <= hi):
        from diablo_drake.yaml_io import ConfigError

        raise ConfigError(f"--leg-length={leg_length_m}: must be in [{lo}, {hi}] m")


def roa_steps(simulate: bool = True) -> int:
    """The steps of one :func:`roa_report`: SOS programs and 3D runs."""
    return certify_solves() + (3 * 2 * bisection_runs() if simulate else 0)


def roa_work(simulate: bool = True) -> float:
    """Their cost in 3D runs, for the estimate of the time left."""
    return certify_work() + (3 * 2 * bisection_runs() if simulate else 0)


#: The three simulated ranges of one leg length: (pitch, supervisor) and their JSON keys.
SIM_CASES = (("simulated_pendulum_rad", 0.0, True),
             ("simulated_pendulum_with_pitch_rad", SIM_PITCH_RAD, True),
             # the supervisor trips at 0.8 rad of tilt: without it, the controller's own limit
             ("simulated_pendulum_no_supervisor_rad", 0.0, False))
#: Processes of one :func:`roa_report` (1: all in this one, in order).
ROA_WORKERS = 2


def _timed(function, *args, **kwargs):
    """(function's result, its wall time, this process's CPU time): a pool task."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = function(*args, **kwargs)
    return out, time.perf_counter() - t0, time.process_time() - c0


def roa_report(leg_length_m: float, params: DiabloParams | None = None,
               simulate: bool = True, progress=None, fast: bool = True,
               workers: int | None = None) -> dict:
    """``progress`` (a :class:`diablo_drake.progress.Progress`, None: silent) advances per
    SOS program and per 3D run (:func:`roa_steps` of them).

    ``workers`` (default :data:`ROA_WORKERS`; 1: serial) processes run the certificate and
    the three simulated ranges side by side, each range a task of its own; progress then
    advances per finished task. ``fast=False``: the reference path throughout (serial,
    :func:`certify`'s and :func:`survives`' ``fast=False``)."""
    from diablo_drake.progress import silent_if_none

    p = silent_if_none(progress)
    p.expect(roa_steps(simulate), roa_work(simulate))
    params = params or DiabloParams()
    workers = (ROA_WORKERS if workers is None else int(workers)) if fast else 1
    t0 = time.perf_counter()
    phases: dict[str, dict] = {}
    sims: dict[str, list] = {}
    if workers <= 1 or not simulate:
        cert, wall, cpu = _timed(certify, leg_length_m, params, progress=p, fast=fast)
        phases["certify"] = {"wall_s": wall, "cpu_s": cpu}
        t_sim = time.perf_counter()
        for key, pitch, sup in (SIM_CASES if simulate else ()):
            sims[key], wall, cpu = _timed(simulated_range, leg_length_m, pitch,
                                          supervisor=sup, progress=p, fast=fast)
            phases[key] = {"wall_s": wall, "cpu_s": cpu}
        simulate_time = time.perf_counter() - t_sim
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")
                                 ) as pool:
            # the certificate first: it is the longest task, the ranges fill the other worker
            tasks = {pool.submit(_timed, certify, leg_length_m, params, fast=True): "certify"}
            for key, pitch, sup in SIM_CASES:
                tasks[pool.submit(_timed, simulated_range, leg_length_m, pitch,
                                  supervisor=sup, fast=True)] = key
            t_sim = None
            for future in as_completed(tasks):
                key = tasks[future]
                out, wall, cpu = future.result()
                phases[key] = {"wall_s": wall, "cpu_s": cpu}
                if key == "certify":
                    cert = out
                    p.advance(certify_solves(), status=f"leg {leg_length_m:.3f} m, SOS: "
                              f"rho {cert.rho:.3e} certified", work=certify_work())
                else:
                    sims[key] = out
                    p.advance(2 * bisection_runs(), status=f"leg {leg_length_m:.3f} m, "
                              f"{key}: [{out[0]:+.3f}, {out[1]:+.3f}] rad",
                              work=2 * bisection_runs())
        simulate_time = sum(phases[k]["wall_s"] for k, _, _ in SIM_CASES)
    out = {
        "leg_length_m": leg_length_m,
        "method": "certified: SOS on the cubic Taylor model of the 2D closed loop, V = z'Sz "
                  "(continuous Lyapunov of the deployed LQR), generalised-sector saturation "
                  "with the motor envelope, S-procedure, rho bisected; simulated: 3D diagram "
                  f"from rest, noise off, {SIM_DURATION_S} s runs (stopped at a fall), fell "
                  "metric, bisection",
        "certified_pendulum_rad": cert.pendulum_range_rad,
        "certified_half_width_rad": cert.pendulum_half_width_rad,
        "theta_trim_rad": cert.theta_trim_rad,
        "rho": cert.rho,
        "rho_unsaturated": cert.rho_unsaturated,
        "rho_unsaturated_sos": cert.rho_unsaturated_sos,
        "unsaturated_half_width_rad": cert.half_width(cert.rho_unsaturated),
        "unsaturated_sos_half_width_rad": cert.half_width(cert.rho_unsaturated_sos),
        "S": cert.S.tolist(),
        "solver": cert.solver,
        "certify_time_s": cert.solve_time_s,
        "certify_phases_s": cert.phases_s,
    }
    if simulate:
        out["simulated_pendulum_rad"] = sims["simulated_pendulum_rad"]
        out["simulated_pitch_rad"] = SIM_PITCH_RAD
        out["simulated_pendulum_with_pitch_rad"] = sims["simulated_pendulum_with_pitch_rad"]
        out["simulated_pendulum_no_supervisor_rad"] = sims[
            "simulated_pendulum_no_supervisor_rad"]
        out["sim_tolerance_rad"] = SIM_TOLERANCE_RAD
        out["sim_duration_s"] = SIM_DURATION_S
        out["sim_noise"] = False
        out["simulate_time_s"] = simulate_time  # summed over the three ranges
    out["workers"] = workers
    out["phases"] = phases  # per task: wall and CPU seconds (in its own process)
    out["total_time_s"] = time.perf_counter() - t0
    return out


def format_roa(rows: list[dict]) -> str:
    lines = [
        "Region of attraction of the balance loop (initial pendulum angle, rad; absolute)",
        f"{'leg m':>6} {'trim':>7} {'certified [lo, hi]':>20} {'rho':>9} "
        f"{'simulated [lo, hi]':>18} {'pitch 0.1: [lo, hi]':>20} {'no supervisor':>16}",
    ]
    for r in rows:
        c, s, w, n = (r["certified_pendulum_rad"], r["simulated_pendulum_rad"],
                      r["simulated_pendulum_with_pitch_rad"],
                      r["simulated_pendulum_no_supervisor_rad"])
        lines.append(f"{r['leg_length_m']:6.3f} {r['theta_trim_rad']:+7.3f} "
                     f"[{c[0]:+.3f}, {c[1]:+.3f}]    {r['rho']:9.3e} "
                     f"[{s[0]:+.2f}, {s[1]:+.2f}]     [{w[0]:+.2f}, {w[1]:+.2f}]"
                     f"     [{n[0]:+.2f}, {n[1]:+.2f}]")
    lines.append(f"certified: {rows[0]['solver']}; floor (never saturates) and ceiling (no "
                 "saturation) half-widths: " + ", ".join(
                     f"{r['unsaturated_half_width_rad']:.3f}/"
                     f"{r['unsaturated_sos_half_width_rad']:.3f}" for r in rows))
    lines.append(f"simulated: 3D diagram, noise off, {SIM_DURATION_S} s per run, bisection "
                 f"to {SIM_TOLERANCE_RAD} rad")
    return "\n".join(lines)
