"""``build_diablo_diagram``: the one place that wires DIABLO's diagram.

    command -> estimator -> controllers -> mixer -> motor model -> plant -> sensors -> ...

The same function builds the simulation graph and the linearisation graph
(``linearization=True``: unsampled plant ports, noise off, no loggers or pushes), and the
graph that is rendered. Python systems update at the controller period; the memoryless ones
(sensor models, mixer, motor envelope) are evaluated when a held output is sampled.
"""

from __future__ import annotations

import dataclasses as dc
import functools

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LogVectorOutput,
    MatrixGain,
    RandomSource,
)
from pydrake.systems.sensors import Accelerometer, Gyroscope

from diablo_drake.control.antisymmetric import AntisymmetricSchedule, design_antisymmetric
from diablo_drake.control.balance import BalanceController, BalanceLaw, BalanceSchedule
from diablo_drake.control.commands import CommandProfile, CommandSource
from diablo_drake.control.height import HeightController, HeightLaw
from diablo_drake.control.mixer import Mixer
from diablo_drake.control.modes import CommandShaper, ModeConfig, ModeManager, ModeTorque
from diablo_drake.control.roll import RollController, RollLaw
from diablo_drake.control.split import SplitAngleController, SplitLaw
from diablo_drake.control.supervisor import SafetySupervisor, SupervisorConfig
from diablo_drake.control.yaw import YawController, YawLaw
from diablo_drake.estimation.complementary import EstimatorConfig, StateEstimator
from diablo_drake.hardware.delay import SensorDelay
from diablo_drake.hardware.faults import (
    MOTOR_KINDS,
    SENSOR_KINDS,
    Fault,
    MotorFaults,
    SensorFaults,
)
from diablo_drake.hardware.motor import MotorModel
from diablo_drake.hardware.sensors import ImuSensor, JointEncoders, SensorNoise, draw_imu_bias
from diablo_drake.model import planar, robot
from diablo_drake.params import DiabloParams
from diablo_drake.signals import ACTUATORS

NOMINAL_LEG_LENGTH_M = 0.20
LOG_PERIOD_S = 0.005  # loggers sample at 200 Hz (the CSV contract asks for 10 ms or finer)


@dc.dataclass(frozen=True)
class Push:
    """A force (N, world axes) on the head's origin from t for duration_s."""

    t: float
    duration_s: float
    force_n: tuple[float, float, float]


@dc.dataclass
class DiagramConfig:
    """Everything that shapes the graph. Picklable; build a diagram per process."""

    commands: CommandProfile
    params: DiabloParams = dc.field(default_factory=DiabloParams)
    noise: SensorNoise = dc.field(default_factory=SensorNoise)
    estimator: EstimatorConfig = dc.field(default_factory=EstimatorConfig)
    height: HeightLaw | None = None  # None: default gains with the plant's head mass
    roll: RollLaw = dc.field(default_factory=RollLaw)
    split: SplitLaw | None = None  # None: designed on the antisymmetric model
    terrain: robot.TerrainConfig = dc.field(default_factory=lambda: robot.FLAT_TERRAIN)
    payload_kg: float = 0.0
    pushes: tuple[Push, ...] = ()
    seed: int = 0
    motor_torque_scale: tuple[float, ...] = (1.0,) * 6
    # A pure delay (s) on the IMU and encoder signals into the controller; 0: no delay
    # system in the graph (the default graph and its linearisation stay as they are).
    sensor_delay_s: float = 0.0
    # Injected sensor and motor faults (hardware/faults.py); none: no fault systems.
    faults: tuple[Fault, ...] = ()
    # The safety supervisor between controller and motors; None: leave it out. The
    # linearisation build never has it (in normal mode it is the identity on the torques).
    supervisor: SupervisorConfig | None = dc.field(default_factory=SupervisorConfig)
    # The mode manager (crawl, stand-up, sit-down, jump, recovery); None: balance only.
    modes: ModeConfig | None = dc.field(default_factory=ModeConfig)
    # Variations of the robot (robustness studies; the controllers keep the nominal design):
    head_mass_scale: float = 1.0  # the head body's mass and rotational inertia
    head_com_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # head frame
    wheel_friction: float | None = None  # tyre-ground dynamic mu; None: the model's 0.8
    imu_bias: tuple[float, ...] | None = None  # gyro xyz, accel xyz; None: drawn from seed
    linearization: bool = False


