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
import functools
import json
import math
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

#: Speed tracking: within 5 % of the 2 m/s command over the hold (ours: the paper shows the
#: track in its Fig. 7 without a number).
SPEED_TOLERANCE_MPS = 0.1


@dc.dataclass(frozen=True)
class Claim:
    """A published claim, checked on one scenario's run.

    ``measure(cols, metrics)`` returns the value; the claim holds when ``lo <= value <= hi``
    and the robot did not fall."""

    key: str
    figure: str  # where the paper shows it
    scenario: str
    claim: str  # the paper's claim, in short
    quantity: str  # what we measure
    unit: str
    lo: float
    hi: float
    measure: Callable
    bound_source: str = "paper"  # "paper" or "ours..." (the paper gives no number)
    note: str = ""  # what we found, printed under the table when the row fails
    allow_fall: bool = False  # the scenario falls on purpose (recovery)


def _window(cols, t0, t1=math.inf):
    t = cols["t"]
    return (t >= t0) & (t <= t1)


def _max_abs(a):
    return float(np.max(np.abs(a))) if len(a) else float("nan")


def _pendulum_extremes(cols, mask=None):
    mask = np.ones_like(cols["t"], bool) if mask is None else mask
    both = np.concatenate([cols["pendulum_left_rad"][mask], cols["pendulum_right_rad"][mask]])
    return both


def _speed_error(cols, t0, t1):
    w = _window(cols, t0, t1)
    return _max_abs(cols["speed_mps"][w] - cols["speed_cmd_mps"][w])


def _past_step(scenario: str):
    """How far past the step's far side the robot (its wheels' midpoint) ends: crossing it,
    up and down again, puts it on the flat beyond."""
    from diablo_drake.scenarios.config import load_scenario

    terrain = load_scenario(scenario, warn=False).terrain
    far_side = terrain.start_x_m + terrain.length

    def measure(cols, metrics):
        return float(cols["x_m"][-1] - far_side)
    return measure


