"""``DiabloSimulation``: one object that builds, starts, runs, linearises and renders.

    sim = DiabloSimulation(load_config("balance"))
    result = sim.run(2.0)            # SimulationResult: .metrics, .fell, .columns()
    sim.reset(seed=3, initial={"pendulum_rad": 0.2})
    lin = sim.linearize()            # closed-loop linearisation, named states, modes

The start-up sequence is the systems' own (initialization events); ``reset`` only puts the
context back to its defaults (the config's initial pose at rest), applies a new seed or
pose, clears the logs and calls ``Simulator.Initialize``.
"""

from __future__ import annotations

import dataclasses as dc
import time
from pathlib import Path

import numpy as np

from diablo_drake.config import DiabloConfig, check_duration, load_config


@dc.dataclass
class Log:
    times: np.ndarray  # (N,) s
    data: np.ndarray  # (signals, N)


@dc.dataclass
class SimulationResult:
    """A run's logs (200 Hz), the true quantities evaluated from the logged plant state and
    the metrics (the keys of ``diablo-drake simulate --json``)."""

    scenario: DiabloConfig
    metrics: dict
    logs: dict  # "state", "torque", "estimate", "command" (+ "mode", "supervisor") -> Log
    truth: dict  # name -> (N,) array, see metrics.TruthEvaluator.evaluate
    wall_time_s: float  # simulation only (Simulator.AdvanceTo)
    duration_s: float  # requested
    failure: tuple | None = None  # (time s, one-line message) if the simulator threw
    # where the six motors' rates sit in the state log's rows (ACTUATORS order)
    rate_rows: list | None = None

    @property
    def config(self) -> DiabloConfig:
        return self.scenario

    @property
    def fell(self) -> bool:
        return bool(self.metrics["fell"])

    @property
    def times(self) -> np.ndarray:
        return self.logs["state"].times

    def columns(self) -> dict:
        """The ``--log`` CSV columns as arrays (``safe_mode``: the supervisor's mode)."""
        from diablo_drake.scenarios import metrics as mx

        cols = mx.log_columns(self.times, self.truth, self.logs["torque"].data,
                              self.logs["estimate"].data, self.logs["command"].data)
        if self.rate_rows is not None:  # windings' temperatures, the battery's power
            from diablo_drake.scenarios.motor_load import motor_load_columns

            cols.update(motor_load_columns(
                self.times, self.logs["torque"].data, self.logs["state"].data[self.rate_rows],
                self.scenario.robot.motor, self.scenario.world.ambient_c))
        if "supervisor" in self.logs:
            cols["safe_mode"] = self.logs["supervisor"].data[0]
        if "mode" in self.logs:  # control/modes.py MODES code, and the jump's phase
            cols["mode"] = self.logs["mode"].data[0]
            cols["mode_phase"] = self.logs["mode"].data[1]
            from diablo_drake.control.modes import MODE_STATE  # 1 while the step reflex hops
            cols["step_reflex"] = self.logs["mode"].data[MODE_STATE["reflex"]]
        return cols

    def to_dataframe(self):
        """The columns as a pandas DataFrame (pandas is optional)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("SimulationResult.to_dataframe needs pandas: "
                              "pip install pandas") from None
        return pd.DataFrame(self.columns())

    def __repr__(self) -> str:
        m = self.metrics
        state = f"fell at {m['fell_time_s']:.3f} s" if m["fell"] else "did not fall"
        return (f"<SimulationResult {m['scenario']!r}: {m['simulated_s']:.2f} s, {state}, "
                f"max |pitch| {m['max_abs_pitch_rad']:.4f} rad, speed rmse "
                f"{m['speed_rmse_mps']:.4f} m/s>")


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return f"{type(err).__name__}: {text}"[:300]


class DiabloSimulation:
    """The whole diagram of a config, a ``Simulator`` on it and its context.

    Parameters
    ----------
    config:
        A :class:`DiabloConfig`, or a built-in scenario name / path / dict for
        :func:`load_config`; checked again when the diagram is built (a config changed
        since it was loaded, e.g. ``config.payload_kg = -50``, raises ConfigError).
    meshcat:
        A ``Meshcat`` to draw the robot and its contact forces in.
    export_command:
        Leave the controller's ``command`` input to the caller (teleop, a planner, a test):
        :meth:`command_port` (``FixValue`` it; until then it holds standing at the initial
        leg length).
    controllers:
        The registered controllers (:func:`diablo_drake.controller.default_controllers`).
    command_source:
        A system with a ``command`` output driving the controller (teleop, a planner).
    sensors:
        The registered sensors (:func:`diablo_drake.hardware.registry.default_sensors`);
        :meth:`reset` reseeds every one.

    Attributes: ``config``, ``built`` (the :class:`~diablo_drake.diagram.DiabloDiagram`),
    ``diagram``, ``plant``, ``simulator``, ``context``.
    """

    def __init__(self, config="balance", *, meshcat=None, export_command: bool = False,
                 controllers: dict | None = None, command_source=None,
                 sensors: dict | None = None):
        if not isinstance(config, DiabloConfig):
            config = load_config(config)
        self._options = dict(meshcat=meshcat, export_command=export_command,
                             controllers=controllers, command_source=command_source,
                             sensors=sensors)
        self._build(config)
        self.reset()

    def _build(self, config: DiabloConfig) -> None:
        from pydrake.systems.analysis import Simulator

        from diablo_drake.diagram import build_diablo_diagram

        t0 = time.perf_counter()
        self.config = config
        self.built = build_diablo_diagram(config, **self._options)
        self.diagram = self.built.diagram
        self.plant = self.built.plant
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.contacts = None  # the wheels' contacts at each plant step, with terrain blocks
        if len(self.built.robot.terrain_geometry_ids) > 1:
            from diablo_drake.scenarios.contacts import ContactRecorder

            self.contacts = ContactRecorder(
                self.plant, self.plant.GetMyContextFromRoot(self.context), self.built.robot)
            self.simulator.set_monitor(self.contacts.monitor)
        self.build_time_s = time.perf_counter() - t0

    def __repr__(self) -> str:
        return (f"<DiabloSimulation {self.config.name!r} at t={self.context.get_time():.3f} s;"
                f" {self.built!r}>")

    # -- driving ---------------------------------------------------------------------------
    # -- watching ----------------------------------------------------------------------------
    def set_realtime_rate(self, rate: float) -> None:
        """Run at ``rate`` times real time at most (0: as fast as possible)."""
        if not (rate >= 0.0 and np.isfinite(rate)):
            raise ValueError(f"realtime_rate={rate!r}: must be finite and >= 0")
        self.simulator.set_target_realtime_rate(float(rate))

    def start_recording(self) -> None:
        """Record what the Meshcat shows (the run can then be scrubbed in its page)."""
        visualizer = self._visualizer()
        visualizer.StartRecording(set_transforms_while_recording=True)
        self.built.systems["camera_follower"].start_recording()

    def publish_recording(self) -> None:
        """Stop recording and publish it to the Meshcat page (its Animations controls)."""
        visualizer = self._visualizer()
        visualizer.StopRecording()
        self.built.systems["camera_follower"].recording = False
        visualizer.get_mutable_recording().set_autoplay(False)
        visualizer.PublishRecording()

    def _visualizer(self):
        if self.built.visualizer is None:
            raise ValueError("this simulation has no Meshcat: DiabloSimulation(..., "
                             "meshcat=StartMeshcat())")
        return self.built.visualizer

    def command_port(self):
        """The exported ``command`` input (``export_command=True``)."""
        if not self._options["export_command"]:
            raise ValueError("command_port: this simulation has its scenario's command "
                             "source; build it with export_command=True")
        return self.diagram.GetInputPort("command")

    def reset(self, seed: int | None = None, initial: dict | None = None) -> None:
        """Back to t = 0 at rest in the config's initial pose (or ``initial``'s: the YAML's
        ``initial`` fields, with ``pose: trim`` or ``crawl``), with the noise of ``seed``
        (default the config's: every registered sensor's noise stream and biases), logs
        cleared, and the systems initialised."""
        from diablo_drake.hardware.registry import reseed_sensors
        from diablo_drake.station import initial_positions

        if initial is not None:
            new = self.config.replace({"initial": dict(initial)})
            if (new.initial.pose == "crawl") != (self.config.initial.pose == "crawl"):
                if self._options["command_source"] is not None:
                    raise ValueError("reset: a change between crawl and standing rebuilds "
                                     "the diagram, and a command_source system belongs to "
                                     "the first one: make a new DiabloSimulation")
                self._build(new)  # crawl starts the mode manager in another mode
            self.config = new
        # A fresh default context, copied in: SetDefaultContext leaves the plant's sampled
        # outputs (an abstract state) at the last step's values, and the IMU's first
        # reading would then be the old run's acceleration.
        self.context.SetTimeStateAndParametersFrom(self.diagram.CreateDefaultContext())
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int | np.integer) \
                    or not 0 <= int(seed) < 2**32:
                raise ValueError(f"reset: seed={seed!r}: allowed range [0, {2**32 - 1}]")
            reseed_sensors(self.built.sensors, self.built.systems, self.context, self.config,
                           int(seed))
            self.seed = int(seed)
        else:
            self.seed = int(self.config.seed)
        if initial is not None:
            plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
            self.plant.SetPositions(plant_context, initial_positions(
                self.config, self.plant, self.built.robot))
        for logger in self.built.loggers.values():
            logger.FindMutableLog(self.context).Clear()
        if self._options["export_command"]:  # until the caller wires or fixes its own
            from diablo_drake.diagram import command_vector

            port = self.diagram.GetInputPort("command")
            if not port.HasValue(self.context):
                port.FixValue(self.context, command_vector(
                    leg_length_m=float(self.config.initial.leg_length_m)))
        self.failure = None
        if self.contacts is not None:
            self.contacts.clear()
        self.simulator.Initialize()

    def run(self, duration_s: float | None = None, *, progress=None) -> SimulationResult:
        """Advance by ``duration_s`` (default: the config's ``duration_s``) and return the
        result of the whole run since :meth:`reset`.

        ``progress``: a :class:`diablo_drake.progress.Progress` told the simulated seconds.
        A software error inside the simulation raises (it is a bug, not a fall). If the
        simulator fails after the robot had fallen (by the fall check on the states logged
        before the failure: tilted past the fall bound, or its head or a roller on the ground
        outside the seated modes), the run ends there and is reported as fallen
        (``result.failure``).
        """
        duration = (self.config.duration_s if duration_s is None
                    else check_duration(duration_s, "DiabloSimulation.run", "duration_s"))
        start = self.context.get_time()
        end = start + duration
        t0 = time.perf_counter()
        try:
            if progress is None:
                self.simulator.AdvanceTo(end)
            else:  # a diablo_drake.progress.Progress: simulated seconds, in 0.5 s steps
                while self.context.get_time() < end - 1e-9:
                    self.simulator.AdvanceTo(min(end, self.context.get_time() + 0.5))
                    progress.update(self.context.get_time() - start)
        except (Exception, SystemExit) as err:  # Drake reports some failures as SystemExit
            if not self._had_fallen():
                raise
            self.failure = (float(self.context.get_time()), _one_line(err))
        wall = time.perf_counter() - t0
        return self.result(end, wall)

    def _had_fallen(self) -> bool:
        """The fall check on the states the run logged (never the state the failing step
        left): an exception is a fall only when the robot had already fallen before it."""
        from diablo_drake.scenarios import metrics as mx

        logs = self._logs()
        if not logs or not logs["state"].data.shape[1]:
            return False
        truth = mx.TruthEvaluator(self.plant, self.built.scene_graph, self.built.robot,
                                  self.config.terrain).evaluate(logs["state"].data)
        return bool(mx.fall_check(logs["state"].times, truth,
                                  seated=mx.seated(logs["command"].data))[0])

    def _logs(self) -> dict:
        logs = {}
        for name, logger in self.built.loggers.items():
            log = logger.FindLog(self.context)
            logs[name] = Log(np.array(log.sample_times()), np.array(log.data()))
        if not logs:
            return logs
        n = min(len(log.times) for log in logs.values())
        return {name: Log(log.times[:n], log.data[:, :n]) for name, log in logs.items()}

    def result(self, duration_s: float | None = None, wall_time_s: float = float("nan")
               ) -> SimulationResult:
        """The result of the run so far (logs, truth, metrics)."""
        from diablo_drake.scenarios import metrics as mx
        from diablo_drake.scenarios.contacts import obstacle_metrics

        end = self.context.get_time() if duration_s is None else duration_s
        logs = self._logs()
        truth = mx.TruthEvaluator(self.plant, self.built.scene_graph, self.built.robot,
                                  self.config.terrain).evaluate(logs["state"].data)
        metrics = mx.compute_metrics(
            self.config.name, logs["state"].times, truth, logs["torque"].data,
            logs["estimate"].data, logs["command"].data, duration_s=end,
            wall_time_s=wall_time_s, failure=self.failure, build_time_s=self.build_time_s,
            status=logs["supervisor"].data if "supervisor" in logs else None,
            joint_rates=logs["state"].data[self.built.actuated_velocities],
            motor=self.config.robot.motor, ambient_c=self.config.world.ambient_c)
        metrics.update(obstacle_metrics(self.contacts, self.config.terrain,
                                        fell=bool(metrics["fell"]),
                                        safe_mode=bool(metrics.get("safe_mode_entered"))))
        return SimulationResult(self.config, metrics, logs, truth, wall_time_s, end,
                                self.failure, self.built.actuated_velocities)

    # -- analysis --------------------------------------------------------------------------
    def linearize(self, *, settle_s: float = 3.0, inputs=(), outputs=()):
        """The closed loop's linearisation about standing balance at the config's leg
        length (:func:`diablo_drake.analysis.closed_loop.linearize_config`): ``Phi`` with
        named states, the fixed point, the modal analysis and its neutral modes.

        ``inputs`` (continuous command fields ``command.speed``, ..., actuator injections
        ``torque_command.left_hip``, ..., held outputs ``balance.out.tau_H``, ...) and
        ``outputs`` (true signals ``speed``, ``yaw_rate``, ``pitch``, ``pendulum``,
        ``leg_length``, ``roll``, ...; ``estimate.<field>``; ``torque.<actuator>``; state
        names) make it an input-output model too: ``A``, ``B``, ``C``, ``D``, ``period``,
        ``to_drake()``, ``to_control()`` (:mod:`diablo_drake.analysis.io_model`)."""
        from diablo_drake.analysis.closed_loop import linearize_config

        return linearize_config(self.config, settle_s=settle_s,
                                controllers=self._options["controllers"],
                                sensors=self._options["sensors"], inputs=inputs,
                                outputs=outputs)

    def controllability(self, *, settle_s: float = 3.0):
        """The 3D plant's controllability at the balancing fixed point
        (:func:`diablo_drake.analysis.controllability.plant_controllability`)."""
        from diablo_drake.analysis.controllability import plant_controllability

        lin = self.linearize(settle_s=settle_s)
        return plant_controllability(lin.built, lin.linearization)

    def render(self, out_dir, *, formats=("svg",)) -> list[Path]:
        """Draw *this* diagram (and its station and controller) into ``out_dir``."""
        from diablo_drake.analysis.render import render_diagram

        return render_diagram(self.built, out_dir, formats=formats)
