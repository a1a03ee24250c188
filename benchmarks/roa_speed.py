"""`diablo-drake roa` per leg length: the original path against the fast one, in one run.

    .venv/bin/python benchmarks/roa_speed.py [--leg-length 0.2] [--new-only] [--workers 2]

Prints the machine load (``uptime``), each path's phases (wall and CPU seconds: the model,
the SOS ceiling, each SOS step, each simulated range) and the result figures side by side
(they should be equal: the fast path visits the same bisection points). The original path
(``roa_report(fast=False)``: single SOS program, floor first, a fresh 2.5 s diagram run per
bisection point, serial) takes about 2.5 minutes on 2 cores. No assertions: a measurement.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time

FIGURES = ("rho", "rho_unsaturated", "rho_unsaturated_sos", "certified_pendulum_rad",
           "certified_half_width_rad", "simulated_pendulum_rad",
           "simulated_pendulum_with_pitch_rad", "simulated_pendulum_no_supervisor_rad")


def load() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "load average: {:.2f}, {:.2f}, {:.2f}".format(*os.getloadavg())


def run(leg: float, fast: bool, workers: int) -> dict:
    from diablo_drake.analysis import roa

    print(f"-- {'fast' if fast else 'original'} path, leg {leg} m ({load()})", flush=True)
    t0, c0 = time.perf_counter(), time.process_time()
    row = roa.roa_report(leg, fast=fast, workers=workers)
    row["bench_wall_s"] = time.perf_counter() - t0
    row["bench_cpu_main_s"] = time.process_time() - c0
    print(f"   wall {row['bench_wall_s']:.1f} s ({load()})")
    for name, t in row["certify_phases_s"].items():
        print(f"   certify  {name:<22} {t:7.2f} s wall")
    for name, t in row["phases"].items():
        print(f"   task     {name:<38} {t['wall_s']:7.2f} s wall {t['cpu_s']:7.2f} s CPU")
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--leg-length", type=float, default=0.20)
    ap.add_argument("--new-only", action="store_true", help="skip the original path")
    ap.add_argument("--workers", type=int, default=2, help="processes of the fast path")
    ap.add_argument("--json", help="write both rows to this file")
    args = ap.parse_args(argv)
    rows = {}
    if not args.new_only:
        rows["original"] = run(args.leg_length, False, 1)
    rows["fast"] = run(args.leg_length, True, args.workers)
    if "original" in rows:
        print("-- result figures: original | fast")
        for k in FIGURES:
            a, b = rows["original"][k], rows["fast"][k]
            print(f"   {k:<40} {json.dumps(a):<44} {json.dumps(b)}"
                  f"{'' if a == b else '   DIFFERENT'}")
        print(f"-- wall: original {rows['original']['bench_wall_s']:.1f} s, fast "
              f"{rows['fast']['bench_wall_s']:.1f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
