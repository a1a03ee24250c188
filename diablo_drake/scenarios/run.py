"""Run a scenario through the whole diagram: ``diablo-drake simulate``.

:func:`run_scenario` builds the diagram of a :class:`~diablo_drake.scenarios.config.Scenario`,
starts it at rest in the initial pose (noise seeded by the scenario's seed), simulates,
and returns a :class:`SimulationResult`: the four logs, the true quantities evaluated from
the logged plant state and the metrics (:mod:`diablo_drake.scenarios.metrics`). If the
simulator throws (e.g. the contact solver fails after a fall) the run stops there and is
reported as fallen at that time; any other exception is a software error and raises.

:func:`cli_simulate` is the subcommand: a short human summary, or ``--json`` one object on
stdout; ``--log`` CSV, ``--plot`` PNG, ``--html`` Meshcat replay. Exit code 0 for a run that
completed (fallen or not: ``fell`` says which), 2 for bad input (one line on stderr), 1 for a
software error (the traceback on stderr; with ``--json`` also ``{"error": ..., "fell": null}``).
"""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

from diablo_drake.scenarios.config import (
    Scenario,
    ScenarioWarning,
    check_duration,
    to_diagram_config,
)
from diablo_drake.simulation import DiabloSimulation, Log, SimulationResult, _one_line  # noqa: F401
from diablo_drake.yaml_io import ConfigError, check_output_file


def run_scenario(scenario: Scenario, *, duration: float | None = None,
                 html: str | Path | None = None,
                 config_overrides: dict | None = None, meshcat=None,
                 realtime_rate: float | None = None, progress=None) -> SimulationResult:
    """Simulate ``scenario`` for ``duration`` (default ``scenario.duration_s``) seconds.

    ``config_overrides``: a nested dict merged over the config (``load_config``'s
    ``overrides``: the Monte Carlo's drawn robot, sensors and pushes). With a ``meshcat`` the
    run is drawn live (at ``realtime_rate``, default as fast as possible) and recorded there.
    A software error raises; a solver failure after a fall is reported as a fall
    (``DiabloSimulation.run``).
    """
    end = (scenario.duration_s if duration is None
           else check_duration(duration, "run_scenario", "duration"))
    config = to_diagram_config(scenario, end)
    if config_overrides:
        config = config.replace(config_overrides)
    sim = DiabloSimulation(config, meshcat=meshcat)
    if realtime_rate is not None:
        sim.set_realtime_rate(realtime_rate)
    if meshcat is not None:
        sim.start_recording()
    result = sim.run(end, progress=progress)
    if meshcat is not None:
        sim.publish_recording()
    if html is not None:
        from diablo_drake.scenarios.replay import write_html

        write_html(result, html)
    return result


def write_csv(result: SimulationResult, path: str | Path) -> None:
    cols = result.columns()
    table = np.column_stack([np.asarray(v, dtype=float) for v in cols.values()])
    np.savetxt(path, table, delimiter=",", header=",".join(cols), comments="", fmt="%.9g")


def format_summary(m: dict) -> str:
    def f(v, spec=".4f"):
        return "n/a" if v is None else format(v, spec)

    state = (f"FELL at t={m['fell_time_s']:.3f} s ({m['fell_reason']})" if m["fell"]
             else "did not fall")
    lines = [
        f"scenario {m['scenario']}: {m['simulated_s']:.2f} of {m['duration_s']:.2f} s "
        f"simulated in {m['wall_time_s']:.2f} s ({f(m['realtime_factor'], '.2f')}x real "
        f"time); {state}",
        f"  pitch      max |.| {f(m['max_abs_pitch_rad'])} rad, max |error vs command| "
        f"{f(m['max_abs_pitch_error_rad'])} rad",
        f"  pendulum   max |.| {f(m['max_abs_pendulum_rad'])} rad, final "
        f"{f(m['final_pendulum_rad'], '+.4f')} rad, deviation over the last 1 s "
        f"{f(m['settled_pendulum_deviation_rad'])} rad",
        f"  roll       max |.| {f(m['max_abs_roll_rad'])} rad, variation "
        f"{f(m['roll_variation_rad'])} rad; split max |.| {f(m['max_abs_split_rad'])} rad",
        f"  speed      rmse {f(m['speed_rmse_mps'])} m/s, max |.| {f(m['max_speed_mps'])} m/s; "
        f"yaw rate rmse {f(m['yaw_rate_rmse_radps'])} rad/s",
        f"  torque     max |wheel| {f(m['max_abs_wheel_torque_nm'], '.2f')} N m, max "
        f"|hip, knee| {f(m['max_abs_joint_torque_nm'], '.2f')} N m",
        f"  estimator  max |error| after {f(m['estimation_window_start_s'], '.1f')} s: pitch "
        f"{f(m['max_estimation_error_pitch_rad'])} rad, pendulum "
        f"{f(m['max_estimation_error_pendulum_rad'])} rad",
        f"  loops      max closure error {f(m['max_loop_closure_error_m'], '.2e')} m",
    ]
    if m.get("safe_mode_entered"):
        lines.append(f"  supervisor safe mode at t={m['safe_mode_time_s']:.3f} s "
                     f"({m['safe_mode_reason']})")
    if m.get("simulator_error"):
        lines.append(f"  simulator  {m['simulator_error']}")
    return "\n".join(lines)


