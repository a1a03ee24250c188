"""``MakeDiabloStation``: the robot's side of the diagram, as one Diagram with named ports.

In the spirit of manipulation's ``MakeHardwareStation``: everything that is the robot and
its world (plant, scene graph, sensors, motor envelope, faults, sensor delay, pushes,
payload), built from a :class:`~diablo_drake.config.DiabloConfig`, exporting every port a
controller, a visualiser or a test needs::

    torque_command ─┐                    ┌─ imu            (IMU layout, after faults/delay)
    applied_spatial_force ─┤  station  ├─ joints         (JOINTS layout, after faults/delay)
                                         ├─ (each further registered sensor's output)
                                         ├─ plant_state    (the plant's q, v)
                                         ├─ torque         (applied, ACTUATORS order)
                                         ├─ measured_torque (the last step's, ACTUATORS)
                                         ├─ query_object   (for MeshcatVisualizer)
                                         ├─ contact_results
                                         ├─ body_poses
                                         ├─ motor_derate   (derate on: envelope scales)
                                         └─ winding_c      (derate on: windings, C)

``torque_command`` is the six motor commands (N m, ``ACTUATORS`` order) before the motors'
torque-speed envelope; ``applied_spatial_force`` (optional) adds forces on bodies to the
config's pushes. The plant's default state is the config's initial pose at rest, so a plain
``Simulator`` starts there. :func:`base_state` reads the base's position, attitude and
forward speed from a context. The sensors are registered (``sensors``:
:func:`diablo_drake.hardware.registry.default_sensors` by default); every one of them goes
through the sensor faults and the sensor delay.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain

from diablo_drake.config import DiabloConfig
from diablo_drake.hardware.delay import SensorDelay
from diablo_drake.hardware.faults import MOTOR_KINDS, SENSOR_KINDS, MotorFaults, SensorFaults
from diablo_drake.hardware.motor import MotorModel, MotorThermal
from diablo_drake.hardware.registry import (  # noqa: F401 (imu_bias, streams: re-exported)
    ENCODER_NOISE_STREAM,
    IMU_NOISE_STREAM,
    SensorBuild,
    build_sensor,
    check_sensors,
    default_sensors,
    imu_bias,
)
from diablo_drake.model import robot
from diablo_drake.model.terrain import TERRAIN_FRICTION
from diablo_drake.signals import SIDES
from diablo_drake.systems import skip_witness_lookup


class PushSource(LeafSystem):
    """The config's pushes on the head, plus whatever the optional input carries.

    .. pydrake_system::

        name: PushSource
        input_ports:
        - applied_spatial_force (optional)
        output_ports:
        - spatial_forces
    """

    def __init__(self, body_index, pushes):
        super().__init__()
        self._body_index = body_index
        self._pushes = tuple((float(p.t), float(p.duration_s), np.asarray(p.force_n, float))
                             for p in pushes)
        self.external_port = self.DeclareAbstractInputPort(
            "applied_spatial_force", Value([ExternallyAppliedSpatialForce()]))
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: Value([ExternallyAppliedSpatialForce()]), self._calc)

    def _calc(self, context, output):
        t = context.get_time()
        forces = []
        if self.external_port.HasValue(context):
            forces = list(self.external_port.Eval(context))
        push = np.zeros(3)
        for t0, duration, force in self._pushes:
            if t0 <= t < t0 + duration:
                push += force
        if push.any():
            applied = ExternallyAppliedSpatialForce()
            applied.body_index = self._body_index
            applied.p_BoBq_B = np.zeros(3)
            applied.F_Bq_W = SpatialForce(np.zeros(3), push)
            forces.append(applied)
        output.set_value(forces)


@dc.dataclass
class StationParts:
    """Handles into a built station (the diagram itself is ``diagram``)."""

    diagram: object
    plant: object
    scene_graph: object
    robot: robot.DiabloHandles
    systems: dict
    actuated_positions: list  # plant state indices of the six motors (ACTUATORS order)
    actuated_velocities: list
    visualizer: object = None  # the MeshcatVisualizer inside, with ``meshcat=``
    sensors: dict = dc.field(default_factory=dict)  # the registered sensors (name -> spec)


#: The payload: a uniform box (m) welded on top of the head, its centre this high above
#: the head frame's origin (:func:`payload_height_m`); no collision geometry.
PAYLOAD_SIZE_M = (0.20, 0.15, 0.10)


def payload_height_m(geometry) -> float:
    """The payload box's centre above the head frame's origin (m)."""
    return geometry.head_top_above_hip_m + PAYLOAD_SIZE_M[2] / 2


def add_payload(plant, handles, mass_kg):
    """A payload box welded on top of the head of an unfinalised ``plant``
    (``PAYLOAD_SIZE_M``, uniform)."""
    size = np.array(PAYLOAD_SIZE_M)
    body = plant.AddRigidBody(
        "payload", handles.model_instance,
        SpatialInertia(mass_kg, np.zeros(3), UnitInertia.SolidBox(*size)))
    plant.WeldFrames(handles.head.body_frame(), body.body_frame(),
                     RigidTransform([0.0, 0.0, payload_height_m(handles.geometry)]))
    return body


def set_wheel_friction(plant, scene_graph, handles, mu_dynamic: float) -> None:
    """Give the tyres the friction that makes the tyre-ground pair's coefficient
    ``mu_dynamic``; static keeps the nominal ratio 0.9 / 0.8.

    Drake combines a pair as mu = 2 mu1 mu2 / (mu1 + mu2), so the tyre needs
    mu1 = mu mu2 / (2 mu2 - mu) against the ground's mu2 (possible for mu < 2 mu2).
    """
    from pydrake.geometry import RoleAssign
    from pydrake.multibody.plant import CoulombFriction

    ground_s, ground_d = TERRAIN_FRICTION
    ratio = ground_s / ground_d
    if not 0.0 < mu_dynamic < 2.0 * ground_d:
        raise ValueError(f"wheel_friction={mu_dynamic!r}: allowed range (0, {2 * ground_d:g})")

    def tyre(mu, ground):
        return mu * ground / (2.0 * ground - mu)

    friction = CoulombFriction(tyre(ratio * mu_dynamic, ground_s), tyre(mu_dynamic, ground_d))
    inspector = scene_graph.model_inspector()
    for side in SIDES:
        for gid in plant.GetCollisionGeometriesForBody(handles.leg(side).wheel_link):
            props = inspector.GetProximityProperties(gid)
            props.UpdateProperty("material", "coulomb_friction", friction)
            scene_graph.AssignRole(plant.get_source_id(), gid, props, RoleAssign.kReplace)


def initial_positions(config: DiabloConfig, plant, handles) -> np.ndarray:
    """The plant's positions for ``config.initial`` (at rest), on the ground under the start
    (a drop's plateau or the top of stairs down: ``TerrainConfig.start_height_m``)."""
    context = plant.CreateDefaultContext()
    ini = config.initial
    ground = config.terrain.start_height_m()
    if ini.pose == "crawl":
        robot.crawling_state(plant, context, handles, ground_z_m=ground)
    else:
        pendulum = ini.pendulum_rad
        if ini.pose == "trim":  # the balance design's trim: the CoM over the wheels
            from diablo_drake.control.balance import BalanceSchedule

            schedule = BalanceSchedule.from_params(config.params)
            pendulum = float(schedule.trim(ini.leg_length_m, ini.pitch_rad)[0])
        robot.standing_state(plant, context, handles, leg_length_m=ini.leg_length_m,
                             pendulum_rad=pendulum, pitch_rad=ini.pitch_rad, ground_z_m=ground)
    return plant.GetPositions(context)


def build_station(config: DiabloConfig, meshcat=None, sensors: dict | None = None
                  ) -> StationParts:
    """The station diagram and its parts (see the module docstring); with a ``meshcat``
    (not in the linearisation build) the visualiser inside (:func:`MakeDiabloStation`);
    ``sensors``: the registered sensors (default
    :func:`~diablo_drake.hardware.registry.default_sensors`)."""
    sensors = default_sensors() if sensors is None else dict(sensors)
    check_sensors(sensors)
    dt = config.dt_s
    lin = config.linearization
    builder = DiagramBuilder()
    r = config.robot
    plant_config = robot.make_plant_config(linearization=lin, time_step=dt,
                                           base=config.plant)
    _, plant, scene_graph, handles = robot.build_plant(
        builder=builder, config=plant_config, finalize=False,
        terrain=config.terrain, **robot.head_options(r))
    plant.set_name("plant")
    if config.payload_kg > 0:
        add_payload(plant, handles, config.payload_kg)
    plant.Finalize()
    if r.wheel_friction is not None:
        set_wheel_friction(plant, scene_graph, handles, r.wheel_friction)
    plant.SetDefaultPositions(initial_positions(config, plant, handles))

    pos_idx, vel_idx = robot.actuated_state_indices(plant, handles)
    systems = {}

    # Sensors: each registered one, then all of them through the faults and the delay.
    build = SensorBuild(config, builder, plant, handles, list(pos_idx), list(vel_idx),
                        systems)
    outputs, channels = {}, []
    for name, spec in sensors.items():
        system = build_sensor(build, name, spec)
        systems[name] = system
        outputs[spec.output] = system.GetOutputPort(spec.output)
        channels.append(spec.channels(name))

    faults = tuple(config.faults)
    stages = []
    if any(f.kind in SENSOR_KINDS for f in faults):
        stages.append(("sensor_faults", SensorFaults(faults, dt, channels)))
    if config.sensors.delay_s > 0.0:
        stages.append(("sensor_delay", SensorDelay(config.sensors.delay_s, dt, channels)))
    for stage_name, stage in stages:
        stage = builder.AddNamedSystem(stage_name, stage)
        for port, out in outputs.items():
            builder.Connect(out, stage.GetInputPort(port))
        outputs = {port: stage.GetOutputPort(port) for port in outputs}
        systems[stage_name] = stage

    # Motors -> plant, by actuator name.
    derated = r.motor.thermal.derate and not lin
    motors = builder.AddNamedSystem(
        "motors", MotorModel(r.motor, np.asarray(r.motor_torque_scale, dtype=float),
                             derated))
    builder.ExportInput(motors.GetInputPort("torque_command"), "torque_command")
    joint_rates = builder.AddNamedSystem(
        "joint_rates", MatrixGain(robot.joint_rate_matrix(plant, handles)))
    builder.Connect(plant.get_state_output_port(), joint_rates.get_input_port())
    builder.Connect(joint_rates.get_output_port(), motors.GetInputPort("joint_rates"))
    torque = motors.GetOutputPort("torque")
    if any(f.kind in MOTOR_KINDS for f in faults):
        motor_faults = builder.AddNamedSystem(
            "motor_faults", MotorFaults(faults, r.motor.stall_torque_nm))
        builder.Connect(torque, motor_faults.GetInputPort("torque"))
        torque = motor_faults.GetOutputPort("torque")
        systems["motor_faults"] = motor_faults
    actuation = builder.AddNamedSystem(
        "actuation_order", MatrixGain(robot.actuation_matrix(plant, handles)))
    builder.Connect(torque, actuation.get_input_port())
    builder.Connect(actuation.get_output_port(), plant.get_actuation_input_port())
    # What the drivers report: the torque the plant applied over the step just taken (its
    # sampled net actuation, a C++ read). The mode manager's contact estimate reads this; read
    # from the motors' output, it would make Drake evaluate the whole torque chain a second
    # time every tick, on the new joint rates.
    measured = builder.AddNamedSystem(
        "measured_torque", MatrixGain(robot.actuation_matrix(plant, handles).T))
    builder.Connect(plant.get_net_actuation_output_port(), measured.get_input_port())
    systems.update(motors=motors, joint_rates=joint_rates, actuation_order=actuation,
                   measured_torque=measured)
    if derated:  # the windings in the loop: the drivers derate and report it
        thermal = builder.AddNamedSystem("motor_thermal",
                                         MotorThermal(r.motor, config.world.ambient_c))
        builder.Connect(torque, thermal.GetInputPort("torque"))
        builder.Connect(thermal.GetOutputPort("derate"), motors.GetInputPort("envelope_scale"))
        builder.ExportOutput(thermal.GetOutputPort("derate"), "motor_derate")
        builder.ExportOutput(thermal.GetOutputPort("winding_c"), "winding_c")
        systems["motor_thermal"] = thermal

    # External forces: the pushes and the optional input. Without pushes (and in the
    # linearisation build, which has none) the plant's own optional port is exported: a
    # Python source in the loop costs 3 us a tick and has no AutoDiff form.
    if lin or not config.pushes:
        builder.ExportInput(plant.get_applied_spatial_force_input_port(),
                            "applied_spatial_force")
    else:
        pushes = builder.AddNamedSystem(
            "pushes", PushSource(handles.head.index(), config.pushes))
        builder.ExportInput(pushes.GetInputPort("applied_spatial_force"),
                            "applied_spatial_force")
        builder.Connect(pushes.get_output_port(), plant.get_applied_spatial_force_input_port())
        systems["pushes"] = pushes

    for port, out in outputs.items():
        builder.ExportOutput(out, port)
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(torque, "torque")
    builder.ExportOutput(measured.get_output_port(), "measured_torque")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    visualizer = None
    if meshcat is not None and not lin:
        from diablo_drake.viewer import add_meshcat

        visualizer, systems["camera_follower"] = add_meshcat(
            builder, scene_graph.get_query_output_port(),
            plant.get_contact_results_output_port(), plant, meshcat, handles.head.index())
    diagram = builder.Build()
    diagram.set_name("station")
    skip_witness_lookup(diagram)
    systems.update(plant=plant, scene_graph=scene_graph)
    return StationParts(diagram, plant, scene_graph, handles, systems, list(pos_idx),
                        list(vel_idx), visualizer, sensors)


def MakeDiabloStation(config: DiabloConfig, builder: DiagramBuilder, meshcat=None, *,
                      sensors: dict | None = None):
    """Add the robot's side (plant, scene graph, sensors, motor envelope, faults, delay,
    pushes, payload) to ``builder`` as one Diagram named ``station``, and return it.

    Inputs: ``torque_command`` (6, ``ACTUATORS`` order, N m, before the motors' envelope)
    and ``applied_spatial_force`` (optional). Outputs: ``imu`` (``IMU`` layout), ``joints``
    (``JOINTS``), ``plant_state`` (the plant's [q; v]), ``torque`` (what the motors apply
    in the next step, ``ACTUATORS``), ``measured_torque`` (what the last step applied, as
    the drivers report it), ``query_object``, ``contact_results``, ``body_poses``, and each
    registered sensor's output port (``sensors``: default
    :func:`~diablo_drake.hardware.registry.default_sensors`; ``docs/sensors.md``).

    Wiring it to :func:`~diablo_drake.MakeDiabloController` (what ``build_diablo_diagram``
    does)::

        station imu             -> controller imu
        station joints          -> controller joints
        station measured_torque -> controller torque     (not the station's ``torque``)
        controller torque_command -> station torque_command

    and a ``command`` source into the controller (``command_vector``). ``meshcat``: a
    ``pydrake.geometry.Meshcat`` to draw the robot in, the visualiser added inside the
    station (a ``MeshcatVisualizer``, contact forces as arrows, a camera following the
    base; as manipulation's ``MakeHardwareStation(scenario, meshcat)``). Inner systems by
    name: ``station.GetSubsystemByName("plant")``; :func:`base_state` reads the base from a
    context.
    """
    parts = build_station(config, meshcat=meshcat, sensors=sensors)
    return builder.AddSystem(parts.diagram)


@dc.dataclass(frozen=True)
class BaseState:
    """The robot's base (the head body, the floating base) at one instant.

    ``position`` (m, world): the head frame's origin, midway between the hip axes.
    ``roll``, ``pitch``, ``yaw`` (rad): the head's attitude as roll-pitch-yaw angles about
    the world's x, y, z (+ pitch noses down, + yaw turns left). ``forward_speed`` (m/s):
    the wheel axle midpoint's velocity along the heading (what the speed command tracks;
    the metrics' ``speed``). ``yaw_rate`` (rad/s): d yaw / dt."""

    position: np.ndarray
    roll: float
    pitch: float
    yaw: float
    forward_speed: float
    yaw_rate: float


def base_state(system, context=None) -> BaseState:
    """The :class:`BaseState` in ``context``.

    ``system``: the station (what :func:`MakeDiabloStation` returns), a ``DiabloDiagram`` or
    a ``DiabloSimulation``; ``context``: the root context of the diagram it is in (default,
    for a ``DiabloSimulation``: its own)."""
    from pydrake.math import RollPitchYaw

    if context is None:
        context = system.context

    plant = getattr(system, "plant", None) or system.GetSubsystemByName("plant")
    c = plant.GetMyContextFromRoot(context)
    head = plant.GetBodyByName("head")
    X_WH = plant.EvalBodyPoseInWorld(c, head)
    rpy = RollPitchYaw(X_WH.rotation())
    rates = rpy.CalcRpyDtFromAngularVelocityInParent(
        plant.EvalBodySpatialVelocityInWorld(c, head).rotational())
    v = sum(plant.EvalBodySpatialVelocityInWorld(c, plant.GetBodyByName(f"{s}_wheel"))
            .translational() for s in SIDES) / len(SIDES)
    yaw = rpy.yaw_angle()
    return BaseState(X_WH.translation().copy(), rpy.roll_angle(), rpy.pitch_angle(), yaw,
                     float(v[0] * np.cos(yaw) + v[1] * np.sin(yaw)), float(rates[2]))


__all__ = ["BaseState", "MakeDiabloStation", "StationParts", "base_state", "build_station"]
