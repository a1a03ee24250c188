"""``MakeDiabloController``: the controller's side, what the robot's micro-controller runs.

One Diagram named ``controller``::

    imu ─────┐                                             ┌─ torque_command (ACTUATORS)
    joints ──┤  estimator -> balance, height, roll, yaw,  ├─ estimate       (ESTIMATE)
    command ─┤  split -> mixer -> modes -> supervisor      ├─ mode           (MODE_STATE)
    torque ──┘                                             ├─ status         (supervisor)
                                                           └─ shaped_command (COMMAND)

``command`` is the ``COMMAND`` layout (:func:`diablo_drake.command_vector` builds one from
named fields); ``torque`` the motor drivers' measured torques (ACTUATORS order), which the
mode manager's ground-contact estimate reads. The estimator and the five controllers are
separate LeafSystems; each controller is a plain law object wrapped once as a held,
AutoDiff-capable system (:func:`diablo_drake.systems.held_controller_system`).

Controllers are *registered*: :func:`default_controllers` returns the five as
:class:`ControllerSpec` entries, by name, then those added by :func:`register_controller`.
Replace one (``specs["balance"] = ...``) or add one, and pass ``controllers=specs``. Each
spec declares what its output drives (``drives``, or a built-in's ``mixer_input``); the
mixer sums the declarations in the specs' order and maps once to the motors. A controller
that declares nothing runs and is logged/linearised but drives nothing
(``docs/custom-controller.md``).
"""

from __future__ import annotations

import dataclasses as dc
import functools

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain, PassThrough

from diablo_drake.config import (
    NOMINAL_LEG_LENGTH_M,
    DiabloConfig,
    HeightGains,
    RollGains,
    SplitGains,
    YawGains,
)
from diablo_drake.control.antisymmetric import AntisymmetricSchedule, design_antisymmetric
from diablo_drake.control.balance import (
    BalanceController,
    BalanceLaw,
    BalanceSchedule,
    PlannedBalanceLaw,
)
from diablo_drake.control.height import HeightController, HeightLaw
from diablo_drake.control.mixer import Mixer
from diablo_drake.control.mode_outputs import CommandShaper, ModeTorque, add_mode_switches
from diablo_drake.control.modes import MODE_STATE, ModeManager
from diablo_drake.control.roll import RollController, RollLaw
from diablo_drake.control.spec import (
    BUILTIN_CONTROLLERS,
    ControllerSpec,
    check_config,
    mixer_routes,
    register_controller,
    registered_controllers,
    unregister_controller,
)
from diablo_drake.control.speed_shaper import SpeedShaper
from diablo_drake.control.split import SplitAngleController, SplitLaw
from diablo_drake.control.supervisor import STATUS, add_supervisor
from diablo_drake.control.yaw import YawController, YawLaw
from diablo_drake.estimation.complementary import OPTIONAL_INPUTS, StateEstimator
from diablo_drake.params import BalanceDesign, Geometry
from diablo_drake.signals import ACTUATORS, COMMAND
from diablo_drake.systems import held_controller_system, skip_witness_lookup

# Once per process (a third of a build's time once the balance schedule is cached).
_nominal_antisymmetric = functools.lru_cache(maxsize=8)(design_antisymmetric)
_antisymmetric_schedule = functools.lru_cache(maxsize=8)(AntisymmetricSchedule.design)


@functools.lru_cache(maxsize=1)
def nominal_mass_kg() -> float:
    """The nominal robot's total mass (the model file's), what the controller knows."""
    from diablo_drake.model.lumped import _plant

    _, plant, _, _, context = _plant()
    return float(plant.CalcTotalMass(plant.GetMyContextFromRoot(context)))


def _lumped():
    from diablo_drake.model import planar

    return planar.lumped_parameters(NOMINAL_LEG_LENGTH_M)


# --------------------------------------------------------------------------------------------
# Registration
# --------------------------------------------------------------------------------------------
LawController_ = held_controller_system("LawController")
LawController = LawController_[None]


def _balance_law(config: DiabloConfig):
    schedule = BalanceSchedule.from_params(config.params)
    planning = config.controllers.lean_planning
    if planning.enabled:  # the planned lean: the same LQR, a planned reference
        return PlannedBalanceLaw.for_motor(schedule, planning, config.robot.motor,
                                           _lumped().R)
    return BalanceLaw(schedule)


