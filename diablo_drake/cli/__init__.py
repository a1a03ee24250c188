"""Command line: thin, parses and calls the library.

One module per subcommand, each with ``add_parser(sub)`` (its flags) and ``run(args)`` (the
exit code); :mod:`diablo_drake.cli.options` holds what they share. The library modules take
plain keyword arguments, never the parsed ones. The subcommands import the library (Drake,
NumPy, the optional extras) inside ``run``, so that ``--help`` and a bad flag answer fast.

Bad input raises an :class:`~diablo_drake.errors.InputError` (``UsageError``,
``ConfigError``, ``DesignError``, ``RenderError``, ...): one line, exit code 2. Ctrl-C is
one line, exit code 130 (long commands clean up first: :mod:`diablo_drake.interrupts`).
Anything else is a bug: its traceback, exit code 1.
"""

from __future__ import annotations

import argparse
import sys

from diablo_drake.cli import (
    analyze,
    crosscheck,
    faults,
    jump_limit,
    montecarlo,
    render,
    reproduce,
    roa,
    scenarios,
    simulate,
    teleop,
)
from diablo_drake.cli.options import UsageError
from diablo_drake.errors import InputError
from diablo_drake.interrupts import sigint_arrived
from diablo_drake.yaml_io import clip

__all__ = ["UsageError", "build_parser", "main"]

#: The subcommands, in the order of the list in ``--help``.
SUBCOMMANDS = (analyze, simulate, scenarios, reproduce, montecarlo, roa, jump_limit, teleop,
               faults, crosscheck, render)


def _version() -> str:
    """The installed distribution's version (the package's own when run from a source tree)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("diablo-drake")
    except PackageNotFoundError:
        from diablo_drake import __version__

        return __version__


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="diablo-drake",
        description="DIABLO wheeled bipedal robot: design, analysis and simulation on Drake.",
    )
    parser.add_argument("--version", action="version", version=f"diablo-drake {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    for subcommand in SUBCOMMANDS:
        subcommand.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:  # e.g. `diablo-drake analyze --json | head` (an OSError: first)
        return 0
    except OSError as err:  # an output path that cannot be written, a scheduler not there
        where = f"{err.filename}: " if getattr(err, "filename", None) else ""
        print(f"diablo-drake {args.command}: error: {where}{err.strerror or err}",
              file=sys.stderr)
        return 2
    except InputError as err:  # ours, each naming the field; a plain ValueError is a bug
        print(f"diablo-drake {args.command}: error: {clip(err, 2000)}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ImportError):  # Ctrl-C, also while a subcommand imports
        # Drake, whose extension modules report it as an ImportError (known by the entry
        # point's handler, diablo_drake.__main__; an ImportError of its own is a bug)
        if not sigint_arrived():
            raise
        print(f"diablo-drake {args.command}: interrupted", file=sys.stderr)
        return 130
