"""``diablo-drake crosscheck SCENARIO``: one scenario on both engines, side by side.

The Drake run is ``diablo-drake simulate``'s (:func:`diablo_drake.scenarios.run.run_scenario`);
the MuJoCo run is :class:`~diablo_drake.mujoco.loop.MujocoLoop`, the same laws on the MJCF of
the same robot. Both traces go through the same truth evaluator and metric functions
(:mod:`diablo_drake.scenarios.metrics`), so each metric is computed once, by one function.

Each compared metric is held to a tolerance ``|mujoco - drake| <= abs + rel |drake|``, with
its reason (:data:`TOLERANCES`); ``fell`` must agree. The real-time factor of each engine is
reported, not compared (a speed, not a behaviour).
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np

from diablo_drake.mujoco.cases import (  # noqa: F401 (names of this module)
    DELAY,
    DIFFERENCES_DOC,
    FAULT_CASES,
    KNOWN_DIFFERENCES,
    PUSHES,
    SCENARIOS,
    scenario_overrides,
)
from diablo_drake.scenarios.run import json_safe


@dc.dataclass(frozen=True)
class Tolerance:
    """``|mujoco - drake| <= abs + rel |drake|``, and why."""

    abs: float
    rel: float
    reason: str

    def holds(self, drake, mujoco) -> bool:
        if drake is None or mujoco is None:
            return drake is None and mujoco is None
        return abs(mujoco - drake) <= self.abs + self.rel * abs(drake)


#: The compared metrics, in the table's order. The contact models differ (Drake: a 1e5 N/m
#: point contact under SAP; MuJoCo: a soft, acceleration-based constraint, docs/crosscheck.md),
#: so the transients through the tyres differ; the mass properties and kinematics are the
#: same numbers (tests/test_mujoco.py holds them to 1e-6), so what the statics set must
#: agree closely.
TOLERANCES = {
    "max_abs_pitch_rad": Tolerance(
        0.015, 0.2, "the head's pitch is held by the hips against the rods' reaction, whose "
        "transients go through the tyres (the start, impacts): each engine's own"),
    "max_abs_pendulum_rad": Tolerance(
        0.02, 0.1, "the rods' peak is set by the start tilt or the ramp's lean, which the "
        "laws command alike; the recovery's overshoot runs through the contact"),
    "settled_pendulum_mean_rad": Tolerance(
        0.005, 0.0, "the balanced rod lean over the last second is the statics' (CoM over "
        "the wheels): the mass properties are the same numbers, the contact point moves "
        "with the tyre's deflection only"),
    "speed_rmse_mps": Tolerance(
        0.02, 0.2, "speed tracking: the estimator rolls on Drake's 1.1 mm tyre deflection "
        "(its rolling radius); on MuJoCo's stiffer tyre the odometry reads 1 % slow, 0.02 "
        "m/s at 2 m/s"),
    "yaw_rate_rmse_radps": Tolerance(
        0.01, 0.2, "the yaw rate is the wheels' differential over the track; tyre slip and "
        "contact damping in a turn differ"),
    "roll_variation_rad": Tolerance(
        0.01, 0.3, "roll: the slope's ramp edge is met through each engine's own contact "
        "(an impact); on flat ground it is noise"),
    "max_abs_split_rad": Tolerance(
        0.01, 0.3, "the split is the yaw-split loop's; small on these scenarios"),
    "max_abs_wheel_torque_nm": Tolerance(
        1.0, 0.15, "the peak wheel torque: the first tick's (the same estimate on both) or "
        "an impact's"),
    "max_abs_joint_torque_nm": Tolerance(
        1.0, 0.15, "the peak hip/knee torque: the same statics; impacts differ"),
    "leg_length_rmse_m": Tolerance(
        0.003, 0.2, "leg-length tracking (height controller) on the same kinematics"),
    "max_estimation_error_pitch_rad": Tolerance(
        0.005, 0.0, "the estimator's pitch error: the accelerometer sees each engine's contact "
        "vibration"),
    "distance_m": Tolerance(
        0.05, 0.02, "distance covered: the speed integrated, with the odometry's 1 % "),
}
#: Reported side by side, no tolerance: each engine's own loop-closure mechanism (SAP's
#: near-rigid constraint, MuJoCo's soft ``connect``) and its speed.
REPORTED = ("max_loop_closure_error_m", "realtime_factor")

def resolve(scenario: str, duration: float | None = None):
    """The :class:`~diablo_drake.config.DiabloConfig` of a cross-check scenario name (or a
    built-in name or YAML file the MuJoCo loop can run); bad input raises ConfigError."""
    from diablo_drake.config import check_duration, load_config
    from diablo_drake.mujoco.loop import UnsupportedConfigError, check_supported
    from diablo_drake.scenarios.config import to_diagram_config
    from diablo_drake.yaml_io import ConfigError

    overrides = scenario_overrides(scenario)
    if overrides is not None:
        config = load_config("balance", overrides, warn=False)
    else:
        config = load_config(scenario, warn=False)
    try:
        check_supported(config)
    except UnsupportedConfigError as err:
        raise ConfigError(f"crosscheck: {err}; the cross-checked scenarios are "
                          f"{', '.join(SCENARIOS)}") from None
    end = (config.duration_s if duration is None
           else check_duration(duration, "crosscheck", "duration"))
    return to_diagram_config(config, end)


def figure_path(scenario: str, plot: str | None, *, json_output: bool = False) -> str | None:
    """The figure ``crosscheck`` writes: ``plot`` (``"none"``: no figure); without one, the
    table's default ``out/crosscheck/SCENARIO.png`` (its folder made here), and no figure
    for ``json_output`` (a figure only when asked)."""
    if plot == "none":
        return None
    if plot is not None:
        return plot
    if json_output:
        return None
    path = Path("out") / "crosscheck" / f"{Path(scenario).stem}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    return str(path)


def known_differences(scenario: str, outside) -> dict:
    """Of the ``outside`` metrics, those docs/crosscheck.md explains for ``scenario``:
    ``{metric: why}``."""
    known = KNOWN_DIFFERENCES.get(scenario, {})
    return {m: known[m] for m in outside if m in known}


def path_length(truth) -> np.ndarray:
    """The distance covered along the run, at each sample (m; 0 at the start)."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(truth["x"]),
                                                     np.diff(truth["y"])))])


