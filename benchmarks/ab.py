"""Before / after: the same closed-loop runs on two source trees, interleaved in one session
(the cores are shared, so a ratio of runs made minutes apart measures the load as much as
the code).

    git worktree add /tmp/old HEAD                # any two trees holding diablo_drake/
    .venv/bin/python benchmarks/ab.py /tmp/old . [--repeat 3] [--duration 10] [--no-logs]

Each repeat runs the plant alone and ``balance`` and ``straight-2ms`` (noise on) once per
tree, alternating which goes first, each in a fresh process with that tree first on the
path (pybind11's override cache is per Python type and per process). A closed-loop sample
times ``Simulator.AdvanceTo`` only, in CPU seconds (``time.process_time``) and wall seconds.
Prints and writes (``--out``) the medians, the median of the per-repeat ratios before /
after (CPU), the closed loop / plant alone ratio of each tree (CPU, within a repeat), and the
per-tick sum of each tree's Python systems (``run.py``'s isolation measurement).

**Logs.** Every closed-loop sample hashes its logs (times and data of each 200 Hz logger);
``balance`` and ``straight-2ms`` are compared sample for sample, and (unless ``--no-logs``)
``jump`` and ``recovery`` are run once per tree over their own durations and compared too, and
so is a scripted teleop session (3 s, the operator's targets changed twice, then a jump
asked for).
A difference is reported as ``DIFFERENT`` with the largest absolute difference per log.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

_CHILD = """
import hashlib, json, sys, time
import numpy as np
sys.path.insert(0, {bench!r})
import run
run.quiet()
what, arg = sys.argv[1], sys.argv[2]


def log_hashes(result, save=""):  # each log's sha256 (times, data) and shape; to npz
    if save:
        np.savez(save, **{{n: l.data for n, l in result.logs.items()}})
    logs = {{}}
    for name, log in sorted(result.logs.items()):
        data = np.ascontiguousarray(log.data, dtype=float)
        times = np.ascontiguousarray(log.times, dtype=float)
        logs[name] = [hashlib.sha256(times.tobytes() + data.tobytes()).hexdigest(),
                      list(data.shape)]
    return logs


if what == "closed_loop":
    from diablo_drake.scenarios.config import load_scenario
    from diablo_drake.scenarios.run import to_diagram_config
    from diablo_drake.simulation import DiabloSimulation
    duration = {duration!r} if sys.argv[3] == "bench" else None
    scenario = load_scenario(arg, warn=False)
    end = scenario.duration_s if duration is None else duration
    sim = DiabloSimulation(to_diagram_config(scenario, end))
    start = sim.context.get_time()
    c0, w0 = time.process_time(), time.perf_counter()
    sim.simulator.AdvanceTo(start + end)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    result = sim.result(end, wall)
    logs = log_hashes(result, sys.argv[4])
    print(json.dumps({{"wall_s": wall, "cpu_s": cpu, "fell": bool(result.metrics["fell"]),
                      "logs": logs}}))
elif what == "teleop":  # a scripted session: the operator's targets change twice
    from diablo_drake.teleop import Teleop
    teleop = Teleop("balance")
    teleop.run(0.5, realtime_rate=0.0)
    tg = teleop.targets
    tg.speed_mps, tg.yaw_rate_radps, tg.leg_length_m, tg.pitch_rad = 0.7, -0.4, 0.15, 0.1
    teleop.run(1.5, realtime_rate=0.0)
    tg.speed_mps, tg.split_rad = 0.0, 0.2
    teleop.request("jump")  # a mode request's pulse, from the next tick
    teleop.run(1.0, realtime_rate=0.0)
    result = teleop.sim.result(3.0, 1.0)
    print(json.dumps({{"logs": log_hashes(result, sys.argv[4])}}))
elif what == "plant":  # AdvanceTo only, as the closed loop's samples (no build, no imports)
    cpu = run.plant_only_wall(float(arg), time.process_time)
    print(json.dumps({{"wall_s": float("nan"), "cpu_s": cpu}}))
else:
    print(json.dumps(run.bench_per_tick(3, int(arg))["python_systems_us_per_tick"]))
