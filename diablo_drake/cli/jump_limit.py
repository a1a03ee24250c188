"""``diablo-drake jump-limit``: the highest jump the motors' envelope allows
(:mod:`diablo_drake.analysis.jump_limit`)."""

from __future__ import annotations

import json

from diablo_drake.cli.options import add_subcommand


def add_parser(sub) -> None:
    jump = add_subcommand(sub, "jump-limit", "the highest jump the motors' torque-speed "
                                             "envelope allows (docs/jump.md)")
    jump.add_argument("--json", action="store_true", help="print one JSON object")
    jump.set_defaults(func=run)


def run(args) -> int:
    from diablo_drake.analysis.jump_limit import format_jump_limit, jump_limit

    result = jump_limit()
    print(json.dumps(result.as_dict()) if args.json else format_jump_limit(result))
    return 0