def extra_metrics(times, truth, command) -> dict:
    """Two metrics of the traces that ``compute_metrics`` has not: the mean leg length's
    RMS error against the command (m) and the distance covered along the run (m)."""
    from diablo_drake.signals import COMMAND

    leg = 0.5 * (truth["leg_length_left"] + truth["leg_length_right"])
    err = leg - command[COMMAND["leg_length"]]
    return {"leg_length_rmse_m": float(np.sqrt(np.mean(err**2))) if len(err) else None,
            "distance_m": float(path_length(truth)[-1])}


def crosscheck(scenario: str = "balance", *, duration: float | None = None,
               plot: str | Path | None = None, contact=None) -> dict:
    """Run ``scenario`` on Drake and on MuJoCo; the side-by-side report (the ``--json``
    object, see docs/cli.md), and a figure of both traces at ``plot`` (PNG) if given."""
    from diablo_drake.mujoco.loop import MujocoLoop
    from diablo_drake.scenarios.run import run_scenario

    config = resolve(scenario, duration)
    end = config.duration_s
    drake = run_scenario(config, duration=end)
    loop = MujocoLoop(config, contact)
    mj_contact = loop.contact
    mj = loop.run(end)
    engines = {}
    for name, r in (("drake", drake), ("mujoco", mj)):
        m = dict(r.metrics)
        m.update(extra_metrics(r.times, r.truth, r.logs["command"].data))
        engines[name] = m
    rows = []
    for key, tol in TOLERANCES.items():
        a, b = engines["drake"][key], engines["mujoco"][key]
        rows.append({"metric": key, "drake": a, "mujoco": b,
                     "difference": None if a is None or b is None else b - a,
                     "tolerance_abs": tol.abs, "tolerance_rel": tol.rel,
                     "within": tol.holds(a, b), "reason": tol.reason})
    for key in REPORTED:
        a, b = engines["drake"][key], engines["mujoco"][key]
        rows.append({"metric": key, "drake": a, "mujoco": b,
                     "difference": None if a is None or b is None else b - a,
                     "tolerance_abs": None, "tolerance_rel": None, "within": None,
                     "reason": "reported, not compared"})
    fell_agree = engines["drake"]["fell"] == engines["mujoco"]["fell"]
    safe_agree = engines["drake"]["safe_mode_entered"] == engines["mujoco"]["safe_mode_entered"]
    modes = {"drake": mode_sequence(drake), "mujoco": mode_sequence(mj)}
    same_modes = [m for _, m in modes["drake"]] == [m for _, m in modes["mujoco"]]
    outside = ([r["metric"] for r in rows if r["within"] is False]
               + ([] if fell_agree else ["fell"])
               + ([] if safe_agree else ["safe_mode_entered"])
               + ([] if same_modes else ["modes"]))
    report = {
        "scenario": config.name,
        "duration_s": float(end),
        "fell": {"drake": engines["drake"]["fell"], "mujoco": engines["mujoco"]["fell"]},
        "fell_time_s": {"drake": engines["drake"]["fell_time_s"],
                        "mujoco": engines["mujoco"]["fell_time_s"]},
        "realtime_factor": {"drake": engines["drake"]["realtime_factor"],
                            "mujoco": engines["mujoco"]["realtime_factor"]},
        "metrics": rows,
        "within_tolerance": not outside,
        "outside_tolerance": outside,
        "known_differences": known_differences(config.name, outside),
        "differences_doc": DIFFERENCES_DOC,
        "drake_left_balance_s": _left_balance_s(drake),
        "safe_mode": {name: {"entered": engines[name]["safe_mode_entered"],
                             "time_s": engines[name]["safe_mode_time_s"],
                             "reason": engines[name]["safe_mode_reason"]}
                      for name in engines},
        "modes": modes,
        "mujoco": {
            "mean_wheel_penetration_m": float(np.mean(mj.extras["wheel_penetration_m"])),
            "max_loop_pin_gap_m": float(np.max(mj.extras["loop_error_m"])),
            "timestep_s": float(config.dt_s),
            "contact_solref": list(mj_contact.contact_solref),
            "loop_solref": list(mj_contact.loop_solref),
            "version": _mujoco_version(),
        },
        "engines": engines,
        "plot": None if plot is None else str(plot),
    }
    if plot is not None:
        plot_traces(drake, mj, plot, title=f"{config.name}: Drake and MuJoCo")
    return json_safe(report)


