"""The 3D DIABLO as a Drake MultibodyPlant: closed-chain parallelogram legs, terrain, poses.

The robot lives in ``models/diablo.urdf`` (package ``diablo_drake_models``); this module adds
it to a plant, chooses its base (floating, planar or welded), adds the terrain and sets
initial states that respect the leg loops and touch the ground.

Conventions are those of :mod:`diablo_drake.params` and :mod:`diablo_drake.model.kinematics`:
every sagittal joint angle is a right-handed rotation about the robot's +y on both sides.
On the loop manifold of each leg ``knee_passive = -knee`` and ``coupler = knee``, so the shin
and the wheel motor keep the absolute angle ``pitch + hip`` of the hip-motor link's arm.

Joints, bodies and actuators are looked up by name (:data:`SIDES` x ``hip``, ``knee``,
``knee_passive``, ``wheel``, ``coupler``); never by index.
"""

# Size: about 530 lines, above the package's ~450. Adding the robot (the legs' loop
# constraints, actuators, rollers, handles), setting its poses on the loop manifold and
# reading them back are one set of conventions (the sign of every sagittal joint, the
# knee_passive = -knee and coupler = knee closure, the wheel-on-ground offsets); the setters
# and readers are each other's tests. The terrain is model/terrain.py.

import copy
import dataclasses as dc
import importlib.resources
import math
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    SceneGraph,
    SceneGraphConfig,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PlanarJoint,
    QuaternionFloatingJoint,
)
from pydrake.systems.framework import DiagramBuilder

from diablo_drake.model import kinematics
from diablo_drake.model.terrain import FLAT_TERRAIN, TerrainConfig, add_terrain
from diablo_drake.params import BalanceDesign, Geometry
from diablo_drake.signals import ACTUATORS, SIDES

PACKAGE_NAME = "diablo_drake_models"
#: The model folder (``models/`` at the repository root), installed as the package data of
#: ``diablo_drake.models`` (setup.py): found in a wheel as in an editable install.
MODELS_DIR = Path(str(importlib.resources.files("diablo_drake.models")))
PACKAGE_XML = MODELS_DIR / "package.xml"
MODEL_URL = f"package://{PACKAGE_NAME}/diablo.urdf"

LEG_JOINTS = ("hip", "knee", "knee_passive", "wheel", "coupler")
ACTUATED = ("hip", "knee", "wheel")
ROLLERS = ("front_left", "front_right", "rear_left", "rear_right")

_GEOMETRY = Geometry()


# --------------------------------------------------------------------------------------------
# Plant configuration
# --------------------------------------------------------------------------------------------
def make_plant_config(*, linearization: bool = False, time_step: float = 1e-3,
                      contact_approximation: str = "lagged",
                      base: MultibodyPlantConfig | None = None) -> MultibodyPlantConfig:
    """Discrete plant, point contact, SAP solver (``lagged``, ``similar`` or ``sap``: all are
    solved by SAP, the only solver that takes the legs' ball constraints).

    ``base``: a config's ``plant`` (its contact solver's settings, ``contact_approximation``
    then ignored), with the step, the contact model and the sampled ports set here.
    ``linearization=True`` turns the sampled output ports off so ``Linearize`` and
    ``FirstOrderTaylorApproximation`` work (keep a separate build for simulation).
    """
    if base is not None:
        contact_approximation = base.discrete_contact_approximation
    if contact_approximation not in ("lagged", "similar", "sap"):
        raise ValueError(f"contact_approximation={contact_approximation!r}: allowed "
                         "'lagged', 'similar', 'sap' (SAP-solved; needed by the constraints)")
    if not time_step > 0:
        raise ValueError(f"time_step={time_step}: must be > 0 (constraints need a discrete plant)")
    config = copy.deepcopy(base) if base is not None else MultibodyPlantConfig()
    config.time_step = time_step
    config.contact_model = "point"
    config.discrete_contact_approximation = contact_approximation
    config.use_sampled_output_ports = not linearization
    return config


