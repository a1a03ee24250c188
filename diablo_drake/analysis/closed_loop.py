"""Closed-loop linearisation of the whole DIABLO diagram about standing balance.

Every periodic event of the diagram (plant 1 ms, estimator and controllers 1 ms) shares one
period, so one call of ``EvalUniquePeriodicDiscreteUpdate`` is the closed loop's one-tick
map ``x_{k+1} = f(x_k)`` over the concatenation of every discrete state group (plant,
estimator filter and held estimate, each controller's held output and memory, named as the
systems declare them: :mod:`~diablo_drake.analysis.linearization`). Drake's
``Linearize`` refuses several discrete groups, so we AutoDiff through that map instead:
``Phi = d f / d x`` at the balancing fixed point.

The fixed point. The linearisation build (unsampled plant ports, no noise, no loggers) is
the map we differentiate, but we settle the robot in the simulation build with the noise off
(the two builds share the fixed point: they differ only in when the accelerometer reads the
plant's acceleration, which is zero at rest) and then polish the state with a few Newton
steps ``x <- x - (Phi - I)^+ (f(x) - x)`` on the linearisation build. The pseudo-inverse
leaves the neutral directions (below) alone and brings the rest to round-off.

Neutral modes (|lambda| = 1) are identified by an explicit basis, not by guessing from the
spectrum: the unit quaternion's norm, the robot's position x, y and heading on flat
ground, the estimator's yaw together with the yaw reference, the wheel angles together with
the estimator's x offset, the balance's x_d together with that offset (the references are
those the controllers declare), and the four free-spinning rollers (angle and rate: a
Jordan block). Their span is Phi-invariant; the rest of the spectrum is that of Phi on the
quotient space, and there every mode must lie strictly inside the unit circle.

Mode labels come from participation factors ``p_i = conj(w_i) v_i / (w^H v)`` (left and
right eigenvectors) in physical coordinates: the plant's quaternion and joint coordinates
mapped to roll, pitch, yaw, x, y, z, mean pendulum, split, leg lengths, wheel travel and
loop-closure errors (left/right sums and differences), the estimator's and controllers'
states grouped by what they hold (their declarations). ``sagittal`` is the share of a mode
on the coordinates that are symmetric under the robot's left/right mirror.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np

from diablo_drake.analysis.design_compare import RELATIVE_TOLERANCE as RELATIVE_TOLERANCE
from diablo_drake.analysis.design_compare import SLOW_MODE_MAGNITUDE as SLOW_MODE_MAGNITUDE
from diablo_drake.analysis.design_compare import compare_with_design
from diablo_drake.analysis.io_model import (
    LinearModel,
    SignalError,
    io_jacobians,
    parse_inputs,
    parse_outputs,
)

# The diagram's named state, its linearisation, physical coordinates and neutral directions
# live in analysis/linearization.py (shared with controllability and margins, which import
# no closed_loop); re-exported here, the closed loop's API.
from diablo_drake.analysis.linearization import (
    ClosedLoopError,
    ClosedLoopLinearization,
    linearize_closed_loop,
    physical_coordinates,
    set_state,
)
from diablo_drake.analysis.linearization import Coordinates as Coordinates
from diablo_drake.analysis.linearization import get_state as get_state
from diablo_drake.analysis.linearization import held_groups as held_groups
from diablo_drake.analysis.linearization import state_layout as state_layout
from diablo_drake.analysis.linearization import step as step
from diablo_drake.analysis.margins import delayed_design_loop as delayed_design_loop
from diablo_drake.analysis.neutral import NEUTRAL_TOL as NEUTRAL_TOL
from diablo_drake.analysis.neutral import NeutralMode, RejectedCandidate, neutral_analysis
from diablo_drake.analysis.neutral import neutral_directions as neutral_directions
from diablo_drake.analysis.report import format_3d

#: Eigenvalues of the deflated closed loop must have |lambda| <= 1 - STABILITY_MARGIN.
STABILITY_MARGIN = 1e-9


# --------------------------------------------------------------------------------------------
# Operating point
# --------------------------------------------------------------------------------------------
@dc.dataclass
class OperatingPoint:
    built: object  # the linearisation build
    context: object  # at the fixed point
    settle_s: float
    residual_after_settling: float
    residual_history: list[float]  # max |f(x) - x| after each Newton step
    max_residual_state: str
    wall_s: float
    config: object = None  # the config it was settled from (not the linearisation variant)
    controllers: dict | None = None  # the registered controllers it was built with


def standing_config(params=None, leg_length_m: float = 0.2, overrides: dict | None = None):
    """The :class:`~diablo_drake.config.DiabloConfig` of standing balance at a leg length
    (noise off, constant commands), with ``params``' balance design and motors."""
    from diablo_drake.config import load_config, merge

    base = {"name": "standing", "initial": {"leg_length_m": float(leg_length_m),
                                            "pendulum_rad": 0.0, "pitch_rad": 0.0},
            "sensors": {"noise": False}}
    if params is not None:
        base["controllers"] = {"balance": dc.asdict(params.balance)}
        base["robot"] = {"motor": dc.asdict(params.motor)}
    return load_config(merge(base, overrides or {}), warn=False)