CLAIMS: tuple[Claim, ...] = (
    Claim("balance_settles", "Sec. V-A (no figure)", "balance",
          "balances, recovering from an initial tilt",
          "pendulum deviation from its final value in the last second", "rad", 0.0, 0.01,
          lambda c, m: m["settled_pendulum_deviation_rad"], "ours"),
    Claim("straight_speed", "Fig. 7", "straight-2ms", "tracks 2 m/s for 2 s (simulation)",
          "max |speed - command| over the 2 s hold (3.5-5.5 s)", "m/s", 0.0,
          SPEED_TOLERANCE_MPS, lambda c, m: _speed_error(c, 3.5, 5.5), "ours"),
    Claim("straight_pendulum", "Fig. 7C", "straight-2ms", "pendulum angle within 0.5 rad",
          "max |pendulum angle|, both legs", "rad", 0.0, 0.5,
          lambda c, m: _max_abs(_pendulum_extremes(c))),
    Claim("straight_pitch", "Fig. 7B", "straight-2ms", "head pitch within 0.02 rad",
          "max |head pitch|", "rad", 0.0, 0.02, lambda c, m: _max_abs(c["pitch_rad"])),
    Claim("pitch_hold_pitch_lo", "Fig. 8C", "pitch-hold",
          "pitch 1.0 +- 0.15 rad while tracking 2 m/s (real robot)",
          "min head pitch once held (2.0 s on)", "rad", 0.85, 1.15,
          lambda c, m: float(np.min(c["pitch_rad"][_window(c, 2.0)]))),
    Claim("pitch_hold_pitch_hi", "Fig. 8C", "pitch-hold",
          "pitch 1.0 +- 0.15 rad while tracking 2 m/s (real robot)",
          "max head pitch once held (2.0 s on)", "rad", 0.85, 1.15,
          lambda c, m: float(np.max(c["pitch_rad"][_window(c, 2.0)]))),
    Claim("pitch_hold_pendulum_lo", "Fig. 8D", "pitch-hold", "pendulum within -0.5 .. 0.3 rad",
          "min pendulum angle, both legs", "rad", -0.5, 0.3,
          lambda c, m: float(np.min(_pendulum_extremes(c)))),
    Claim("pitch_hold_pendulum_hi", "Fig. 8D", "pitch-hold", "pendulum within -0.5 .. 0.3 rad",
          "max pendulum angle, both legs", "rad", -0.5, 0.3,
          lambda c, m: float(np.max(_pendulum_extremes(c)))),
    Claim("pitch_hold_speed", "Fig. 8", "pitch-hold", "tracking 2 m/s with the head at 1 rad",
          "max |speed - command| at 2 m/s (5.0-7.0 s)", "m/s", 0.0, SPEED_TOLERANCE_MPS,
          lambda c, m: _speed_error(c, 5.0, 7.0), "ours"),
    Claim("slope_roll", "Fig. 9", "slope-single-leg",
          "roll variation within 0.1 rad, one wheel over a 30 deg slope",
          "max - min roll", "rad", 0.0, 0.1, lambda c, m: float(np.ptp(c["roll_rad"]))),
    Claim("spacewalk_split", "Fig. 10", "spacewalk", "split angle reaches 0.5 rad at 2 m/s",
          "max |split| during the wave (4.5 s on)", "rad", 0.475, math.inf,
          lambda c, m: _max_abs(c["split_rad"][_window(c, 4.5)]), "ours: 0.5 rad less 5 %"),
    Claim("spacewalk_speed", "Fig. 10", "spacewalk", "... while maintaining 2 m/s",
          "max |speed - command| during the wave (4.5 s on)", "m/s", 0.0,
          SPEED_TOLERANCE_MPS, lambda c, m: _speed_error(c, 4.5, math.inf), "ours",
          "At 2 m/s the wheels turn at 93 % of the motors' no-load speed (2.15 m/s) and the "
          "envelope leaves 1.2 N m per wheel for driving. Swinging the split at 1 Hz moves "
          "each wheel +-0.31 m/s about the robot's speed: one would need 2.31 m/s, past the "
          "no-load speed, and the robot falls. Holding a split needs no wheel torque: the "
          "hips hold it against gravity, about +-4 N m each at 0.5 rad (the split's gravity "
          "feed-forward, -16.2 N m/rad at 0.20 m; without it the split PD's static gain is "
          "1.43 and the wheels ended up holding the excess). A 0.5 Hz wave completes at 2 m/s "
          "(max split 0.503 rad: `simulate spacewalk --set split_wave.frequency_hz=0.5`); "
          "the paper gives no frequency. At 1 m/s (`spacewalk-1ms`) the 1 Hz wave tracks."),
    Claim("spacewalk_1ms_split", "Fig. 10 (at 1 m/s)", "spacewalk-1ms",
          "split angle reaches 0.5 rad (at half the paper's speed)",
          "max |split| during the wave (3.5 s on)", "rad", 0.475, math.inf,
          lambda c, m: _max_abs(c["split_rad"][_window(c, 3.5)]), "ours: 0.5 rad less 5 %"),
    Claim("spacewalk_1ms_speed", "Fig. 10 (at 1 m/s)", "spacewalk-1ms",
          "... while maintaining the speed (1 m/s)",
          "max |speed - command| during the wave (3.5 s on)", "m/s", 0.0,
          SPEED_TOLERANCE_MPS, lambda c, m: _speed_error(c, 3.5, math.inf), "ours"),
    Claim("yaw_standing", "Sec. V-B (no figure)", "yaw-turn", "yaw-rate tracking (LQR)",
          "RMS yaw-rate error turning on the spot, 1.5-4.0 s", "rad/s", 0.0, 0.1,
          lambda c, m: _rms_yaw(c, 1.5, 4.0), "ours"),
    Claim("yaw_moving", "Sec. V-B (no figure)", "yaw-turn", "yaw-rate tracking at 1 m/s",
          "RMS yaw-rate error at 1 m/s, 6.5-9.0 s", "rad/s", 0.0, 0.1,
          lambda c, m: _rms_yaw(c, 6.5, 9.0), "ours"),
    Claim("height_low", "Sec. V-B (no figure)", "height-change",
          "leg length down to the creeping range and back while balancing",
          "min leg length reached", "m", 0.0, 0.07,
          lambda c, m: float(np.min([c["leg_length_left_m"], c["leg_length_right_m"]])),
          "ours: within 1 cm of 0.06 m"),
    Claim("height_back", "Sec. V-B (no figure)", "height-change", "... and back",
          "|leg length - 0.20 m| at the end", "m", 0.0, 0.01,
          lambda c, m: abs(0.5 * (c["leg_length_left_m"][-1] + c["leg_length_right_m"][-1])
                           - 0.20), "ours"),
    Claim("payload", "Sec. III-A", "payload", "carries 4 kg standing",
          "pendulum deviation in the last second (moving at 1 m/s)", "rad", 0.0, 0.05,
          lambda c, m: m["settled_pendulum_deviation_rad"], "ours"),
    Claim("obstacle", "Sec. III-A", "obstacle", "easily traverses obstacles up to 8 cm",
          "distance past the step's far side at the end (no fall)", "m", 0.3, math.inf,
          _past_step("obstacle"), "ours",
          "The wheel (R = 0.0935 m) meets an 8 cm edge at 82 deg from vertical. Rolling up it "
          "quasi-statically needs each leg to push about 0.9 times its wheel load "
          "horizontally into the edge, a lean of about 40 deg; the balance controller cannot "
          "produce that, and momentum alone does not carry the robot up: approached at 1 m/s "
          "it trips and falls forward, at 0.5 m/s it stops at the edge (`simulate obstacle` "
          "with the speed edited). The real robot's claim likely uses its legs (a hop), "
          "which is the jump controller's job: `obstacle-jump` crosses the same step with "
          "a running jump."),
    Claim("obstacle_jump", "Sec. III-A (running jump)", "obstacle-jump",
          "traverses an 8 cm step, with a jump timed by the operator",
          "distance past the step's far side at the end (no fall)", "m", 0.3, math.inf,
          _past_step("obstacle-jump"), "ours"),
)


