"""The in-place floor of the closed loop's tick: what a tick would cost if every system other
than the required ones cost nothing at all (the sensors, the noise, the motors, the mixer,
the command source and shaping, the mode torque, the supervisor, the loggers), measured by
running the required systems themselves, in one diagram with the plant, on the very inputs
they read in the closed loop.

The design requirement keeps six Python systems (the estimator and the balance, height,
roll, yaw and split controllers), and the mode manager at 1 kHz (at 100 Hz the step reflex
and the jump fail). ``required_floor.py`` adds their costs measured apart; here they run
in place, so the figure includes whatever the framework charges for them in a diagram.

Measurements, interleaved ``--repeat`` times in one process (``balance``, noise on,
``--duration`` s; CPU seconds of ``Simulator.AdvanceTo`` only; medians):

1. **the closed loop**, as ``required_floor.closed_loop``, logging at every tick (C++
   loggers, period ``dt``) what the required systems read: the station's ``imu``,
   ``joints`` and ``measured_torque``, the controller's ``shaped_command`` and ``status``,
   and its ``estimate`` and ``mode`` outputs;
2. **the floor**: one diagram holding (a) the plant replaying the loop's torques
   (``required_floor.replay``: a fresh plant, the logged torques held by a C++
   ``TrajectorySource``), (b) new instances of the six required systems built and wired as
   ``controller.build_controller`` does, the estimator reading the logged ``imu`` and
   ``joints``, the controllers its estimate and the logged shaped command, each log held by
   a C++ zero-order-hold ``TrajectorySource``; nothing else (no logger);
3. **the floor with the mode manager** (a new ``ModeManager`` as ``build_controller``
   makes it: the new estimator's estimate, and the logged command, torque, supervisor
   status and imu);
4. **the plant alone** (``run.plant_only_wall``, crawl pose, zero torque): the ratios'
   denominator.

**Equivalence** (what makes it a floor of the same computation): once, untimed, the closed
loop runs again with a monitor that records every required system's output at every tick
(the five controllers' outputs are inside the ``controller`` diagram, out of a logger's
reach), and the floor runs with loggers on the new systems' outputs; the two must agree at
every tick. Every round's logs are also checked against the first round's (the loop is
deterministic), so the check covers every timed run.

The replay's timing: Drake's Simulator handles update events at the start of a step and
publish events (the loggers; the monitor) at its end, so the values logged at ``t_k`` are
the ones the systems' discrete updates at ``t_k`` read (and the one at ``t_0`` is what the
initialization events read). Each log is therefore held from half a tick before its time:
``[t_k - dt/2, t_k+1 - dt/2)`` (breakpoints that no tick's round-off reaches). The torques
follow ``required_floor.replay`` (the one logged at ``t_k+1`` acted in the step at ``t_k``).

The mode manager reads, in the loop, the speed shaper's command (before the modes'
shaping), which is inside the controller diagram; the floor gives it the logged shaped
command instead. The two differ only in ``mode`` and ``hold`` (and, outside balance, in
fields the manager reads only in balance); the equivalence check covers it.

Writes ``benchmarks/inplace_floor.json``.

    .venv/bin/python benchmarks/inplace_floor.py [--repeat 3] [--duration 10]
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

#: The required controllers (their names in ``build_diablo_diagram(config).systems``).
CONTROLLERS = ("balance", "height", "roll", "yaw", "split")
#: What the closed loop logs with C++ loggers: (system, output port) by name.
LOGGED = {"imu": ("station", "imu"), "joints": ("station", "joints"),
          "torque": ("station", "measured_torque"), "state": ("station", "plant_state"),
          "command": ("controller", "shaped_command"), "status": ("controller", "status"),
          "estimate": ("controller", "estimate"), "mode": ("controller", "mode")}
#: What the required systems output: the estimate, each controller's one output, the mode.
OUTPUTS = ("estimate", *CONTROLLERS, "mode")


def _config(duration_s: float):
    from diablo_drake.scenarios.config import load_scenario
    from diablo_drake.scenarios.run import to_diagram_config

    return to_diagram_config(load_scenario("balance", warn=False), duration_s)


def _output_port(name: str, system):
    """A required system's output: ``estimate``, ``mode``, or a controller's one port."""
    if name in ("estimate", "mode"):
        return system.GetOutputPort(name)
    assert system.num_output_ports() == 1, system.get_name()
    return system.get_output_port(0)


def closed_loop(duration_s: float, monitor: bool = False):
    """The closed loop: (CPU s of AdvanceTo, config, logs by name (times under ``t``)).

    ``monitor``: also record every required system's output at every step (a Python
    monitor: for the untimed check run only)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, EventStatus
    from pydrake.systems.primitives import LogVectorOutput

    from diablo_drake.diagram import build_diablo_diagram

    config = _config(duration_s)
    builder = DiagramBuilder()
    built = build_diablo_diagram(config, builder=builder)
    loggers = {name: LogVectorOutput(built.systems[system].GetOutputPort(port), builder,
                                     config.dt_s)
               for name, (system, port) in LOGGED.items()}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    recorded = {"t": [], **{name: [] for name in OUTPUTS}}
    if monitor:
        root = simulator.get_context()
        names = {"estimate": "estimator", "mode": "mode_manager"}
        ports = {}
        for name in OUTPUTS:
            system = built.systems[names.get(name, name)]
            ports[name] = (_output_port(name, system), system.GetMyContextFromRoot(root))

        def record(context):
            recorded["t"].append(context.get_time())
            for name, (port, sub) in ports.items():
                recorded[name].append(port.Eval(sub).copy())
            return EventStatus.Succeeded()

        simulator.set_monitor(record)
    simulator.Initialize()
    c0 = time.process_time()
    simulator.AdvanceTo(duration_s)
    cpu = time.process_time() - c0
    context = simulator.get_context()
    logs = {name: logger.FindLog(context) for name, logger in loggers.items()}
    out = {"t": logs["imu"].sample_times().copy()}
    for name, log in logs.items():
        assert np.array_equal(log.sample_times(), out["t"]), name
        out[name] = log.data().copy()
    if monitor:
        out["monitor"] = {"t": np.array(recorded["t"]),
                          **{n: np.column_stack(recorded[n]) for n in OUTPUTS}}
    return cpu, config, out