def _height_law(config: DiabloConfig):
    lumped = _lumped()
    g = config.controllers.height
    return HeightLaw(carried_mass=lumped.m_head + lumped.m_leg + config.payload_kg,
                     g=lumped.g, kp=float(g.kp), kd=float(g.kd), dt_s=config.dt_s)


def _roll_law(config: DiabloConfig):
    g = config.controllers.roll
    return RollLaw(kp=float(g.kp), kd=float(g.kd), dt_s=config.dt_s)


def _schedule(config: DiabloConfig):
    b = config.controllers.balance
    return _antisymmetric_schedule(config.dt_s, b.leg_length_min_m, b.leg_length_max_m)


def _yaw_law(config: DiabloConfig):
    # Yaw and split are designed together on the antisymmetric model, scheduled over the
    # leg-length range like the balance gains (the fixed gain is the 0.20 m design's).
    y = config.controllers.yaw
    nominal = _nominal_antisymmetric(NOMINAL_LEG_LENGTH_M, config.dt_s)
    if y.gain is not None:
        gain, schedule = tuple(float(k) for k in y.gain), None
    else:
        gain, schedule = nominal.yaw_gain, _schedule(config)
    return YawLaw(gain=gain, schedule=schedule, dt_s=config.dt_s,
                  max_angle_error_rad=float(y.max_angle_error_rad),
                  gain_scale=float(y.gain_scale),
                  head_counter_yaw=bool(y.head_counter_yaw))


def _split_law(config: DiabloConfig):
    s = config.controllers.split
    nominal = _nominal_antisymmetric(NOMINAL_LEG_LENGTH_M, config.dt_s)
    kg = nominal.split_kg if s.gravity_feedforward else 0.0
    if s.kp is not None:
        return SplitLaw(kp=float(s.kp), kd=float(s.kd), kg=kg, dt_s=config.dt_s)
    return SplitLaw(kp=nominal.split_kp, kd=nominal.split_kd, kg=kg,
                    schedule=_schedule(config), dt_s=config.dt_s)


def builtin_controllers() -> dict[str, ControllerSpec]:
    """The paper's five controllers, by name (the system is ``NAME_controller``)."""
    specs = {
        "balance": ControllerSpec(_balance_law, "balance_torque", BalanceController,
                                  config=BalanceDesign),
        "height": ControllerSpec(_height_law, "leg_force", HeightController,
                                 config=HeightGains),
        "roll": ControllerSpec(_roll_law, "leg_force_delta", RollController,
                               config=RollGains),
        "yaw": ControllerSpec(_yaw_law, "wheel_torque_delta", YawController,
                              config=YawGains),
        "split": ControllerSpec(_split_law, "rod_torque_delta", SplitAngleController,
                                config=SplitGains),
    }
    assert tuple(specs) == BUILTIN_CONTROLLERS
    return specs


def default_controllers() -> dict[str, ControllerSpec]:
    """The paper's five controllers, then the registered ones (:func:`register_controller`),
    by name (the system is ``NAME_controller``)."""
    return {**builtin_controllers(), **registered_controllers()}


# --------------------------------------------------------------------------------------------
# The diagram
# --------------------------------------------------------------------------------------------
def make_estimator(config: DiabloConfig, geometry: Geometry, inputs=()):
    """The estimator as the controller runs it (at the controller period); ``inputs``: the
    optional estimator inputs a registered sensor feeds (``heading``)."""
    return StateEstimator(dc.replace(config.estimator, dt_s=config.dt_s), geometry,
                          inputs=tuple(inputs))


def make_mode_manager(config: DiabloConfig, geometry: Geometry):
    """``(mode manager, its ModeConfig)`` as the controller runs them: at the controller
    period, and starting in crawl when the robot starts seated on its rollers."""
    modes = dc.replace(config.modes, dt_s=config.dt_s,
                       initial_mode="crawl" if config.initial.pose == "crawl"
                       else config.modes.initial_mode)
    lumped = _lumped()
    manager = ModeManager(modes, geometry.thigh_length_m, 0.5 * lumped.m_wheel,
                          (nominal_mass_kg() + config.payload_kg) * lumped.g)
    return manager, modes