@functools.cache
def jump_target_m() -> float:
    """70 % of the envelope's best wheel clearance at the apex, legs pulled in during the
    flight (:func:`diablo_drake.analysis.jump_limit.jump_limit`, docs/jump.md)."""
    from diablo_drake.analysis.jump_limit import jump_limit

    return 0.7 * jump_limit().retracted.clearance_retracted_m


def _final_mode(cols, name):
    from diablo_drake.control.modes import MODE

    return 1.0 if "mode" in cols and round(cols["mode"][-1]) == MODE[name] else 0.0


def _settled(cols, window_s=1.0):
    """Largest deviation of the mean rod angle from its final value in the last second."""
    w = cols["t"] >= cols["t"][-1] - window_s
    pend = 0.5 * (cols["pendulum_left_rad"][w] + cols["pendulum_right_rad"][w])
    return float(np.max(np.abs(pend - pend[-1])))


def _balanced_at_end(cols, m):
    """The settled deviation if the run ends balancing, else infinity (fails the bound)."""
    return _settled(cols) if _final_mode(cols, "balance") else math.inf


BEYOND = "beyond the paper"

BEYOND_CLAIMS: tuple[Claim, ...] = (
    Claim("stand_up_balanced", BEYOND, "stand-up", "stands up from crawling and balances",
          "rod deviation in the last second, balancing at the end", "rad", 0.0, 0.01,
          _balanced_at_end, "ours"),
    Claim("stand_up_head_clear", BEYOND, "stand-up", "... without the head striking the ground",
          "lowest point of the head box and hips over the ground", "m", 0.0, math.inf,
          lambda c, m: m["min_body_clearance_m"], "ours"),
    Claim("sit_down_crawl", BEYOND, "sit-down", "sits down onto its rollers and crawls",
          "1 if the run ends in crawl mode", "-", 1.0, 1.0,
          lambda c, m: _final_mode(c, "crawl"), "ours"),
    Claim("sit_down_head_clear", BEYOND, "sit-down", "... without the head striking the ground",
          "lowest point of the head box and hips over the ground", "m", 0.0, math.inf,
          lambda c, m: m["min_body_clearance_m"], "ours"),
    Claim("jump_clearance", BEYOND, "jump",
          "jumps: >= 70 % of the envelope's best wheel clearance (docs/jump.md)",
          "highest wheel clearance over the ground", "m", jump_target_m, math.inf,
          lambda c, m: m["max_wheel_clearance_m"], "ours: 0.7 x jump-limit"),
    Claim("jump_landing", BEYOND, "jump", "... and lands balanced",
          "rod deviation in the last second, balancing at the end", "rad", 0.0, 0.02,
          _balanced_at_end, "ours"),
    Claim("recovery", BEYOND, "recovery",
          "after a fall onto the rollers: fold, stand up, balance",
          "rod deviation in the last second, balancing at the end", "rad", 0.0, 0.01,
          _balanced_at_end, "ours", allow_fall=True),
)