@dc.dataclass
class DiabloDiagram:
    """The built diagram and named handles to its parts."""

    diagram: object
    plant: object
    scene_graph: object
    robot: robot.DiabloHandles
    systems: dict
    loggers: dict
    config: DiagramConfig
    actuated_positions: list  # plant state indices of the six motor joints (ACTUATORS order)
    actuated_velocities: list


class PushSource(LeafSystem):
    """Scheduled pushes on the head, as externally applied spatial forces."""

    def __init__(self, body_index, pushes):
        super().__init__()
        self._body_index = body_index
        self._pushes = tuple(pushes)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: Value([ExternallyAppliedSpatialForce()]), self._calc)

    def _calc(self, context, output):
        t = context.get_time()
        force = np.zeros(3)
        for push in self._pushes:
            if push.t <= t < push.t + push.duration_s:
                force += np.asarray(push.force_n, dtype=float)
        applied = ExternallyAppliedSpatialForce()
        applied.body_index = self._body_index
        applied.p_BoBq_B = np.zeros(3)
        applied.F_Bq_W = SpatialForce(np.zeros(3), force)
        output.set_value([applied])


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


def _set_wheel_friction(plant, scene_graph, handles, mu_dynamic: float) -> None:
    """Give the tyres the friction that makes the tyre-ground pair's coefficient
    ``mu_dynamic``; static keeps the nominal ratio 0.9 / 0.8.

    Drake combines a pair as mu = 2 mu1 mu2 / (mu1 + mu2), so the tyre needs
    mu1 = mu mu2 / (2 mu2 - mu) against the ground's mu2 (possible for mu < 2 mu2).
    """
    from pydrake.geometry import RoleAssign
    from pydrake.multibody.plant import CoulombFriction

    ground_s, ground_d = robot.TERRAIN_FRICTION
    ratio = ground_s / ground_d
    if not 0.0 < mu_dynamic < 2.0 * ground_d:
        raise ValueError(f"wheel_friction={mu_dynamic!r}: allowed range (0, {2 * ground_d:g})")

    def tyre(mu, ground):
        return mu * ground / (2.0 * ground - mu)

    friction = CoulombFriction(tyre(ratio * mu_dynamic, ground_s), tyre(mu_dynamic, ground_d))
    inspector = scene_graph.model_inspector()
    for side in robot.SIDES:
        for gid in plant.GetCollisionGeometriesForBody(handles.leg(side).wheel_link):
            props = inspector.GetProximityProperties(gid)
            props.UpdateProperty("material", "coulomb_friction", friction)
            scene_graph.AssignRole(plant.get_source_id(), gid, props, RoleAssign.kReplace)


def set_head_variation(built, context) -> None:
    """Scale the head's mass (and its inertia about its CoM) and shift its CoM, in the
    plant's parameters of ``context``, as ``built.config`` asks (nothing if nominal)."""
    from pydrake.multibody.tree import RotationalInertia

    cfg = built.config
    offset = np.asarray(cfg.head_com_offset_m, dtype=float)
    if cfg.head_mass_scale == 1.0 and not offset.any():
        return
    head = built.robot.head
    M = head.default_spatial_inertia()
    p = M.get_com()
    I_cm = M.Shift(p).CalcRotationalInertia().CopyToFullMatrix3()
    scaled = RotationalInertia(*(cfg.head_mass_scale * I_cm[i, j]
                                 for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))))
    new = SpatialInertia.MakeFromCentralInertia(cfg.head_mass_scale * M.get_mass(),
                                                p + offset, scaled)
    head.SetSpatialInertiaInBodyFrame(built.plant.GetMyMutableContextFromRoot(context), new)