def _held(builder, times, values, dt):
    """A C++ TrajectorySource holding ``values[:, k]`` over [t_k - dt/2, t_k+1 - dt/2)."""
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    breaks = np.concatenate([times - 0.5 * dt, [times[-1] + 0.5 * dt]])
    samples = np.column_stack([values, values[:, -1:]])
    return builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(breaks, samples))).get_output_port()


def floor_diagram(config, logs, mode_manager: bool, check: bool = False):
    """The floor: the plant replaying the loop's torques and new required systems reading
    the loop's logged inputs. A Simulator, initialised; with ``check``, loggers on the
    required systems' outputs (name -> logger) and the plant (for its final state)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from diablo_drake.control.modes import ModeManager
    from diablo_drake.controller import (
        MODE_MANAGER_PERIOD_S,
        LawController,
        _lumped,
        default_controllers,
        nominal_mass_kg,
    )
    from diablo_drake.estimation.complementary import StateEstimator
    from diablo_drake.model import robot
    from diablo_drake.params import Geometry
    from diablo_drake.station import initial_positions
    from diablo_drake.systems import skip_witness_lookup

    dt, times = config.dt_s, logs["t"]
    # (a) the plant, as required_floor.replay: the torque logged at t_k+1 acted at t_k
    builder, plant, _, handles = robot.build_plant(
        config=robot.make_plant_config(time_step=dt), terrain=config.terrain)
    to_plant = robot.actuation_matrix(plant, handles)
    torques = logs["torque"]
    breaks = np.concatenate([[times[0] - 0.5 * dt], times[1:] - 0.5 * dt,
                             [times[-1] + 0.5 * dt]])
    values = to_plant @ np.column_stack([torques[:, 1:], torques[:, -1:], torques[:, -1:]])
    source = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(breaks, values)))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    plant.SetDefaultPositions(initial_positions(config, plant, handles))

    # (b) the six required systems, as build_controller builds and wires them
    held = {name: _held(builder, times, logs[name], dt)
            for name in ("imu", "joints", "command")
            + (("torque", "status") if mode_manager else ())}
    geometry = Geometry()
    estimator = builder.AddNamedSystem(
        "estimator", StateEstimator(dc.replace(config.estimator, dt_s=dt), geometry))
    builder.Connect(held["imu"], estimator.GetInputPort("imu"))
    builder.Connect(held["joints"], estimator.GetInputPort("joints"))
    estimate = estimator.GetOutputPort("estimate")
    systems = {"estimate": estimator}
    specs = default_controllers()
    for name in CONTROLLERS:
        spec = specs[name]
        system = builder.AddNamedSystem(f"{name}_controller",
                                        (spec.system or LawController)(spec.make_law(config)))
        builder.Connect(estimate, system.GetInputPort("estimate"))
        builder.Connect(held["command"], system.GetInputPort("command"))
        systems[name] = system
    # (c) the mode manager, as build_controller makes it
    if mode_manager:
        modes = dc.replace(config.modes, dt_s=MODE_MANAGER_PERIOD_S or dt,
                           initial_mode="crawl" if config.initial.pose == "crawl"
                           else config.modes.initial_mode)
        lumped = _lumped()
        manager = builder.AddNamedSystem("mode_manager", ModeManager(
            modes, geometry.thigh_length_m, 0.5 * lumped.m_wheel,
            (nominal_mass_kg() + config.payload_kg) * lumped.g))
        builder.Connect(estimate, manager.GetInputPort("estimate"))
        for port, name in (("command", "command"), ("torque", "torque"),
                           ("supervisor_status", "status"), ("imu", "imu")):
            builder.Connect(held[name], manager.GetInputPort(port))
        systems["mode"] = manager
    for system in systems.values():
        skip_witness_lookup(system)
    loggers = {}
    if check:
        loggers = {name: LogVectorOutput(_output_port(name, s), builder, dt)
                   for name, s in systems.items()}
        loggers["state"] = LogVectorOutput(plant.get_state_output_port(), builder, dt)
    diagram = builder.Build()
    skip_witness_lookup(diagram)
    simulator = Simulator(diagram)
    simulator.Initialize()
    return simulator, loggers


def timed_floor(config, logs, mode_manager: bool) -> float:
    """CPU s of the floor's AdvanceTo over the logged span."""
    simulator, _ = floor_diagram(config, logs, mode_manager)
    c0 = time.process_time()
    simulator.AdvanceTo(logs["t"][-1])
    return time.process_time() - c0