def make_scene_graph_config() -> SceneGraphConfig:
    """SceneGraph's settings for the point-contact plant: Drake's defaults without the
    hydroelastic modulus and resolution hint.

    SceneGraph writes its default proximity properties into every collision geometry that
    lacks them. With a hydroelastic modulus and a resolution hint a rigid geometry is enrolled
    in deformable contact, and a half space (the ground) cannot be: Drake warns "Rigid
    (non-deformable) half spaces are not currently supported for deformable contact" at each
    build. The plant has no deformable bodies and no hydroelastic geometry (the compliance type
    stays ``undefined``), so neither property is read; without them the ground is not
    enrolled and nothing else changes.
    """
    config = SceneGraphConfig()
    config.default_proximity_properties.hydroelastic_modulus = None
    config.default_proximity_properties.resolution_hint = None
    return config


# --------------------------------------------------------------------------------------------
# Handles
# --------------------------------------------------------------------------------------------
@dc.dataclass
class LegHandles:
    """One leg's joints, bodies, actuators and loop constraint."""

    side: str
    hip: object
    knee: object
    knee_passive: object
    wheel: object
    coupler: object
    hip_link: object
    thigh: object
    shin: object
    coupler_link: object
    wheel_link: object
    actuators: dict
    ball_constraint: object | None
    stator_link: object | None = None  # the wheel motor's stator, when split from the wheel


@dc.dataclass
class DiabloHandles:
    """Named handles of one DIABLO in a plant (see :func:`add_diablo`).

    ``base``: ``"floating"`` (a QuaternionFloatingJoint ``floating_base``), ``"planar"``
    (PlanarJoint ``planar_base`` whose positions are ``[z, x, pitch]``: its frame has x along
    world z, y along world x, z along world +y, so its angle is the head pitch) or
    ``"welded"`` (head welded to the world at ``X_WH``).
    """

    model_instance: object
    head: object
    battery: object
    imu: object
    base: str
    base_joint: object | None
    X_WH: RigidTransform | None
    legs: dict
    joints: dict
    actuators: dict
    ball_constraints: dict
    rollers: dict
    roller_links: dict
    terrain: TerrainConfig | None
    terrain_geometry_ids: list = dc.field(default_factory=list)
    geometry: Geometry = dc.field(default_factory=Geometry)

    def leg(self, side: str) -> LegHandles:
        if side not in self.legs:
            raise ValueError(f"side={side!r}: allowed {SIDES}")
        return self.legs[side]


