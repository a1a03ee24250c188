"""The obstacle map: step height 2-8 cm x approach speed 0.3-1.5 m/s x three start distances,
no jump command (:mod:`diablo_drake.analysis.obstacle_map`).

Writes ``docs/reproduction/obstacle_map.png`` and the rows as ``obstacle_map.csv`` and
``obstacle_map.json`` next to it (``--out DIR`` elsewhere), and prints the table.

Run: ``.venv/bin/python scripts/obstacle_map.py`` (84 runs; ``--heights 0.08`` for the 8 cm
row alone).
"""

import argparse
import csv
import json
import sys
import time
import warnings
from pathlib import Path

from diablo_drake.analysis.obstacle_map import (
    HEIGHTS_M,
    SPEEDS_MPS,
    STARTS_M,
    obstacle_map,
    plot_obstacle_map,
)

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = ("height_m", "start_x_m", "speed_mps", "outcome", "impacts", "first_impact_s",
           "slip_after_impacts_mps", "max_slip_mps", "fell_time_s", "safe_mode_reason",
           "max_abs_pendulum_rad")


def _floats(text):
    return tuple(float(v) for v in text.split(","))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "reproduction"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=None, help="default: the scenario's")
    parser.add_argument("--heights", type=_floats, default=HEIGHTS_M, metavar="H,H,...")
    parser.add_argument("--speeds", type=_floats, default=SPEEDS_MPS, metavar="V,V,...")
    parser.add_argument("--starts", type=_floats, default=STARTS_M, metavar="X,X,...")
    parser.add_argument("--from-json", default=None,
                        help="redraw from the rows of an earlier obstacle_map.json")
    args = parser.parse_args(argv)
    out = Path(args.out)
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()

    def progress(row):
        print(f"  {100 * row['height_m']:.0f} cm at {row['start_x_m']:.1f} m, "
              f"{row['speed_mps']:.1f} m/s: {row['outcome']} "
              f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)

    if args.from_json:
        rows = json.loads(Path(args.from_json).read_text())["rows"]
    else:
        rows = obstacle_map(args.heights, args.speeds, args.starts, workers=args.workers,
                            seed=args.seed, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    plot_obstacle_map(rows, out / "obstacle_map.png")
    with open(out / "obstacle_map.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "obstacle_map.json").write_text(json.dumps({"rows": rows}, indent=1) + "\n")
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for r in rows:
        cells = [r[c] if not isinstance(r[c], float) else f"{r[c]:.3f}" for c in COLUMNS]
        print("| " + " | ".join(str(c) for c in cells) + " |")
    print(f"wrote {out}/obstacle_map.{{png,csv,json}} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
