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

# The diagram's named state, its linearisation, physical coordinates and neutral directions
# live in analysis/linearization.py (shared with controllability and margins, which import
# no closed_loop); re-exported here, the closed loop's API.
from diablo_drake.analysis.linearization import (
    ClosedLoopError,
    ClosedLoopLinearization,
    NeutralMode,
    linearize_closed_loop,
    neutral_directions,
    physical_coordinates,
    set_state,
)
from diablo_drake.analysis.linearization import Coordinates as Coordinates
from diablo_drake.analysis.linearization import get_state as get_state
from diablo_drake.analysis.linearization import held_groups as held_groups
from diablo_drake.analysis.linearization import state_layout as state_layout
from diablo_drake.analysis.linearization import step as step
from diablo_drake.analysis.margins import delayed_design_loop

#: Eigenvalues of the deflated closed loop must have |lambda| <= 1 - STABILITY_MARGIN.
STABILITY_MARGIN = 1e-9
#: A neutral direction n must satisfy |(Phi - I) n| <= NEUTRAL_TOL |n| (rollers' rates:
#: after removing their angles' share, which is dt exactly).
NEUTRAL_TOL = 1e-6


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
                    config=None, controllers: dict | None = None,
                    sensors: dict | None = None) -> OperatingPoint:
    """Standing balance: settle in the simulation build, then polish on the linearisation
    build (``config.for_linearization()``).

    Either ``config`` (a :class:`~diablo_drake.config.DiabloConfig`: its leg length, gains
    and robot, with the noise off and constant standing commands) or ``params`` and
    ``leg_length_m`` (:func:`standing_config`); ``config_overrides`` is a nested dict merged
    over it (``load_config``'s overrides), ``controllers`` the registered controllers,
    ``sensors`` the registered sensors.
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
    sim_built = build_diablo_diagram(config, controllers=controllers, sensors=sensors)
    simulator = Simulator(sim_built.diagram)
    sim_context = simulator.get_mutable_context()
    simulator.Initialize()
    simulator.AdvanceTo(settle_s)

    lin_built = build_diablo_diagram(config.for_linearization(), controllers=controllers,
                                     sensors=sensors)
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
    worst = lin.state_names[int(np.argmax(np.abs(lin.residual)))]
    return OperatingPoint(lin_built, context, settle_s, first, history, worst,
                          time.perf_counter() - t0)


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

    @property
    def magnitude(self) -> float:
        return abs(self.eigenvalue)

    def as_dict(self) -> dict:
        return {"re": float(self.eigenvalue.real), "im": float(self.eigenvalue.imag),
                "magnitude": float(self.magnitude),
                "continuous_rad_s": [float(self.continuous.real), float(self.continuous.imag)],
                "label": self.label, "sagittal_share": float(self.sagittal)}


@dc.dataclass
class ModalAnalysis:
    modes: list[Mode]  # the non-neutral modes, largest |lambda| first
    neutral: list[NeutralMode]
    neutral_eigenvalues: np.ndarray  # Phi on the neutral subspace
    invariance_error: float  # |Q_perp' Phi Q_N| / |Phi|: 0 if the neutral span is invariant

    @property
    def spectral_radius(self) -> float:
        return max(m.magnitude for m in self.modes)


def _continuous(z: complex, dt: float) -> complex:
    return complex(np.log(complex(z)) / dt) if z != 0 else complex(-np.inf)


def _label(shares: dict) -> str:
    ranked = sorted(shares.items(), key=lambda kv: -kv[1])
    top = [name for name, share in ranked[:3] if share >= 0.15] or [ranked[0][0]]
    return " + ".join(top)


def modal_analysis(built, lin: ClosedLoopLinearization) -> ModalAnalysis:
    """Deflate the neutral directions, then label every other mode by participation."""
    import scipy.linalg

    n = len(lin.x_star)
    neutral = neutral_directions(built, lin)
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
        right = coords.T @ (Qp @ y + QN @ c)
        left = Tinv_T @ (Qp @ u)  # left eigenvectors of Phi are orthogonal to the neutral span
        p = np.abs(np.conj(left) * right)
        p = p / p.sum()
        shares: dict[str, float] = {}
        for g, share in zip(coords.groups, p, strict=True):
            shares[g] = shares.get(g, 0.0) + float(share)
        signed = p[coords.parity != 0]
        sym = float(p[coords.parity > 0].sum() / signed.sum()) if signed.sum() > 0 else 0.5
        modes.append(Mode(complex(z), _continuous(z, lin.dt_s), _label(shares), sym, shares))
    modes.sort(key=lambda mode: (-mode.magnitude, -mode.eigenvalue.imag))
    return ModalAnalysis(modes, neutral, np.linalg.eigvals(A11), invariance)


# --------------------------------------------------------------------------------------------
# The design model, with and without the diagram's pipeline
# --------------------------------------------------------------------------------------------
#: Slow design modes (|lambda| above this) are compared with the 3D loop.
SLOW_MODE_MAGNITUDE = 0.9
#: Relative tolerance on a slow mode (continuous time) when the estimator's attitude filter is
#: taken out of the 3D loop: computed shifts are 0.6 % (pipeline delay, design model) and at
#: most 3 % (each lumped parameter off by 3 %). The 3D robot adds what the rigid design
#: model lacks (compliant legs under the height PD, tyres, two legs): the measured residual
#: is up to 11 % on the position-loop cluster (-2.1 +- 0.9j, -3.8 rad/s; 20 % before the
#: odometry used the tyre's rolling radius). 25 % was set when that residual was 20 %, and
#: kept. See ``analyze_3d``'s ``design_sagittal_modes``.
RELATIVE_TOLERANCE = 0.25


def _nearest(s: complex, candidates: list[complex]) -> int:
    return int(np.argmin([abs(s - c) for c in candidates]))


def compare_with_design(modes: list[Mode], result, attitude_time_constant_s: float | None
                        ) -> list[dict]:
    """Each slow design mode, its delayed-design counterpart and the nearest sagittal 3D
    mode (continuous time, rad/s), with the tolerance it is held to: ``RELATIVE_TOLERANCE``
    of |s| plus, when the estimator's attitude filter is in the loop, its bandwidth
    1 / tau (a filter pole that couples to a design pole can pull it at most about that
    far when the two merge, as the -2 rad/s filter pole does with the -2.1 +- 0.9j, -3.8
    position cluster)."""
    dt = result.dt_s
    design_ev = np.linalg.eigvals(result.Ad - result.Bd @ result.K)
    delayed = [_continuous(z, dt) for z in np.linalg.eigvals(delayed_design_loop(result))]
    sag = [m for m in modes if m.sagittal > 0.5]
    filter_bw = 0.0 if attitude_time_constant_s is None else 1.0 / attitude_time_constant_s
    out = []
    for z in sorted(design_ev, key=lambda z: (-abs(z), np.imag(z))):
        if abs(z) <= SLOW_MODE_MAGNITUDE:
            continue
        s = _continuous(z, dt)
        d = delayed[_nearest(s, delayed)]
        m = sag[_nearest(s, [mode.continuous for mode in sag])]
        tol = RELATIVE_TOLERANCE * abs(s) + filter_bw
        out.append({
            "design_rad_s": [s.real, s.imag], "design_magnitude": float(abs(z)),
            "delayed_design_rad_s": [d.real, d.imag], "delay_shift_rad_s": abs(d - s),
            "matched_3d_rad_s": [m.continuous.real, m.continuous.imag],
            "matched_3d_label": m.label, "error_rad_s": abs(m.continuous - s),
            "relative_error": abs(m.continuous - s) / abs(s), "tolerance_rad_s": tol,
            "within_tolerance": bool(abs(m.continuous - s) <= tol),
        })
    return out


# --------------------------------------------------------------------------------------------
# `diablo-drake analyze --model 3d`
# --------------------------------------------------------------------------------------------
DOMINANT_COUNT = 16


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


def analyze_3d(params, leg_length_m: float, progress=None) -> dict:
    """The closed loop of the whole diagram, and the plant's controllability, standing at a
    leg length. JSON-ready. ``progress``: a :class:`diablo_drake.progress.Progress`, told
    each of the six stages (None: silent)."""
    from diablo_drake.analysis.controllability import plant_controllability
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
    modal = modal_analysis(op.built, lin)
    result = design.design_balance(leg_length_m, params)
    tau = op.built.config.estimator.attitude_time_constant_s
    matches = compare_with_design(modal.modes, result, tau)
    # The same loop with the attitude filter's accelerometer pull taken out (gyro only):
    # isolates what the filter does to the slow modes.
    gyro = {"estimator": {"attitude_time_constant_s": 1e9}}
    p.stage("gyro-only variant")
    op_g = operating_point(params, leg_length_m, config_overrides=gyro)
    lin_g = linearize_closed_loop(op_g.built, op_g.context)
    modal_g = modal_analysis(op_g.built, lin_g)
    matches_g = compare_with_design(modal_g.modes, result, None)
    p.stage("controllability")
    controllability = plant_controllability(op.built, lin)
    from diablo_drake.analysis.margins import design_margins, diagram_margins

    p.stage("margins")
    margins_3d = diagram_margins(op.built, lin)
    margins_2d = design_margins(leg_length_m, params).as_dict()
    p.finish()
    return {
        "model": "3d",
        "leg_length_m": float(leg_length_m),
        "dt_s": lin.dt_s,
        "state_dimension": len(lin.x_star),
        "closed_loop_spectral_radius": modal.spectral_radius,
        "closed_loop_stable": bool(modal.spectral_radius < 1.0 - STABILITY_MARGIN),
        "closed_loop_dominant_eigenvalues": [m.as_dict() for m in modal.modes[:DOMINANT_COUNT]],
        "closed_loop_eigenvalues": [m.as_dict() for m in modal.modes],
        "neutral_modes": [{"label": m.label, "reason": m.reason, "eigenvalue": [1.0, 0.0],
                           "residual": m.residual} for m in modal.neutral],
        "neutral_invariance_error": modal.invariance_error,
        "design_sagittal_modes": matches,
        "design_sagittal_modes_gyro_only_attitude": matches_g,
        "design_tolerance": {
            "relative": RELATIVE_TOLERANCE,
            "attitude_filter_bandwidth_rad_s": 1.0 / tau,
            "note": "tolerance = relative * |s| (+ 1/tau with the attitude filter in the "
                    "loop); computed shifts: pipeline delay (delay_shift_rad_s), lumped "
                    "parameters off by 3 % (<= 0.12 rad/s); the gyro-only comparison "
                    "isolates the filter",
        },
        "fixed_point_residual": _fixed_point_report(op, lin, modal.neutral),
        "plant_controllability": controllability.as_dict(),
        "margins": margins_3d,
        "design_margins": margins_2d,
        "wall_s": time.perf_counter() - t0,
    }


def _fmt_s(s) -> str:
    re, im = s
    return f"{re:+9.3f}{im:+9.3f}j" if abs(im) > 1e-9 else f"{re:+9.3f}         "


def format_3d(report: dict) -> str:
    r = report
    fp = r["fixed_point_residual"]
    newton = ", ".join(f"{v:.1e}" for v in fp["newton_history_max_abs"])
    lines = [
        f"DIABLO 3D closed loop (whole diagram, {r['state_dimension']} discrete states) "
        f"standing at leg length {r['leg_length_m']:.3f} m, period {r['dt_s'] * 1e3:g} ms",
        f"Fixed point: |f(x*) - x*| = {fp['max_abs']:.2e} (after {fp['settle_s']:g} s settling "
        f"{fp['after_settling_max_abs']:.2e}, Newton {newton})",
        "",
        f"Neutral modes (|lambda| = 1, {len(r['neutral_modes'])}; invariance error "
        f"{r['neutral_invariance_error']:.1e}):",
    ]
    lines += [f"  {m['label']:<48s} |(Phi-I)n|/|n| = {m['residual']:.1e}"
              for m in r["neutral_modes"]]
    verdict = "stable" if r["closed_loop_stable"] else "NOT STABLE"
    lines += [
        "",
        f"Every other mode: spectral radius {r['closed_loop_spectral_radius']:.6f} ({verdict})",
        "Dominant modes:   |lambda|    s = log(lambda)/dt (rad/s)   sagittal  label",
    ]
    for m in r["closed_loop_dominant_eigenvalues"]:
        lines.append(f"  {m['magnitude']:.6f}  {_fmt_s(m['continuous_rad_s'])}   "
                     f"{m['sagittal_share']:6.2f}    {m['label']}")
    for title, key in (("Design slow modes vs the 3D loop", "design_sagittal_modes"),
                       ("... with the attitude filter taken out (gyro-only pitch)",
                        "design_sagittal_modes_gyro_only_attitude")):
        lines += ["", f"{title} (rad/s):",
                  "  design                 delayed design         3D                     "
                  "error   tol     label"]
        for d in r[key]:
            lines.append(
                f"  {_fmt_s(d['design_rad_s'])}  {_fmt_s(d['delayed_design_rad_s'])}  "
                f"{_fmt_s(d['matched_3d_rad_s'])}  {d['error_rad_s']:6.3f}  "
                f"{d['tolerance_rad_s']:6.3f}  {d['matched_3d_label']}"
                + ("" if d["within_tolerance"] else "  OUT OF TOLERANCE"))
    c = r["plant_controllability"]
    lines += [
        "",
        f"Plant controllability: {c['full_dimension']} states, reduced to "
        f"{c['reduced_dimension']} (|lambda| > {c['reduction_threshold']}; equilibrium "
        f"residual {c['equilibrium_residual']:.1e}); rank {c['rank']} of "
        f"{c['reduced_dimension']} (Krylov gap {c['krylov_rank_gap'][0]:.1e} / "
        f"{c['krylov_rank_gap'][1]:.1e})",
        "Uncontrollable:",
    ]
    lines += [f"  {u['label']:<34s} lambda {u['eigenvalue'][0]:.6f}: {u['reason']}"
              for u in c["uncontrollable_modes"]]
    lines.append("Weakly controllable (only through SAP's regularised friction):")
    for w in c["weakly_controllable"]:
        combo = " ".join(f"{v:+.2f} {k}" for k, v in w["functional"].items())
        lines.append(f"  Gramian {w['relative_gramian']:.1e} of max: {combo}")
    lines += ["", "Margins at the balance torque (loop at a time; 3D diagram vs 2D design):"]
    for name, c3 in r["margins"]["channels"].items():
        c2 = r["design_margins"]["channels"][name]
        lines.append(
            f"  {name:6s} gain x[{c3['gain_margin'][0]:.3f}, {c3['gain_margin'][1]:.3f}] "
            f"(2D x[{c2['gain_margin'][0]:.3f}, {c2['gain_margin'][1]:.3f}])  phase "
            f"{c3['phase_margin_deg']:.1f} deg ({c2['phase_margin_deg']:.1f})  delay "
            f"{c3['delay_margin_s'] * 1e3:.2f} ms ({c2['delay_margin_s'] * 1e3:.2f})"
            + ("" if c3["eigenvalue_check"] else "  EIGENVALUE CHECK FAILED"))
    d3, d2 = r["margins"]["disk_margin"], r["design_margins"]["disk_margin"]
    lines.append(f"  both   disk alpha {d3['alpha']:.3f} (2D {d2['alpha']:.3f})")
    lines.append(f"(analysis {r['wall_s']:.1f} s)")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# One call: DiabloSimulation.linearize()
# --------------------------------------------------------------------------------------------
@dc.dataclass
class ClosedLoopAnalysis:
    """The closed loop linearised at its balancing fixed point, with its modes.

    ``Phi`` and ``state_names`` are the one-period map's Jacobian and its states' names;
    ``modal.neutral`` the named neutral modes (|lambda| = 1, each with its reason) and
    ``spectral_radius`` the largest |lambda| of every other mode."""

    operating_point: OperatingPoint
    linearization: ClosedLoopLinearization
    modal: ModalAnalysis

    @property
    def built(self):
        return self.operating_point.built

    @property
    def Phi(self) -> np.ndarray:
        return self.linearization.Phi

    @property
    def state_names(self) -> list[str]:
        return self.linearization.state_names

    @property
    def spectral_radius(self) -> float:
        return self.modal.spectral_radius

    @property
    def stable(self) -> bool:
        return bool(self.spectral_radius < 1.0 - STABILITY_MARGIN)

    @property
    def neutral_modes(self) -> list:
        return self.modal.neutral

    def __repr__(self) -> str:
        return (f"<ClosedLoopAnalysis: {len(self.state_names)} states, "
                f"{len(self.neutral_modes)} neutral modes, spectral radius of the rest "
                f"{self.spectral_radius:.6f} ({'stable' if self.stable else 'NOT stable'})>")


def linearize_config(config, *, settle_s: float = 3.0, controllers: dict | None = None,
                     sensors: dict | None = None) -> ClosedLoopAnalysis:
    """Settle ``config``'s robot standing at its leg length, polish the fixed point and
    linearise the whole closed loop there (:func:`operating_point`,
    :func:`linearize_closed_loop`, :func:`modal_analysis`)."""
    op = operating_point(config=config, settle_s=settle_s, controllers=controllers,
                         sensors=sensors)
    lin = linearize_closed_loop(op.built, op.context)
    return ClosedLoopAnalysis(op, lin, modal_analysis(op.built, lin))