def add_diablo(
    plant: MultibodyPlant,
    *,
    floating_base: bool = True,
    planar: bool = False,
    loop_closure: bool = True,
    terrain: TerrainConfig | None = FLAT_TERRAIN,
    X_WH: RigidTransform | None = None,
    geometry: Geometry = _GEOMETRY,
    parser: Parser | None = None,
    head_mass_scale: float = 1.0,
    head_com_offset_m=(0.0, 0.0, 0.0),
    spinning_mass_fraction: float = 1.0,
) -> DiabloHandles:
    """Add DIABLO (and the terrain, unless ``terrain=None``) to an unfinalised plant.

    Bases: ``planar=True`` a PlanarJoint in the world's x-z plane (x, z, pitch);
    ``floating_base=True`` (default) a 6-DoF QuaternionFloatingJoint; else the head is
    welded to the world at ``X_WH`` (default 0.6 m up, level). ``loop_closure=False`` removes
    the two ball constraints from the model file (open-chain legs). The head and wheel
    keywords vary the model file (:func:`varied_model_text`).
    """
    if plant.is_finalized():
        raise ValueError("add_diablo: the plant is already finalised")
    if parser is None:
        parser = Parser(plant)
    parser.package_map().AddPackageXml(str(PACKAGE_XML))
    ids_before = set(plant.GetConstraintIds())
    text = varied_model_text(head_mass_scale, head_com_offset_m, spinning_mass_fraction)
    if text is None:
        (model,) = parser.AddModelsFromUrl(MODEL_URL)
    else:  # a variation of the robot is a variation of its model file
        (model,) = parser.AddModelsFromString(text, "urdf")
    new_ids = [i for i in plant.GetConstraintIds() if i not in ids_before]
    if len(new_ids) != len(SIDES):
        raise RuntimeError(f"{MODEL_URL}: expected 2 ball constraints, found {len(new_ids)}")
    # The file declares the left leg's constraint first (Parser keeps declaration order).
    ball = dict(zip(SIDES, sorted(new_ids, key=lambda i: i.get_value()), strict=True))
    if not loop_closure:
        for cid in ball.values():
            plant.RemoveConstraint(cid)
        ball = {}

    head = plant.GetBodyByName("head", model)
    world = plant.world_frame()
    base_joint = None
    if planar:
        R_WF = RotationMatrix(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))
        F = plant.AddFrame(FixedOffsetFrame("planar_base_F", world, RigidTransform(R_WF)))
        M = plant.AddFrame(FixedOffsetFrame("planar_base_M", head.body_frame(),
                                            RigidTransform(R_WF), model))
        base_joint = plant.AddJoint(PlanarJoint("planar_base", F, M))
        base, X_WH = "planar", None
    elif floating_base:
        base_joint = plant.AddJoint(
            QuaternionFloatingJoint("floating_base", world, head.body_frame()))
        base, X_WH = "floating", None
    else:
        X_WH = RigidTransform([0.0, 0.0, 0.6]) if X_WH is None else X_WH
        plant.WeldFrames(world, head.body_frame(), X_WH)
        base = "welded"

    joints, actuators, legs = {}, {}, {}
    for side in SIDES:
        j = {k: plant.GetJointByName(f"{side}_{k}_joint", model) for k in LEG_JOINTS}
        a = {k: plant.GetJointActuatorByName(f"{side}_{k}", model) for k in ACTUATED}
        joints.update({f"{side}_{k}": v for k, v in j.items()})
        actuators.update({f"{side}_{k}": v for k, v in a.items()})
        legs[side] = LegHandles(
            side=side, **j,
            hip_link=plant.GetBodyByName(f"{side}_hip_link", model),
            thigh=plant.GetBodyByName(f"{side}_thigh", model),
            shin=plant.GetBodyByName(f"{side}_shin", model),
            coupler_link=plant.GetBodyByName(f"{side}_coupler", model),
            wheel_link=plant.GetBodyByName(f"{side}_wheel", model),
            actuators=a,
            ball_constraint=ball.get(side),
            stator_link=(plant.GetBodyByName(f"{side}_wheel_stator", model)
                         if plant.HasBodyNamed(f"{side}_wheel_stator", model) else None),
        )
    rollers = {r: plant.GetJointByName(f"{r}_roller_joint", model) for r in ROLLERS}
    roller_links = {r: plant.GetBodyByName(f"{r}_roller", model) for r in ROLLERS}
    joints.update({f"{r}_roller": v for r, v in rollers.items()})
    terrain_ids = [] if terrain is None else add_terrain(plant, terrain, geometry)
    return DiabloHandles(
        model_instance=model,
        head=head,
        battery=plant.GetBodyByName("battery", model),
        imu=plant.GetFrameByName("imu", model),
        base=base,
        base_joint=base_joint,
        X_WH=X_WH,
        legs=legs,
        joints=joints,
        actuators=actuators,
        ball_constraints=ball,
        rollers=rollers,
        roller_links=roller_links,
        terrain=terrain,
        terrain_geometry_ids=terrain_ids,
        geometry=geometry,
    )


def actuation_matrix(plant: MultibodyPlant, handles: DiabloHandles) -> np.ndarray:
    """The ``(plant.num_actuated_dofs(), 6)`` 0/1 matrix that takes the six motor torques in
    :data:`~diablo_drake.signals.ACTUATORS` order to the plant's actuation input order."""
    to_plant = np.zeros((plant.num_actuated_dofs(), ACTUATORS.size))
    for k, name in enumerate(ACTUATORS.names):
        to_plant[handles.actuators[name].input_start(), k] = 1.0
    return to_plant


def actuated_state_indices(plant: MultibodyPlant,
                           handles: DiabloHandles) -> tuple[list[int], list[int]]:
    """Where the six motor joints' angles and rates (``ACTUATORS`` order) sit in the plant's
    state vector ``[q, v]`` (the rates offset by ``num_positions``)."""
    nq = plant.num_positions()
    joints = [handles.actuators[n].joint() for n in ACTUATORS.names]
    return [j.position_start() for j in joints], [nq + j.velocity_start() for j in joints]


def joint_rate_matrix(plant: MultibodyPlant, handles: DiabloHandles) -> np.ndarray:
    """The ``(6, plant.num_multibody_states())`` 0/1 matrix that picks the six motor joints'
    rates (``ACTUATORS`` order) out of the plant's state."""
    _, vel_idx = actuated_state_indices(plant, handles)
    select = np.zeros((ACTUATORS.size, plant.num_multibody_states()))
    for k, i in enumerate(vel_idx):
        select[k, i] = 1.0
    return select