# Once per process (a third of a build's time once the balance schedule is cached).
_nominal_antisymmetric = functools.lru_cache(maxsize=8)(design_antisymmetric)


def build_controller(config: DiagramConfig):
    """The controller subdiagram and its systems by name.

    Inputs ``imu`` (``IMU``), ``joints`` (``JOINTS``), ``command`` (``COMMAND``); outputs
    ``torque_command`` (``ACTUATORS``, before the motors' envelope) and ``estimate``
    (``ESTIMATE``). What a robot's micro-controller runs.
    """
    params = config.params
    dt = params.balance.dt_s
    g = params.geometry
    builder = DiagramBuilder()
    estimator = builder.AddNamedSystem(
        "estimator", StateEstimator(dc.replace(config.estimator, dt_s=dt), g))
    builder.ExportInput(estimator.GetInputPort("imu"), "imu")
    builder.ExportInput(estimator.GetInputPort("joints"), "joints")

    lumped = planar.lumped_parameters(NOMINAL_LEG_LENGTH_M)
    height_law = config.height or HeightLaw(
        carried_mass=lumped.m_head + lumped.m_leg + config.payload_kg, g=lumped.g)
    # Yaw and split are designed together on the antisymmetric model, scheduled over the
    # leg-length range like the balance gains (the fixed gains are the 0.20 m design's).
    b = params.balance
    anti = AntisymmetricSchedule.design(dt, b.leg_length_min_m, b.leg_length_max_m)
    nominal = _nominal_antisymmetric(NOMINAL_LEG_LENGTH_M, dt)
    yaw_law = YawLaw(gain=nominal.yaw_gain, dt_s=dt, schedule=anti)
    split_law = config.split or SplitLaw(kp=nominal.split_kp, kd=nominal.split_kd,
                                         schedule=anti)
    controllers = {
        "balance": BalanceController(BalanceLaw(BalanceSchedule.from_params(params))),
        "height": HeightController(dc.replace(height_law, dt_s=dt)),
        "roll": RollController(dc.replace(config.roll, dt_s=dt)),
        "yaw": YawController(yaw_law),
        "split": SplitAngleController(dc.replace(split_law, dt_s=dt)),
    }
    command_inputs = []
    for name, system in controllers.items():
        builder.AddNamedSystem(f"{name}_controller", system)
        builder.Connect(estimator.GetOutputPort("estimate"), system.GetInputPort("estimate"))
        command_inputs.append(system.GetInputPort("command"))
    command = builder.ExportInput(command_inputs[0], "command")
    for port in command_inputs[1:]:  # one exported input feeds them all
        builder.ConnectInput(command, port)

    mixer = builder.AddNamedSystem("mixer", Mixer(g))
    for source, output, target in (("balance", "torque", "balance_torque"),
                                   ("height", "leg_force", "leg_force"),
                                   ("roll", "leg_force_delta", "leg_force_delta"),
                                   ("yaw", "wheel_torque_delta", "wheel_torque_delta"),
                                   ("split", "rod_torque_delta", "rod_torque_delta")):
        builder.Connect(controllers[source].GetOutputPort(output), mixer.GetInputPort(target))
    builder.Connect(estimator.GetOutputPort("estimate"), mixer.GetInputPort("estimate"))
    builder.ExportOutput(mixer.GetOutputPort("torque_command"), "torque_command")
    builder.ExportOutput(estimator.GetOutputPort("estimate"), "estimate")
    controller = builder.Build()
    controller.set_name("controller")
    return controller, dict(controllers, estimator=estimator, mixer=mixer)


