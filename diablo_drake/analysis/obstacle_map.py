"""The obstacle map: step height x approach speed x start distance, with no jump command.

The paper says DIABLO "can easily traverse obstacles of up to 8 cm". Each cell runs the
built-in ``obstacle`` scenario (noise on, the step reflex alone) with a step of the cell's
height whose top is 2 m long (a crossing never includes the drop off its far side), at the
cell's distance ahead of the start, and the speed command set to the cell's speed at 0.5 s
(the speed shaper ramps it). The run lasts until 3 s after the wheels would reach the step
at that speed: long enough to hop, land and stay 0.5 s on the top, or to stop, settle and
be measured 0.5 s after the last impact.

The outcome of a cell comes from the obstacle metrics (:mod:`diablo_drake.scenarios.contacts`):
``crossed``, ``safe stop``, else ``fell`` or ``neither`` (standing, but bouncing off the
edge or still slipping). :func:`plot_obstacle_map` draws it in the form of the spacewalk
map (:mod:`diablo_drake.analysis.spacewalk_map`).
"""

from __future__ import annotations

import dataclasses as dc
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HEIGHTS_M = (0.02, 0.04, 0.06, 0.08)
SPEEDS_MPS = (0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5)
STARTS_M = (1.0, 1.5, 2.0)
SCENARIO = "obstacle"
TOP_LENGTH_M = 2.0
COMMAND_S = 0.5  # the speed command's step
AFTER_S = 3.0  # run this long after the wheels would reach the step


@dc.dataclass(frozen=True)
class Cell:
    height_m: float
    speed_mps: float
    start_x_m: float


def cell_overrides(cell: Cell, *, seed: int | None = None) -> dict:
    """The config overrides (``load_config``'s) of ``cell`` over the obstacle scenario."""
    overrides = {
        "duration_s": round(COMMAND_S + cell.start_x_m / cell.speed_mps + AFTER_S, 3),
        "terrain": {"kind": "step", "height_m": float(cell.height_m),
                    "start_x_m": float(cell.start_x_m), "length_m": TOP_LENGTH_M},
        "commands": [{"t": 0.0, "speed_mps": 0.0, "yaw_rate_radps": 0.0, "leg_length_m": 0.20,
                      "pitch_rad": 0.0, "roll_rad": 0.0, "split_rad": 0.0},
                     {"t": COMMAND_S, "speed_mps": float(cell.speed_mps)}],
    }
    if seed is not None:
        overrides["seed"] = int(seed)
    return overrides


def outcome(m: dict) -> str:
    if m["crossed"] and not m["fell"]:
        return "crossed"
    if m["safe_stop"]:
        return "safe stop"
    return "fell" if m["fell"] else "neither"


def run_cell(cell: Cell, *, seed: int | None = None) -> dict:
    """One cell's row: the cell, its outcome and the metrics that explain it."""
    from diablo_drake.config import load_config
    from diablo_drake.simulation import DiabloSimulation

    config = load_config(SCENARIO, cell_overrides(cell, seed=seed), warn=False)
    m = DiabloSimulation(config).run().metrics
    keys = ("impacts", "first_impact_s", "max_slip_mps", "slip_after_impacts_mps",
            "fell_time_s", "safe_mode_reason", "max_abs_pendulum_rad",
            "max_abs_wheel_torque_nm")
    return {**dc.asdict(cell), "seed": int(config.seed), "duration_s": config.duration_s,
            "outcome": outcome(m), **{k: m[k] for k in keys}}


def _run(args) -> dict:
    cell, seed = args
    return run_cell(cell, seed=seed)


def obstacle_map(heights_m=HEIGHTS_M, speeds_mps=SPEEDS_MPS, starts_m=STARTS_M, *,
                 workers: int = 2, seed: int | None = None, progress=None) -> list[dict]:
    """The rows of every (height, start, speed) cell, in that order; ``workers`` > 1 runs
    them in a process pool; ``progress(row)`` is called as each row comes in."""
    cells = [Cell(float(h), float(v), float(x)) for h in heights_m for x in starts_m
             for v in speeds_mps]
    rows = []
    if workers <= 1:
        for cell in cells:
            rows.append(run_cell(cell, seed=seed))
            if progress:
                progress(rows[-1])
        return rows
    from diablo_drake.scenarios.reproduce import _terminate, _worker_init

    pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init)
    try:
        futures = [pool.submit(_run, (cell, seed)) for cell in cells]
        for future in futures:  # in the cells' order
            rows.append(future.result())
            if progress:
                progress(rows[-1])
    except BaseException:
        _terminate(pool)
        raise
    pool.shutdown()
    return rows


_COLORS = {"crossed": "#9fd89f", "safe stop": "#a9c8f0", "neither": "#f3d37a",
           "fell": "#ef8f8f"}


def plot_obstacle_map(rows, path: str | Path) -> Path:
    """One panel per start distance: speed x height cells colored by outcome, annotated with
    the impacts, the largest slip after them and the fall time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    path = Path(path)
    heights = sorted({r["height_m"] for r in rows})
    speeds = sorted({r["speed_mps"] for r in rows})
    starts = sorted({r["start_x_m"] for r in rows})
    fig, axes = plt.subplots(1, len(starts), squeeze=False,
                             figsize=(max(7.0, 4.6 * len(starts)), 1.8 + 1.0 * len(heights)))
    for ax, start in zip(axes[0], starts, strict=True):
        for r in rows:
            if r["start_x_m"] != start:
                continue
            i, j = speeds.index(r["speed_mps"]), heights.index(r["height_m"])
            ax.add_patch(plt.Rectangle((i - 0.5, j - 0.5), 1, 1, color=_COLORS[r["outcome"]],
                                       ec="white", lw=2))
            slip = r["slip_after_impacts_mps"]
            text = f"{r['impacts']} hit\nslip {slip:.2f}" if slip is not None else \
                f"{r['impacts']} hit"
            if r["fell_time_s"] is not None:
                text += f"\nfell {r['fell_time_s']:.1f} s"
            ax.text(i, j, text, ha="center", va="center", fontsize=6.5)
        ax.set_xlim(-0.5, len(speeds) - 0.5)
        ax.set_ylim(-0.5, len(heights) - 0.5)
        ax.set_xticks(range(len(speeds)), [f"{v:g}" for v in speeds])
        ax.set_yticks(range(len(heights)), [f"{100 * h:g}" for h in heights])
        ax.set_xlabel("approach speed (m/s)")
        ax.set_ylabel("step height (cm)")
        ax.set_title(f"step {start:g} m ahead")
    fig.legend(handles=[Patch(color=c, label=k) for k, c in _COLORS.items()],
               loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle("obstacle map, no jump command (the step reflex alone), noise on:\n"
                 "impacts with the edge, max slip from 0.5 s after the last one (m/s)",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0.08, 1, 0.92))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
