"""What the subcommands share: their bad-usage error, the --params/--set/--quiet flags, the
one reader of ``--params`` and the checks of flags that several subcommands take."""

from __future__ import annotations

import contextlib
import math
import sys
import warnings
from pathlib import Path

from diablo_drake.errors import InputError
from diablo_drake.yaml_io import ConfigError


class UsageError(InputError):
    """Bad input from the user: printed as one line, exit code 2."""


def add_subcommand(sub, name: str, text: str):
    """The subparser ``name``: ``text`` is its line in the list of subcommands and the
    description its ``--help`` opens with."""
    return sub.add_parser(name, help=text, description=text)


def scenario_arg(parser) -> None:
    parser.add_argument("scenario", help="a built-in scenario name or a YAML file")


def duration_flag(parser) -> None:
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="override the scenario's duration_s")


def config_flags(parser, *, params_help: str | None = None,
                 example: str = "controllers.yaw.gain_scale=2 or sensors.noise=false") -> None:
    """--params and --set: the one configuration door (diablo_drake.config.load_config)."""
    parser.add_argument("--params", default=None, metavar="YAML",
                        help=params_help or "a YAML file of config fields merged over the "
                        "scenario (any part of the tree: controllers, robot, sensors, ...)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help=f"a config field by dotted path, e.g. {example} (repeatable; "
                             "applied after --params)")


def quiet_flag(parser) -> None:
    parser.add_argument("--quiet", action="store_true",
                        help="no progress on stderr (by default: a bar on a terminal, "
                             "plain lines otherwise)")


def read_params(path: str) -> dict:
    """The mapping a ``--params`` YAML file holds (within yaml_io's limits); anything else
    is a ConfigError naming the file."""
    from diablo_drake.config import _read_yaml

    data = _read_yaml(Path(path))
    if not isinstance(data, dict):
        raise ConfigError(f"--params {path}: expected a mapping of DiabloConfig's fields")
    return data


def input_files(args) -> list[Path]:
    """The files a subcommand reads its config from: the scenario's (a built-in's too) and
    ``--params``; an output may be none of them."""
    from diablo_drake.config import resolve

    out = [Path(args.params)] if getattr(args, "params", None) else []
    with contextlib.suppress(ConfigError):  # not a file: loading it says why
        out.append(resolve(getattr(args, "scenario", None) or "balance"))
    return out


def config_overrides(params: dict, set_items) -> dict:
    """The ``--set KEY=VALUE`` items merged over ``params`` (a mapping of config fields)."""
    from diablo_drake.config import merge, parse_set

    return merge(params, parse_set(set_items))


def config_from_args(args, command: str):
    """The config of a subcommand's SCENARIO, ``--params YAML`` and ``--set KEY=VALUE``
    (in that order, each merged over the last), with its warnings on stderr."""
    from diablo_drake.config import ScenarioWarning, load_config

    overrides = config_overrides(read_params(args.params) if args.params else {}, args.set)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScenarioWarning)
        config = load_config(args.scenario or "balance", overrides or None)
    for w in caught:
        print(f"diablo-drake {command}: warning: {w.message}", file=sys.stderr)
    return config


def check_realtime_rate(rate: float) -> None:
    """``--realtime-rate``: finite and at least 0 (0: as fast as possible)."""
    if not (rate >= 0.0 and math.isfinite(rate)):
        raise ConfigError(f"--realtime-rate={rate}: must be finite and >= 0")


def check_workers(workers: int) -> None:
    """``--workers`` of the process pools: 1 to 64."""
    if not isinstance(workers, int) or not 1 <= workers <= 64:
        raise ConfigError(f"--workers={workers}: allowed range [1, 64]")