def _copy_state_by_name(src_diagram, src_context, dst_diagram, dst_context) -> None:
    """Every discrete state group of the destination's systems from the source's system of
    the same name (the simulation build holds systems the linearisation build has not)."""
    from diablo_drake.analysis.linearization import leaf_systems

    src = {a.GetSystemPathname(): a for a in leaf_systems(src_diagram)}
    for b in leaf_systems(dst_diagram):
        name = b.GetSystemPathname()
        cb = b.GetMyMutableContextFromRoot(dst_context)
        if not cb.num_discrete_state_groups():
            continue
        if name not in src:
            raise ClosedLoopError(f"operating point: {name} holds state but the simulation "
                                  "build has no system of that name")
        ca = src[name].GetMyContextFromRoot(src_context)
        for g in range(cb.num_discrete_state_groups()):
            cb.SetDiscreteState(g, ca.get_discrete_state(g).CopyToVector())


def operating_point(params=None, leg_length_m: float = 0.2, *, settle_s: float = 3.0,
                    newton_steps: int = 4, config_overrides: dict | None = None,
                    config=None, controllers: dict | None = None) -> OperatingPoint:
    """Standing balance: settle in the simulation build, then polish on the linearisation
    build (``config.for_linearization()``).

    Either ``config`` (a :class:`~diablo_drake.config.DiabloConfig`: its leg length, gains
    and robot, with the noise off and constant standing commands) or ``params`` and
    ``leg_length_m`` (:func:`standing_config`); ``config_overrides`` is a nested dict merged
    over it (``load_config``'s overrides), ``controllers`` the registered controllers.
    """
    from pydrake.systems.analysis import Simulator

    from diablo_drake.control.design import check_leg_length
    from diablo_drake.diagram import build_diablo_diagram

    t0 = time.perf_counter()
    if config is None:
        config = standing_config(params, leg_length_m, config_overrides)
    else:
        config = config.replace(dict(config_overrides or {}, sensors={"noise": False},
                                     commands=[], split_wave={"amplitude_rad": 0.0},
                                     pushes=[], faults=[],
                                     initial={"pendulum_rad": 0.0, "pose": "standing"}))
        leg_length_m = config.initial.leg_length_m
    check_leg_length(config.initial.leg_length_m, config.params)
    if not (np.isfinite(settle_s) and settle_s > 0):
        raise ClosedLoopError(f"settle_s={settle_s}: must be > 0")
    sim_built = build_diablo_diagram(config, controllers=controllers)
    simulator = Simulator(sim_built.diagram)
    sim_context = simulator.get_mutable_context()
    simulator.Initialize()
    simulator.AdvanceTo(settle_s)

    lin_built = build_diablo_diagram(config.for_linearization(), controllers=controllers)
    context = lin_built.diagram.CreateDefaultContext()
    context.SetTime(sim_context.get_time())
    _copy_state_by_name(sim_built.diagram, sim_context, lin_built.diagram, context)
    lin = linearize_closed_loop(lin_built, context)
    first = float(np.abs(lin.residual).max())
    history = []
    for _ in range(newton_steps):
        if np.abs(lin.residual).max() < 1e-13:
            break
        A = lin.Phi - np.eye(len(lin.x_star))
        dx = np.linalg.lstsq(A, -lin.residual, rcond=1e-10)[0]
        x_new = lin.x_star + dx
        set_state(context, x_new)
        trial = linearize_closed_loop(lin_built, context)
        if np.abs(trial.residual).max() >= np.abs(lin.residual).max():
            set_state(context, lin.x_star)  # no progress: keep the better point
            break
        lin = trial
        history.append(float(np.abs(lin.residual).max()))
    if np.abs(lin.residual).max() > DRIFT_RESIDUAL:
        lin = _polish_steady_motion(lin_built, context, lin, newton_steps, history)
    worst = lin.state_names[int(np.argmax(np.abs(lin.residual)))]
    return OperatingPoint(lin_built, context, settle_s, first, history, worst,
                          time.perf_counter() - t0, config, controllers)