def _rms_yaw(cols, t0, t1):
    w = _window(cols, t0, t1)
    e = cols["yaw_rate_radps"][w] - cols["yaw_rate_cmd_radps"][w]
    return float(np.sqrt(np.mean(e**2)))


ALL_CLAIMS = CLAIMS + BEYOND_CLAIMS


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


def write_report(rows: list[dict], runs: dict[str, ScenarioRun], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    scenarios = {name: {k: v for k, v in run.metrics.items()
                        if isinstance(v, (bool, int, float, str)) or v is None}
                 for name, run in runs.items()}
    summary = {"passed": sum(r["pass"] for r in rows), "rows": len(rows)}
    (out / "report.json").write_text(json.dumps(
        {"generated_by": "diablo-drake reproduce", "summary": summary, "rows": rows,
         "scenarios": scenarios}, indent=1, sort_keys=False) + "\n")
    lines = [
        "# Reproduction of the DIABLO paper's experiments",
        "",
        "Generated by `diablo-drake reproduce --out docs/reproduction` (sensor noise on, motor",
        "envelope on, values from the simulated truth). `margin` is the distance inside the",
        "bound (negative: outside). Bounds marked *ours* are where the paper gives no number.",
        "",
        f"**{summary['passed']} of {summary['rows']} rows pass.**",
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
    for name in runs:
        lines.append(f"![{name}]({name}.png)")
        lines.append("")
    (out / "report.md").write_text("\n".join(lines))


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
    write_report(rows, ordered, out)
    for name, run in ordered.items():
        plot_run(run, out / f"{name}.png")
    return rows


def cli_reproduce(args) -> int:
    if not isinstance(args.workers, int) or not 1 <= args.workers <= 64:
        from diablo_drake.yaml_io import ConfigError

        raise ConfigError(f"--workers={args.workers}: allowed range [1, 64]")
    from diablo_drake.yaml_io import check_writable_dir

    check_writable_dir("--out", args.out)  # before the runs, not after them
    from diablo_drake.interrupts import Interrupted
    from diablo_drake.progress import progress_for

    try:
        with progress_for("reproduce", unit="scenarios",
                          quiet=getattr(args, "quiet", False)) as p:
            rows = reproduce(args.out, args.workers, progress=p)
            p.finish()
    except Interrupted as err:  # the pool is shut down, its processes ended
        print(f"diablo-drake reproduce: interrupted ({err}); no report written",
              file=sys.stderr)
        return err.code
    width = max(len(r["key"]) for r in rows)
    for r in rows:
        print(f"{r['key']:<{width}s}  {'pass' if r['pass'] else 'FAIL'}  "
              f"measured {r['measured']:.3f} {r['unit']}, margin {r['margin']:+.3f}")
    print(f"{sum(r['pass'] for r in rows)} of {len(rows)} pass; report: "
          f"{Path(args.out) / 'report.md'}")
    return 0
