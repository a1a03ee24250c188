"""Before / after: the same closed-loop runs on two source trees, interleaved in one session
(the cores are shared, so a ratio of runs made minutes apart measures the load as much as
the code).

    git archive OLD | tar -x -C /tmp/before      # any two trees holding diablo_drake/
    .venv/bin/python benchmarks/ab.py /tmp/before . [--repeat 3] [--duration 10]

Each repeat runs ``balance`` and ``straight-2ms`` (noise on) once per tree, alternating which
goes first, in a fresh process with that tree first on the path; prints and writes (``--out``)
the median wall times, the median of the per-repeat ratios before / after, and the per-tick
sum of each tree's Python systems (``run.py``'s isolation measurement).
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
import json, sys
sys.path.insert(0, {bench!r})
import run
run.quiet()
what, arg = sys.argv[1], sys.argv[2]
if what == "closed_loop":
    print(json.dumps(run.closed_loop_run(arg, {duration!r})))
else:
    print(json.dumps(run.bench_per_tick(3, int(arg))["python_systems_us_per_tick"]))
"""


def _child(tree: Path, what: str, arg: str, duration: float):
    env = dict(os.environ, PYTHONPATH=str(tree.resolve()))
    # each tree's own harness (how a diagram is built and started changes with the API)
    own = tree.resolve() / "benchmarks"
    code = _CHILD.format(bench=str(own if (own / "run.py").is_file() else HERE),
                         duration=duration)
    out = subprocess.run([sys.executable, "-c", code, what, arg], env=env, check=True,
                         capture_output=True, text=True, cwd=tree).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=HERE / "ab.json")
    args = parser.parse_args(argv)
    trees = {"before": args.before, "after": args.after}
    walls = {(t, s): [] for t in trees for s in ("balance", "straight-2ms")}
    for k in range(args.repeat):
        order = ("before", "after") if k % 2 == 0 else ("after", "before")
        for scenario in ("balance", "straight-2ms"):
            for tree in order:
                run = _child(trees[tree], "closed_loop", scenario, args.duration)
                walls[(tree, scenario)].append(run["wall_s"])
                print(f"repeat {k}: {tree:6s} {scenario:12s} {run['wall_s']:.2f} s"
                      f"{' (fell)' if run['fell'] else ''}", file=sys.stderr, flush=True)
    per_tick = {t: _child(trees[t], "per_tick", "1000", args.duration) for t in trees}
    result = {"duration_s": args.duration, "repeat": args.repeat, "load": os.getloadavg(),
              "trees": {t: str(p) for t, p in trees.items()}, "per_tick_python_us": per_tick,
              "scenarios": {}}
    for scenario in ("balance", "straight-2ms"):
        before, after = walls[("before", scenario)], walls[("after", scenario)]
        result["scenarios"][scenario] = {
            "before_wall_s": statistics.median(before), "after_wall_s": statistics.median(after),
            "before_rtf": args.duration / statistics.median(before),
            "after_rtf": args.duration / statistics.median(after),
            "speedup": statistics.median(b / a for b, a in zip(before, after, strict=True)),
            "samples": {"before": before, "after": after}}
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    for scenario, r in result["scenarios"].items():
        print(f"{scenario}: real-time factor {r['before_rtf']:.2f}x -> {r['after_rtf']:.2f}x, "
              f"speed-up {r['speedup']:.2f} (median of per-repeat ratios)")
    print(f"Python systems per tick (isolated): {per_tick['before']:.0f} -> "
          f"{per_tick['after']:.0f} µs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