def equivalence(config, logs, mode_manager: bool) -> dict:
    """Max |floor - closed loop| per output over every tick (and of the plant's final
    state); ``logs`` with the monitor's record of the loop's outputs."""
    simulator, loggers = floor_diagram(config, logs, mode_manager, check=True)
    simulator.AdvanceTo(logs["t"][-1])
    context = simulator.get_context()
    reference = logs["monitor"]
    assert np.array_equal(reference["t"], logs["t"]), "monitor and loggers at other times"
    out = {}
    for name, logger in loggers.items():
        log = logger.FindLog(context)
        assert np.array_equal(log.sample_times(), logs["t"]), name
        if name == "state":
            out["plant_final_state"] = float(np.max(np.abs(log.data()[:, -1]
                                                            - logs["state"][:, -1])))
            continue
        out[name] = float(np.max(np.abs(log.data() - reference[name])))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=HERE / "inplace_floor.json")
    args = parser.parse_args(argv)
    import run

    run.quiet()
    ticks = args.duration / 1e-3
    samples = {"closed_loop": [], "floor": [], "floor_with_mode_manager": [],
               "plant_alone": []}
    _, config, warm = closed_loop(0.05)  # first-use costs out of the samples
    timed_floor(config, warm, True)
    first = None
    for _ in range(args.repeat):
        cpu, config, logs = closed_loop(args.duration)
        samples["closed_loop"].append(cpu)
        samples["floor"].append(timed_floor(config, logs, False))
        samples["floor_with_mode_manager"].append(timed_floor(config, logs, True))
        samples["plant_alone"].append(run.plant_only_wall(args.duration, time.process_time))
        if first is None:
            first = logs
        assert all(np.array_equal(logs[k], first[k]) for k in logs), "a nondeterministic loop"
    # the check, untimed: the loop again with the monitor (identical logs), then the floor
    _, config, checked = closed_loop(args.duration, monitor=True)
    assert all(np.array_equal(checked[k], first[k]) for k in first), "a nondeterministic loop"
    same = {"floor": equivalence(config, checked, False),
            "floor_with_mode_manager": equivalence(config, checked, True)}
    # the monitor agrees with the loggers where both record (the estimate, the mode)
    monitor_vs_loggers = max(
        float(np.max(np.abs(checked["monitor"][k] - checked[k]))) for k in ("estimate", "mode"))
    us = {k: 1e6 * statistics.median(v) / ticks for k, v in samples.items()}
    worst = max(v for d in same.values() for v in d.values())
    result = {
        "duration_s": args.duration, "repeat": args.repeat, "scenario": "balance",
        "load": os.getloadavg(), "us_per_tick": us,
        "plant_alone_over": {k: us["plant_alone"] / us[k]
                             for k in ("closed_loop", "floor", "floor_with_mode_manager")},
        "equivalence_max_abs_difference": same,
        "monitor_vs_loggers_max_abs_difference": monitor_vs_loggers,
        "samples_s": samples,
    }
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    r = result["plant_alone_over"]
    print(f"µs/tick: closed loop {us['closed_loop']:.0f}, in-place floor (plant + 6 required "
          f"systems) {us['floor']:.0f}, + mode manager {us['floor_with_mode_manager']:.0f}, "
          f"plant alone {us['plant_alone']:.0f}; equivalence max |diff| {worst:.1e}")
    print(f"plant alone / closed loop {r['closed_loop']:.3f}; / floor {r['floor']:.3f}; "
          f"/ floor with mode manager {r['floor_with_mode_manager']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
