"""``diablo-drake faults``: the fault cases on the 3D diagram as a Markdown table
(:mod:`diablo_drake.analysis.faults`)."""

from __future__ import annotations

from diablo_drake.analysis.faults import latest_fault_s, table
from diablo_drake.cli.options import add_subcommand
from diablo_drake.fields import check_number
from diablo_drake.params import MAX_DURATION_S


def add_parser(sub) -> None:
    faults = add_subcommand(sub, "faults", "the fault cases on the 3D diagram, as a Markdown "
                                           "table (docs/results.md)")
    faults.add_argument("--duration", type=float, default=3.0, metavar="S",
                        help="each run's length (default 3 s; the faults come at 1 s, the "
                             "modes' rows up to 1.5 s: it must be longer)")
    faults.set_defaults(func=run)


def run(args) -> int:
    # checked here, before any run: the runs' own check would name their temporary file
    check_number("", "--duration", args.duration, latest_fault_s(), MAX_DURATION_S,
                 lo_open=True, lo_label="the latest fault's t")
    print(table(args.duration))
    return 0
