"""Teleop and the live view at real-time rate 1: how much of the 1 ms budget a tick takes.

``diablo-drake teleop``'s loop (``Teleop.run``: the TeleopSource, the whole diagram, a
``MeshcatVisualizer`` and the contact arrows, Meshcat polled every 50 ms, the status twice a
second) on a local Meshcat server with no browser attached, paced at real-time rate 1 for
``--duration`` s, after a 1 s warm-up. The figure is the process's CPU time per simulated
millisecond (the controller, the plant, the visualiser's messages and Meshcat's server
threads; the rest of each millisecond is sleep), beside the same loop without Meshcat, and
(unpaced, no Meshcat) the teleop loop beside the ``balance`` closed loop in one process.
A browser drawing the page on the same cores would add its own load (docs/performance.md).

    .venv/bin/python benchmarks/live_view.py [--duration 10] [--repeat 3]

Writes ``benchmarks/live_view.json``. Outside the test suite; no timing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def cpu_per_tick_us(duration_s: float, meshcat: bool) -> tuple[float, float]:
    """(CPU µs per 1 ms tick, the real-time factor reached) of teleop at rate 1."""
    from diablo_drake.teleop import Teleop

    server = None
    if meshcat:
        from pydrake.geometry import Meshcat

        server = Meshcat()
    teleop = Teleop("balance", meshcat=server)
    teleop.run(1.0, realtime_rate=1.0)  # warm-up: the first publishes, the controls
    t_sim, c0, w0 = teleop.sim.context.get_time(), time.process_time(), time.perf_counter()
    teleop.run(duration_s, realtime_rate=1.0)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    ticks = (teleop.sim.context.get_time() - t_sim) / teleop.sim.config.dt_s
    return 1e6 * cpu / ticks, (teleop.sim.context.get_time() - t_sim) / wall


def unpaced_us(duration_s: float) -> dict:
    """CPU µs per tick, unpaced (real-time rate 0) and without Meshcat, of the teleop loop
    and of the ``balance`` closed loop in the same process: what the teleop tick costs beyond
    the closed loop's."""
    from diablo_drake.simulation import DiabloSimulation
    from diablo_drake.teleop import Teleop

    teleop = Teleop("balance")
    teleop.run(0.5, realtime_rate=0.0)
    c0 = time.process_time()
    teleop.run(duration_s, realtime_rate=0.0)
    out = {"teleop": 1e6 * (time.process_time() - c0) / (duration_s / teleop.sim.config.dt_s)}
    sim = DiabloSimulation("balance")
    sim.simulator.AdvanceTo(0.5)
    c0 = time.process_time()
    sim.simulator.AdvanceTo(0.5 + duration_s)
    out["balance"] = 1e6 * (time.process_time() - c0) / (duration_s / sim.config.dt_s)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", type=Path, default=HERE / "live_view.json")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    import run

    run.quiet()
    samples = {"meshcat": [], "no_meshcat": []}
    rates = {"meshcat": [], "no_meshcat": []}
    unpaced = {"teleop": [], "balance": []}
    for _ in range(args.repeat):
        for variant in samples:
            us, rate = cpu_per_tick_us(args.duration, variant == "meshcat")
            samples[variant].append(us)
            rates[variant].append(rate)
        for k, v in unpaced_us(args.duration).items():
            unpaced[k].append(v)
    result = {
        "duration_s": args.duration, "repeat": args.repeat, "load": os.getloadavg(),
        "cpu_us_per_tick": {k: statistics.median(v) for k, v in samples.items()},
        "realtime_factor": {k: statistics.median(v) for k, v in rates.items()},
        "samples_us": samples,
        "unpaced_no_meshcat_us_per_tick": {k: statistics.median(v) for k, v in unpaced.items()},
        "unpaced_samples_us": unpaced,
    }
    result["budget_share"] = {k: v / 1000.0 for k, v in result["cpu_us_per_tick"].items()}
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    for k in samples:
        print(f"teleop {k.replace('_', ' ')}: {result['cpu_us_per_tick'][k]:.0f} CPU µs per 1 ms "
              f"tick ({100 * result['budget_share'][k]:.0f} % of the budget), real-time factor "
              f"{result['realtime_factor'][k]:.2f}")
    u = result["unpaced_no_meshcat_us_per_tick"]
    print(f"unpaced, no Meshcat: teleop {u['teleop']:.0f} CPU µs per tick, the balance closed "
          f"loop {u['balance']:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