"""


def _child(tree: Path, what: str, arg: str, duration: float, *extra):
    env = dict(os.environ, PYTHONPATH=str(tree.resolve()))
    # each tree's own harness (how a diagram is built and started changes with the API),
    # but this one's per-tick count for both trees (one method on both sides)
    own = tree.resolve() / "benchmarks"
    bench = own if (own / "run.py").is_file() and what != "per_tick" else HERE
    code = _CHILD.format(bench=str(bench), duration=duration)
    args = [sys.executable, "-c", code, what, arg, *extra]
    if what in ("closed_loop", "teleop") and len(extra) < 2:
        args += [""] * (2 - len(extra))
    out = subprocess.run(args, env=env, check=True, capture_output=True, text=True,
                         cwd=tree).stdout
    return json.loads(out.strip().splitlines()[-1])


def _compare(name: str, a: dict, b: dict, tree_a: Path, tree_b: Path,
             what: str = "closed_loop", mode: str = "own", duration: float = 0.0) -> str:
    """The largest difference per log, from re-runs of the same runs (``what``, ``mode``:
    ``bench`` over ``duration`` or the scenario's ``own``) saved to npz."""
    if a == b:
        return f"{name}: logs bit-identical ({', '.join(sorted(a))})"
    import tempfile

    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        pa, pb = Path(tmp, "a.npz"), Path(tmp, "b.npz")
        _child(tree_a, what, name, duration, mode, str(pa))
        _child(tree_b, what, name, duration, mode, str(pb))
        la, lb = np.load(pa), np.load(pb)
        diffs = []
        for key in sorted(set(la) | set(lb)):
            if key not in la or key not in lb or la[key].shape != lb[key].shape:
                diffs.append(f"{key} shape differs")
                continue
            d = float(np.nanmax(np.abs(la[key] - lb[key]))) if la[key].size else 0.0
            diffs.append(f"{key} max |diff| {d:.3g}")
    return f"{name}: logs DIFFERENT ({'; '.join(diffs)})"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--no-logs", action="store_true",
                        help="skip the jump, recovery and teleop log comparison")
    parser.add_argument("--no-per-tick", action="store_true",
                        help="skip the isolated per-system measurement")
    parser.add_argument("--out", type=Path, default=HERE / "ab.json")
    args = parser.parse_args(argv)
    trees = {"before": args.before, "after": args.after}
    scenarios = ("balance", "straight-2ms")
    runs = {(t, s): [] for t in trees for s in ("plant", *scenarios)}
    loads = [os.getloadavg()[0]]
    for k in range(args.repeat):
        order = ("before", "after") if k % 2 == 0 else ("after", "before")
        for scenario in ("plant", *scenarios):
            for tree in order:
                if scenario == "plant":
                    run = _child(trees[tree], "plant", str(args.duration), args.duration)
                else:
                    run = _child(trees[tree], "closed_loop", scenario, args.duration,
                                 "bench")
                runs[(tree, scenario)].append(run)
                print(f"repeat {k}: {tree:6s} {scenario:12s} cpu {run['cpu_s']:.2f} s "
                      f"wall {run['wall_s']:.2f} s{' (fell)' if run.get('fell') else ''}",
                      file=sys.stderr, flush=True)
        loads.append(os.getloadavg()[0])
    per_tick = None
    if not args.no_per_tick:
        per_tick = {t: _child(trees[t], "per_tick", "1000", args.duration) for t in trees}
    result = {"duration_s": args.duration, "repeat": args.repeat, "load_1min": loads,
              "trees": {t: str(p) for t, p in trees.items()},
              "per_tick_python_us": per_tick, "scenarios": {}, "logs": []}
    ticks = args.duration / 1e-3
    plant = {t: [r["cpu_s"] for r in runs[(t, "plant")]] for t in trees}
    result["plant"] = {t: {"cpu_us_per_tick": 1e6 * statistics.median(v) / ticks,
                           "samples_cpu_s": v} for t, v in plant.items()}
    for scenario in scenarios:
        cpu = {t: [r["cpu_s"] for r in runs[(t, scenario)]] for t in trees}
        wall = {t: [r["wall_s"] for r in runs[(t, scenario)]] for t in trees}
        result["scenarios"][scenario] = {
            **{f"{t}_cpu_us_per_tick": 1e6 * statistics.median(cpu[t]) / ticks for t in trees},
            **{f"{t}_rtf_wall": args.duration / statistics.median(wall[t]) for t in trees},
            **{f"{t}_over_plant": statistics.median(
                p / c for p, c in zip(plant[t], cpu[t], strict=True)) for t in trees},
            "speedup_cpu": statistics.median(
                b / a for b, a in zip(cpu["before"], cpu["after"], strict=True)),
            "speedup_wall": statistics.median(
                b / a for b, a in zip(wall["before"], wall["after"], strict=True)),
            "samples": {t: runs[(t, scenario)] for t in trees}}
        logs_b = [r["logs"] for r in runs[("before", scenario)]]
        logs_a = [r["logs"] for r in runs[("after", scenario)]]
        same_run = all(x == logs_b[0] for x in logs_b + logs_a)
        result["logs"].append(
            f"{scenario}: logs bit-identical over {len(logs_b) + len(logs_a)} samples"
            if same_run else _compare(scenario, logs_b[0], logs_a[0], trees["before"],
                                      trees["after"], "closed_loop", "bench",
                                      args.duration))
    if not args.no_logs:
        for scenario in ("jump", "recovery", "teleop"):
            what = "teleop" if scenario == "teleop" else "closed_loop"
            a = _child(trees["before"], what, scenario, args.duration, "own")
            b = _child(trees["after"], what, scenario, args.duration, "own")
            if a["logs"] == b["logs"]:
                result["logs"].append(f"{scenario}: logs bit-identical")
            else:
                result["logs"].append(_compare(scenario, a["logs"], b["logs"],
                                               trees["before"], trees["after"], what))
    result["load_1min"].append(os.getloadavg()[0])
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    for t in trees:
        print(f"plant alone ({t}): {result['plant'][t]['cpu_us_per_tick']:.0f} CPU µs/tick")
    for scenario, r in result["scenarios"].items():
        print(f"{scenario}: {r['before_cpu_us_per_tick']:.0f} -> "
              f"{r['after_cpu_us_per_tick']:.0f} CPU µs/tick, speed-up {r['speedup_cpu']:.3f} "
              f"CPU ({r['speedup_wall']:.3f} wall; median of per-repeat ratios); closed / "
              f"plant {r['before_over_plant']:.3f} -> {r['after_over_plant']:.3f}")
    for line in result["logs"]:
        print(line)
    if per_tick is not None:
        print(f"Python systems per tick (isolated): {per_tick['before']:.0f} -> "
              f"{per_tick['after']:.0f} µs")
    print(f"load (1 min) during the run: {min(loads):.2f} .. {max(loads):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