#: A residual left above this by the Newton steps is tried as a steady motion (below).
DRIFT_RESIDUAL = 1e-9


def _off_span(r: np.ndarray, N: np.ndarray) -> np.ndarray:
    return r - N @ np.linalg.lstsq(N, r, rcond=None)[0]


def _polish_steady_motion(built, context, lin, steps: int, history: list):
    """Newton steps modulo the neutral directions: a law with no position loop may settle
    into a steady motion (a constant speed against a trim it does not quite know), which is
    no fixed point, but one up to the symmetries: f(x) = x + N a. Solve
    ``(Phi - I) dx - N a = -(f(x) - x)``, judging progress by the residual's part off the
    neutral span (what ``history`` then records)."""
    from diablo_drake.analysis.neutral import neutral_directions

    n = len(lin.x_star)
    N = np.column_stack([m.vector for m in neutral_directions(built, lin)])
    off = float(np.abs(_off_span(lin.residual, N)).max())
    for _ in range(steps):
        if off < 1e-13:
            break
        M = np.column_stack([lin.Phi - np.eye(n), -N])
        dx = np.linalg.lstsq(M, -lin.residual, rcond=1e-10)[0][:n]
        set_state(context, lin.x_star + dx)
        trial = linearize_closed_loop(built, context)
        N_trial = np.column_stack([m.vector for m in neutral_directions(built, trial)])
        trial_off = float(np.abs(_off_span(trial.residual, N_trial)).max())
        if trial_off >= off:
            set_state(context, lin.x_star)
            break
        lin, N, off = trial, N_trial, trial_off
        history.append(off)
    return lin


# --------------------------------------------------------------------------------------------
# Modes
# --------------------------------------------------------------------------------------------
@dc.dataclass
class Mode:
    eigenvalue: complex
    continuous: complex  # log(lambda) / dt, rad/s
    label: str
    sagittal: float  # share of the mode on mirror-symmetric coordinates
    participation: dict  # group -> share (summing to 1)
    #: the right eigenvector's largest entries (state name -> entry, the largest 1 in
    #: magnitude), in the raw state
    components: dict = dc.field(default_factory=dict)

    @property
    def magnitude(self) -> float:
        return abs(self.eigenvalue)

    def as_dict(self) -> dict:
        return {"re": float(self.eigenvalue.real), "im": float(self.eigenvalue.imag),
                "magnitude": float(self.magnitude),
                "continuous_rad_s": [float(self.continuous.real), float(self.continuous.imag)],
                "label": self.label, "sagittal_share": float(self.sagittal)}

    def describe(self) -> str:
        """One line: |lambda|, s, the label and the largest state components."""
        s = self.continuous
        parts = ", ".join(f"{name} {value:+.2f}" for name, value in self.components.items())
        return (f"|lambda| {self.magnitude:.6f} (s = {s.real:+.4f}{s.imag:+.4f}j rad/s) "
                f"{self.label!r}" + (f": largest states {parts}" if parts else ""))


#: How many of a mode's largest state components it names.
COMPONENT_COUNT = 4


