"""``diablo-drake faults``: the fault cases on the 3D diagram as a Markdown table
(:mod:`diablo_drake.analysis.faults`)."""

from __future__ import annotations

from diablo_drake.analysis.faults import table
from diablo_drake.cli.options import add_subcommand


def add_parser(sub) -> None:
    faults = add_subcommand(sub, "faults", "the fault cases on the 3D diagram, as a Markdown "
                                           "table (docs/results.md)")
    faults.add_argument("--duration", type=float, default=3.0, metavar="S",
                        help="each run's length (default 3 s; the fault comes at 1 s)")
    faults.set_defaults(func=run)


def run(args) -> int:
    print(table(args.duration))
    return 0
