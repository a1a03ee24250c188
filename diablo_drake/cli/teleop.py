"""``diablo-drake teleop``: Meshcat with buttons, keys and sliders driving the robot live
(:mod:`diablo_drake.teleop`); Ctrl-C to quit."""

from __future__ import annotations

import sys
import warnings

from diablo_drake.cli.options import (
    add_subcommand,
    check_realtime_rate,
    config_flags,
    config_from_args,
)


def add_parser(sub) -> None:
    teleop = add_subcommand(sub, "teleop", "drive the robot live in Meshcat (buttons, keys "
                                           "and sliders)")
    teleop.add_argument("scenario", nargs="?", default="balance",
                        help="the robot and world of this scenario (default balance; its "
                             "commands are replaced by yours)")
    teleop.add_argument("--realtime-rate", type=float, default=None, metavar="R",
                        help="run at most R times real time (default 1.0)")
    teleop.add_argument("--duration", type=float, default=None, metavar="S",
                        help="stop after S simulated seconds (default: at Ctrl-C)")
    config_flags(teleop)
    teleop.set_defaults(func=run)


def run(args) -> int:
    from diablo_drake.config import ScenarioWarning, check_duration
    from diablo_drake.teleop import KEYS, Teleop
    from diablo_drake.viewer import make_meshcat

    config = config_from_args(args, "teleop")
    rate = 1.0 if args.realtime_rate is None else args.realtime_rate
    check_realtime_rate(rate)
    if args.duration is not None:
        check_duration(args.duration)
    meshcat = make_meshcat()
    teleop = Teleop(config, meshcat=meshcat)
    teleop.add_controls()
    keys = ", ".join(f"{'Space' if k == ' ' else k.upper()} {label}"
                     for k, (label, _) in KEYS.items())
    print(f"diablo-drake teleop: open {meshcat.web_url()} (buttons and sliders under Open "
          f"Controls; keys with the page focused: "
          f"{keys}); Ctrl-C to quit", file=sys.stderr)
    with warnings.catch_warnings():
        warnings.simplefilter("always", ScenarioWarning)
        warnings.showwarning = (lambda message, *a, **k:  # one line per clamp
                                print(f"diablo-drake teleop: warning: {message}",
                                      file=sys.stderr))
        teleop.run(args.duration, realtime_rate=rate)
    print(f"diablo-drake teleop: stopped at t = {teleop.sim.context.get_time():.2f} s "
          f"({teleop.status_line()})", file=sys.stderr)
    return 0
