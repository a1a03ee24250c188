"""``diablo-drake scenarios``: the built-in scenarios, one line each."""

from __future__ import annotations

from diablo_drake.cli.options import add_subcommand


def add_parser(sub) -> None:
    scenarios = add_subcommand(sub, "scenarios", "list the built-in scenarios")
    scenarios.set_defaults(func=run)


def run(args) -> int:
    from diablo_drake.scenarios.config import describe_scenarios

    for name, text in describe_scenarios():
        print(f"{name:<18s} {text}")
    return 0