def build_controller(config: DiabloConfig, controllers: dict | None = None,
                     sensors: dict | None = None):
    """The controller diagram and its systems by name (see the module docstring);
    ``sensors``: the station's registered sensors (a ``SensorSpec`` by name), whose outputs
    named as an optional estimator input (``OPTIONAL_INPUTS``: ``heading``) become
    controller inputs of that name."""
    specs = default_controllers() if controllers is None else dict(controllers)
    dt = config.dt_s
    geometry = Geometry()
    builder = DiagramBuilder()
    systems = {}
    optional = [spec.output for spec in (sensors or {}).values()
                if spec.output in OPTIONAL_INPUTS]
    estimator = builder.AddNamedSystem("estimator", make_estimator(config, geometry, optional))
    for port in ("imu", "joints", *optional):
        builder.ExportInput(estimator.GetInputPort(port), port)
    estimate = estimator.GetOutputPort("estimate")
    systems["estimator"] = estimator

    # The command every controller reads: the input's speed limited to what the balance
    # can follow (control/speed_shaper.py), then the modes' shaping.
    modes = None if config.linearization else config.modes
    for name, spec in specs.items():
        check_config(name, spec, config)
    laws = {name: spec.make_law(config) for name, spec in specs.items()}
    routes = mixer_routes(specs, laws)
    mixer = builder.AddNamedSystem("mixer", Mixer(geometry, tuple(routes.values())))
    builder.Connect(estimate, mixer.GetInputPort("estimate"))
    systems["mixer"] = mixer
    shaping = config.controllers.speed_shaping
    speed_shaper = None
    if shaping.enabled and not config.linearization:  # linearised: a constant command
        speed_shaper = builder.AddNamedSystem("speed_shaper", SpeedShaper(
            shaping, BalanceSchedule.from_params(config.params), dt))
        builder.ExportInput(speed_shaper.get_input_port(), "command")
        systems["speed_shaper"] = speed_shaper
    if modes is not None:
        manager, modes = make_mode_manager(config, geometry)
        manager = builder.AddNamedSystem("mode_manager", manager)
        shaper = builder.AddNamedSystem("command_shaper", CommandShaper(modes))
        if speed_shaper is not None:
            command = speed_shaper.get_output_port()
        else:  # a pass-through for the exported command: the mode switch reads an output
            command = builder.AddNamedSystem("command_in", PassThrough(COMMAND.size))
            builder.ExportInput(command.get_input_port(), "command")
            command = command.get_output_port()
        builder.Connect(command, shaper.GetInputPort("command"))
        builder.Connect(command, manager.GetInputPort("command"))
        builder.Connect(manager.GetOutputPort("mode"), shaper.GetInputPort("mode"))
        builder.Connect(estimate, manager.GetInputPort("estimate"))
        builder.ConnectInput("imu", manager.GetInputPort("imu"))
        builder.ExportInput(manager.GetInputPort("torque"), "torque")
        mode_torque = builder.AddNamedSystem("mode_torque", ModeTorque(
            modes, geometry.thigh_length_m, geometry.wheel_radius_m, geometry.half_track_m,
            config.robot.motor.stall_torque_nm))
        # In balance neither the shaper nor the mode torque is evaluated (C++ switches).
        shaped, mode_torque_out = add_mode_switches(
            builder, manager, shaper, mode_torque, command,
            mixer.GetOutputPort("torque_command"))
        systems.update(mode_manager=manager, command_shaper=shaper, mode_torque=mode_torque)
    else:  # the same ports without the modes: the command as is, the torque unread
        if speed_shaper is not None:
            shaped = speed_shaper.get_output_port()
        else:
            passthrough = builder.AddNamedSystem("command_passthrough",
                                                 PassThrough(COMMAND.size))
            builder.ExportInput(passthrough.get_input_port(), "command")
            shaped = passthrough.get_output_port()
        sink = builder.AddNamedSystem("torque_unused", PassThrough(ACTUATORS.size))
        builder.ExportInput(sink.get_input_port(), "torque")

    for name, spec in specs.items():
        law = laws[name]
        system_class = spec.system or LawController
        system = builder.AddNamedSystem(f"{name}_controller", system_class(law))
        builder.Connect(estimate, system.GetInputPort("estimate"))
        builder.Connect(shaped, system.GetInputPort("command"))
        systems[name] = system
        if name in routes:
            builder.Connect(system.GetOutputPort(law.output_name),
                            mixer.GetInputPort(routes[name].port))

    stack_torque = mixer.GetOutputPort("torque_command")
    if modes is not None:
        mode_torque = systems["mode_torque"]
        for port, source in (("stack_torque", stack_torque),
                             ("mode", systems["mode_manager"].GetOutputPort("mode")),
                             ("estimate", estimate), ("command", shaped)):
            builder.Connect(source, mode_torque.GetInputPort(port))
        builder.ConnectInput("joints", mode_torque.GetInputPort("joints"))
        stack_torque = mode_torque_out
    supervisor_config = None if config.linearization else config.supervisor
    if supervisor_config is not None:
        supervisor_config = dc.replace(
            supervisor_config, dt_s=dt,
            # noise-free sensors can repeat a frame at rest
            check_stale=supervisor_config.check_stale and config.noise.enabled)
        # the torque passes by a C++ switch: no Python call per tick while it is normal
        derate = config.robot.motor.thermal.derate
        supervisor, switch = add_supervisor(builder, supervisor_config, geometry,
                                            derate=derate)
        if derate:  # the drivers' derating, reported in the status
            builder.ExportInput(supervisor.GetInputPort("motor_derate"), "motor_derate")
        for port, source in (("torque_command", stack_torque), ("estimate", estimate),
                             ("command", shaped)):
            builder.Connect(source, supervisor.GetInputPort(port))
        builder.Connect(stack_torque, switch.GetInputPort("command"))
        builder.ConnectInput("joints", supervisor.GetInputPort("joints"))
        builder.ConnectInput("imu", supervisor.GetInputPort("imu"))
        builder.ConnectInput("command", supervisor.GetInputPort("operator_command"))
        stack_torque = switch.get_output_port()
        status = supervisor.GetOutputPort("status")
        systems["supervisor"] = supervisor
    else:
        status = builder.AddNamedSystem(
            "no_supervisor", ConstantVectorSource(np.zeros(len(STATUS)))).get_output_port()
    if "mode_manager" in systems:
        mode_status = status
        if status.size() > len(STATUS):  # the derating entries are not the mode manager's
            safety = builder.AddNamedSystem("safety_status", MatrixGain(
                np.eye(len(STATUS), status.size())))
            builder.Connect(status, safety.get_input_port())
            mode_status = safety.get_output_port()
        builder.Connect(mode_status, systems["mode_manager"].GetInputPort("supervisor_status"))
        mode = systems["mode_manager"].GetOutputPort("mode")
    else:
        no_mode = np.zeros(MODE_STATE.size)
        mode = builder.AddNamedSystem("no_modes", ConstantVectorSource(no_mode)
                                      ).get_output_port()

    builder.ExportOutput(stack_torque, "torque_command")
    builder.ExportOutput(estimate, "estimate")
    builder.ExportOutput(mode, "mode")
    builder.ExportOutput(status, "status")
    builder.ExportOutput(shaped, "shaped_command")
    diagram = builder.Build()
    diagram.set_name("controller")
    skip_witness_lookup(diagram)
    return diagram, systems