@dc.dataclass
class ModalAnalysis:
    modes: list[Mode]  # the non-neutral modes, largest |lambda| first
    neutral: list[NeutralMode]
    neutral_eigenvalues: np.ndarray  # Phi on the neutral subspace
    invariance_error: float  # |Q_perp' Phi Q_N| / |Phi|: 0 if the neutral span is invariant
    #: the structural candidates Phi does not keep (see analysis/neutral.py)
    rejected: list[RejectedCandidate] = dc.field(default_factory=list)

    @property
    def spectral_radius(self) -> float:
        return max(m.magnitude for m in self.modes)

    @property
    def stable(self) -> bool:
        return bool(self.spectral_radius < 1.0 - STABILITY_MARGIN)

    @property
    def unaccounted(self) -> list[Mode]:
        """The modes with |lambda| >= 1 - STABILITY_MARGIN that no neutral direction
        accounts for: what makes the loop not stable."""
        return [m for m in self.modes if m.magnitude >= 1.0 - STABILITY_MARGIN]

    def verdict(self) -> str:
        """``stable``, or ``NOT stable`` with every unaccounted mode named."""
        if self.stable:
            return "stable"
        bad = self.unaccounted
        return (f"NOT stable: {len(bad)} mode(s) with |lambda| >= 1 not accounted for: "
                + "; ".join(m.describe() for m in bad))


def _continuous(z: complex, dt: float) -> complex:
    return complex(np.log(complex(z)) / dt) if z != 0 else complex(-np.inf)


def _label(shares: dict) -> str:
    ranked = sorted(shares.items(), key=lambda kv: -kv[1])
    top = [name for name, share in ranked[:3] if share >= 0.15] or [ranked[0][0]]
    return " + ".join(top)


def _components(v: np.ndarray, names: list[str]) -> dict:
    k = int(np.argmax(np.abs(v)))
    v = v * (abs(v[k]) / v[k])  # the largest entry real and positive
    v = v / abs(v[k])
    return {names[i]: float(v[i].real) for i in np.argsort(-np.abs(v))[:COMPONENT_COUNT]
            if abs(v[i]) > 1e-3}


def modal_analysis(built, lin: ClosedLoopLinearization) -> ModalAnalysis:
    """Deflate the neutral directions, then label every other mode by participation."""
    import scipy.linalg

    n = len(lin.x_star)
    found = neutral_analysis(built, lin)
    neutral = found.neutral
    N = np.column_stack([m.vector for m in neutral])
    Q, _ = np.linalg.qr(np.column_stack([N, np.eye(n)]))
    m = N.shape[1]
    if np.linalg.matrix_rank(N) != m:
        raise ClosedLoopError("the neutral directions are not independent")
    QN, Qp = Q[:, :m], Q[:, m:]
    A11, A12, A21, A22 = QN.T @ lin.Phi @ QN, QN.T @ lin.Phi @ Qp, Qp.T @ lin.Phi @ QN, \
        Qp.T @ lin.Phi @ Qp
    invariance = float(np.linalg.norm(A21) / np.linalg.norm(lin.Phi))
    coords = physical_coordinates(built, lin)
    Tinv_T = np.linalg.inv(coords.T).T
    lam, U, Y = scipy.linalg.eig(A22, left=True, right=True)
    modes = []
    for k, z in enumerate(lam):
        y, u = Y[:, k], U[:, k]
        try:  # right eigenvector of Phi: Qp y + QN c, (A11 - z) c = -A12 y
            c = np.linalg.solve(A11 - z * np.eye(m), -A12 @ y)
        except np.linalg.LinAlgError:
            c = np.zeros(m)
        vector = Qp @ y + QN @ c
        right = coords.T @ vector
        left = Tinv_T @ (Qp @ u)  # left eigenvectors of Phi are orthogonal to the neutral span
        p = np.abs(np.conj(left) * right)
        p = p / p.sum()
        shares: dict[str, float] = {}
        for g, share in zip(coords.groups, p, strict=True):
            shares[g] = shares.get(g, 0.0) + float(share)
        signed = p[coords.parity != 0]
        sym = float(p[coords.parity > 0].sum() / signed.sum()) if signed.sum() > 0 else 0.5
        modes.append(Mode(complex(z), _continuous(z, lin.dt_s), _label(shares), sym, shares,
                          _components(vector, lin.state_names)))
    modes.sort(key=lambda mode: (-mode.magnitude, -mode.eigenvalue.imag))
    return ModalAnalysis(modes, neutral, np.linalg.eigvals(A11), invariance, found.rejected)