def head_variation_urdf(mass_scale: float, com_offset_m) -> str:
    """The model file with the head's mass and rotational inertia (about its CoM) scaled by
    ``mass_scale`` and its CoM moved by ``com_offset_m`` (head frame, m)."""
    import re

    text = (MODELS_DIR / "diablo.urdf").read_text()
    start = text.index('<link name="head"')
    end = text.index("</inertial>", start)
    block = text[start:end]

    def scaled(match):
        return f'{match.group(1)}="{float(match.group(2)) * mass_scale!r}"'

    new = re.sub(r'(value|ixx|ixy|ixz|iyy|iyz|izz)="([-0-9.eE+]+)"', scaled, block)
    origin = re.search(r'<origin xyz="([^"]+)"', new)
    xyz = [float(v) + float(d) for v, d in zip(origin.group(1).split(), com_offset_m,
                                                strict=True)]
    new = new.replace(origin.group(0), '<origin xyz="{} {} {}"'.format(*map(repr, xyz)), 1)
    return text[:start] + new + text[end:]


def varied_model_text(head_mass_scale: float = 1.0, head_com_offset_m=(0.0, 0.0, 0.0),
                      spinning_mass_fraction: float = 1.0):
    """The model file's text for a varied head or a split wheel motor
    (:mod:`diablo_drake.model.wheel_rotor`), or ``None`` for the nominal file.

    The one "nominal file or varied one" decision: :func:`add_diablo` loads the nominal
    file by its package URL (``None``), and :func:`diablo_drake.mujoco.model.urdf_text`
    reads the same file, so the two never disagree on which model a config gives.
    """
    from diablo_drake.model.wheel_rotor import split_wheel_model

    if head_mass_scale == 1.0 and not any(head_com_offset_m) and spinning_mass_fraction == 1.0:
        return None
    return split_wheel_model(head_variation_urdf(head_mass_scale, head_com_offset_m),
                             spinning_mass_fraction)


def head_options(robot_config) -> dict:
    """:func:`add_diablo`'s model keywords (the head's, the wheel motor's split) of a
    ``RobotConfig`` (``config.robot``).

    Plain floats and a tuple, so every plant built from one config (the station's, the
    MuJoCo mirror's) gets the same head from the same conversion.
    """
    return {
        "head_mass_scale": float(robot_config.head_mass_scale),
        "head_com_offset_m": tuple(float(v) for v in robot_config.head_com_offset_m),
        "spinning_mass_fraction": float(robot_config.wheel.spinning_mass_fraction),
    }


def build_plant(
    *,
    config: MultibodyPlantConfig | None = None,
    linearization: bool = False,
    time_step: float = 1e-3,
    builder: DiagramBuilder | None = None,
    finalize: bool = True,
    **add_diablo_kwargs,
) -> tuple[DiagramBuilder, MultibodyPlant, SceneGraph, DiabloHandles]:
    """A builder holding plant + scene graph with DIABLO in it (finalised by default).

    ``config`` overrides :func:`make_plant_config` (``linearization``, ``time_step``); the
    scene graph takes :func:`make_scene_graph_config`; the other keywords go to
    :func:`add_diablo`.
    """
    if config is None:
        config = make_plant_config(linearization=linearization, time_step=time_step)
    builder = DiagramBuilder() if builder is None else builder
    plant, scene_graph = AddMultibodyPlant(config, make_scene_graph_config(), builder)
    handles = add_diablo(plant, **add_diablo_kwargs)
    if finalize:
        plant.Finalize()
    return builder, plant, scene_graph, handles


# --------------------------------------------------------------------------------------------
# Configuration helpers
# --------------------------------------------------------------------------------------------
def set_base_pose(plant, context, handles: DiabloHandles, *, x_m=0.0, z_m=0.0, pitch_rad=0.0,
                  y_m=0.0) -> None:
    """Place the head (its origin, the hip-axis midpoint) at (x, y, z), pitched about +y.

    Floating: full pose; planar: x, z, pitch (y ignored); welded: not movable (ValueError).
    """
    if handles.base == "floating":
        X = RigidTransform(RotationMatrix.MakeYRotation(pitch_rad), [x_m, y_m, z_m])
        handles.base_joint.SetPose(context, X)
    elif handles.base == "planar":
        handles.base_joint.set_translation(context, [z_m, x_m])
        handles.base_joint.set_rotation(context, pitch_rad)
    else:
        raise ValueError("set_base_pose: the head is welded to the world (floating_base=False)")


