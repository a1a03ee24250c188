"""Run a scenario through the whole diagram: ``diablo-drake simulate``.

:func:`run_scenario` builds the diagram of a :class:`~diablo_drake.scenarios.config.Scenario`,
starts it at rest in the initial pose (noise seeded by the scenario's seed), simulates,
and returns a :class:`SimulationResult`: the four logs, the true quantities evaluated from
the logged plant state and the metrics (:mod:`diablo_drake.scenarios.metrics`). If the
simulator throws (e.g. the contact solver fails after a fall) the run stops there and is
reported as fallen at that time; any other exception is a software error and raises.

Writing the outputs: :func:`write_csv` (the log), :func:`format_summary` (the human
summary), :func:`json_safe` (no NaN in JSON), :func:`check_outputs` (the output paths, before
the run). The subcommand itself is :mod:`diablo_drake.cli.simulate`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from diablo_drake.scenarios.config import (
    Scenario,
    check_duration,
    to_diagram_config,
)
from diablo_drake.simulation import DiabloSimulation, Log, SimulationResult  # noqa: F401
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
    if m.get("max_winding_c_any") is not None:
        limit = m["time_to_thermal_limit_s"]
        lines.append(
            f"  motors     hottest winding {m['max_winding_c_any']:.1f} C (limit "
            f"{m['thermal_limit_c']:.0f} C" + ("" if limit is None else
                                                f", reached at {limit:.1f} s") + ")"
            + ("" if m.get("electrical_energy_j") is None else
               f"; energy {m['electrical_energy_j']:.0f} J, mean bus current "
               f"{m['mean_bus_current_a']:.2f} A"))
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