# --------------------------------------------------------------------------------------------
# `diablo-drake analyze --model 3d` and ClosedLoopAnalysis.report()
# --------------------------------------------------------------------------------------------
DOMINANT_COUNT = 16
#: The same loop with the attitude filter's accelerometer pull taken out (gyro only):
#: isolates what the filter does to the slow modes.
GYRO_ONLY = {"estimator": {"attitude_time_constant_s": 1e9}}


def _fixed_point_report(op: OperatingPoint, lin: ClosedLoopLinearization,
                        neutral: list[NeutralMode]) -> dict:
    r = lin.residual
    N = np.column_stack([m.vector for m in neutral])
    Q, _ = np.linalg.qr(N)
    along = Q @ (Q.T @ r)
    return {"max_abs": float(np.abs(r).max()), "norm": float(np.linalg.norm(r)),
            "neutral_part_norm": float(np.linalg.norm(along)),
            "other_part_norm": float(np.linalg.norm(r - along)),
            "largest_state": op.max_residual_state,
            "after_settling_max_abs": op.residual_after_settling,
            "newton_history_max_abs": op.residual_history,
            "settle_s": op.settle_s}


def builtin_balance_law(built) -> str | None:
    """None when the diagram's balance controller is the built-in two-output law (what the
    design comparison and the margins at the balance torque assume); else why not."""
    from diablo_drake.control.balance import BalanceLaw
    from diablo_drake.control.design import INPUT_NAMES

    system = built.systems.get("balance")
    law = getattr(system, "law", None)
    if law is None:
        return "this diagram has no controller named balance"
    if not isinstance(law, BalanceLaw) or list(law.output_fields) != list(INPUT_NAMES):
        return f"this diagram's balance law is {type(law).__name__}"
    return None


def _mode_dict(m: Mode) -> dict:
    return dict(m.as_dict(), components=m.components)


def report_dict(analysis: ClosedLoopAnalysis, *, params=None, progress=None,
                gyro_point=None) -> dict:
    """The sections of ``analyze --model 3d`` that apply to the analysed diagram, JSON-ready
    (:func:`diablo_drake.analysis.report.format_3d` prints them). ``params``: the design's
    parameters (default the config's); ``gyro_point``: a callable giving the gyro-only
    variant's operating point (default: the analysis's config with ``GYRO_ONLY``);
    ``progress`` is told the stages after the modal analysis."""
    from diablo_drake.analysis.controllability import plant_controllability
    from diablo_drake.analysis.margins import design_margins, diagram_margins
    from diablo_drake.control import design
    from diablo_drake.progress import silent_if_none

    p = silent_if_none(progress)
    op, lin, modal = analysis.operating_point, analysis.linearization, analysis.modal
    built = op.built
    leg = float(built.config.initial.leg_length_m)
    params = params or built.config.params
    why = builtin_balance_law(built)
    r = {
        "model": "3d",
        "leg_length_m": leg,
        "dt_s": lin.dt_s,
        "state_dimension": len(lin.x_star),
        "closed_loop_spectral_radius": modal.spectral_radius,
        "closed_loop_stable": modal.stable,
        "closed_loop_dominant_eigenvalues": [m.as_dict() for m in modal.modes[:DOMINANT_COUNT]],
        "closed_loop_eigenvalues": [m.as_dict() for m in modal.modes],
        "neutral_modes": [{"label": m.label, "reason": m.reason, "eigenvalue": [1.0, 0.0],
                           "residual": m.residual} for m in modal.neutral],
        "neutral_invariance_error": modal.invariance_error,
    }
    if why is None:
        result = design.design_balance(leg, params)
        tau = built.config.estimator.attitude_time_constant_s
        r["design_sagittal_modes"] = compare_with_design(modal.modes, result, tau)
        p.stage("gyro-only variant")
        if gyro_point is None:
            op_g = operating_point(config=op.config, settle_s=op.settle_s,
                                   config_overrides=GYRO_ONLY, controllers=op.controllers)
        else:
            op_g = gyro_point()
        lin_g = linearize_closed_loop(op_g.built, op_g.context)
        r["design_sagittal_modes_gyro_only_attitude"] = compare_with_design(
            modal_analysis(op_g.built, lin_g).modes, result, None)
        r["design_tolerance"] = {
            "relative": RELATIVE_TOLERANCE,
            "attitude_filter_bandwidth_rad_s": 1.0 / tau,
            "note": "tolerance = relative * |s| (+ 1/tau with the attitude filter in the "
                    "loop); computed shifts: pipeline delay (delay_shift_rad_s), lumped "
                    "parameters off by 3 % (<= 0.12 rad/s); the gyro-only comparison "
                    "isolates the filter",
        }
    r["fixed_point_residual"] = _fixed_point_report(op, lin, modal.neutral)
    p.stage("controllability")
    r["plant_controllability"] = plant_controllability(built, lin).as_dict()
    if why is None:
        p.stage("margins")
        r["margins"] = diagram_margins(built, lin)
        r["design_margins"] = design_margins(leg, params).as_dict()
    else:
        r["left_out"] = ("the design comparison and the margins at the balance torque: both "
                         "assume the built-in two-output balance law (BalanceLaw, outputs "
                         f"{', '.join(design.INPUT_NAMES)}), and {why}")
    r["rejected_neutral_candidates"] = [
        {"label": c.label, "residual": c.residual, "moved": c.moved, "reason": c.reason}
        for c in modal.rejected]
    r["unaccounted_modes"] = [_mode_dict(m) for m in modal.unaccounted]
    p.finish()
    return r


