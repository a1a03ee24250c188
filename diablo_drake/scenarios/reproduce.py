"""`diablo-drake reproduce`: the paper's experiments as built-in scenarios, measured on the
simulated truth (sensor noise on, motor envelope on), against the paper's published claims.

One row per published figure or claim: the paper's words, the quantity we measure, the
bound we read from the paper, our value, the margin (how far inside the bound, in the
quantity's unit; negative: outside) and pass/fail. Where the paper gives no number (speed
tracking "tracks 2 m/s", "easily traverse obstacles"), the bound is ours and the row says
so. Each scenario runs once; rows share its run.
"""

from __future__ import annotations

import contextlib
import dataclasses as dc
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from diablo_drake.scenarios.claims import ALL_CLAIMS as PAPER_CLAIMS
from diablo_drake.scenarios.claims import Claim
from diablo_drake.scenarios.thermal_claims import THERMAL_CLAIMS

#: Every row of the report: the claims of ``claims.py``, then the motors' heat
#: (``thermal_claims.py``).
ALL_CLAIMS: tuple[Claim, ...] = PAPER_CLAIMS + THERMAL_CLAIMS


def paper_scenarios() -> list[str]:
    """The scenarios the claims use (the paper's, then beyond it), in the claims' order."""
    return list(dict.fromkeys(c.scenario for c in ALL_CLAIMS))


@dc.dataclass
class ScenarioRun:
    name: str
    metrics: dict
    columns: dict  # the --log columns
    wall_s: float


def run_one(name: str) -> ScenarioRun:
    """Run a built-in scenario (in a worker process: everything returned is picklable)."""
    from diablo_drake.scenarios.config import load_scenario
    from diablo_drake.scenarios.run import run_scenario

    t0 = time.perf_counter()
    result = run_scenario(load_scenario(name, warn=False))
    cols = {k: np.asarray(v) for k, v in result.columns().items()}
    return ScenarioRun(name, result.metrics, cols, time.perf_counter() - t0)


def bounds(claim: Claim) -> tuple[float, float]:
    """(lo, hi); a bound may be a function (computed, e.g. from the jump's envelope limit)."""
    return tuple(b() if callable(b) else b for b in (claim.lo, claim.hi))


def evaluate(claim: Claim, run: ScenarioRun) -> dict:
    value = float(claim.measure(run.columns, run.metrics))
    fell = bool(run.metrics["fell"]) and not claim.allow_fall
    lo, hi = bounds(claim)
    margin = min(value - lo, hi - value)
    passed = bool(np.isfinite(value) and lo <= value <= hi and not fell)
    return {"key": claim.key, "figure": claim.figure, "scenario": claim.scenario,
            "claim": claim.claim, "quantity": claim.quantity, "unit": claim.unit,
            "bound": [_json_number(lo), _json_number(hi)],
            "bound_source": claim.bound_source, "measured": value, "margin": float(margin),
            "fell": fell, "fell_time_s": run.metrics.get("fell_time_s"),
            "pass": passed, "note": claim.note}


def _json_number(x: float):
    return None if not math.isfinite(x) else float(x)


def run_all(names: list[str], workers: int, progress=None) -> dict[str, ScenarioRun]:
    """Each scenario run once; ``progress`` (a :class:`diablo_drake.progress.Progress`,
    None: silent) advances per scenario."""
    from diablo_drake.progress import silent_if_none

    p = silent_if_none(progress)
    p.expect(len(names))
    runs = {}

    def report(run: ScenarioRun):
        runs[run.name] = run
        state = "FELL" if run.metrics["fell"] else "ok"
        p.advance(status=f"{run.name} {state} ({run.wall_s:.1f} s)")

    if workers <= 1:
        for name in names:
            report(run_one(name))
    else:
        from diablo_drake.interrupts import interrupts_raise

        pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init)
        try:
            with interrupts_raise():
                for future in as_completed([pool.submit(run_one, n) for n in names]):
                    report(future.result())
        except BaseException:  # a signal, Ctrl-C, a run that raised: no run is worth waiting
            _terminate(pool)
            raise
        pool.shutdown()
    return runs