def mode_sequence(result) -> list:
    """The modes a run went through: ``[(time s, mode name), ...]`` from its command log's
    ``mode`` field (the first sample's mode, then each change); empty without modes."""
    from diablo_drake.control.modes import MODES
    from diablo_drake.signals import COMMAND

    mode = np.round(result.logs["command"].data[COMMAND["mode"]]).astype(int)
    if not mode.size or mode[0] < 0:
        return []
    changes = np.concatenate([[0], np.flatnonzero(np.diff(mode)) + 1])
    return [(float(result.times[k]), MODES[mode[k]]) for k in changes]


def _left_balance_s(result):
    """The first time the run's command left balance mode, or None (it never did, or it
    has no mode manager)."""
    from diablo_drake.control.modes import MODE
    from diablo_drake.signals import COMMAND

    mode = np.round(result.logs["command"].data[COMMAND["mode"]])
    off = np.flatnonzero((mode != MODE["balance"]) & (mode != -1))
    return None if off.size == 0 else float(result.times[off[0]])


def _mujoco_version() -> str:
    import mujoco

    return str(mujoco.__version__)


def plot_traces(drake, mj, path, title: str = "") -> None:
    """Both engines' traces, one panel per quantity (speed, rods, pitch, roll, yaw rate,
    split, leg length, wheel and knee torques, distance), the command dashed."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend stays as it is

    from diablo_drake.signals import ACTUATORS, COMMAND

    fig = Figure(figsize=(11, 11), tight_layout=True)
    axes = fig.subplots(5, 2, sharex=True).ravel()
    panels = (
        ("speed (m/s)", lambda r: r.truth["speed"], COMMAND["speed"]),
        ("rod angle, mean (rad)", lambda r: r.truth["pendulum"], None),
        ("head pitch (rad)", lambda r: r.truth["pitch"], COMMAND["pitch"]),
        ("roll (rad)", lambda r: r.truth["roll"], COMMAND["roll"]),
        ("yaw rate (rad/s)", lambda r: r.truth["yaw_rate"], COMMAND["yaw_rate"]),
        ("split (rad)", lambda r: r.truth["split"], COMMAND["split"]),
        ("leg length, mean (m)", lambda r: 0.5 * (r.truth["leg_length_left"]
                                                  + r.truth["leg_length_right"]),
         COMMAND["leg_length"]),
        ("left wheel torque (N m)", lambda r: r.logs["torque"].data[ACTUATORS["left_wheel"]],
         None),
        ("left knee torque (N m)", lambda r: r.logs["torque"].data[ACTUATORS["left_knee"]],
         None),
        ("distance covered (m)", lambda r: path_length(r.truth), None),
    )
    for ax, (label, value, command) in zip(axes, panels, strict=True):
        for r, name in ((drake, "Drake"), (mj, "MuJoCo")):
            ax.plot(r.times, value(r), lw=1.0, label=name)
        if command is not None:
            ax.plot(drake.times, drake.logs["command"].data[command], "k--", lw=0.8,
                    label="command")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    for ax in axes[-2:]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)


def _fmt(value, kind: str) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if kind.endswith("_m") and abs(value) < 1e-2 and value != 0:
        return f"{value:.2e}"
    return f"{value:.4f}" if abs(value) < 100 else f"{value:.1f}"


def _cells(report: dict, rel: str, marks: tuple) -> list:
    """Per metric: (name, Drake, MuJoCo, difference, tolerance, mark) as text; ``rel`` the
    relative tolerance's unit, ``marks`` the (within, outside) words."""
    out = []
    for r in report["metrics"]:
        tol = ("reported" if r["tolerance_abs"] is None
               else f"{r['tolerance_abs']:g} + {r['tolerance_rel']:g} {rel}")
        mark = "" if r["within"] is None else marks[0 if r["within"] else 1]
        out.append((r["metric"], *(_fmt(r[k], r["metric"]) for k in ("drake", "mujoco",
                                                                      "difference")),
                    tol, mark))
    return out