def set_leg(plant, context, handles: DiabloHandles, side: str, *, hip_rad, knee_rad,
            wheel_rad=0.0) -> None:
    """Set one leg's motor angles and its passive joints on the loop manifold."""
    leg = handles.leg(side)
    leg.hip.set_angle(context, hip_rad)
    leg.knee.set_angle(context, knee_rad)
    leg.knee_passive.set_angle(context, -knee_rad)
    leg.coupler.set_angle(context, knee_rad)
    leg.wheel.set_angle(context, wheel_rad)


def _zero_velocities(plant, context, handles):
    model = handles.model_instance
    plant.SetVelocities(context, model, np.zeros(plant.num_velocities(model)))


def _set_both_legs_rolling(plant, context, handles, *, leg_length_m, pendulum_rad, pitch_rad,
                           x_m, z_hip_m):
    knee = float(kinematics.knee_from_leg_length(leg_length_m, handles.geometry.thigh_length_m))
    _, hip, _, wheel = kinematics.controller_to_joint_state(
        pitch_rad, pendulum_rad, x_m, leg_length_m, handles.geometry.wheel_radius_m,
        handles.geometry.thigh_length_m)
    for side in SIDES:
        set_leg(plant, context, handles, side, hip_rad=hip, knee_rad=knee, wheel_rad=wheel)
    for r in handles.rollers.values():
        r.set_angle(context, 0.0)
    if handles.base != "welded":
        # The wheel axis sits at x_m, R up; the hip axis L (sin theta, cos theta) from it.
        set_base_pose(plant, context, handles,
                      x_m=x_m + leg_length_m * math.sin(pendulum_rad),
                      z_m=z_hip_m, pitch_rad=pitch_rad)
    _zero_velocities(plant, context, handles)


def standing_state(plant, context, handles: DiabloHandles, leg_length_m: float = 0.20,
                   pendulum_rad: float = 0.0, pitch_rad: float = 0.0, x_m: float = 0.0,
                   ground_z_m: float = 0.0) -> None:
    """Both legs at ``leg_length_m`` and rod angle ``pendulum_rad`` (world, about +y), head
    pitch ``pitch_rad``, wheel axes at x = ``x_m`` with the wheel spheres' bottoms exactly on
    z = ``ground_z_m`` (flat ground, or a plateau's top); velocities zero. The wheel joints
    are set so that ``kinematics.joint_to_controller_state`` gives x = ``x_m``. A welded base
    keeps its pose.
    """
    R = handles.geometry.wheel_radius_m
    _set_both_legs_rolling(plant, context, handles, leg_length_m=leg_length_m,
                           pendulum_rad=pendulum_rad, pitch_rad=pitch_rad, x_m=x_m,
                           z_hip_m=ground_z_m + R + leg_length_m * math.cos(pendulum_rad))


def crouched_state(plant, context, handles: DiabloHandles,
                   leg_length_m: float = BalanceDesign().leg_length_min_m,
                   pendulum_rad: float = 0.0, pitch_rad: float = 0.0, x_m: float = 0.0) -> None:
    """:func:`standing_state` at the shortest balancing leg (params.BalanceDesign: 0.06 m,
    rollers 2 cm clear of the ground with the head level)."""
    standing_state(plant, context, handles, leg_length_m, pendulum_rad, pitch_rad, x_m)


def crawling_state(plant, context, handles: DiabloHandles, x_m: float = 0.0,
                   knee_rad: float = _GEOMETRY.knee_angle_crawl_rad,
                   ground_z_m: float = 0.0) -> None:
    """Head level on its four rollers (their sphere bottoms exactly on z = ``ground_z_m``,
    flat ground or a plateau's top), legs folded to
    ``knee_rad`` (default: the folded limit). The folded leg (0.0375 m) is slightly longer than
    the hip's height over a wheel axis on the ground (0.1306 - R = 0.0371 m), so the rod leans
    forward (wheel ahead of the hip, negative rod angle) by the angle that puts the wheels
    exactly on the ground too; if the leg is shorter than that, the rods stay vertical and the
    wheels hover. Forward, because there the pose is at rest with zero torque: moving the
    wheel along the ground would unfold the knee and lift the thigh, so gravity keeps the
    knee on its folded limit. (Leaning back, the thigh would drop and the leg swing out.)
    """
    g = handles.geometry
    z_hip = g.roller_radius_m - g.roller_z_m
    L = float(kinematics.leg_length(knee_rad, g.thigh_length_m))
    reach = (z_hip - g.wheel_radius_m) / L
    theta = -math.acos(reach) if reach < 1.0 else 0.0
    _set_both_legs_rolling(plant, context, handles, leg_length_m=L, pendulum_rad=theta,
                           pitch_rad=0.0, x_m=x_m, z_hip_m=ground_z_m + z_hip)


