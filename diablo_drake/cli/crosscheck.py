"""``diablo-drake crosscheck SCENARIO``: the table (or ``--json``, or ``--markdown``) of one
scenario on Drake and on MuJoCo, the plot at ``--plot`` (:mod:`diablo_drake.mujoco.crosscheck`).
Needs the optional extra ``mujoco``."""

from __future__ import annotations

import json
import math
import sys

from diablo_drake.cli.options import add_subcommand, duration_flag
from diablo_drake.yaml_io import ConfigError


def add_parser(sub) -> None:
    cross = add_subcommand(sub, "crosscheck", "a scenario on Drake and on MuJoCo (the same "
                                              "laws), metrics side by side "
                                              "(docs/crosscheck.md)")
    cross.add_argument("scenario", help="a cross-checked scenario (docs/crosscheck.md: "
                                        "balance, jump, obstacle, recovery, pushes, "
                                        "fault-imu-nan, delay-10ms, ...) or another "
                                        "built-in or YAML file")
    duration_flag(cross)
    cross.add_argument("--json", action="store_true", help="print one JSON object")
    cross.add_argument("--markdown", action="store_true",
                       help="print the table as Markdown (docs/crosscheck.md)")
    cross.add_argument("--plot", default=None, metavar="PNG",
                       help="the figure of both traces (default out/crosscheck/SCENARIO.png, "
                            "with --json only when given; none: no figure)")
    cross.add_argument("--contact-time-constant", type=float, default=None, metavar="S",
                       help="MuJoCo's contact time constant (default 0.0107 s: Drake's tyre's "
                            "93 rad/s; a sensitivity study)")
    cross.set_defaults(func=run)


def run(args) -> int:
    try:  # an optional dependency: the extra ``mujoco``
        import mujoco  # noqa: F401
    except ImportError:
        print("diablo-drake crosscheck: needs the mujoco package: "
              "pip install 'diablo-drake[mujoco]'", file=sys.stderr)
        return 2
    from diablo_drake.config import check_duration
    from diablo_drake.mujoco.crosscheck import (
        crosscheck,
        figure_path,
        format_markdown,
        format_report,
        resolve,
    )
    from diablo_drake.mujoco.model import MujocoContact
    from diablo_drake.scenarios.run import check_outputs

    duration = None if args.duration is None else check_duration(args.duration)
    resolve(args.scenario, duration)  # bad input before any run (and any folder made)
    contact = None
    if args.contact_time_constant is not None:
        tc = args.contact_time_constant
        if not (math.isfinite(tc) and 0.002 <= tc <= 1.0):
            raise ConfigError(f"--contact-time-constant={tc}: allowed range [0.002, 1] s "
                              "(MuJoCo needs at least two time steps)")
        contact = MujocoContact(contact_solref=(tc, 1.0))
    plot = figure_path(args.scenario, args.plot, json_output=args.json)
    if plot is not None:
        check_outputs({"--plot": plot})
    report = crosscheck(args.scenario, duration=duration, plot=plot, contact=contact)
    if args.json:
        print(json.dumps(report))
    elif args.markdown:
        print(format_markdown(report))
    else:
        print(format_report(report))
    sys.stdout.flush()
    return 0