def _worker_init() -> None:
    """In each pool process: SIGTERM ends it (not a handler inherited from the parent), Ctrl-C
    is the parent's to handle, and on Linux it dies with its parent, even one killed by
    SIGKILL."""
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _terminate(pool: ProcessPoolExecutor, grace_s: float = 5.0) -> None:
    """The pool shut down and its processes ended now, even in the middle of a run
    (``shutdown(wait=False)`` alone would let them finish it, minutes later)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.terminate()
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.join(grace_s)
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)


def _fmt(x):
    return "-" if x is None or not math.isfinite(x) else f"{x:.3f}"


#: Pictures beyond one per scenario (file in the report's folder, caption). The step reflex's
#: is drawn by :func:`reproduce` from the ``obstacle`` run; the spacewalk map, 30 runs, by
#: ``scripts/spacewalk_map.py`` (linked when present).
EXTRA_FIGURES = (
    ("obstacle_reflex.png", "The step reflex on the 8 cm step (`obstacle`): the robot's "
                            "height and its wheels' speed at the edge, and when it fired"),
    ("spacewalk_map.png", "The spacewalk's frequency x speed map (`scripts/spacewalk_map.py`)"),
    ("thermal_sensitivity.png", "How the thermal rows move with the network's parameters "
                                "(`scripts/thermal_sensitivity.py`)"),
)


def write_report(rows: list[dict], runs: dict[str, ScenarioRun], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    scenarios = {name: {k: v for k, v in run.metrics.items()
                        if isinstance(v, (bool, int, float, str)) or v is None}
                 for name, run in runs.items()}
    summary = {"passed": sum(r["pass"] for r in rows), "rows": len(rows)}
    report = {"generated_by": "diablo-drake reproduce", "summary": summary, "rows": rows,
              "scenarios": scenarios}
    (out / "report.json").write_text(json.dumps(report, indent=1, sort_keys=False) + "\n")
    lines = [
        "# Reproduction of the DIABLO paper's experiments",
        "",
        "Generated by `diablo-drake reproduce --out docs/reproduction` (sensor noise on, motor",
        "envelope on, values from the simulated truth). `margin` is the distance inside the",
        "bound (negative: outside). Bounds marked *ours* are where the paper gives no number.",
        "",
        summary_table(report),
        "",
        "## Each claim in full",
        "",
        "| figure | scenario | paper's claim | measured quantity | bound | measured | margin "
        "| result |",
        "|---|---|---|---|---|---|---|---|",
    ]
    def cell(text):
        return str(text).replace("|", "\\|")

    for r in rows:
        lo, hi = r["bound"]
        bound = (f"[{_fmt(lo)}, {_fmt(hi)}]" if hi is not None else f">= {_fmt(lo)}") \
            + f" {r['unit']}" + (f" ({r['bound_source']})" if r["bound_source"] != "paper"
                                 else "")
        result = "pass" if r["pass"] else (f"FAIL (fell at {r['fell_time_s']:.2f} s)"
                                           if r["fell"] else "FAIL")
        lines.append(f"| {r['figure']} | `{r['scenario']}` | {cell(r['claim'])} | "
                     f"{cell(r['quantity'])} | {cell(bound)} | {r['measured']:.3f} | "
                     f"{r['margin']:+.3f} | {result} |")
    notes = [(r["key"], r["note"]) for r in rows if not r["pass"] and r["note"]]
    if notes:
        lines += ["", "## What fails and why", ""]
        lines += [f"* **{key}**: {note}" for key, note in notes]
    lines += ["", "## Figures", ""]
    for png, caption in EXTRA_FIGURES:
        if (out / png).exists():
            lines += [f"![{caption}]({png})", "", f"*{caption}*", ""]
    for name in runs:
        lines.append(f"![{name}]({name}.png)")
        lines.append("")
    (out / "report.md").write_text("\n".join(lines))


def summary_table(report: dict) -> str:
    """The reproduction summary at the top of ``report.md``: the pass count and one line
    per row of a ``report.json`` (its key, figure, scenario, measured value, bound, result)."""
    lines = [f"**{report['summary']['passed']} of {report['summary']['rows']} rows pass.**", "",
             "| row | figure | scenario | measured | bound | result |", "|---|---|---|---|---|---|"]
    for r in report["rows"]:
        lo, hi = r["bound"]
        lo, hi = (-math.inf if lo is None else lo), (math.inf if hi is None else hi)
        bound = f"[{_fmt(lo)}, {_fmt(hi)}]" if math.isfinite(hi) else f">= {_fmt(lo)}"
        result = "pass" if r["pass"] else ("FAIL (fell)" if r["fell"] else "FAIL")
        unit = "" if r["unit"] == "-" else f" {r['unit']}"
        lines.append(f"| `{r['key']}` | {r['figure']} | `{r['scenario']}` | "
                     f"{r['measured']:.3f}{unit} | {bound} | {result} |")
    return "\n".join(lines)


def plot_run(run: ScenarioRun, path: Path) -> None:
    """A small figure in the layout of the paper's Figs. 7-10: pitch, pendulum angles,
    speed against command, wheel torques, and roll / split / leg lengths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c, m = run.columns, run.metrics
    t = c["t"]
    fig, axes = plt.subplots(5, 1, figsize=(6, 8), sharex=True, constrained_layout=True)
    state = f"fell at {m['fell_time_s']:.2f} s" if m["fell"] else "did not fall"
    fig.suptitle(f"{run.name} ({state})", fontsize=10)
    panels = (
        ("pitch (rad)", [("pitch_rad", "true"), ("pitch_cmd_rad", "command")]),
        ("pendulum (rad)", [("pendulum_left_rad", "left"), ("pendulum_right_rad", "right")]),
        ("speed (m/s)", [("speed_mps", "true"), ("speed_cmd_mps", "command")]),
        ("wheel torque (N m)", [("tau_left_wheel", "left"), ("tau_right_wheel", "right")]),
        ("roll, split (rad)", [("roll_rad", "roll"), ("split_rad", "split"),
                               ("split_cmd_rad", "split command")]),
    )
    for ax, (label, series) in zip(axes, panels, strict=True):
        for key, name in series:
            style = {"ls": "--", "color": "k", "lw": 0.8} if "cmd" in key else {"lw": 0.9}
            ax.plot(t, c[key], label=name, **style)
        ax.set_ylabel(label, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)", fontsize=8)
    fig.savefig(path, dpi=60)
    plt.close(fig)


def reproduce(out: str | Path, workers: int = 2, progress=None) -> list[dict]:
    """``progress``: see :func:`run_all` (None: silent)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        from diablo_drake.yaml_io import ConfigError

        raise ConfigError(f"--out={out}: exists and is not a folder")
    runs = run_all(paper_scenarios(), workers, progress)
    if progress is not None:
        progress.update(status="writing the report and the figures", force=True)
    rows = [evaluate(claim, runs[claim.scenario]) for claim in ALL_CLAIMS]
    ordered = {name: runs[name] for name in paper_scenarios()}
    out.mkdir(parents=True, exist_ok=True)
    for name, run in ordered.items():
        plot_run(run, out / f"{name}.png")
    if "obstacle" in ordered:
        from diablo_drake.scenarios.step_figure import plot_step_reflex

        plot_step_reflex(ordered["obstacle"].columns, out / "obstacle_reflex.png")
    write_report(rows, ordered, out)  # after the pictures: it links those present
    return rows