def analyze_3d(params, leg_length_m: float, progress=None) -> dict:
    """The closed loop of the whole diagram, and the plant's controllability, standing at a
    leg length. JSON-ready. ``progress``: a :class:`diablo_drake.progress.Progress`, told
    each of the six stages (None: silent)."""
    from diablo_drake.control import design
    from diablo_drake.params import DiabloParams
    from diablo_drake.progress import silent_if_none

    t0 = time.perf_counter()
    p = silent_if_none(progress)
    params = params or DiabloParams()
    design.check_leg_length(leg_length_m, params)
    p.expect(6)
    p.stage("settling")
    op = operating_point(params, leg_length_m)
    p.stage("linearisation")
    lin = linearize_closed_loop(op.built, op.context)
    p.stage("modal analysis")
    analysis = ClosedLoopAnalysis(op, lin, modal_analysis(op.built, lin))
    report = report_dict(analysis, params=params, progress=p, gyro_point=lambda: operating_point(
        params, leg_length_m, config_overrides=GYRO_ONLY))
    report["leg_length_m"] = float(leg_length_m)
    report["wall_s"] = time.perf_counter() - t0
    return report


# --------------------------------------------------------------------------------------------
# One call: DiabloSimulation.linearize()
# --------------------------------------------------------------------------------------------
@dc.dataclass
class ClosedLoopAnalysis:
    """The closed loop linearised at its balancing fixed point, with its modes.

    ``Phi`` (also ``A``) and ``state_names`` are the one-period map's Jacobian and its
    states' names; ``modal.neutral`` the named neutral modes (|lambda| = 1, each with its
    reason), ``modal.rejected`` the structural candidates that are not neutral, and
    ``spectral_radius`` the largest |lambda| of every other mode (``modal.unaccounted``:
    those with |lambda| >= 1).

    With inputs and outputs (:meth:`with_io`, ``DiabloSimulation.linearize(inputs=...,
    outputs=...)``) it is an input-output model too: ``B``, ``C``, ``D``, ``input_names``,
    ``output_names``, ``period`` (:mod:`~diablo_drake.analysis.io_model`);
    :meth:`linear_model`, :meth:`to_drake` and :meth:`to_control` give it with the neutral
    modes the outputs do not see deflated (``deflate=False``: the full model), and
    :meth:`dc_gain`, :meth:`step_response`, :meth:`frequency_response` use that one.
    :meth:`margins` breaks the loop at a controller's held output or at the actuators;
    :meth:`report` prints what ``analyze --model 3d`` prints, for this diagram."""

    operating_point: OperatingPoint
    linearization: ClosedLoopLinearization
    modal: ModalAnalysis
    model: LinearModel | None = None  # the full input-output model (with_io)

    @property
    def built(self):
        return self.operating_point.built

    @property
    def Phi(self) -> np.ndarray:
        return self.linearization.Phi

    A = Phi

    @property
    def state_names(self) -> list[str]:
        return self.linearization.state_names

    @property
    def period(self) -> float:
        return self.linearization.dt_s

    @property
    def spectral_radius(self) -> float:
        return self.modal.spectral_radius

    @property
    def stable(self) -> bool:
        return self.modal.stable

    @property
    def neutral_modes(self) -> list:
        return self.modal.neutral

    def linear_model(self, deflate: bool = True) -> LinearModel:
        """The input-output model (no inputs or outputs before :meth:`with_io`), less the
        neutral modes that its outputs do not see unless ``deflate=False``."""
        full = self.model or LinearModel(
            self.Phi, np.zeros((len(self.Phi), 0)), np.zeros((0, len(self.Phi))),
            np.zeros((0, 0)), self.period, list(self.state_names), [], [])
        if not deflate:
            return full
        return full.deflated([m.vector for m in self.neutral_modes],
                             [m.jordan_of for m in self.neutral_modes])

    @property
    def B(self) -> np.ndarray:
        return self.linear_model(deflate=False).B

    @property
    def C(self) -> np.ndarray:
        return self.linear_model(deflate=False).C

    @property
    def D(self) -> np.ndarray:
        return self.linear_model(deflate=False).D

    @property
    def input_names(self) -> list[str]:
        return self.linear_model(deflate=False).input_names

    @property
    def output_names(self) -> list[str]:
        return self.linear_model(deflate=False).output_names

    def to_drake(self, deflate: bool = True):
        """A Drake ``LinearSystem`` (:meth:`linear_model`)."""
        return self.linear_model(deflate).to_drake()

    def to_control(self, deflate: bool = True):
        """A python-control ``StateSpace`` with the names (:meth:`linear_model`)."""
        return self.linear_model(deflate).to_control()

    def dc_gain(self) -> np.ndarray:
        return self.linear_model().dc_gain()

    def step_response(self, input: str, duration_s: float, amplitude: float = 1.0):
        """``(times, {output: response})`` of the deflated model (see
        :meth:`LinearModel.step_response`)."""
        return self.linear_model().step_response(input, duration_s, amplitude)

    def frequency_response(self, w) -> np.ndarray:
        return self.linear_model().frequency_response(w)

    def io_build(self):
        """``(built, context)``: the linearisation build with the exported ``command`` and
        ``torque_injection`` inputs, at this fixed point (the command fixed at the
        operating point's, the injection at zero); built once."""
        if getattr(self, "_io", None) is None:
            self._io = _io_build(self.operating_point)
        return self._io

    def with_io(self, inputs=(), outputs=()) -> ClosedLoopAnalysis:
        """This analysis with the named inputs and outputs
        (:mod:`~diablo_drake.analysis.io_model`); the fixed point and Phi are this one's."""
        names = self.state_names
        ins, outs = parse_inputs(inputs, names), parse_outputs(outputs, names)
        built, context = self.io_build()
        B, C, D = io_jacobians(built, context, self.Phi, names, ins, outs)
        model = LinearModel(self.Phi, B, C, D, self.period, list(names),
                            [s.name for s in ins], [s.name for s in outs])
        out = dc.replace(self, model=model)
        out._io = self._io
        return out

    def margins(self, at: str = "balance.out") -> dict:
        """Loop-at-a-time and disk margins where the loop closes: at a controller's held
        output (``<controller>.out``, default the balance torque) or at the actuators
        (``torque_command``), JSON-ready (:func:`~diablo_drake.analysis.margins.loop_margins`)."""
        from diablo_drake.analysis import margins as mg
        from diablo_drake.signals import ACTUATORS

        if at == "torque_command":
            built, context = self.io_build()
            ins = parse_inputs([f"torque_command.{a}" for a in ACTUATORS.names], self.state_names)
            outs = parse_outputs([f"torque_command.{a}" for a in ACTUATORS.names],
                                 self.state_names)
            B, C, _ = io_jacobians(built, context, self.Phi, self.state_names, ins, outs)
            loop = mg.broken_loop(self.Phi, B, C, [m.vector for m in self.neutral_modes],
                                  self.period)
            return mg.loop_margins(loop, list(ACTUATORS.names),
                                   "3D diagram linearised at standing, broken at the six "
                                   "motors' torque commands (before the motor envelope)")
        if at.endswith(".out") and at in self.linearization.slices:
            return mg.diagram_margins(self.built, self.linearization, at=at)
        held = sorted(k for k in self.linearization.slices if k.endswith(".out"))
        raise SignalError(f"margins: at={at!r}: a loop closes at a controller's held output "
                          f"({', '.join(held)}) or at the actuators (torque_command); a "
                          "command is an input, not a loop")

    def report_dict(self, progress=None) -> dict:
        """The sections of ``analyze --model 3d`` that apply here (:func:`report_dict`)."""
        return report_dict(self, progress=progress)

    def format_report(self) -> str:
        return format_3d(self.report_dict())

    def report(self) -> None:
        """Print what ``analyze --model 3d`` prints, for this diagram: the margins and the
        design comparison only for the built-in balance law (a line says what was left out
        and why). Computes the gyro-only variant, the controllability and the margins."""
        print(self.format_report())

    def __repr__(self) -> str:
        io = ""
        if self.model is not None:
            io = f", inputs {self.input_names}, outputs {self.output_names}"
        return (f"<ClosedLoopAnalysis: {len(self.state_names)} states, "
                f"{len(self.neutral_modes)} neutral modes, spectral radius of the rest "
                f"{self.spectral_radius:.6f} ({self.modal.verdict()}){io}>")