def build_diablo_diagram(config: DiagramConfig) -> DiabloDiagram:
    params = config.params
    dt = params.balance.dt_s
    lin = config.linearization
    builder = DiagramBuilder()
    _, plant, scene_graph, handles = robot.build_plant(
        builder=builder, linearization=lin, finalize=False, terrain=config.terrain,
        geometry=params.geometry)
    plant.set_name("plant")
    if config.payload_kg > 0:
        _add_payload(plant, handles, config.payload_kg)
    plant.Finalize()
    if config.wheel_friction is not None:
        _set_wheel_friction(plant, scene_graph, handles, config.wheel_friction)

    nq = plant.num_positions()
    pos_idx = [handles.actuators[n].joint().position_start() for n in ACTUATORS.names]
    vel_idx = [nq + handles.actuators[n].joint().velocity_start() for n in ACTUATORS.names]
    nx = plant.num_multibody_states()
    noise = config.noise if not lin else dc.replace(config.noise, enabled=False)
    rng = np.random.default_rng(config.seed)

    def noise_source(name, size):
        if noise.enabled:
            src = RandomSource(RandomDistribution.kGaussian, size, dt)
        else:
            src = ConstantVectorSource(np.zeros(size))
        src.set_name(name)
        return builder.AddSystem(src)

    # Sensors.
    encoders = builder.AddNamedSystem(
        "encoders", JointEncoders(pos_idx, vel_idx, nx, noise))
    builder.Connect(plant.get_state_output_port(), encoders.GetInputPort("plant_state"))
    builder.Connect(noise_source("encoder_noise", 6).get_output_port(0),
                    encoders.GetInputPort("noise"))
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
    bias = draw_imu_bias(noise, rng) if config.imu_bias is None or not noise.enabled \
        else np.asarray(config.imu_bias, dtype=float)
    imu = builder.AddNamedSystem("imu", ImuSensor(noise, bias))
    builder.Connect(gyro.get_measurement_output_port(), imu.GetInputPort("angular_velocity"))
    builder.Connect(accel.get_measurement_output_port(), imu.GetInputPort("specific_force"))
    builder.Connect(noise_source("imu_noise", 6).get_output_port(0), imu.GetInputPort("noise"))

    # The controller: estimator, five controllers and the mixer, as one subdiagram.
    commands = builder.AddNamedSystem("commands", CommandSource(config.commands))
    controller, inner = build_controller(config)
    builder.AddSystem(controller)
    imu_out, joints_out = imu.GetOutputPort("imu"), encoders.GetOutputPort("joints")
    extra = {}
    faults = () if lin else tuple(config.faults)
    if any(f.kind in SENSOR_KINDS for f in faults):
        sensor_faults = builder.AddNamedSystem("sensor_faults", SensorFaults(faults, dt))
        builder.Connect(imu_out, sensor_faults.GetInputPort("imu"))
        builder.Connect(joints_out, sensor_faults.GetInputPort("joints"))
        imu_out = sensor_faults.GetOutputPort("imu")
        joints_out = sensor_faults.GetOutputPort("joints")
        extra["sensor_faults"] = sensor_faults
    if config.sensor_delay_s > 0.0:
        delay = builder.AddNamedSystem("sensor_delay", SensorDelay(config.sensor_delay_s, dt))
        builder.Connect(imu_out, delay.GetInputPort("imu"))
        builder.Connect(joints_out, delay.GetInputPort("joints"))
        imu_out, joints_out = delay.GetOutputPort("imu"), delay.GetOutputPort("joints")
        extra["sensor_delay"] = delay
    builder.Connect(imu_out, controller.GetInputPort("imu"))
    builder.Connect(joints_out, controller.GetInputPort("joints"))
    # Modes (control/modes.py): the manager's held mode reshapes the command the stack sees
    # and picks the torques; in balance both maps are the identity. Not in the
    # linearisation build, which is balance by definition.
    command_out = commands.GetOutputPort("command")
    stack_torque = controller.GetOutputPort("torque_command")
    if config.modes is not None and not lin:
        modes_config = dc.replace(config.modes, dt_s=dt)
        lumped = planar.lumped_parameters(NOMINAL_LEG_LENGTH_M)
        manager = builder.AddNamedSystem("mode_manager", ModeManager(
            modes_config, params.geometry.thigh_length_m, 0.5 * lumped.m_wheel,
            plant.CalcTotalMass(plant.CreateDefaultContext()) * lumped.g))
        shaper = builder.AddNamedSystem("command_shaper", CommandShaper(modes_config))
        mode_torque = builder.AddNamedSystem("mode_torque", ModeTorque(
            modes_config, params.geometry.thigh_length_m, params.geometry.wheel_radius_m))
        builder.Connect(command_out, shaper.GetInputPort("command"))
        builder.Connect(manager.GetOutputPort("mode"), shaper.GetInputPort("mode"))
        builder.Connect(command_out, manager.GetInputPort("command"))
        builder.Connect(controller.GetOutputPort("estimate"), manager.GetInputPort("estimate"))
        builder.Connect(imu_out, manager.GetInputPort("imu"))
        for port, source in (("stack_torque", stack_torque),
                             ("mode", manager.GetOutputPort("mode")),
                             ("estimate", controller.GetOutputPort("estimate")),
                             ("joints", joints_out),
                             ("command", shaper.GetOutputPort("command"))):
            builder.Connect(source, mode_torque.GetInputPort(port))
        command_out = shaper.GetOutputPort("command")
        stack_torque = mode_torque.GetOutputPort("torque_command")
        extra.update(mode_manager=manager, command_shaper=shaper, mode_torque=mode_torque)
    builder.Connect(command_out, controller.GetInputPort("command"))

    # Motors -> plant, by actuator name.
    motor = builder.AddNamedSystem(
        "motors", MotorModel(params.motor, np.asarray(config.motor_torque_scale, dtype=float)))
    torque_command = stack_torque
    if config.supervisor is not None and not lin:
        supervisor_config = dc.replace(
            config.supervisor, dt_s=dt, check_stale=config.supervisor.check_stale
            and noise.enabled)  # noise-free sensors can repeat a frame at rest
        supervisor = builder.AddNamedSystem(
            "supervisor", SafetySupervisor(supervisor_config, params.geometry))
        for port, source in (("torque_command", torque_command),
                             ("estimate", controller.GetOutputPort("estimate")),
                             ("command", command_out),
                             ("joints", joints_out), ("imu", imu_out)):
            builder.Connect(source, supervisor.GetInputPort(port))
        torque_command = supervisor.GetOutputPort("torque_command")
        extra["supervisor"] = supervisor
    builder.Connect(torque_command, motor.GetInputPort("torque_command"))
    select_rates = np.zeros((6, nx))
    for k, i in enumerate(vel_idx):
        select_rates[k, i] = 1.0
    joint_rates = builder.AddNamedSystem("joint_rates", MatrixGain(select_rates))
    builder.Connect(plant.get_state_output_port(), joint_rates.get_input_port())
    builder.Connect(joint_rates.get_output_port(), motor.GetInputPort("joint_rates"))
    to_plant = np.zeros((plant.num_actuated_dofs(), 6))
    for k, name in enumerate(ACTUATORS.names):
        to_plant[handles.actuators[name].input_start(), k] = 1.0
    actuation = builder.AddNamedSystem("actuation_order", MatrixGain(to_plant))
    torque = motor.GetOutputPort("torque")
    if any(f.kind in MOTOR_KINDS for f in faults):
        motor_faults = builder.AddNamedSystem(
            "motor_faults", MotorFaults(faults, params.motor.stall_torque_nm))
        builder.Connect(torque, motor_faults.GetInputPort("torque"))
        torque = motor_faults.GetOutputPort("torque")
        extra["motor_faults"] = motor_faults
    builder.Connect(torque, actuation.get_input_port())
    if "mode_manager" in extra:  # the manager's contact estimate reads the motors' torques
        builder.Connect(torque, extra["mode_manager"].GetInputPort("torque"))
        status = (extra["supervisor"].GetOutputPort("status") if "supervisor" in extra
                  else builder.AddNamedSystem("no_supervisor",
                                              ConstantVectorSource(np.zeros(3))).get_output_port())
        builder.Connect(status, extra["mode_manager"].GetInputPort("supervisor_status"))
    builder.Connect(actuation.get_output_port(), plant.get_actuation_input_port())

    if config.pushes and not lin:
        pushes = builder.AddNamedSystem("pushes", PushSource(handles.head.index(), config.pushes))
        builder.Connect(pushes.get_output_port(), plant.get_applied_spatial_force_input_port())

    loggers = {}
    if not lin:
        for name, port in (("state", plant.get_state_output_port()),
                           ("torque", torque),
                           ("estimate", controller.GetOutputPort("estimate")),
                           ("command", command_out)):
            loggers[name] = LogVectorOutput(port, builder, LOG_PERIOD_S)
            loggers[name].set_name(f"{name}_log")
        if "mode_manager" in extra:
            loggers["mode"] = LogVectorOutput(
                extra["mode_manager"].GetOutputPort("mode"), builder, LOG_PERIOD_S)
            loggers["mode"].set_name("mode_log")
        if "supervisor" in extra:
            loggers["supervisor"] = LogVectorOutput(
                extra["supervisor"].GetOutputPort("status"), builder, LOG_PERIOD_S)
            loggers["supervisor"].set_name("supervisor_log")

    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(controller.GetOutputPort("estimate"), "estimate")
    builder.ExportOutput(command_out, "command")
    builder.ExportOutput(torque, "torque")
    diagram = builder.Build()
    diagram.set_name("diablo")
    systems = dict(inner, controller=controller, imu=imu, encoders=encoders, motors=motor,
                   commands=commands, **extra)
    return DiabloDiagram(diagram, plant, scene_graph, handles, systems, loggers, config,
                         pos_idx, vel_idx)