# --------------------------------------------------------------------------------------------
# Kinematics read from the plant
# --------------------------------------------------------------------------------------------
def head_pitch(plant, context, handles: DiabloHandles) -> float:
    """Head pitch about world +y (roll-pitch-yaw convention)."""
    from pydrake.math import RollPitchYaw

    X_WH = plant.EvalBodyPoseInWorld(context, handles.head)
    return float(RollPitchYaw(X_WH.rotation()).pitch_angle())


def hip_position_in_head(handles: DiabloHandles, side: str) -> np.ndarray:
    """Hip joint centre in the head frame, from the joint's frame on the head."""
    return handles.leg(side).hip.frame_on_parent().GetFixedPoseInBodyFrame().translation()


def wheel_from_hip(plant, context, handles: DiabloHandles, side: str,
                   expressed_in: str = "head") -> np.ndarray:
    """Wheel axis centre relative to the hip joint, from the plant's own kinematics, expressed
    in the head frame (``"head"``) or in world axes (``"world"``)."""
    leg = handles.leg(side)
    p_H = plant.CalcPointsPositions(context, leg.wheel_link.body_frame(), np.zeros(3),
                                    handles.head.body_frame())[:, 0]
    d_H = p_H - hip_position_in_head(handles, side)
    if expressed_in == "head":
        return d_H
    if expressed_in == "world":
        return plant.EvalBodyPoseInWorld(context, handles.head).rotation().multiply(d_H)
    raise ValueError(f"expressed_in={expressed_in!r}: allowed 'head', 'world'")


def leg_from_plant(plant, context, handles: DiabloHandles, side: str) -> tuple[float, float]:
    """(leg length, rod angle) measured on the plant: the hip-to-wheel-axis vector in the
    heading frame (world turned by the head's yaw), its length in the sagittal plane and its
    angle from the downward vertical about the heading frame's +y."""
    from pydrake.math import RollPitchYaw

    R_WH = plant.EvalBodyPoseInWorld(context, handles.head).rotation()
    yaw = RollPitchYaw(R_WH).yaw_angle()
    d = RotationMatrix.MakeZRotation(-yaw).multiply(
        wheel_from_hip(plant, context, handles, side, "world"))
    return float(math.hypot(d[0], d[2])), float(math.atan2(-d[0], -d[2]))


def joint_angles(plant, context, handles: DiabloHandles, side: str) -> dict[str, float]:
    """Head pitch and one leg's motor angles as the encoders/IMU read them."""
    leg = handles.leg(side)
    return {
        "pitch": head_pitch(plant, context, handles),
        "hip": float(leg.hip.get_angle(context)),
        "knee": float(leg.knee.get_angle(context)),
        "wheel": float(leg.wheel.get_angle(context)),
    }


def leg_from_joints(plant, context, handles: DiabloHandles, side: str) -> tuple[float, float]:
    """(leg length, rod angle) from joint angles via :mod:`kinematics`."""
    q = joint_angles(plant, context, handles, side)
    g = handles.geometry
    _, theta, _ = kinematics.joint_to_controller_state(q["pitch"], q["hip"], q["knee"],
                                                       q["wheel"], g.wheel_radius_m)
    return float(kinematics.leg_length(q["knee"], g.thigh_length_m)), float(theta)


def loop_closure_error(plant, context, handles: DiabloHandles, side: str) -> float:
    """Distance (m) between the coupler's far pin and the shin's pin: zero when closed."""
    leg, g = handles.leg(side), handles.geometry
    p_coupler = plant.CalcPointsPositions(context, leg.coupler_link.body_frame(),
                                          [g.coupler_length_m, 0.0, 0.0], plant.world_frame())
    p_shin = plant.CalcPointsPositions(context, leg.shin.body_frame(),
                                       [g.arm_length_m, 0.0, 0.0], plant.world_frame())
    return float(np.linalg.norm(p_coupler - p_shin))
