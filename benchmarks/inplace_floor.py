"""The in-place floor of the closed loop's tick: what a tick would cost if every system other
than the required ones cost nothing at all (the sensors and their noise, the motors, the
mixer, the command source and shaping, the mode torque, the supervisor, the loggers),
measured by running the required systems themselves, in one diagram with the plant, on the
very values they read in the closed loop.

The design requirement keeps six Python systems (the estimator and the balance, height,
roll, yaw and split controllers), and the mode manager at 1 kHz (at 100 Hz the step reflex
and the jump fail). ``required_floor.py`` adds their costs measured apart; here they run
in place, so the figure includes whatever the framework charges for them in a diagram.

Measurements, interleaved ``--repeat`` times in one process (``balance``, noise on,
``--duration`` s; CPU seconds of ``Simulator.AdvanceTo`` only; medians):

1. **the closed loop**, as ``required_floor.closed_loop``, recording at every tick what the
   required systems read there (the station's ``imu``, ``joints`` and ``measured_torque``,
   the controller's ``shaped_command`` and ``status``: each through a C++ ``ZeroOrderHold``
   into a C++ logger, see below), and its ``estimate``, ``mode`` and plant state;
2. **the floor**: one diagram holding (a) the plant replaying the loop's torques (as
   ``required_floor.replay``: a fresh plant, the torques held by a C++ zero-order-hold
   ``TrajectorySource``), (b) new instances of the six required systems, built and wired
   as ``controller.build_controller`` does: the estimator reading the recorded ``imu`` and
   ``joints``, the controllers its estimate and the recorded shaped command, each record
   held by a C++ ``TrajectorySource``; nothing else (no logger);
3. **the floor with the mode manager** (a new ``ModeManager`` as ``build_controller``
   makes it, reading the new estimator's estimate and the recorded command, torque,
   supervisor status and imu);
4. **the plant alone** (``run.plant_only_wall``: crawl pose, zero torque), the ratios'
   denominator.

**What a system reads at a tick.** Drake's Simulator does a tick's unrestricted updates
(the plant's sampled step) before its discrete ones (every Python system here), and its
publishes (loggers) at the end of a step, before the next tick's updates. The estimator's
update at ``t_k`` thus reads the sensors on the plant state *after* the step at ``t_k``
with the noise drawn for ``t_k``: a mix that no logger at any tick records (a logger at
``t_k+1`` has that state but the noise of ``t_k+1``). A C++ ``ZeroOrderHold`` does read it:
its own discrete update at ``t_k`` samples the same context the estimator's does (a cached
value: no second evaluation of the sensors), and a logger at ``t_k+1`` records it. Each
system's initialization event reads the values before any initialization (the command's
too, before the speed shaper's own): evaluated once before ``Initialize``.

**Replay.** Each record is held over ``[t_k - dt/2, t_k+1 - dt/2)`` (breakpoints no tick's
round-off reaches), and the initialization's value before ``t_0 - dt/2``. A time-indexed
source has one value at ``t = 0``, where the loop's initialization and first update read
different ones, so the floor starts at ``t = -3 dt / 4``: its initialization events run
there (none of the required systems' reads the time), the first update at ``t_0``.

**Equivalence** (what makes it a floor of the same computation): once, untimed, the loop
runs again with a monitor recording every required system's output at every tick (the
controllers' outputs are inside the ``controller`` diagram, out of a logger's reach), and
the floor with loggers on the new systems' outputs; the differences are reported (0: bit
for bit). Every round's records are checked equal to the first round's (the loop is
deterministic), so the check covers every timed run. The mode manager reads, in the loop,
the speed shaper's command (before the modes' shaping), inside the controller diagram; the
floor gives it the shaped command, which differs only in fields the manager does not read
in balance (``mode``, ``hold``): the check covers that too.

Writes ``benchmarks/inplace_floor.json``.

    .venv/bin/python benchmarks/inplace_floor.py [--repeat 3] [--duration 10]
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
sys.path.insert(0, str(HERE))

from required_floor import REQUIRED  # noqa: E402  (the same six, by diagram path)

#: The required controllers, by their names in ``build_diablo_diagram(config).systems``.
CONTROLLERS = ("balance", "height", "roll", "yaw", "split")
assert {f"controller/{n}_controller" for n in CONTROLLERS} | {"controller/estimator"} \
    == set(REQUIRED)
#: What the required systems read, recorded through a ZeroOrderHold: (system, output port).
READ = {"imu": ("station", "imu"), "joints": ("station", "joints"),
        "torque": ("station", "measured_torque"),
        "command": ("controller", "shaped_command"), "status": ("controller", "status")}
#: ... and what their initialization events read (evaluated before Initialize).
READ_AT_START = ("imu", "joints", "command")
#: Logged as they are: (system, output port).
LOGGED = {"estimate": ("controller", "estimate"), "mode": ("controller", "mode"),
          "state": ("station", "plant_state")}
#: What the required systems output: the estimate, each controller's one output, the mode.
OUTPUTS = ("estimate", *CONTROLLERS, "mode")
SYSTEM_OF = {"estimate": "estimator", "mode": "mode_manager"}
START = -0.75  # the floor's start time, in ticks (see the module docstring)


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
    """The closed loop: (CPU s of AdvanceTo, config, records). Records: ``t`` (the ticks
    t_0..t_N), ``read`` (name -> what the required systems' updates at t_0..t_N-1 read, one
    column a tick), ``start`` (what their initialization events read), and the ``LOGGED``
    signals at t_0..t_N. ``monitor``: also ``monitor``, every required system's output at
    every tick (a Python monitor: for the untimed check only)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, EventStatus
    from pydrake.systems.primitives import LogVectorOutput, ZeroOrderHold

    from diablo_drake.diagram import build_diablo_diagram

    config = _config(duration_s)
    dt = config.dt_s
    builder = DiagramBuilder()
    built = build_diablo_diagram(config, builder=builder)
    ports = {name: built.systems[system].GetOutputPort(port)
             for name, (system, port) in {**READ, **LOGGED}.items()}
    loggers = {}
    for name in READ:
        hold = builder.AddSystem(ZeroOrderHold(dt, ports[name].size()))
        builder.Connect(ports[name], hold.get_input_port())
        loggers[name] = LogVectorOutput(hold.get_output_port(), builder, dt)
    for name in LOGGED:
        loggers[name] = LogVectorOutput(ports[name], builder, dt)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_context()
    start = {name: ports[name].Eval(diagram.GetSubsystemContext(
        built.systems[READ[name][0]], root)).copy() for name in READ_AT_START}
    recorded = {"t": [], **{name: [] for name in OUTPUTS}}
    if monitor:
        watched = {}
        for name in OUTPUTS:
            system = built.systems[SYSTEM_OF.get(name, name)]
            watched[name] = (_output_port(name, system), system.GetMyContextFromRoot(root))

        def record(context):
            recorded["t"].append(context.get_time())
            for name, (port, sub) in watched.items():
                recorded[name].append(port.Eval(sub).copy())
            return EventStatus.Succeeded()

        simulator.set_monitor(record)
    simulator.Initialize()
    c0 = time.process_time()
    simulator.AdvanceTo(duration_s)
    cpu = time.process_time() - c0
    logs = {name: logger.FindLog(root) for name, logger in loggers.items()}
    out = {"t": logs["estimate"].sample_times().copy(), "start": start, "read": {}}
    for name, log in logs.items():
        assert np.array_equal(log.sample_times(), out["t"]), name
        if name in READ:  # the hold's sample at t_k+1 is what was read at t_k
            out["read"][name] = log.data()[:, 1:].copy()
        else:
            out[name] = log.data().copy()
    if monitor:
        assert np.array_equal(recorded["t"], out["t"]), "the monitor ran at other times"
        out["monitor"] = {n: np.column_stack(recorded[n]) for n in OUTPUTS}
    return cpu, config, out


