"""Command line: thin, parses and calls the library. Imports are lazy (fast --help).

Each subcommand's work lives in the library; a function there takes the parsed arguments
and returns the exit code, raising :class:`UsageError` or
:class:`~diablo_drake.yaml_io.ConfigError` (``DesignError``, ``RenderError``: see
:func:`_bad_input_types`) for bad input: one line, exit code 2. Anything else is a bug: its
traceback, exit code 1.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys

DEFAULT_LEG_LENGTH_M = 0.20  # the paper's experiments stand at about this leg length [est]


class _DropBenignDrakeWarnings(logging.Filter):
    """Drake warns on every plant build that our rigid half-space (the ground) takes no part
    in deformable contact, which this model has none of: noise on stderr, not news."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "not currently supported for deformable contact" not in record.getMessage()


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit code 2."""


def _cmd_analyze(args) -> int:
    import json

    from diablo_drake.scenarios.config import TILT_LIMIT_RAD  # the scenarios' tilt limit

    params = _analyze_params(args)
    _check_analyze_params(params)
    if not (math.isfinite(args.pitch) and abs(args.pitch) <= TILT_LIMIT_RAD):
        raise UsageError(f"--pitch={args.pitch}: allowed range [-{TILT_LIMIT_RAD}, "
                         f"{TILT_LIMIT_RAD}] rad")
    if args.model == "3d" and (args.pitch != 0.0 or getattr(args, "delay_margin", False)):
        raise UsageError("--pitch and --delay-margin apply to --model 2d only")
    leg_length = DEFAULT_LEG_LENGTH_M if args.leg_length is None else args.leg_length
    from diablo_drake.progress import progress_for

    quiet = getattr(args, "quiet", False)
    if args.model == "3d":
        from diablo_drake.analysis.closed_loop import analyze_3d, format_3d

        with progress_for("analyze --model 3d", unit="stages", quiet=quiet) as p:
            report = analyze_3d(params, leg_length, progress=p)
        print(json.dumps(report) if args.json else format_3d(report))
        return 0
    from diablo_drake.analysis.planar_report import analyze_planar, format_planar

    with progress_for("analyze --delay-margin", unit="runs", quiet=quiet) as p:
        report = analyze_planar(params, leg_length, args.pitch,
                                measure_delay=getattr(args, "delay_margin", False),
                                progress=p)
    print(json.dumps(report) if args.json else format_planar(report))
    return 0


def _analyze_params(args):
    """--params in the first wave's form (``balance: {...}``, the parameters of
    diablo_drake/params.py) or as config fields (``controllers: {balance: {...}}``), then
    --set on the config tree; the design's parameters of the result."""
    import dataclasses as dc

    from diablo_drake.params import DiabloParams, load_params

    legacy = {f.name for f in dc.fields(DiabloParams)}
    overrides = {}
    if args.params:
        from pathlib import Path

        from diablo_drake.config import _read_yaml

        data = _read_yaml(Path(args.params))
        if isinstance(data, dict) and set(data) <= legacy:
            params = load_params(args.params)
            if not args.set:
                return params
            overrides = {"controllers": {"balance": dc.asdict(params.balance)},
                         "robot": {"motor": dc.asdict(params.motor)}}
            if params != DiabloParams(motor=params.motor, balance=params.balance):
                return params  # geometry or gravity: refused by the check that follows
        else:
            overrides = data
    if not overrides and not args.set:
        return DiabloParams()
    from diablo_drake.config import load_config, merge, parse_set

    config = load_config("balance", merge(overrides, parse_set(args.set)), warn=False)
    return config.params


def _check_analyze_params(params) -> None:
    """``analyze`` designs from the plant built from models/diablo.urdf: its geometry, masses
    and gravity come from there, so overriding them in --params would be silently ignored."""
    import dataclasses as dc

    from diablo_drake.params import DiabloParams

    default = DiabloParams()
    ignored = [f.name for f in dc.fields(params)
               if f.name != "balance" and getattr(params, f.name) != getattr(default, f.name)]
    if ignored:
        raise UsageError(f"--params: {', '.join(ignored)} cannot be overridden here (the "
                         "design reads the robot from models/diablo.urdf); allowed: balance.*")


