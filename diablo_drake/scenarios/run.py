"""Run a scenario through the whole diagram: ``diablo-drake simulate``.

:func:`run_scenario` builds the diagram of a :class:`~diablo_drake.scenarios.config.Scenario`,
starts it at rest in the initial pose (noise seeded by the scenario's seed), simulates,
and returns a :class:`SimulationResult`: the four logs, the true quantities evaluated from
the logged plant state and the metrics (:mod:`diablo_drake.scenarios.metrics`). If the
simulator throws (e.g. the contact solver fails after a fall) the run stops there and is
reported as fallen at that time.

:func:`cli_simulate` is the subcommand: a short human summary, or ``--json`` one object on
stdout; ``--log`` CSV, ``--plot`` PNG, ``--html`` Meshcat replay. Exit code 0 for a run that
completed (fallen or not: ``fell`` says which), 2 for bad input (one line on stderr).
"""

from __future__ import annotations

import dataclasses as dc
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from diablo_drake.scenarios import metrics as mx
from diablo_drake.scenarios.config import (
    Scenario,
    ScenarioWarning,
    check_duration,
    load_scenario,
    to_diagram_config,
)
from diablo_drake.yaml_io import ConfigError


@dc.dataclass
class Log:
    times: np.ndarray  # (N,) s
    data: np.ndarray  # (signals, N)


@dc.dataclass
class SimulationResult:
    scenario: Scenario
    metrics: dict
    logs: dict  # "state", "torque", "estimate", "command" -> Log (same sample times)
    truth: dict  # name -> (N,) array, see metrics.TruthEvaluator.evaluate
    wall_time_s: float  # simulation only (Simulator.AdvanceTo)
    duration_s: float  # requested
    failure: tuple | None = None  # (time s, one-line message) if the simulator threw

    @property
    def times(self) -> np.ndarray:
        return self.logs["state"].times

    def columns(self) -> dict:
        """The ``--log`` CSV columns (``safe_mode``: the supervisor's mode, 0 or 1)."""
        cols = mx.log_columns(self.times, self.truth, self.logs["torque"].data,
                              self.logs["estimate"].data, self.logs["command"].data)
        if "supervisor" in self.logs:
            cols["safe_mode"] = self.logs["supervisor"].data[0]
        if "mode" in self.logs:  # control/modes.py MODES code, and the jump's phase
            cols["mode"] = self.logs["mode"].data[0]
            cols["mode_phase"] = self.logs["mode"].data[1]
        return cols


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return f"{type(err).__name__}: {text}"[:300]


def run_scenario(scenario: Scenario, *, duration: float | None = None,
                 html: str | Path | None = None,
                 config_overrides: dict | None = None) -> SimulationResult:
    """Simulate ``scenario`` for ``duration`` (default ``scenario.duration_s``) seconds.

    ``config_overrides``: :class:`~diablo_drake.diagram.DiagramConfig` fields replaced after
    the scenario's (the Monte Carlo's drawn robot, sensors and pushes)."""
    from pydrake.common import RandomGenerator
    from pydrake.systems.analysis import Simulator

    from diablo_drake.diagram import build_diablo_diagram, prime
    from diablo_drake.model import robot

    end = scenario.duration_s if duration is None else check_duration(duration)
    config = to_diagram_config(scenario, end)
    if config_overrides:
        config = dc.replace(config, **config_overrides)
    t0 = time.perf_counter()
    built = build_diablo_diagram(config)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    built.diagram.SetRandomContext(context, RandomGenerator(int(scenario.seed)))
    plant_context = built.plant.GetMyMutableContextFromRoot(context)
    ini = scenario.initial
    if ini.pose == "crawl":
        robot.crawling_state(built.plant, plant_context, built.robot)
    else:
        robot.standing_state(built.plant, plant_context, built.robot,
                             leg_length_m=ini.leg_length_m, pendulum_rad=ini.pendulum_rad,
                             pitch_rad=ini.pitch_rad)
    prime(built, context)
    simulator.Initialize()
    build_time = time.perf_counter() - t0
    failure = None
    t0 = time.perf_counter()
    try:
        simulator.AdvanceTo(end)
    except (Exception, SystemExit) as err:  # Drake reports some failures as SystemExit
        failure = (float(context.get_time()), _one_line(err))
    wall = time.perf_counter() - t0

    logs = {}
    for name, logger in built.loggers.items():
        log = logger.FindLog(context)
        logs[name] = Log(np.array(log.sample_times()), np.array(log.data()))
    n = min(len(log.times) for log in logs.values())
    for name, log in logs.items():
        logs[name] = Log(log.times[:n], log.data[:, :n])
    truth = mx.TruthEvaluator(built.plant, built.scene_graph, built.robot,
                             config.terrain).evaluate(logs["state"].data)
    metrics = mx.compute_metrics(
        scenario.name, logs["state"].times, truth, logs["torque"].data,
        logs["estimate"].data, logs["command"].data, duration_s=end, wall_time_s=wall,
        failure=failure, build_time_s=build_time,
        status=logs["supervisor"].data if "supervisor" in logs else None)
    result = SimulationResult(scenario, metrics, logs, truth, wall, end, failure)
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


def _finite(value):
    """JSON has no NaN or infinity: those become null."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def _check_output(flag: str, path: str | None) -> None:
    if path is None:
        return
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise ConfigError(f"{flag}={path}: the directory {parent} does not exist")


def cli_simulate(args) -> int:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScenarioWarning)
        scenario = load_scenario(args.scenario)
    for w in caught:
        print(f"diablo-drake simulate: warning: {w.message}", file=sys.stderr)
    duration = None if args.duration is None else check_duration(args.duration)
    for flag in ("log", "plot", "html"):
        _check_output(f"--{flag}", getattr(args, flag))
    result = run_scenario(scenario, duration=duration, html=args.html)
    written = {}
    if args.html:
        written["html"] = str(args.html)
    if args.log:
        write_csv(result, args.log)
        written["log"] = str(args.log)
    if args.plot:
        from diablo_drake.scenarios.plot import plot_result

        plot_result(result, args.plot)
        written["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(_finite(dict(result.metrics, outputs=written))))
    else:
        print(format_summary(result.metrics))
    out = sys.stderr if args.json else sys.stdout
    for kind, path in written.items():
        print(f"wrote {kind}: {path}", file=out)
    return 0
