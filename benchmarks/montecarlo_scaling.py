"""Monte Carlo throughput: ``diablo-drake montecarlo balance --duration 5`` on 1 and 2 local
workers (a ``LocalCluster``) and on a local multi-process cluster of ``--cluster-workers``
single-threaded workers reached with ``--scheduler`` (``dask scheduler`` and ``dask worker``
started here, as a user would on a cluster). Each campaign is one CLI process, timed from
its start to its end (start-up included); runs per minute and the time 1000 runs would take
at that rate.

    .venv/bin/python benchmarks/montecarlo_scaling.py [--n 40] [--cluster-workers 4]

Writes ``benchmarks/montecarlo_scaling.json``. Outside the test suite; no timing asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def campaign(n: int, duration_s: float, out: Path, *, workers=None, scheduler=None) -> float:
    """Wall seconds of one ``montecarlo`` CLI campaign of ``n`` runs."""
    args = [str(BIN / "diablo-drake"), "montecarlo", "balance", "--n", str(n), "--duration",
            str(duration_s), "--quiet", "--out", str(out)]
    args += ["--workers", str(workers)] if scheduler is None else ["--scheduler", scheduler]
    t0 = time.perf_counter()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def cluster_campaign(n: int, duration_s: float, out: Path, n_workers: int) -> float:
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    scheduler = subprocess.Popen([str(BIN / "dask"), "scheduler", "--port", str(port),
                                  "--no-dashboard"], **quiet)
    workers = subprocess.Popen([str(BIN / "dask"), "worker", address, "--nworkers",
                                str(n_workers), "--nthreads", "1", "--no-dashboard"],
                               **quiet)
    try:
        time.sleep(5.0)  # the workers join (the campaign also waits for one)
        return campaign(n, duration_s, out, scheduler=address)
    finally:
        for process in (workers, scheduler):
            process.terminate()
        for process in (workers, scheduler):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=40, help="runs per campaign")
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--cluster-workers", type=int, default=4)
    parser.add_argument("--out", type=Path, default=HERE / "montecarlo_scaling.json")
    args = parser.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="mc_scaling_"))
    walls = {}
    try:
        walls["1 local worker"] = campaign(args.n, args.duration, tmp / "w1", workers=1)
        walls["2 local workers"] = campaign(args.n, args.duration, tmp / "w2", workers=2)
        walls[f"{args.cluster_workers}-worker cluster, --scheduler"] = cluster_campaign(
            args.n, args.duration, tmp / "cluster", args.cluster_workers)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rates = {k: 60.0 * args.n / w for k, w in walls.items()}
    result = {"n": args.n, "duration_s": args.duration, "cores": os.cpu_count(),
              "load": os.getloadavg(), "wall_s": walls, "runs_per_min": rates,
              "minutes_for_1000_runs": {k: 1000.0 / r for k, r in rates.items()},
              "scaling_over_1_worker": {k: r / rates["1 local worker"] for k, r in rates.items()}}
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    for k in walls:
        print(f"{k}: {args.n} runs x {args.duration:g} s in {walls[k]:.1f} s, "
              f"{rates[k]:.1f} runs/min ({result['scaling_over_1_worker'][k]:.2f}x one worker), "
              f"1000 runs in {result['minutes_for_1000_runs'][k]:.1f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