def ideal_static_imu(plant, plant_context, handles) -> np.ndarray:
    """What a resting IMU reads in this pose: no rotation, the reaction to gravity."""
    X_WI = handles.imu.CalcPoseInWorld(plant_context)
    g_W = plant.gravity_field().gravity_vector()
    return np.concatenate([np.zeros(3), -X_WI.rotation().inverse().multiply(g_W)])


def prime(built: DiabloDiagram, context) -> None:
    """Start the estimator and the controllers as a robot that booted at rest in this pose.

    The estimator takes the encoders and a resting IMU reading (its start-up calibration);
    each controller's held output is its law's output for that estimate and the command at
    t = 0 (so the first millisecond is not torque-free). Call after setting the plant state.
    It also applies the config's head variation to the plant's parameters.
    """
    plant, systems = built.plant, built.systems
    set_head_variation(built, context)  # the robot's own parameters, before it boots
    plant_context = plant.GetMyContextFromRoot(context)
    imu = ideal_static_imu(plant, plant_context, built.robot)
    joints = systems["encoders"].GetOutputPort("joints").Eval(
        systems["encoders"].GetMyContextFromRoot(context))
    est_context = systems["estimator"].GetMyMutableContextFromRoot(context)
    systems["estimator"].prime(est_context, imu, joints)
    for name in ("sensor_faults", "sensor_delay"):  # they hold the same resting readings
        if name in systems:
            system = systems[name]
            system.prime(system.GetMyMutableContextFromRoot(context), imu, joints)
    estimate = systems["estimator"].GetOutputPort("estimate").Eval(est_context)
    command = built.config.commands.evaluate(context.get_time())
    for name in ("balance", "height", "roll", "yaw", "split"):
        system = systems[name]
        sub = system.GetMyMutableContextFromRoot(context)
        law = system.law
        output, memory = law.step(estimate, command, np.zeros(law.memory_size))
        sub.SetDiscreteState(system.output_state, np.asarray(output, dtype=float))
        if law.memory_size:
            memory = np.asarray(memory, dtype=float)
            if name == "balance":
                memory[:] = 0.0  # integrals and x_d start at zero (x reads 0 at start)
            sub.SetDiscreteState(system.memory_state, memory)
