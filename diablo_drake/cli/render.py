"""``diablo-drake render``: the diagram graphs, one path a line
(:mod:`diablo_drake.analysis.render`)."""

from __future__ import annotations

from diablo_drake.analysis.render import render
from diablo_drake.cli.options import add_subcommand


def add_parser(sub) -> None:
    parser = add_subcommand(sub, "render", "write the diagram graphs (.dot, .svg)")
    parser.add_argument("--out", default="diagrams", metavar="DIR",
                        help="output folder (default diagrams/)")
    parser.set_defaults(func=run)


def run(args) -> int:
    for path in render(args.out):
        print(path)
    return 0