def _fell_line(report: dict) -> str:
    return (f"fell Drake {_fmt(report['fell']['drake'], '')}, MuJoCo "
            f"{_fmt(report['fell']['mujoco'], '')}; ")


def _modes_line(report: dict) -> str | None:
    """The modes each engine went through, with when they began ('' without modes)."""
    modes = report.get("modes") or {}
    if not any(modes.values()):
        return None

    def seq(events):
        return ", ".join(f"{name} {t:.2f}" for t, name in events) or "none"

    return f"modes (from s): Drake {seq(modes['drake'])}; MuJoCo {seq(modes['mujoco'])}"


def _mujoco_line(report: dict) -> str:
    mj = report["mujoco"]
    return (f"MuJoCo: mean tyre penetration {mj['mean_wheel_penetration_m'] * 1e3:.2f} mm, "
            f"largest loop pin gap {mj['max_loop_pin_gap_m'] * 1e3:.3f} mm")


def format_report(report: dict) -> str:
    """A human table: metric, Drake, MuJoCo, difference, tolerance, within."""
    lines = [f"crosscheck {report['scenario']} ({report['duration_s']:.1f} s): "
             + _fell_line(report)
             + ("all metrics within tolerance" if report["within_tolerance"] else
                "outside tolerance: " + ", ".join(report["outside_tolerance"])),
             f"  {'metric':34s} {'Drake':>10s} {'MuJoCo':>10s} {'diff':>10s}  tolerance"]
    known = report.get("known_differences") or {}
    for name, drake, mujoco, diff, tol, mark in _cells(report, "|Drake|", ("ok", "OUTSIDE")):
        mark += " (known)" if name in known else ""
        lines.append(f"  {name:34s} {drake:>10s} {mujoco:>10s} {diff:>10s}  {tol} {mark}")
    lines.append("  " + _mujoco_line(report))
    if _modes_line(report):
        lines.append("  " + _modes_line(report))
    for name, why in known.items():
        lines.append(f"  known difference: {name}: {why} ({DIFFERENCES_DOC})")
    unknown = [m for m in report["outside_tolerance"] if m not in known]
    if unknown:
        lines.append(f"  outside tolerance and not among the known differences of "
                     f"{DIFFERENCES_DOC}: {', '.join(unknown)}")
    if report.get("plot"):
        lines.append(f"  plot: {report['plot']}")
    return "\n".join(lines)


def format_markdown(report: dict) -> str:
    """The report as Markdown table rows (docs/crosscheck.md)."""
    lines = [f"**{report['scenario']}** ({report['duration_s']:.0f} s): " + _fell_line(report)
             + ("all within tolerance." if report["within_tolerance"] else
                "outside tolerance: " + ", ".join(f"`{m}`" for m in
                                                  report["outside_tolerance"]) + "."),
             "", "| metric | Drake | MuJoCo | MuJoCo - Drake | tolerance | within |",
             "|---|---:|---:|---:|---|---|"]
    for name, drake, mujoco, diff, tol, mark in _cells(report, "x Drake", ("yes", "**no**")):
        lines.append(f"| `{name}` | {drake} | {mujoco} | {diff} | {tol} | {mark} |")
    lines += ["", _mujoco_line(report) + "."]
    if _modes_line(report):
        lines[-1] += " " + _modes_line(report)[0].upper() + _modes_line(report)[1:] + "."
    return "\n".join(lines)
