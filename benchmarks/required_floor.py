"""The floor of the closed loop under the design requirement: the plant as it runs inside the
loop, plus the six Python systems that must stay (the estimator and the balance, height,
roll, yaw and split controllers), and nothing else.

Three measurements, interleaved ``--repeat`` times in one process:

1. **the closed loop** ``balance`` (noise on, ``--duration`` s), timing ``AdvanceTo`` in CPU
   seconds, with the torque the plant applied at each step logged at 1 kHz (the station's
   ``measured_torque``: its sampled net actuation);
2. **the plant replaying those torques** open loop: the same plant and start, the logged
   torques held over each step by a C++ ``TrajectorySource`` (zero-order hold). Its final
   state is compared with the closed loop's (the replay is the same trajectory, so its cost
   is the plant's cost *in the loop*: standing on its wheels, contact, varying torques);
3. **the plant alone** as ``make bench`` defines it (crawl pose, zero torque; here in CPU
   seconds): the ratio's denominator.

The six required systems' own cost per tick is ``run.bench_per_tick``'s isolated figure (an
update and its outputs, inputs fixed), and the framework's cost per Python system is
``floor.py``'s (a trivial 1 kHz Python system; measured here too). The floor of the ratio
"closed loop / plant alone" is then

    plant alone / (replay + six systems)                  (no framework cost at all)
    plant alone / (replay + six systems + 6 x per-system) (with it)

Every figure is a median. Writes ``benchmarks/required_floor.json``.

    .venv/bin/python benchmarks/required_floor.py [--repeat 3] [--duration 10]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REQUIRED = ("controller/estimator", "controller/balance_controller",
            "controller/height_controller", "controller/roll_controller",
            "controller/yaw_controller", "controller/split_controller")


def closed_loop(duration_s: float):
    """CPU s of the closed loop, and the logged per-step torques (ACTUATORS order)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from diablo_drake.diagram import build_diablo_diagram
    from diablo_drake.scenarios.config import load_scenario
    from diablo_drake.scenarios.run import to_diagram_config

    config = to_diagram_config(load_scenario("balance", warn=False), duration_s)
    builder = DiagramBuilder()
    built = build_diablo_diagram(config, builder=builder)
    station = built.systems["station"]
    torque_log = LogVectorOutput(station.GetOutputPort("measured_torque"), builder, config.dt_s)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    c0 = time.process_time()
    simulator.AdvanceTo(duration_s)
    cpu = time.process_time() - c0
    context = simulator.get_context()
    torques = torque_log.FindLog(context)
    plant = built.plant
    x_end = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(context))
    return cpu, config, torques.sample_times().copy(), torques.data().copy(), x_end


def replay(config, times, torques):
    """CPU s of the plant alone replaying ``torques``; its final state."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from diablo_drake.model import robot
    from diablo_drake.station import initial_positions

    builder, plant, _, handles = robot.build_plant(
        config=robot.make_plant_config(time_step=config.dt_s), terrain=config.terrain)
    to_plant = robot.actuation_matrix(plant, handles)
    # The torque logged at t_k acted over [t_k - dt, t_k]: hold it from half a step before
    # (the breakpoints never fall on a step's time, whatever its round-off).
    dt = config.dt_s
    breaks = np.concatenate([[times[0] - 0.5 * dt], times[1:] - 0.5 * dt,
                             [times[-1] + 0.5 * dt]])
    values = to_plant @ np.column_stack([torques[:, 1:], torques[:, -1:], torques[:, -1:]])
    source = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(breaks, values)))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    plant.SetDefaultPositions(initial_positions(config, plant, handles))
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    c0 = time.process_time()
    simulator.AdvanceTo(times[-1])
    cpu = time.process_time() - c0
    x = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(simulator.get_context()))
    return cpu, x


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=HERE / "required_floor.json")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    import floor
    import run

    run.quiet()
    ticks = args.duration / 1e-3
    samples = {"closed_loop": [], "replay": [], "plant_alone": [], "trivial_python": []}
    deviation = []
    closed_loop(0.05)  # first-use costs out of the samples
    for _ in range(args.repeat):
        cpu, config, times, torques, x_end = closed_loop(args.duration)
        samples["closed_loop"].append(cpu)
        cpu, x = replay(config, times, torques)
        samples["replay"].append(cpu)
        deviation.append(float(np.max(np.abs(x - x_end))))
        samples["plant_alone"].append(run.plant_only_wall(args.duration, time.process_time))
        simulator = floor._simulator("python", 6)
        c0 = time.process_time()
        simulator.AdvanceTo(args.duration)
        samples["trivial_python"].append(time.process_time() - c0)
    us = {k: 1e6 * statistics.median(v) / ticks for k, v in samples.items()}
    per_tick = run.bench_per_tick(3, 2000)["systems"]
    required_us = sum(per_tick[name]["total_us"] for name in REQUIRED)
    per_system_us = (us["trivial_python"] - us["plant_alone"]) / 6
    floor_bare = us["replay"] + required_us
    floor_framework = floor_bare + 6 * per_system_us
    result = {
        "duration_s": args.duration, "repeat": args.repeat, "load": os.getloadavg(),
        "us_per_tick": us, "samples_s": samples,
        "replay_final_state_max_abs_deviation": max(deviation),
        "required_systems_us_per_tick": {n: per_tick[n]["total_us"] for n in REQUIRED},
        "required_systems_sum_us_per_tick": required_us,
        "framework_us_per_python_system": per_system_us,
        "closed_over_plant_alone": us["plant_alone"] / us["closed_loop"],
        "floor_ratio_no_framework": us["plant_alone"] / floor_bare,
        "floor_ratio_with_framework": us["plant_alone"] / floor_framework,
    }
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"closed loop {us['closed_loop']:.0f} µs/tick; the plant replaying its torques "
          f"{us['replay']:.0f} (final state within {max(deviation):.1e}); the plant alone "
          f"{us['plant_alone']:.0f}; the six required systems {required_us:.0f} µs/tick "
          f"isolated, the framework {per_system_us:.1f} µs per Python system")
    print(f"closed / plant alone {result['closed_over_plant_alone']:.3f}; the floor of that "
          f"ratio with only the six required systems: {result['floor_ratio_no_framework']:.3f} "
          f"(no framework cost), {result['floor_ratio_with_framework']:.3f} (with it)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
