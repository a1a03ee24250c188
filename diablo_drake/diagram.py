"""``build_diablo_diagram``: the one place that wires DIABLO's diagram.

    command source -> controller -> station -> controller ...

The station (:mod:`diablo_drake.station`: plant, sensors, motors, faults) and the controller
(:mod:`diablo_drake.controller`: estimator, five controllers, mixer, modes, supervisor) are
two diagrams with named ports, in the spirit of dairlib's simulation/controller split. The
same function builds the simulation graph, the linearisation graph
(``config.for_linearization()``) and the graph that is rendered.

A plain ``Simulator(build_diablo_diagram(cfg).diagram)`` starts correctly: the plant's
default state is the config's initial pose, the estimator and the controllers initialise
themselves (initialization events) and the noise is seeded by ``cfg.seed``.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from diablo_drake.config import CommandPoint, DiabloConfig, load_config, validate
from diablo_drake.control.commands import CommandSource
from diablo_drake.controller import build_controller
from diablo_drake.fields import spec_of
from diablo_drake.model import robot
from diablo_drake.signals import ACTUATORS, COMMAND
from diablo_drake.station import build_station
from diablo_drake.systems import skip_witness_lookup

LOG_PERIOD_S = 0.005  # loggers sample at 200 Hz (the CSV contract asks for 10 ms or finer)


@dc.dataclass
class DiabloDiagram:
    """The built diagram and named handles to its parts.

    ``systems``: every leaf system of ours by name (``plant``, ``estimator``, ``balance``,
    ``height``, ``roll``, ``yaw``, ``split``, ``mixer``, ``supervisor``, ``imu``, ...),
    plus ``station``, ``controller`` and ``commands`` (absent with an exported command).
    """

    diagram: object
    plant: object
    scene_graph: object
    robot: robot.DiabloHandles
    systems: dict
    loggers: dict
    config: DiabloConfig
    actuated_positions: list  # plant state indices of the six motor joints (ACTUATORS order)
    actuated_velocities: list
    station: object = None
    controller: object = None
    visualizer: object = None
    sensors: dict = dc.field(default_factory=dict)  # the registered sensors (name -> spec)

    def __repr__(self) -> str:
        ports = [self.diagram.get_input_port(i).get_name()
                 for i in range(self.diagram.num_input_ports())]
        kind = "linearisation" if self.config.linearization else "simulation"
        return (f"<DiabloDiagram {self.config.name!r} ({kind}): "
                f"{len(self.systems)} systems, inputs {ports or 'none'}, outputs "
                f"{[self.diagram.get_output_port(i).get_name() for i in range(self.diagram.num_output_ports())]}>")  # noqa: E501


def build_diablo_diagram(config: DiabloConfig | str | None = None, *, meshcat=None,
                         export_command: bool = False, controllers: dict | None = None,
                         builder: DiagramBuilder | None = None,
                         command_source=None, sensors: dict | None = None,
                         inject_torque: bool = False) -> DiabloDiagram:
    """Station + controller + the config's command source, wired.

    Parameters
    ----------
    config:
        A :class:`DiabloConfig` (or a built-in name / path for :func:`load_config`), checked
        (:func:`~diablo_drake.config.validate`) whatever was done to it since it was loaded:
        a field out of range raises :class:`~diablo_drake.yaml_io.ConfigError`.
    meshcat:
        A ``pydrake.geometry.Meshcat``: adds a ``MeshcatVisualizer``, a
        ``ContactVisualizer`` (contact forces as arrows) and a camera 3/4 behind the robot
        that follows its base (:mod:`diablo_drake.viewer`).
    export_command:
        Export the controller's ``command`` input (``COMMAND`` layout, see
        :func:`diablo_drake.command_vector`) instead of the scenario's command source, so
        that teleop, a planner or a test drives the robot.
    controllers:
        The registered controllers (:func:`diablo_drake.controller.default_controllers`).
    sensors:
        The registered sensors (:func:`diablo_drake.hardware.registry.default_sensors`);
        a sensor's output feeds the controller's input of the same name, if it has one.
    command_source:
        A system with a ``command`` output port (``COMMAND`` layout) to drive the
        controller instead of the scenario's commands (e.g.
        :class:`diablo_drake.teleop.TeleopSource`).
    builder:
        Build into this builder (then ``.diagram`` is None: the caller builds); default a
        new one, built into the diagram ``diablo``.
    inject_torque:
        Add an exported ``torque_injection`` input (six torques, N m, ``ACTUATORS`` order)
        to the controller's ``torque_command`` before the station: where the input-output
        linearisation (``analysis/io_model.py``) injects at the actuators and breaks the
        loop there. Fixed at zero it changes nothing (x + 0 is x).

    The top-level diagram exports ``plant_state``, ``estimate``, ``command`` (the command
    the stack follows, after the modes' shaping), ``torque`` (applied), ``mode``,
    ``status``, ``query_object`` and ``contact_results``.
    """
    if config is None or isinstance(config, str):
        config = load_config(config or "balance")
    else:  # checked again: a config may have been changed since load_config
        validate(config)
    lin = config.linearization
    own_builder = builder is None
    builder = DiagramBuilder() if own_builder else builder
    station_parts = build_station(config, sensors=sensors)
    station = builder.AddSystem(station_parts.diagram)
    controller_diagram, controller_systems = build_controller(config, controllers,
                                                              station_parts.sensors)
    clash = sorted(set(station_parts.sensors) & set(controller_systems))
    if clash:  # DiabloDiagram.systems holds both sides by name
        from diablo_drake.hardware.registry import SensorError

        raise SensorError(f"sensors[{clash[0]!r}]: a controller's system has that name; "
                          "name the sensor otherwise")
    controller = builder.AddSystem(controller_diagram)
    for spec in station_parts.sensors.values():  # imu, joints, and the optional ones read
        if controller.HasInputPort(spec.output):
            builder.Connect(station.GetOutputPort(spec.output),
                            controller.GetInputPort(spec.output))
    builder.Connect(station.GetOutputPort("measured_torque"), controller.GetInputPort("torque"))
    if controller.HasInputPort("motor_derate") and station.HasOutputPort("motor_derate"):
        builder.Connect(station.GetOutputPort("motor_derate"),
                        controller.GetInputPort("motor_derate"))
    if inject_torque:
        from pydrake.systems.primitives import Adder

        injection = builder.AddNamedSystem("torque_injection", Adder(2, ACTUATORS.size))
        builder.Connect(controller.GetOutputPort("torque_command"), injection.get_input_port(0))
        builder.ExportInput(injection.get_input_port(1), "torque_injection")
        builder.Connect(injection.get_output_port(), station.GetInputPort("torque_command"))
    else:
        builder.Connect(controller.GetOutputPort("torque_command"),
                        station.GetInputPort("torque_command"))
    systems = dict(station_parts.systems, **controller_systems, station=station,
                   controller=controller)
    if command_source is not None:  # a system of the caller's (teleop, a planner)
        source = builder.AddSystem(command_source)
        builder.Connect(source.GetOutputPort("command"), controller.GetInputPort("command"))
        systems["command_source"] = source
    elif export_command:
        builder.ExportInput(controller.GetInputPort("command"), "command")
    else:
        commands = builder.AddNamedSystem("commands", CommandSource(config.command_profile()))
        builder.Connect(commands.GetOutputPort("command"), controller.GetInputPort("command"))
        systems["commands"] = commands

    outputs = {
        "plant_state": station.GetOutputPort("plant_state"),
        "estimate": controller.GetOutputPort("estimate"),
        "command": controller.GetOutputPort("shaped_command"),
        "torque": station.GetOutputPort("torque"),
        "mode": controller.GetOutputPort("mode"),
        "status": controller.GetOutputPort("status"),
    }
    loggers = {}
    if not lin:
        logged = {"state": "plant_state", "torque": "torque", "estimate": "estimate",
                  "command": "command"}
        if "mode_manager" in systems:
            logged["mode"] = "mode"
        if "supervisor" in systems:
            logged["supervisor"] = "status"
        for name, port in logged.items():
            loggers[name] = LogVectorOutput(outputs[port], builder, LOG_PERIOD_S)
            loggers[name].set_name(f"{name}_log")
    visualizer = None
    if meshcat is not None and not lin:
        from diablo_drake.viewer import add_meshcat

        visualizer, systems["camera_follower"] = add_meshcat(
            builder, station.GetOutputPort("query_object"),
            station.GetOutputPort("contact_results"), station, meshcat,
            station_parts.robot.head.index())
    for name, port in outputs.items():
        builder.ExportOutput(port, name)
    builder.ExportOutput(station.GetOutputPort("query_object"), "query_object")
    builder.ExportOutput(station.GetOutputPort("contact_results"), "contact_results")
    for system in builder.GetSystems():  # ours, and a caller's command source
        skip_witness_lookup(system)
    diagram = None
    if own_builder:
        diagram = builder.Build()
        diagram.set_name("diablo")
    return DiabloDiagram(diagram, station_parts.plant, station_parts.scene_graph,
                         station_parts.robot, systems, loggers, config,
                         station_parts.actuated_positions, station_parts.actuated_velocities,
                         station=station, controller=controller, visualizer=visualizer,
                         sensors=station_parts.sensors)


_DEFAULT_CONFIG = DiabloConfig()  # the ranges command_vector checks a field against


def command_vector(**fields) -> np.ndarray:
    """The ``command`` port's value (``COMMAND`` layout) from named fields.

    Fields: ``speed_mps``, ``yaw_rate_radps``, ``leg_length_m``, ``pitch_rad``,
    ``roll_rad``, ``split_rad``, and ``mode`` (a requested mode's name: ``balance``,
    ``crawl``, ``stand_up``, ``sit_down``, ``jump``). Left out: standing at 0.20 m, no
    request. Rates and accelerations of the references are zero (a constant command).
    Each field is checked as a scenario's command breakpoint is (finite, in its range; the
    leg length in the default balance design's); else :class:`~diablo_drake.yaml_io.ConfigError`
    (a ``ValueError``) naming it.
    """
    from diablo_drake.config import REQUESTABLE_MODES
    from diablo_drake.control.modes import MODE

    defaults = {"speed_mps": 0.0, "yaw_rate_radps": 0.0, "leg_length_m": 0.20,
                "pitch_rad": 0.0, "roll_rad": 0.0, "split_rad": 0.0, "mode": None}
    unknown = sorted(set(fields) - set(defaults))
    if unknown:
        raise ValueError(f"command_vector: unknown field(s) {unknown}; allowed "
                         f"{sorted(defaults)}")
    values = dict(defaults, **fields)
    mode = values.pop("mode")
    if mode is not None and mode not in REQUESTABLE_MODES:
        raise ValueError(f"command_vector: mode={mode!r}: allowed {list(REQUESTABLE_MODES)}")
    point_fields = {f.name: f for f in dc.fields(CommandPoint)}
    for name, value in values.items():  # the ranges of a YAML command, at the default design
        spec_of(point_fields[name]).check("command_vector", name, value, root=_DEFAULT_CONFIG)
    out = np.zeros(COMMAND.size)
    out[COMMAND["speed"]] = values["speed_mps"]
    out[COMMAND["yaw_rate"]] = values["yaw_rate_radps"]
    out[COMMAND["leg_length"]] = values["leg_length_m"]
    out[COMMAND["pitch"]] = values["pitch_rad"]
    out[COMMAND["roll"]] = values["roll_rad"]
    out[COMMAND["split"]] = values["split_rad"]
    out[COMMAND["mode_request"]] = -1.0 if mode is None else float(MODE[mode])
    out[COMMAND["mode"]] = -1.0
    return out