def _held(builder, record, name, dt):
    """A C++ TrajectorySource: the initialization's value of ``name`` before t_0 - dt/2,
    what the update at t_k read over [t_k - dt/2, t_k+1 - dt/2), the last one on."""
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    times, read = record["t"], record["read"][name]
    start = record["start"].get(name, read[:, 0])
    breaks = np.concatenate([[times[0] - dt], times - 0.5 * dt, [times[-1] + 0.5 * dt]])
    samples = np.column_stack([start, read, read[:, -1:], read[:, -1:]])
    return builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(breaks, samples)))


def floor_diagram(config, record, mode_manager: bool, check: bool = False,
                  required: bool = True):
    """The floor: the plant replaying the loop's torques and new required systems reading
    what the loop's read (``required=False``: the plant replaying alone). (Simulator,
    initialised at START ticks; loggers by name: with ``check``, on the required systems'
    outputs and on the plant's state)."""
    from pydrake.systems.primitives import MatrixGain

    from diablo_drake.controller import (
        LawController,
        default_controllers,
        make_estimator,
        make_mode_manager,
    )
    from diablo_drake.model import robot
    from diablo_drake.params import Geometry
    from diablo_drake.station import initial_positions

    dt = config.dt_s
    # (a) the plant, as required_floor.replay: the step at t_k applies the torque the drivers
    # report after it (its sampled net actuation), in ACTUATORS order -> the plant's
    builder, plant, _, handles = robot.build_plant(
        config=robot.make_plant_config(time_step=dt), terrain=config.terrain)
    torque = _held(builder, record, "torque", dt)
    to_plant = builder.AddSystem(MatrixGain(robot.actuation_matrix(plant, handles)))
    builder.Connect(torque.get_output_port(), to_plant.get_input_port())
    builder.Connect(to_plant.get_output_port(), plant.get_actuation_input_port())
    plant.SetDefaultPositions(initial_positions(config, plant, handles))

    # (b) the six required systems, as build_controller builds and wires them
    held = {name: _held(builder, record, name, dt).get_output_port()
            for name in ("imu", "joints", "command")
            + (("torque", "status") if mode_manager else ())}
    geometry = Geometry()
    systems = {}
    if not required:  # the replay alone: what the plant costs in this diagram
        return _started(builder, plant, systems, check, dt)
    estimator = builder.AddNamedSystem("estimator", make_estimator(config, geometry))
    builder.Connect(held["imu"], estimator.GetInputPort("imu"))
    builder.Connect(held["joints"], estimator.GetInputPort("joints"))
    estimate = estimator.GetOutputPort("estimate")
    systems["estimate"] = estimator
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
        manager = builder.AddNamedSystem("mode_manager",
                                         make_mode_manager(config, geometry)[0])
        builder.Connect(estimate, manager.GetInputPort("estimate"))
        for port, name in (("command", "command"), ("torque", "torque"),
                           ("supervisor_status", "status"), ("imu", "imu")):
            builder.Connect(held[name], manager.GetInputPort(port))
        systems["mode"] = manager
    return _started(builder, plant, systems, check, dt)


