"""What the architecture costs before any control law runs: the plant alone (crawl pose, zero
torque), the same with Drake's accelerometer and gyroscope evaluated (and logged) at every
tick, and the same with ``--systems`` trivial Python LeafSystems, each updated at 1 kHz and
reading the plant's state once (one Eval, one state write: the least a held Python system
does). The variants run interleaved, ``--repeat`` times each; medians.

    .venv/bin/python benchmarks/floor.py [--repeat 5] [--systems 15] [--duration 2]

Writes ``benchmarks/floor.json``. Outside the test suite; no timing is asserted anywhere.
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


def _simulator(variant: str, n_systems: int):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import LeafSystem
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput
    from pydrake.systems.sensors import Accelerometer, Gyroscope

    from diablo_drake.model import robot

    class Trivial(LeafSystem):
        def __init__(self, size):
            super().__init__()
            self.u = self.DeclareVectorInputPort("u", size)
            self.s = self.DeclareDiscreteState(6)
            self.DeclarePeriodicDiscreteUpdateEvent(0.001, 0.0, self._update)
            self.DeclareStateOutputPort("y", self.s)

        def _update(self, context, discrete_state):
            discrete_state.set_value(self.s, self.u.Eval(context)[:6])

    builder, plant, _, handles = robot.build_plant()
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuated_dofs())))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    if variant == "imu":
        X_HI = handles.imu.GetFixedPoseInBodyFrame()
        accel = builder.AddSystem(
            Accelerometer(handles.head, X_HI, plant.gravity_field().gravity_vector()))
        gyro = builder.AddSystem(Gyroscope(handles.head, X_HI))
        for sensor in (accel, gyro):
            builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
            builder.Connect(plant.get_body_spatial_velocities_output_port(),
                            sensor.get_body_velocities_input_port())
            LogVectorOutput(sensor.get_measurement_output_port(), builder, 0.001)
        builder.Connect(plant.get_body_spatial_accelerations_output_port(),
                        accel.get_body_accelerations_input_port())
    if variant == "python":
        for _ in range(n_systems):
            system = builder.AddSystem(Trivial(plant.num_multibody_states()))
            builder.Connect(plant.get_state_output_port(), system.get_input_port())
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    robot.crawling_state(plant, plant.GetMyMutableContextFromRoot(context), handles)
    simulator.Initialize()
    return simulator


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--systems", type=int, default=15,
                        help="trivial Python systems (the closed loop has 15 Python systems)")
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--out", type=Path, default=HERE / "floor.json")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    import run

    run.quiet()
    variants = ("plant", "imu", "python")
    walls = {v: [] for v in variants}
    _simulator("plant", 0).AdvanceTo(0.05)  # first-use costs out of the samples
    for _ in range(args.repeat):
        for v in variants:
            simulator = _simulator(v, args.systems)
            t0 = time.perf_counter()
            simulator.AdvanceTo(args.duration)
            walls[v].append(time.perf_counter() - t0)
    ticks = args.duration / 1e-3
    us = {v: 1e6 * statistics.median(w) / ticks for v, w in walls.items()}
    result = {
        "duration_s": args.duration, "repeat": args.repeat, "systems": args.systems,
        "load": os.getloadavg(), "us_per_tick": us, "samples_s": walls,
        "imu_extra_us_per_tick": us["imu"] - us["plant"],
        "per_python_system_us_per_tick": (us["python"] - us["plant"]) / args.systems,
    }
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"plant alone {us['plant']:.0f} µs/tick; + accelerometer and gyroscope every tick "
          f"{result['imu_extra_us_per_tick']:+.1f} µs/tick; + {args.systems} trivial Python "
          f"systems {us['python'] - us['plant']:+.0f} µs/tick "
          f"({result['per_python_system_us_per_tick']:.1f} each)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
