"""A small Monte Carlo campaign on a dask ``LocalCluster``, read back as a table.

Each run is one seed; the seed draws the robot's and sensors' variations (head mass and
CoM, tyre friction, IMU noise and biases, sensor delay, motor strength, one push) and seeds
the noise. The rows go to ``OUT/montecarlo.csv`` and are read back with pandas when it is
installed (``pip install 'diablo-drake[dataframe]'``), else as csv rows.

    python examples/monte_carlo.py [--n 4] [--duration 2] [--workers 2] [--out out]
    python examples/monte_carlo.py --quick        # 2 runs of 1 s
(needs the ``montecarlo`` extra: ``pip install 'diablo-drake[montecarlo]'``)
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from diablo_drake import load_config
from diablo_drake.analysis.montecarlo import format_summary, run_campaign, write_table

SHOWN = ["seed", "head_mass_scale", "wheel_friction", "sensor_delay_s", "push_fx_n",
         "push_fy_n", "fell", "max_abs_pitch_rad", "max_abs_pendulum_rad", "success"]


def read_table(path: Path):
    """The table as a pandas DataFrame, or as a list of dicts (csv rows) without pandas."""
    try:
        import pandas as pd
    except ImportError:
        with path.open(newline="") as f:
            return list(csv.DictReader(f))
    return pd.read_csv(path)


def show(table) -> str:
    if isinstance(table, list):  # csv rows: every cell a string
        def cell(text):
            try:
                return f"{float(text):.4g}"
            except ValueError:
                return text

        cells = [[cell(row[c]) for c in SHOWN] for row in table]
        widths = [max(len(c), *(len(r[k]) for r in cells)) for k, c in enumerate(SHOWN)]
        return "\n".join(" ".join(f"{v:>{w}s}" for v, w in zip(r, widths, strict=True))
                         for r in [SHOWN, *cells])
    return table[SHOWN].to_string(index=False, float_format=lambda v: f"{v:.4g}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="balance")
    parser.add_argument("--n", type=int, default=4, help="runs (default 4)")
    parser.add_argument("--duration", type=float, default=2.0, help="s per run (default 2)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--quick", action="store_true", help="2 runs of 1 s")
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    args = parser.parse_args(argv)
    n, duration = (2, 1.0) if args.quick else (args.n, args.duration)

    scenario = load_config(args.scenario, warn=False)
    print(f"campaign: {n} runs of {scenario.name!r}, {duration:g} s each, "
          f"on a LocalCluster of {args.workers} workers")
    rows, summary = run_campaign(scenario, n, duration_s=duration, workers=args.workers)
    print(format_summary(summary, rows))

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "montecarlo.csv"
    write_table(rows, path)
    (args.out / "montecarlo.csv.summary.json").write_text(json.dumps(summary, indent=2))
    table = read_table(path)
    kind = "csv rows" if isinstance(table, list) else type(table).__name__
    print(f"wrote table: {path}; read back as {kind}, {len(table)} rows:")
    print(show(table))
    return 1 if summary["errors"] else 0


if __name__ == "__main__":  # the guard dask's worker processes need
    raise SystemExit(main())