def MakeDiabloController(config: DiabloConfig, controllers: dict | None = None,
                         sensors: dict | None = None):
    """The controller diagram: inputs ``imu`` (``IMU`` layout), ``joints`` (``JOINTS``),
    ``command`` (``COMMAND``: :func:`diablo_drake.command_vector`), ``torque`` (the
    motors' measured torques, ``ACTUATORS``), and ``heading`` when a registered sensor has
    that output (``sensors``, as the station's); outputs ``torque_command`` (N m,
    ``ACTUATORS``), ``estimate`` (``ESTIMATE``), ``mode``, ``status`` (the supervisor's),
    ``shaped_command`` (``COMMAND``, as the controllers read it).

    Wiring it to :func:`~diablo_drake.MakeDiabloStation` (what ``build_diablo_diagram``
    does)::

        station imu             -> controller imu
        station joints          -> controller joints
        station measured_torque -> controller torque     (not the station's ``torque``)
        controller torque_command -> station torque_command
        a command source        -> controller command    (e.g. a ConstantVectorSource)

    ``torque_command`` passes the stack's command as it is between the supervisor's checks
    (every ``supervisor.check_period_s``): a command that is not finite goes out until the
    next check latches safe mode. The station's drives refuse it (zero torque); a plant of
    one's own should do the same (:func:`diablo_drake.hardware.motor.available_torque`).

    ``controllers``: the registered controllers (default :func:`default_controllers`)."""
    return build_controller(config, controllers, sensors)[0]


__all__ = ["ControllerSpec", "LawController", "MakeDiabloController", "build_controller",
           "builtin_controllers", "default_controllers", "mixer_routes", "nominal_mass_kg",
           "register_controller", "unregister_controller"]