def _cmd_simulate(args) -> int:
    from diablo_drake.scenarios.run import cli_simulate

    return cli_simulate(args)


def _cmd_render(args) -> int:
    from diablo_drake.analysis.render import cli_render

    return cli_render(args)


def _cmd_scenarios(args) -> int:
    from diablo_drake.scenarios.config import describe_scenarios

    for name, text in describe_scenarios():
        print(f"{name:<18s} {text}")
    return 0


def _cmd_reproduce(args) -> int:
    from diablo_drake.scenarios.reproduce import cli_reproduce

    return cli_reproduce(args)


def _cmd_montecarlo(args) -> int:
    try:  # an optional dependency: the extra ``montecarlo``
        import dask.distributed  # noqa: F401
    except ImportError as err:
        raise UsageError(f"needs dask.distributed ({err}): "
                         "pip install 'diablo-drake[montecarlo]'") from None
    from diablo_drake.analysis.montecarlo import cli_montecarlo

    return cli_montecarlo(args)


def _cmd_roa(args) -> int:
    from diablo_drake.analysis.roa import cli_roa

    return cli_roa(args)


def _cmd_teleop(args) -> int:
    from diablo_drake.teleop import cli_teleop

    return cli_teleop(args)


def _cmd_faults(args) -> int:
    from diablo_drake.analysis.faults import cli_faults

    return cli_faults(args)


def _cmd_jump_limit(args) -> int:
    from diablo_drake.analysis.jump_limit import cli_jump_limit

    return cli_jump_limit(args)


def _cmd_crosscheck(args) -> int:
    try:  # an optional dependency: the extra ``mujoco``
        import mujoco  # noqa: F401
    except ImportError:
        print("diablo-drake crosscheck: needs the mujoco package: "
              "pip install 'diablo-drake[mujoco]'", file=sys.stderr)
        return 2
    from diablo_drake.mujoco.crosscheck import cli_crosscheck

    return cli_crosscheck(args)