def _io_build(op: OperatingPoint):
    from diablo_drake.diagram import build_diablo_diagram
    from diablo_drake.signals import ACTUATORS

    built = build_diablo_diagram(op.built.config, controllers=op.controllers,
                                 export_command=True, inject_torque=True)
    context = built.diagram.CreateDefaultContext()
    context.SetTime(op.context.get_time())
    _copy_state_by_name(op.built.diagram, op.context, built.diagram, context)
    if "commands" in op.built.systems:
        source = op.built.systems["commands"]
        command = source.get_output_port().Eval(source.GetMyContextFromRoot(op.context))
    else:
        command = op.built.diagram.GetInputPort("command").Eval(op.context)
    built.diagram.GetInputPort("command").FixValue(context, command)
    built.diagram.GetInputPort("torque_injection").FixValue(context, np.zeros(ACTUATORS.size))
    return built, context


def linearize_config(config, *, settle_s: float = 3.0, controllers: dict | None = None,
                     inputs=(), outputs=()) -> ClosedLoopAnalysis:
    """Settle ``config``'s robot standing at its leg length, polish the fixed point and
    linearise the whole closed loop there (:func:`operating_point`,
    :func:`linearize_closed_loop`, :func:`modal_analysis`); with ``inputs`` or ``outputs``
    named, as an input-output model too (:meth:`ClosedLoopAnalysis.with_io`)."""
    if inputs or outputs:  # refuse a bad name before the settling
        from diablo_drake.analysis.linearization import state_layout
        from diablo_drake.diagram import build_diablo_diagram

        names, _ = state_layout(build_diablo_diagram(config.for_linearization(),
                                                     controllers=controllers))
        parse_inputs(inputs, names)
        parse_outputs(outputs, names)
    op = operating_point(config=config, settle_s=settle_s, controllers=controllers)
    lin = linearize_closed_loop(op.built, op.context)
    analysis = ClosedLoopAnalysis(op, lin, modal_analysis(op.built, lin))
    return analysis.with_io(inputs, outputs) if inputs or outputs else analysis
