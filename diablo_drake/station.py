"""``MakeDiabloStation``: the robot's side of the diagram, as one Diagram with named ports.

In the spirit of manipulation's ``MakeHardwareStation``: everything that is the robot and
its world (plant, scene graph, sensors, motor envelope, faults, sensor delay, pushes,
payload), built from a :class:`~diablo_drake.config.DiabloConfig`, exporting every port a
controller, a visualiser or a test needs::

    torque_command ─┐                    ┌─ imu            (IMU layout, after faults/delay)
    applied_spatial_force ─┤  station  ├─ joints         (JOINTS layout, after faults/delay)
                                         ├─ plant_state    (the plant's q, v)
                                         ├─ torque         (applied, ACTUATORS order)
                                         ├─ measured_torque (the last step's, ACTUATORS)
                                         ├─ query_object   (for MeshcatVisualizer)
                                         ├─ contact_results
                                         └─ body_poses

``torque_command`` is the six motor commands (N m, ``ACTUATORS`` order) before the motors'
torque-speed envelope; ``applied_spatial_force`` (optional) adds forces on bodies to the
config's pushes. The plant's default state is the config's initial pose at rest, so a plain
``Simulator`` starts there.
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
from pydrake.systems.sensors import Accelerometer, Gyroscope

from diablo_drake.config import DiabloConfig
from diablo_drake.hardware.delay import SensorDelay
from diablo_drake.hardware.faults import MOTOR_KINDS, SENSOR_KINDS, MotorFaults, SensorFaults
from diablo_drake.hardware.motor import MotorModel
from diablo_drake.hardware.sensors import ImuSensor, JointEncoders, draw_imu_bias
from diablo_drake.model import robot
from diablo_drake.model.terrain import TERRAIN_FRICTION
from diablo_drake.signals import SIDES
from diablo_drake.systems import skip_witness_lookup

# Noise streams: the same seed drives both sources, apart.
ENCODER_NOISE_STREAM, IMU_NOISE_STREAM = 1, 2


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


def _add_payload(plant, handles, mass_kg):
    """A payload box welded on top of the head (0.2 x 0.15 x 0.1 m, uniform)."""
    g = handles.geometry
    size = np.array([0.20, 0.15, 0.10])
    body = plant.AddRigidBody(
        "payload", handles.model_instance,
        SpatialInertia(mass_kg, np.zeros(3), UnitInertia.SolidBox(*size)))
    plant.WeldFrames(handles.head.body_frame(), body.body_frame(),
                     RigidTransform([0.0, 0.0, g.head_top_above_hip_m + size[2] / 2]))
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
    """The plant's positions for ``config.initial`` (at rest)."""
    context = plant.CreateDefaultContext()
    ini = config.initial
    if ini.pose == "crawl":
        robot.crawling_state(plant, context, handles)
    else:
        pendulum = ini.pendulum_rad
        if ini.pose == "trim":  # the balance design's trim: the CoM over the wheels
            from diablo_drake.control.balance import BalanceSchedule

            schedule = BalanceSchedule.from_params(config.params)
            pendulum = float(schedule.trim(ini.leg_length_m, ini.pitch_rad)[0])
        robot.standing_state(plant, context, handles, leg_length_m=ini.leg_length_m,
                             pendulum_rad=pendulum, pitch_rad=ini.pitch_rad)
    return plant.GetPositions(context)


def imu_bias(config: DiabloConfig, seed: int | None = None) -> np.ndarray:
    """The run's IMU biases: the config's, or drawn from the seed (zero with noise off)."""
    noise = config.noise
    if not noise.enabled:
        return np.zeros(6)
    if config.sensors.imu_bias is not None:
        return np.asarray(config.sensors.imu_bias, dtype=float)
    return draw_imu_bias(noise, np.random.default_rng(config.seed if seed is None else seed))


def reseed(systems: dict, root_context, config: DiabloConfig, seed: int) -> None:
    """The sensor noise of ``seed`` in a built diagram's context (``systems``: its
    ``DiabloDiagram.systems``): each noise stream's seed and the IMU bias, as a build of
    ``config`` with that seed would have them."""
    for name in ("encoders", "imu"):  # each draws its own seeded noise stream
        sensor = systems[name]
        if sensor.seed_index is not None:
            sensor.set_seed(sensor.GetMyMutableContextFromRoot(root_context), int(seed))
    imu = systems["imu"]
    imu.set_bias(imu.GetMyMutableContextFromRoot(root_context), imu_bias(config, int(seed)))