def json_safe(value):
    """JSON has no NaN or infinity: those become null."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def check_outputs(outputs: dict, inputs=()) -> None:
    """:func:`~diablo_drake.yaml_io.check_output_file` of each ``{flag: path}``, and no two
    the same file."""
    seen = {}
    for flag, path in outputs.items():
        if path is None:
            continue
        check_output_file(flag, path, inputs)
        key = Path(path).resolve()
        if key in seen:
            raise ConfigError(f"{flag}={path}: also given to {seen[key]}; each output needs "
                              "its own file")
        seen[key] = flag
    plot = outputs.get("--plot")
    if plot is not None:
        _check_plot_format(plot)


def _check_plot_format(path: str) -> None:
    """The --plot file's extension is one matplotlib writes (none: PNG)."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if not suffix:
        return
    from matplotlib.figure import Figure

    formats = Figure().canvas.get_supported_filetypes()
    if suffix not in formats:
        raise ConfigError(f"--plot={path}: unknown figure format .{suffix}; allowed "
                          f"{', '.join('.' + f for f in sorted(formats))}")


def config_from_args(args, command: str):
    """The config of a subcommand's SCENARIO, ``--params YAML`` and ``--set KEY=VALUE``
    (in that order, each merged over the last), with its warnings on stderr."""
    from diablo_drake.config import load_config, merge, parse_set

    overrides = {}
    params = getattr(args, "params", None)
    if params:
        from diablo_drake.config import _read_yaml

        data = _read_yaml(Path(params))
        if not isinstance(data, dict):
            raise ConfigError(f"--params {params}: expected a mapping of DiabloConfig's "
                              "fields")
        overrides = data
    overrides = merge(overrides, parse_set(getattr(args, "set", None)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScenarioWarning)
        config = load_config(getattr(args, "scenario", None) or "balance", overrides or None)
    for w in caught:
        print(f"diablo-drake {command}: warning: {w.message}", file=sys.stderr)
    return config


def cli_simulate(args) -> int:
    scenario = config_from_args(args, "simulate")
    duration = None if args.duration is None else check_duration(args.duration)
    inputs = [p for p in (scenario.source, getattr(args, "params", None))
              if p and Path(p).is_file()]
    check_outputs({f"--{flag}": getattr(args, flag) for flag in ("log", "plot", "html")},
                  inputs)
    meshcat = None
    if getattr(args, "meshcat", False):
        from diablo_drake.viewer import make_meshcat

        meshcat = make_meshcat()  # prints its URL
    rate = getattr(args, "realtime_rate", None)
    if rate is not None and not (rate >= 0.0 and math.isfinite(rate)):
        raise ConfigError(f"--realtime-rate={rate}: must be finite and >= 0")
    from diablo_drake.progress import progress_for

    end = scenario.duration_s if duration is None else duration
    try:  # a bar or lines on stderr, for runs that take more than 10 s of wall time
        with progress_for("simulate", total=end, unit="s",
                          quiet=getattr(args, "quiet", False), after_s=10.0) as progress:
            result = run_scenario(scenario, duration=duration, html=args.html,
                                  meshcat=meshcat, progress=progress,
                                  realtime_rate=(1.0 if rate is None else rate) if meshcat
                                  else rate)
    except Exception as err:  # a software error: not a fall, not bad input
        import traceback

        traceback.print_exc(file=sys.stderr)
        if args.json:
            print(json.dumps({"scenario": scenario.name, "error": _one_line(err),
                              "fell": None}))
        return 1
    written, failed = {}, None
    if args.html:
        written["html"] = str(args.html)
    try:  # checked before the run; should one fail now, --json still prints the metrics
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
        raise failed  # one line, exit code 2 (cli.main)
    if meshcat is not None:
        _hold(meshcat, getattr(args, "hold", None))
    return 0


def _hold(meshcat, hold_s: float | None) -> None:
    """Keep serving the Meshcat page (its recording can be scrubbed) for ``hold_s`` seconds,
    or until Enter or Ctrl-C when stdin is a terminal."""
    import time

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
