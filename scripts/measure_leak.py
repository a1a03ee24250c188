"""RSS of a Monte Carlo worker over many runs, and of the gym env over many resets, with and
without the workarounds for pydrake's kept diagrams (docs/performance.md, "Memory per
build").

    python scripts/measure_leak.py worker --runs 500 --duration 0.2 [--in-process]
    python scripts/measure_leak.py gym --resets 500 [--rebuild] [--variations]

``worker``: the runs of a campaign's worker, seeds 0.., of ``balance`` (``--duration`` s
each): ``--in-process`` builds every run in this process (a dask worker running run_one);
without it they go through ``analysis.recycled`` every 50 runs, as ``run_campaign`` does,
and the figures are this process's RSS and its child's. ``gym``: ``DiabloEnv`` reset with
seeds 0.. (0.5 s episodes, no step); ``--rebuild`` builds the diagram at every reset.
Prints one line per 50 runs or resets: count, RSS MB (and the child's), live Diagrams.
"""

import argparse
import gc
import time
import warnings


def rss_mb(pid="self") -> float:
    import os

    try:
        with open(f"/proc/{pid}/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except OSError:  # the child has just been replaced
        return float("nan")


def diagrams() -> int:
    from pydrake.systems.framework import Diagram

    gc.collect()
    return sum(isinstance(o, Diagram) for o in gc.get_objects())


def report(k: int, t0: float, child: float | None = None) -> None:
    extra = "" if child is None else f"  child {child:7.1f} MB"
    print(f"{k:5d}  {rss_mb():7.1f} MB{extra}  Diagrams {diagrams():5d}  "
          f"{time.perf_counter() - t0:6.1f} s", flush=True)


def worker(runs: int, duration: float, in_process: bool) -> None:
    from diablo_drake.analysis import montecarlo as mc
    from diablo_drake.analysis import recycled
    from diablo_drake.scenarios.config import load_scenario

    scenario = load_scenario("balance", warn=False)
    t0, child = time.perf_counter(), 0.0
    report(0, t0, None if in_process else child)
    for seed in range(runs):
        if in_process:
            mc.run_one(scenario, seed, duration)
        else:
            recycled.call(mc.run_one, scenario, seed, duration, calls_per_child=50)
            child = max([child, *(rss_mb(p) for p in recycled.child_pids())])
        if (seed + 1) % 50 == 0:
            report(seed + 1, t0, None if in_process else child)
            child = 0.0  # the largest child RSS within each 50 runs


def gym(resets: int, rebuild: bool, variations: bool) -> None:
    import diablo_drake.gym as dgym

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = dgym.DiabloEnv(episode_s=0.5, variations=variations)
    t0 = time.perf_counter()
    report(0, t0)
    for seed in range(resets):
        if rebuild:
            env._built_for = None  # what every reset did before the diagram was reused
        env.reset(seed=seed)
        if (seed + 1) % 50 == 0:
            report(seed + 1, t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    w = sub.add_parser("worker")
    w.add_argument("--runs", type=int, default=500)
    w.add_argument("--duration", type=float, default=0.2)
    w.add_argument("--in-process", action="store_true")
    g = sub.add_parser("gym")
    g.add_argument("--resets", type=int, default=500)
    g.add_argument("--rebuild", action="store_true")
    g.add_argument("--variations", action="store_true")
    args = ap.parse_args()
    if args.what == "worker":
        worker(args.runs, args.duration, args.in_process)
    else:
        gym(args.resets, args.rebuild, args.variations)


if __name__ == "__main__":
    main()