def _version() -> str:
    """The installed distribution's version (the package's own when run from a source tree)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("diablo-drake")
    except PackageNotFoundError:
        from diablo_drake import __version__

        return __version__


def _config_flags(parser, *, params_help: str | None = None,
                  example: str = "controllers.yaw.gain_scale=2 or sensors.noise=false") -> None:
    """--params and --set: the one configuration door (diablo_drake.config.load_config)."""
    parser.add_argument("--params", default=None, metavar="YAML",
                        help=params_help or "a YAML file of config fields merged over the "
                        "scenario (any part of the tree: controllers, robot, sensors, ...)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help=f"a config field by dotted path, e.g. {example} (repeatable; "
                             "applied after --params)")


def _quiet_flag(parser) -> None:
    parser.add_argument("--quiet", action="store_true",
                        help="no progress on stderr (by default: a bar on a terminal, "
                             "plain lines otherwise)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="diablo-drake",
        description="DIABLO wheeled bipedal robot: design, analysis and simulation on Drake.",
    )
    parser.add_argument("--version", action="version", version=f"diablo-drake {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    analyze = sub.add_parser(
        "analyze", help="the balance design (2D) or the closed loop of the whole diagram (3D)")
    analyze.add_argument("--model", choices=("2d", "3d"), default="2d",
                         help="2d: design model, LQR, gain schedule (default); 3d: the "
                              "diagram's closed-loop linearisation and the plant's "
                              "controllability")
    analyze.add_argument("--leg-length", type=float, default=None, metavar="M",
                         help=f"leg length in m (default {DEFAULT_LEG_LENGTH_M})")
    analyze.add_argument("--pitch", type=float, default=0.0, metavar="RAD",
                         help="head pitch of the trim, rad (default 0; 2d only)")
    analyze.add_argument("--json", action="store_true", help="print one JSON object")
    analyze.add_argument("--delay-margin", action="store_true",
                         help="2d: also bisect the sensor delay the 3D diagram survives "
                              "(16 balance runs of 3 s)")
    _quiet_flag(analyze)
    _config_flags(analyze, params_help="parameter overrides, e.g. balance: {Q_diag: [...]} "
                  "(or config fields: controllers: {balance: {...}})",
                  example="controllers.balance.Q_diag=[400,4,4,1,0.25,1,100,1]")
    analyze.set_defaults(func=_cmd_analyze)

    simulate = sub.add_parser("simulate", help="simulate a scenario (built-in name or YAML)")
    simulate.add_argument("scenario", help="a built-in scenario name or a YAML file")
    simulate.add_argument("--duration", type=float, default=None, metavar="S",
                          help="override the scenario's duration_s")
    simulate.add_argument("--json", action="store_true", help="print the metrics as JSON")
    simulate.add_argument("--log", default=None, metavar="CSV", help="write a CSV log")
    simulate.add_argument("--plot", default=None, metavar="PNG", help="write a figure")
    simulate.add_argument("--html", default=None, metavar="HTML",
                          help="write a standalone Meshcat replay")
    _quiet_flag(simulate)
    simulate.add_argument("--meshcat", action="store_true",
                          help="draw the run live in Meshcat (prints its URL), at real time, "
                               "with a camera following the robot; the run is recorded there")
    simulate.add_argument("--realtime-rate", type=float, default=None, metavar="R",
                          help="run at most R times real time (default 1.0 with --meshcat, "
                               "else as fast as possible)")
    simulate.add_argument("--hold", type=float, default=None, metavar="S",
                          help="with --meshcat: keep serving the page S seconds after the run "
                               "(default: until Enter when interactive, else 0)")
    _config_flags(simulate)
    simulate.set_defaults(func=_cmd_simulate)

    scenarios = sub.add_parser("scenarios", help="list the built-in scenarios")
    scenarios.set_defaults(func=_cmd_scenarios)

    reproduce = sub.add_parser("reproduce", help="run the paper's experiments; write a report "
                                                 "against the paper's figures")
    reproduce.add_argument("--out", default="out/reproduction", metavar="DIR",
                           help="output folder (default out/reproduction)")
    reproduce.add_argument("--workers", type=int, default=2, metavar="N",
                           help="scenarios run in parallel processes (default 2)")
    _quiet_flag(reproduce)
    reproduce.set_defaults(func=_cmd_reproduce)

    mc = sub.add_parser("montecarlo", help="randomised runs of a scenario on dask.distributed")
    mc.add_argument("scenario", help="a built-in scenario name or a YAML file")
    mc.add_argument("--n", type=int, required=True, metavar="N", help="number of runs")
    mc.add_argument("--workers", type=int, default=None, metavar="W",
                    help="local worker processes (default: one per core)")
    mc.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="an existing Dask scheduler, e.g. tcp://host:8786")
    mc.add_argument("--out", default="montecarlo.csv", metavar="FILE",
                    help="the table, .csv or .parquet (default montecarlo.csv); the summary "
                         "goes to FILE.summary.json")
    mc.add_argument("--duration", type=float, default=None, metavar="S",
                    help="override the scenario's duration_s")
    mc.add_argument("--first-seed", type=int, default=0, metavar="S",
                    help="seeds S .. S+N-1 (default 0); --n 1 --first-seed S reruns one")
    mc.add_argument("--resume", action="store_true",
                    help="keep the rows of FILE.partial (or FILE) and run only the missing "
                         "seeds")
    mc.add_argument("--connect-timeout", type=float, default=30.0, metavar="S",
                    help="with --scheduler: wait at most S seconds for a worker (default 30)")
    _quiet_flag(mc)
    _config_flags(mc)
    mc.set_defaults(func=_cmd_montecarlo)

    roa = sub.add_parser("roa", help="region of attraction: certified (SOS, 2D) and simulated "
                                     "(3D diagram)")
    roa.add_argument("--leg-length", type=float, default=None, metavar="M",
                     help="one leg length in m (default: three, 0.10, 0.20 and 0.26 m, a few "
                          "minutes each)")
    roa.add_argument("--json", action="store_true", help="print one JSON object")
    roa.add_argument("--workers", type=int, default=None, metavar="N",
                     help="processes for the certificate and the simulated ranges (default 2; "
                          "1: one after the other)")
    _quiet_flag(roa)
    roa.set_defaults(func=_cmd_roa)

    jump = sub.add_parser("jump-limit", help="the highest jump the motors' torque-speed "
                                             "envelope allows (docs/jump.md)")
    jump.add_argument("--json", action="store_true", help="print one JSON object")
    jump.set_defaults(func=_cmd_jump_limit)

    teleop = sub.add_parser("teleop", help="drive the robot live in Meshcat (buttons, keys "
                                           "and sliders)")
    teleop.add_argument("scenario", nargs="?", default="balance",
                        help="the robot and world of this scenario (default balance; its "
                             "commands are replaced by yours)")
    teleop.add_argument("--realtime-rate", type=float, default=None, metavar="R",
                        help="run at most R times real time (default 1.0)")
    teleop.add_argument("--duration", type=float, default=None, metavar="S",
                        help="stop after S simulated seconds (default: at Ctrl-C)")
    _config_flags(teleop)
    teleop.set_defaults(func=_cmd_teleop)

    faults = sub.add_parser("faults", help="the fault cases on the 3D diagram, as a Markdown "
                                           "table (docs/results.md)")
    faults.add_argument("--duration", type=float, default=3.0, metavar="S",
                        help="each run's length (default 3 s; the fault comes at 1 s)")
    faults.set_defaults(func=_cmd_faults)

    cross = sub.add_parser("crosscheck", help="a scenario on Drake and on MuJoCo (the same "
                                              "laws), metrics side by side "
                                              "(docs/crosscheck.md)")
    cross.add_argument("scenario", help="balance, straight-2ms, yaw-turn, slope-single-leg, "
                                        "height-change, pushes (or a built-in or YAML the "
                                        "MuJoCo loop can run: no modes, faults or delays)")
    cross.add_argument("--duration", type=float, default=None, metavar="S",
                       help="override the scenario's duration_s")
    cross.add_argument("--json", action="store_true", help="print one JSON object")
    cross.add_argument("--markdown", action="store_true",
                       help="print the table as Markdown (docs/crosscheck.md)")
    cross.add_argument("--plot", default=None, metavar="PNG",
                       help="the figure of both traces (default out/crosscheck/SCENARIO.png; "
                            "none: no figure)")
    cross.add_argument("--contact-time-constant", type=float, default=None, metavar="S",
                       help="MuJoCo's contact time constant (default 0.0107 s: Drake's tyre's "
                            "93 rad/s; a sensitivity study)")
    cross.set_defaults(func=_cmd_crosscheck)

    render = sub.add_parser("render", help="write the diagram graphs (.dot, .svg)")
    render.add_argument("--out", default="diagrams", metavar="DIR",
                        help="output folder (default diagrams/)")
    render.set_defaults(func=_cmd_render)
    return parser


def _bad_input_types() -> tuple:
    """The exceptions that are bad input (exit 2, one line): ours, each naming the field.
    Any other exception, a plain ValueError from deep inside included, is a bug: exit 1 and
    its traceback. The classes of modules not imported cannot have been raised."""
    from diablo_drake.yaml_io import ConfigError

    kinds = [UsageError, ConfigError]
    for module, name in (("diablo_drake.control.design", "DesignError"),  # Q, R, leg length
                         ("diablo_drake.analysis.render", "RenderError")):  # --out, dot
        loaded = sys.modules.get(module)
        if loaded is not None:
            kinds.append(getattr(loaded, name))
    return tuple(kinds)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.getLogger("drake").addFilter(_DropBenignDrakeWarnings())
    try:
        return args.func(args)
    except BrokenPipeError:  # e.g. `diablo-drake analyze --json | head` (an OSError: first)
        return 0
    except OSError as err:  # an output path that cannot be written, a scheduler not there
        where = f"{err.filename}: " if getattr(err, "filename", None) else ""
        print(f"diablo-drake {args.command}: error: {where}{err.strerror or err}",
              file=sys.stderr)
        return 2
    except Exception as err:
        if not isinstance(err, _bad_input_types()):
            raise  # a bug: the traceback, exit code 1
        from diablo_drake.yaml_io import clip

        print(f"diablo-drake {args.command}: error: {clip(err, 2000)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
