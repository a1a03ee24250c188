"""The reproduction rows (``scenarios/claims.py: ALL_CLAIMS``) with an option switched on,
against a file of the rows without it: what a behaviour-changing speed-up does to them.

    .venv/bin/python benchmarks/rows.py --out /tmp/rows_base.json
    .venv/bin/python benchmarks/rows.py --setup 'import diablo_drake.controller as c; \\
        c.MODE_MANAGER_PERIOD_S = 0.01' --out /tmp/rows_100hz.json --against /tmp/rows_base.json

``--setup CODE`` runs in each worker process before its first scenario. Prints each row's
measured value and pass/fail (and, with ``--against``, the other file's value beside it).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _init(setup: str) -> None:
    sys.path.insert(0, str(HERE))
    import run

    run.quiet()
    exec(setup)  # noqa: S102 (the caller's option switch)


def _run(name: str):
    from diablo_drake.scenarios.reproduce import run_one

    return run_one(name)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--setup", default="")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--only", nargs="*", help="scenarios (default: every claim's)")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--against", type=Path)
    args = parser.parse_args(argv)
    from diablo_drake.scenarios.claims import ALL_CLAIMS
    from diablo_drake.scenarios.reproduce import evaluate

    claims = [c for c in ALL_CLAIMS if not args.only or c.scenario in args.only]
    names = sorted({c.scenario for c in claims})
    with ProcessPoolExecutor(args.workers, initializer=_init,
                             initargs=(args.setup,)) as pool:
        runs = dict(zip(names, pool.map(_run, names), strict=True))
    rows = [evaluate(c, runs[c.scenario]) for c in claims]
    wall = {n: r.wall_s if hasattr(r, "wall_s") else None for n, r in runs.items()}
    args.out.write_text(json.dumps({"setup": args.setup, "rows": rows, "wall_s": wall},
                                   indent=1, default=float) + "\n")
    other = {}
    if args.against is not None:
        other = {r["key"]: r for r in json.loads(args.against.read_text())["rows"]}
    for r in rows:
        o = other.get(r["key"])
        beside = "" if o is None else (f"   was {o['measured']:.4g} "
                                       f"{'pass' if o['pass'] else 'FAIL'}")
        print(f"{r['key']:40s} {r['scenario']:22s} {r['measured']:.4g} "
              f"{'pass' if r['pass'] else 'FAIL'}{beside}")
    failed = [r["key"] for r in rows if not r["pass"]]
    print(f"{len(rows) - len(failed)} of {len(rows)} rows pass"
          + (f"; failing: {', '.join(failed)}" if failed else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
