"""The closed loop's operating point: standing balance, settled and polished.

The linearisation build (unsampled plant ports, no noise, no loggers) is the map that is
differentiated, but the robot is settled in the simulation build with the noise off (the two
builds share the fixed point: they differ only in when the accelerometer reads the plant's
acceleration, which is zero at rest), and the state is then polished with a few Newton
steps ``x <- x - (Phi - I)^+ (f(x) - x)`` on the linearisation build. The pseudo-inverse
leaves the neutral directions (:mod:`~diablo_drake.analysis.neutral`) alone and brings the
rest to round-off. A law with no position loop may settle into a steady motion instead (a
constant speed against a trim it does not quite know): that is a fixed point up to the
symmetries, and further Newton steps solve for it modulo the neutral span.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np

from diablo_drake.analysis.linearization import (
    ClosedLoopError,
    leaf_systems,
    linearize_closed_loop,
    set_state,
)
from diablo_drake.analysis.neutral import neutral_directions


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
    sensors: dict | None = None  # the registered sensors it was built with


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
    if np.abs(lin.residual).max() > DRIFT_RESIDUAL:
        lin = _polish_steady_motion(lin_built, context, lin, newton_steps, history)
    worst = lin.state_names[int(np.argmax(np.abs(lin.residual)))]
    return OperatingPoint(lin_built, context, settle_s, first, history, worst,
                          time.perf_counter() - t0, config, controllers, sensors)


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
