"""The same robot and the same control laws on Drake and on MuJoCo, side by side.

    python examples/crosscheck.py                    # yaw-turn, 4 s -> out/crosscheck.png
    python examples/crosscheck.py balance --duration 5
    python examples/crosscheck.py --quick            # balance, 1.5 s (what the tests run)

Needs the optional extra: ``pip install 'diablo-drake[mujoco]'``. docs/crosscheck.md has the
full comparison and what differs between the engines.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from diablo_drake import load_config
from diablo_drake.mujoco import MujocoLoop, crosscheck, format_report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="yaw-turn",
                        help="a built-in scenario the MuJoCo loop can run (default yaw-turn)")
    parser.add_argument("--duration", type=float, default=4.0, help="seconds (default 4)")
    parser.add_argument("--quick", action="store_true", help="balance, 1.5 s")
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    args = parser.parse_args(argv)
    scenario, duration = ("balance", 1.5) if args.quick else (args.scenario, args.duration)
    args.out.mkdir(parents=True, exist_ok=True)

    # Both engines, every metric with its difference and the tolerance it is held to.
    report = crosscheck(scenario, duration=duration, plot=args.out / "crosscheck.png")
    print(format_report(report))
    rtf = report["realtime_factor"]
    print(f"{scenario}: within tolerance: {report['within_tolerance']}; real-time factor "
          f"Drake {rtf['drake']:.2f}, MuJoCo {rtf['mujoco']:.2f}; plot: {report['plot']}")

    # The MuJoCo loop on its own, on a config of yours: the laws are the objects the Drake
    # diagram wraps, so a changed gain changes both engines alike.
    config = load_config(scenario, overrides={"controllers": {"yaw": {"gain_scale": 0.5}}},
                         warn=False)
    result = MujocoLoop(config).run(duration)
    print(f"MuJoCo alone, yaw gain x0.5: fell {result.fell}, max |pitch| "
          f"{result.metrics['max_abs_pitch_rad']:.4f} rad, {len(result.times)} samples")
    return 1 if report["fell"]["drake"] or report["fell"]["mujoco"] or result.fell else 0


if __name__ == "__main__":
    raise SystemExit(main())
