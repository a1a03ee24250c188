"""Region of attraction of the balance loop: certified on the 2D model, measured on the 3D one.

**Certified** (:func:`~diablo_drake.analysis.roa_certificate.certify`): an SOS certificate on
the 2D design model with the motors' torque envelope (:mod:`diablo_drake.analysis.roa_certificate`).

**Measured** (:func:`simulated_range`): the full 3D diagram started at rest with the rods at an
initial angle (and optionally the head pitched), noise off so the boundary is the
controller's and not a noise draw's; fell / did not fall from the scenario's ``fell`` metric;
bisection on the angle, forward (positive: hips ahead) and backward.

**Speed** (``fast``, the default; ``fast=False`` everywhere is the reference path that the
tests compare it against). The same bisection points are visited and the same figures come
out; what is cheaper: each SOS step is two smaller programs in a reduced basis
(``roa_certificate.sos_feasible``), the floor's program is skipped when a step above it is
certified (``roa_certificate.certify``), a 3D run reuses its diagram and stops when the
robot has fallen (:func:`survives`), the upright run is shared by both directions, and the
certificate and the three simulated ranges run side by side in a pool of :data:`ROA_WORKERS`
processes (:func:`roa_report`).
"""

from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np

from diablo_drake.analysis.roa_certificate import certify, certify_solves, certify_work
from diablo_drake.params import DiabloParams
from diablo_drake.scenarios.config import TILT_LIMIT_RAD

#: Leg lengths of the default report: short, the paper's stance, and near standing.
LEG_LENGTHS_M = (0.10, 0.20, 0.26)
SIM_DURATION_S = 2.5  # enough for a recoverable tilt to come back or a fall to show
SIM_TOLERANCE_RAD = 0.02  # bisection stops when the bracket is this narrow
SIM_PITCH_RAD = 0.1  # the "with an initial pitch" runs: head nose-down 0.1 rad (5.7 deg)
SIM_MAX_RAD = TILT_LIMIT_RAD  # the fall bound of the metrics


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
