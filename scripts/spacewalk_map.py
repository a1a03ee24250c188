"""The spacewalk's frequency x speed map: split-wave frequency 0.2 .. 1.0 Hz x
speed 1.0, 1.5, 2.0 m/s, with the heading held and with the head counter-yawing
(:mod:`diablo_drake.analysis.spacewalk_map`).

Writes ``docs/reproduction/spacewalk_map.png`` and the rows as ``spacewalk_map.csv`` and
``spacewalk_map.json`` next to it (``--out DIR`` elsewhere), and prints the table and the
highest frequency that completes at 2 m/s with margin.

Run: ``.venv/bin/python scripts/spacewalk_map.py`` (30 runs, about 6 minutes on 2 cores).
"""

import argparse
import csv
import json
import sys
import time
import warnings
from pathlib import Path

from diablo_drake.analysis.spacewalk_map import (
    FREQUENCIES_HZ,
    MARGIN,
    SPEEDS_MPS,
    YAW_MODES,
    highest_passing_frequency,
    plot_spacewalk_map,
    spacewalk_map,
)

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = ("yaw_mode", "speed_mps", "frequency_hz", "outcome", "fell_time_s",
           "max_abs_split_rad", "max_speed_error_mps", "peak_wheel_motor_speed_ratio",
           "peak_wheel_ground_speed_ratio", "peak_wheel_motor_time_s", "first_no_load_time_s",
           "max_head_yaw_swing_rad")


def write_outputs(rows, out: Path) -> dict:
    """The PNG, CSV and JSON of ``rows`` in ``out``; returns the chosen frequencies."""
    out.mkdir(parents=True, exist_ok=True)
    plot_spacewalk_map(rows, out / "spacewalk_map.png")
    with open(out / "spacewalk_map.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    chosen = {
        "highest_passing_at_2mps_hz": {m: highest_passing_frequency(rows, 2.0, m)
                                       for m in YAW_MODES},
        "highest_passing_with_margin_at_2mps_hz": {
            m: highest_passing_frequency(rows, 2.0, m, **MARGIN) for m in YAW_MODES},
        "margin": MARGIN,
    }
    (out / "spacewalk_map.json").write_text(json.dumps({"rows": rows, **chosen}, indent=1)
                                            + "\n")
    return chosen


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "reproduction"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=None, help="default: the scenario's")
    parser.add_argument("--from-json", default=None,
                        help="redraw from the rows of an earlier spacewalk_map.json")
    args = parser.parse_args(argv)
    out = Path(args.out)
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()

    def progress(row):
        print(f"  {row['yaw_mode']:11s} {row['speed_mps']:.1f} m/s {row['frequency_hz']:.1f} Hz"
              f": {row['outcome']} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr,
              flush=True)

    if args.from_json:
        rows = json.loads(Path(args.from_json).read_text())["rows"]
    else:
        rows = spacewalk_map(FREQUENCIES_HZ, SPEEDS_MPS, YAW_MODES, workers=args.workers,
                             seed=args.seed, progress=progress)
    chosen = write_outputs(rows, out)
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for r in rows:
        cells = [r[c] if not isinstance(r[c], float) else f"{r[c]:.3f}" for c in COLUMNS]
        print("| " + " | ".join(str(c) for c in cells) + " |")
    for key in ("highest_passing_at_2mps_hz", "highest_passing_with_margin_at_2mps_hz"):
        print(f"{key}: {chosen[key]}")
    print(f"wrote {out}/spacewalk_map.{{png,csv,json}} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