def _started(builder, plant, systems, check, dt):
    """The floor diagram built, with loggers on ``systems`` if ``check``; its simulator
    started at ``START * dt``."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import LogVectorOutput

    from diablo_drake.systems import skip_witness_lookup

    loggers = {}
    if check:
        loggers = {name: LogVectorOutput(_output_port(name, s), builder, dt)
                   for name, s in systems.items()}
        loggers["state"] = LogVectorOutput(plant.get_state_output_port(), builder, dt)
    diagram = builder.Build()
    skip_witness_lookup(diagram)
    simulator = Simulator(diagram)
    simulator.get_mutable_context().SetTime(START * dt)
    simulator.Initialize()
    return simulator, loggers


def timed_floor(config, record, mode_manager: bool, required: bool = True) -> float:
    """CPU s of the floor's AdvanceTo over the recorded ticks."""
    simulator, _ = floor_diagram(config, record, mode_manager, required=required)
    c0 = time.process_time()
    simulator.AdvanceTo(record["t"][-1])
    return time.process_time() - c0


def equivalence(config, record, mode_manager: bool) -> dict:
    """Max |floor - closed loop| per output over every tick t_0..t_N, and of the plant's
    state at t_N; ``record`` with the monitor's."""
    simulator, loggers = floor_diagram(config, record, mode_manager, check=True)
    simulator.AdvanceTo(record["t"][-1])
    out = {}
    for name, logger in loggers.items():
        log = logger.FindLog(simulator.get_context())
        assert np.array_equal(log.sample_times(), record["t"]), name
        if name == "state":
            out["plant_final_state"] = float(np.max(np.abs(log.data()[:, -1]
                                                            - record["state"][:, -1])))
        else:
            out[name] = float(np.max(np.abs(log.data() - record["monitor"][name])))
    return out


