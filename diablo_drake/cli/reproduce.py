"""``diablo-drake reproduce``: the paper's experiments, a line per claim, and the report
(:mod:`diablo_drake.scenarios.reproduce`)."""

from __future__ import annotations

import sys
from pathlib import Path

from diablo_drake.cli.options import add_subcommand, check_workers, quiet_flag
from diablo_drake.interrupts import Interrupted
from diablo_drake.progress import progress_for
from diablo_drake.yaml_io import check_writable_dir


def add_parser(sub) -> None:
    reproduce = add_subcommand(sub, "reproduce", "run the paper's experiments; write a report "
                                                 "against the paper's figures")
    reproduce.add_argument("--out", default="out/reproduction", metavar="DIR",
                           help="output folder (default out/reproduction)")
    reproduce.add_argument("--workers", type=int, default=2, metavar="N",
                           help="scenarios run in parallel processes (default 2)")
    quiet_flag(reproduce)
    reproduce.set_defaults(func=run)


def run(args) -> int:
    from diablo_drake.scenarios.reproduce import reproduce

    check_workers(args.workers)
    check_writable_dir("--out", args.out)  # before the runs, not after them
    try:
        with progress_for("reproduce", unit="scenarios", quiet=args.quiet) as p:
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
