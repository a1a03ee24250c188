"""``diablo-drake simulate SCENARIO``: a short human summary, or ``--json`` one object on
stdout; ``--log`` CSV, ``--plot`` PNG, ``--html`` Meshcat replay. Exit code 0 for a run that
completed (fallen or not: ``fell`` says which), 2 for bad input (one line on stderr), 1 for a
software error (the traceback on stderr; with ``--json`` also ``{"error": ..., "fell": null}``).
"""

from __future__ import annotations

import json
import sys
import time
import traceback
from pathlib import Path

from diablo_drake.cli.options import (
    add_subcommand,
    check_realtime_rate,
    config_flags,
    config_from_args,
    duration_flag,
    quiet_flag,
    scenario_arg,
)
from diablo_drake.fields import check_number
from diablo_drake.params import MAX_DURATION_S
from diablo_drake.progress import progress_for


def add_parser(sub) -> None:
    simulate = add_subcommand(sub, "simulate", "simulate a scenario (built-in name or YAML)")
    scenario_arg(simulate)
    duration_flag(simulate)
    simulate.add_argument("--json", action="store_true", help="print the metrics as JSON")
    simulate.add_argument("--log", default=None, metavar="CSV", help="write a CSV log")
    simulate.add_argument("--plot", default=None, metavar="PNG", help="write a figure")
    simulate.add_argument("--html", default=None, metavar="HTML",
                          help="write a standalone Meshcat replay")
    quiet_flag(simulate)
    simulate.add_argument("--meshcat", action="store_true",
                          help="draw the run live in Meshcat (prints its URL), at real time, "
                               "with a camera following the robot; the run is recorded there")
    simulate.add_argument("--realtime-rate", type=float, default=None, metavar="R",
                          help="run at most R times real time (default 1.0 with --meshcat, "
                               "else as fast as possible)")
    simulate.add_argument("--hold", type=float, default=None, metavar="S",
                          help="with --meshcat: keep serving the page S seconds after the run "
                               "(default: until Enter when interactive, else 0)")
    config_flags(simulate)
    simulate.set_defaults(func=run)


def run(args) -> int:
    from diablo_drake.scenarios.config import check_duration
    from diablo_drake.scenarios.run import (
        check_outputs,
        format_summary,
        json_safe,
        run_scenario,
        write_csv,
    )
    from diablo_drake.simulation import _one_line

    scenario = config_from_args(args, "simulate")
    duration = None if args.duration is None else check_duration(args.duration)
    inputs = [p for p in (scenario.source, args.params) if p and Path(p).is_file()]
    check_outputs({f"--{flag}": getattr(args, flag) for flag in ("log", "plot", "html")},
                  inputs)
    meshcat = None
    if args.meshcat:
        from diablo_drake.viewer import make_meshcat

        meshcat = make_meshcat()  # prints its URL
    rate = args.realtime_rate
    if rate is not None:
        check_realtime_rate(rate)
    if args.hold is not None:  # before the run: it comes after it
        check_number("", "--hold", args.hold, 0.0, MAX_DURATION_S)
    end = scenario.duration_s if duration is None else duration
    try:  # a bar or lines on stderr, for runs that take more than 10 s of wall time
        with progress_for("simulate", total=end, unit="s", quiet=args.quiet,
                          after_s=10.0) as progress:
            result = run_scenario(scenario, duration=duration, meshcat=meshcat,
                                  progress=progress,
                                  realtime_rate=(1.0 if rate is None else rate) if meshcat
                                  else rate)
    except Exception as err:  # a software error: not a fall, not bad input
        traceback.print_exc(file=sys.stderr)
        if args.json:
            print(json.dumps({"scenario": scenario.name, "error": _one_line(err),
                              "fell": None}))
        return 1
    written, failed = {}, None
    try:  # checked before the run; should one fail now, --json still prints the metrics
        if args.html:
            from diablo_drake.scenarios.replay import write_html

            write_html(result, args.html)
            written["html"] = str(args.html)
        if args.log:
            write_csv(result, args.log)
            written["log"] = str(args.log)
        if args.plot:
            from diablo_drake.scenarios.plot import plot_result

            plot_result(result, args.plot)
            written["plot"] = str(args.plot)
    except OSError as err:
        failed = err
    if args.json:
        print(json.dumps(json_safe(dict(result.metrics, outputs=written,
                                      error=None if failed is None else _one_line(failed)))))
    else:
        print(format_summary(result.metrics))
    out = sys.stderr if args.json else sys.stdout
    for kind, path in written.items():
        print(f"wrote {kind}: {path}", file=out)
    if failed is not None:
        raise failed  # one line, exit code 2 (diablo_drake.cli.main)
    if meshcat is not None:
        hold(meshcat, args.hold)
    return 0


def hold(meshcat, hold_s: float | None) -> None:
    """Keep serving the Meshcat page (its recording can be scrubbed) for ``hold_s`` seconds,
    or until Enter or Ctrl-C when stdin is a terminal."""
    print(f"the run's recording is in the Meshcat page ({meshcat.web_url()}: Open Controls, "
          "Animations); ", end="", file=sys.stderr)
    try:
        if hold_s is None and sys.stdin.isatty():
            print("press Enter (or Ctrl-C) to quit", file=sys.stderr)
            input()
        elif hold_s:
            print(f"serving it for {hold_s:g} s (Ctrl-C to quit)", file=sys.stderr)
            time.sleep(hold_s)
        else:
            print("exiting (use --hold S to keep it)", file=sys.stderr)
    except (KeyboardInterrupt, EOFError):
        pass