def build_station(config: DiabloConfig) -> StationParts:
    """The station diagram and its parts (see the module docstring)."""
    dt = config.dt_s
    lin = config.linearization
    builder = DiagramBuilder()
    r = config.robot
    plant_config = robot.make_plant_config(linearization=lin, time_step=dt)
    _, plant, scene_graph, handles = robot.build_plant(
        builder=builder, config=plant_config, finalize=False,
        terrain=config.terrain, **robot.head_options(r))
    plant.set_name("plant")
    if config.payload_kg > 0:
        _add_payload(plant, handles, config.payload_kg)
    plant.Finalize()
    if r.wheel_friction is not None:
        set_wheel_friction(plant, scene_graph, handles, r.wheel_friction)
    plant.SetDefaultPositions(initial_positions(config, plant, handles))

    pos_idx, vel_idx = robot.actuated_state_indices(plant, handles)
    noise = config.noise
    systems = {}

    def own_noise(stream):  # each sensor draws its own seeded stream (no system per stream)
        return (dt, int(config.seed), stream) if noise.enabled else None

    # Sensors.
    encoders = builder.AddNamedSystem(
        "encoders", JointEncoders(pos_idx, vel_idx, plant.num_multibody_states(), noise,
                                  own_noise(ENCODER_NOISE_STREAM)))
    builder.Connect(plant.get_state_output_port(), encoders.GetInputPort("plant_state"))
    X_HI = handles.imu.GetFixedPoseInBodyFrame()
    gyro = builder.AddNamedSystem("gyroscope", Gyroscope(handles.head, X_HI))
    accel = builder.AddNamedSystem(
        "accelerometer",
        Accelerometer(handles.head, X_HI, plant.gravity_field().gravity_vector()))
    for sensor in (gyro, accel):
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        builder.Connect(plant.get_body_spatial_velocities_output_port(),
                        sensor.get_body_velocities_input_port())
    builder.Connect(plant.get_body_spatial_accelerations_output_port(),
                    accel.get_body_accelerations_input_port())
    imu = builder.AddNamedSystem("imu", ImuSensor(noise, imu_bias(config),
                                                  own_noise(IMU_NOISE_STREAM)))
    builder.Connect(gyro.get_measurement_output_port(), imu.GetInputPort("angular_velocity"))
    builder.Connect(accel.get_measurement_output_port(), imu.GetInputPort("specific_force"))
    systems.update(encoders=encoders, gyroscope=gyro, accelerometer=accel, imu=imu)

    imu_out, joints_out = imu.GetOutputPort("imu"), encoders.GetOutputPort("joints")
    faults = tuple(config.faults)
    if any(f.kind in SENSOR_KINDS for f in faults):
        sensor_faults = builder.AddNamedSystem("sensor_faults", SensorFaults(faults, dt))
        builder.Connect(imu_out, sensor_faults.GetInputPort("imu"))
        builder.Connect(joints_out, sensor_faults.GetInputPort("joints"))
        imu_out = sensor_faults.GetOutputPort("imu")
        joints_out = sensor_faults.GetOutputPort("joints")
        systems["sensor_faults"] = sensor_faults
    if config.sensors.delay_s > 0.0:
        delay = builder.AddNamedSystem("sensor_delay",
                                       SensorDelay(config.sensors.delay_s, dt))
        builder.Connect(imu_out, delay.GetInputPort("imu"))
        builder.Connect(joints_out, delay.GetInputPort("joints"))
        imu_out, joints_out = delay.GetOutputPort("imu"), delay.GetOutputPort("joints")
        systems["sensor_delay"] = delay

    # Motors -> plant, by actuator name.
    motors = builder.AddNamedSystem(
        "motors", MotorModel(r.motor, np.asarray(r.motor_torque_scale, dtype=float)))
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

    builder.ExportOutput(imu_out, "imu")
    builder.ExportOutput(joints_out, "joints")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(torque, "torque")
    builder.ExportOutput(measured.get_output_port(), "measured_torque")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    diagram = builder.Build()
    diagram.set_name("station")
    skip_witness_lookup(diagram)
    systems.update(plant=plant, scene_graph=scene_graph)
    return StationParts(diagram, plant, scene_graph, handles, systems, list(pos_idx),
                        list(vel_idx))


def MakeDiabloStation(config: DiabloConfig, builder: DiagramBuilder):
    """Add the robot's side (plant, scene graph, sensors, motor envelope, faults, delay,
    pushes, payload) to ``builder`` as one Diagram named ``station``, and return it.

    Inputs ``torque_command`` (6, ``ACTUATORS`` order, N m) and ``applied_spatial_force``
    (optional); outputs ``imu``, ``joints``, ``plant_state``, ``torque``,
    ``measured_torque``, ``query_object``,
    ``contact_results``, ``body_poses``. Inner systems by name:
    ``station.GetSubsystemByName("plant")``.
    """
    parts = build_station(config)
    return builder.AddSystem(parts.diagram)


__all__ = ["MakeDiabloStation", "StationParts", "build_station"]
