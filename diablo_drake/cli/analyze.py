"""``diablo-drake analyze``: the balance design (2D) or the closed loop of the whole diagram
(3D)."""

from __future__ import annotations

import dataclasses as dc
import json
import math

from diablo_drake.cli.options import (
    UsageError,
    add_subcommand,
    config_flags,
    config_overrides,
    quiet_flag,
    read_params,
)
from diablo_drake.params import DiabloParams, load_params
from diablo_drake.progress import progress_for

DEFAULT_LEG_LENGTH_M = 0.20  # the paper's experiments stand at about this leg length [est]


def add_parser(sub) -> None:
    analyze = add_subcommand(
        sub, "analyze", "the balance design (2D) or the closed loop of the whole diagram (3D)")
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
    quiet_flag(analyze)
    config_flags(analyze, params_help="parameter overrides, e.g. balance: {Q_diag: [...]} "
                 "(or config fields: controllers: {balance: {...}})",
                 example="controllers.balance.Q_diag=[400,4,4,1,0.25,1,100,1]")
    analyze.set_defaults(func=run)


def run(args) -> int:
    from diablo_drake.scenarios.config import TILT_LIMIT_RAD  # the scenarios' tilt limit

    params = analyze_params(args)
    check_analyze_params(params)
    if not (math.isfinite(args.pitch) and abs(args.pitch) <= TILT_LIMIT_RAD):
        raise UsageError(f"--pitch={args.pitch}: allowed range [-{TILT_LIMIT_RAD}, "
                         f"{TILT_LIMIT_RAD}] rad")
    if args.model == "3d" and (args.pitch != 0.0 or args.delay_margin):
        raise UsageError("--pitch and --delay-margin apply to --model 2d only")
    leg_length = DEFAULT_LEG_LENGTH_M if args.leg_length is None else args.leg_length
    if args.model == "3d":
        from diablo_drake.analysis.closed_loop import analyze_3d, format_3d

        with progress_for("analyze --model 3d", unit="stages", quiet=args.quiet) as p:
            report = analyze_3d(params, leg_length, progress=p)
        print(json.dumps(report) if args.json else format_3d(report))
        return 0
    from diablo_drake.analysis.planar_report import analyze_planar, format_planar

    with progress_for("analyze --delay-margin", unit="runs", quiet=args.quiet) as p:
        report = analyze_planar(params, leg_length, args.pitch,
                                measure_delay=args.delay_margin, progress=p)
    print(json.dumps(report) if args.json else format_planar(report))
    return 0


def analyze_params(args) -> DiabloParams:
    """--params in DiabloParams' form (``balance: {...}``, the parameters of
    diablo_drake/params.py) or as config fields (``controllers: {balance: {...}}``), then
    --set on the config tree; the design's parameters of the result."""
    overrides = {}
    if args.params:
        data = read_params(args.params)
        if set(data) <= {f.name for f in dc.fields(DiabloParams)}:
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
    from diablo_drake.config import load_config

    return load_config("balance", config_overrides(overrides, args.set), warn=False).params


def check_analyze_params(params: DiabloParams) -> None:
    """``analyze`` designs from the plant built from models/diablo.urdf: its geometry, masses
    and gravity come from there, so overriding them in --params would be silently ignored."""
    default = DiabloParams()
    ignored = [f.name for f in dc.fields(params)
               if f.name != "balance" and getattr(params, f.name) != getattr(default, f.name)]
    if ignored:
        raise UsageError(f"--params: {', '.join(ignored)} cannot be overridden here (the "
                         "design reads the robot from models/diablo.urdf); allowed: balance.*")