def _same(a, b) -> bool:
    """Two records equal, bit for bit."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return np.array_equal(a, b)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=HERE / "inplace_floor.json")
    args = parser.parse_args(argv)
    import run

    run.quiet()
    w0 = time.perf_counter()
    ticks = args.duration / 1e-3
    samples = {"closed_loop": [], "replay": [], "floor": [], "floor_with_mode_manager": [],
               "plant_alone": []}
    _, config, warm = closed_loop(0.05)  # first-use costs out of the samples
    timed_floor(config, warm, True)
    first = None
    for _ in range(args.repeat):
        cpu, config, record = closed_loop(args.duration)
        samples["closed_loop"].append(cpu)
        samples["replay"].append(timed_floor(config, record, False, required=False))
        samples["floor"].append(timed_floor(config, record, False))
        samples["floor_with_mode_manager"].append(timed_floor(config, record, True))
        samples["plant_alone"].append(run.plant_only_wall(args.duration, time.process_time))
        first = record if first is None else first
        assert _same(record, first), "the closed loop is not deterministic"
    # the check, untimed: the loop again with the monitor (the same records), then the floor
    _, config, checked = closed_loop(args.duration, monitor=True)
    assert _same({k: v for k, v in checked.items() if k != "monitor"}, first), \
        "the closed loop is not deterministic"
    same = {"floor": equivalence(config, checked, False),
            "floor_with_mode_manager": equivalence(config, checked, True)}
    # the monitor and the loggers agree where both record (the estimate, the mode)
    monitor_vs_loggers = max(float(np.max(np.abs(checked["monitor"][k] - checked[k])))
                             for k in ("estimate", "mode"))
    us = {k: 1e6 * statistics.median(v) / ticks for k, v in samples.items()}
    worst = max(v for d in same.values() for v in d.values())
    result = {
        "scenario": "balance", "duration_s": args.duration, "repeat": args.repeat,
        "load": os.getloadavg(), "us_per_tick": us,
        "plant_alone_over": {k: us["plant_alone"] / us[k]
                             for k in ("closed_loop", "floor", "floor_with_mode_manager")},
        # the six required systems in place: the floor less the plant replaying in it
        "required_in_place_us_per_tick": us["floor"] - us["replay"],
        "equivalence_max_abs_difference": same,
        "monitor_vs_loggers_max_abs_difference": monitor_vs_loggers,
        "samples_s": samples, "wall_s": time.perf_counter() - w0,
    }
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    r = result["plant_alone_over"]
    print(f"µs/tick: closed loop {us['closed_loop']:.0f}; in-place floor (plant + the 6 "
          f"required systems) {us['floor']:.0f}, with the mode manager "
          f"{us['floor_with_mode_manager']:.0f}; the plant replaying alone "
          f"{us['replay']:.0f}; plant alone {us['plant_alone']:.0f} "
          f"(floor = loop at every tick: max |diff| {worst:.1e})")
    print(f"plant alone / closed loop {r['closed_loop']:.3f}; / floor {r['floor']:.3f}; "
          f"/ floor with the mode manager {r['floor_with_mode_manager']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
