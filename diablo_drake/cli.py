"""Command line: thin, parses and calls the library. Imports are lazy (fast --help)."""

from __future__ import annotations

import argparse
import json
import sys

DEFAULT_LEG_LENGTH_M = 0.20  # the paper's experiments stand at about this leg length [est]


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit code 2."""


def _cmd_analyze(args) -> int:
    from diablo_drake.analysis.planar_report import analyze_planar, format_planar
    from diablo_drake.control.design import DesignError
    from diablo_drake.params import load_params
    from diablo_drake.yaml_io import ConfigError

    try:
        params = load_params(args.params)
        leg_length = DEFAULT_LEG_LENGTH_M if args.leg_length is None else args.leg_length
        report = analyze_planar(params, leg_length, args.pitch)
    except (DesignError, ConfigError, ValueError) as err:  # ours: messages name the field
        raise UsageError(str(err)) from None
    print(json.dumps(report) if args.json else format_planar(report))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="diablo-drake",
        description="DIABLO wheeled bipedal robot: design, analysis and simulation on Drake.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    analyze = sub.add_parser("analyze", help="the 2D balance design: model, LQR, gain schedule")
    analyze.add_argument("--leg-length", type=float, default=None, metavar="M",
                         help="leg length in m (default 0.20)")
    analyze.add_argument("--pitch", type=float, default=0.0, metavar="RAD",
                         help="head pitch of the trim, rad (default 0)")
    analyze.add_argument("--params", default=None, metavar="YAML",
                         help="parameter overrides, e.g. balance: {Q_diag: [...]}")
    analyze.add_argument("--json", action="store_true", help="print one JSON object")
    analyze.set_defaults(func=_cmd_analyze)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except UsageError as err:
        print(f"diablo-drake {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
