"""Simulate a scenario on the 3D diagram, plot it and print a few metrics.

    python examples/simulate_and_plot.py                 # yaw-turn, 3 s -> out/yaw-turn.png
    python examples/simulate_and_plot.py balance --duration 5 --out results
    python examples/simulate_and_plot.py --quick         # 1.5 s (what the tests run)

Any built-in scenario (``diablo-drake scenarios``) or a YAML file works; ``--set`` style
overrides are a nested dict in Python (see ``load_config``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from diablo_drake import DiabloSimulation, load_config
from diablo_drake.scenarios.plot import plot_result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="yaw-turn",
                        help="built-in scenario name or YAML path (default yaw-turn)")
    parser.add_argument("--duration", type=float, default=3.0, help="seconds (default 3)")
    parser.add_argument("--quick", action="store_true", help="a 1.5 s run")
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    args = parser.parse_args(argv)
    duration = 1.5 if args.quick else args.duration

    # Half the yaw controller's gain, as in the README's quick start: any config field can
    # be overridden by a nested dict.
    config = load_config(args.scenario,
                         overrides={"controllers": {"yaw": {"gain_scale": 0.5}}})
    sim = DiabloSimulation(config)
    print(f"built {sim.built!r} in {sim.build_time_s:.1f} s")
    result = sim.run(duration)
    print(result)

    m = result.metrics
    for key in ("fell", "max_abs_pitch_rad", "max_abs_pendulum_rad", "speed_rmse_mps",
                "yaw_rate_rmse_radps", "max_abs_wheel_torque_nm", "realtime_factor"):
        value = m[key]
        print(f"  {key:28s} {value:.4f}" if isinstance(value, float) else
              f"  {key:28s} {value}")
    cols = result.columns()
    print(f"  {len(cols['t'])} samples; final speed {cols['speed_mps'][-1]:+.3f} m/s, "
          f"final yaw rate {cols['yaw_rate_radps'][-1]:+.3f} rad/s")

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{config.name}.png"
    fig = plot_result(result, path)  # returns the Figure; writes it when given a path
    print(f"wrote plot: {path} ({len(fig.axes)} axes)")
    return 1 if result.fell else 0


if __name__ == "__main__":
    raise SystemExit(main())
