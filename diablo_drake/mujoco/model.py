"""The DIABLO of ``models/diablo.urdf`` as an MJCF model, and the map between the two
engines' states.

:func:`mjcf` reads the URDF (``xml.etree``) and writes the same tree: every link a body
with the file's mass, CoM and inertia (``fullinertia``, so MuJoCo takes them as given:
``inertiafromgeom="false"``), every joint a hinge with the file's axis and limits (fixed
joints are bodies without a joint), the head on a free joint. The parallelogram loops that
Drake closes with the file's ``drake:ball_constraint`` (coupler's far pin to the shin's
pin) are closed here by ``connect`` equality constraints between two sites at those same
points. Contact geometry is the file's collision geometry (the wheels are spheres of the
wheel radius, as in Drake), and the terrain is :func:`diablo_drake.model.terrain.add_terrain`'s
(a half-space at z = 0 plus the boxes of :func:`~diablo_drake.model.terrain.terrain_boxes`).

Contact and constraint parameters (:class:`MujocoContact`) are chosen, not derived: the two
engines' contact models differ (docs/crosscheck.md says how and what it does).
"""

from __future__ import annotations

import dataclasses as dc
import xml.etree.ElementTree as ET

import numpy as np

from diablo_drake.signals import ACTUATORS

_DRAKE_NS = "{http://drake.mit.edu}"
#: The six motor joints in ``ACTUATORS`` order (the URDF's names).
MOTOR_JOINTS = tuple(f"{name}_joint" for name in ACTUATORS.names)
#: The collision group bits: the robot collides with the terrain only (Drake's plant sees
#: no contact between the robot's own bodies either: the wheels, rollers and head never meet).
_ROBOT_BITS, _TERRAIN_BITS = 2, 1


@dc.dataclass(frozen=True)
class MujocoContact:
    """MuJoCo's soft-constraint parameters for the contacts, the loops and the knee limits.

    ``contact_solref``: (time constant s, damping ratio) of a contact. Drake's tyre is a
    1e5 N/m point contact with Hunt-Crossley dissipation about critical for a wheel's share
    of the mass, a natural frequency of sqrt(1e5 / 11.4 kg) = 93 rad/s; MuJoCo's contact is
    acceleration-based, and 1 / 93 rad/s = 0.0107 s at damping ratio 1 gives it about the
    same frequency whatever the load. ``contact_solimp``: MuJoCo's default impedance.
    ``loop_solref``: the parallelogram ``connect`` constraints; 2 ms (two time steps, the
    stiffest MuJoCo advises) for a near-rigid pin like SAP's, and ``loop_solimp`` an
    impedance of 0.99..0.999, MuJoCo's stiffest range (the pin gaps it leaves:
    docs/crosscheck.md).
    ``limit_solref``: the knee's joint limits, 2 ms likewise.
    """

    contact_solref: tuple[float, float] = (0.0107, 1.0)
    contact_solimp: tuple[float, ...] = (0.9, 0.95, 0.001, 0.5, 2.0)
    loop_solref: tuple[float, float] = (0.002, 1.0)
    loop_solimp: tuple[float, ...] = (0.99, 0.999, 0.001, 0.5, 2.0)
    limit_solref: tuple[float, float] = (0.002, 1.0)
    timestep_s: float = 0.001
    integrator: str = "implicitfast"
    cone: str = "elliptic"


def _floats(text: str | None, default="0 0 0") -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


def _rpy_matrix(rpy) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw, R = Rz(yaw) Ry(pitch) Rx(roll): Drake's RollPitchYaw."""
    from pydrake.math import RollPitchYaw

    return RollPitchYaw(np.asarray(rpy, dtype=float)).ToRotationMatrix().matrix()


def _quat(R: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix (MuJoCo's order)."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(9))
    return q


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _drake_pair_friction(mu_robot: float, mu_terrain: float) -> float:
    """Drake's combination of two friction coefficients, 2 mu1 mu2 / (mu1 + mu2). MuJoCo
    takes the larger of two geoms' (or the higher ``priority``'s): the robot's geoms carry
    the pair's value with priority 1."""
    return 2.0 * mu_robot * mu_terrain / (mu_robot + mu_terrain)


def urdf_text(config) -> str:
    """The model file's text for ``config`` (its head variation, as the station reads it)."""
    from diablo_drake.model import robot

    # The same head keywords and the same nominal-or-varied choice as the station's plant.
    text = robot.varied_model_text(**robot.head_options(config.robot))
    if text is None:
        return (robot.MODELS_DIR / "diablo.urdf").read_text()
    return text


def mjcf(config=None, contact: MujocoContact | None = None) -> str:
    """The MJCF text of the robot and the terrain of ``config`` (a
    :class:`~diablo_drake.config.DiabloConfig`; default the ``balance`` scenario's)."""
    from diablo_drake.config import load_config
    from diablo_drake.model.terrain import TERRAIN_FRICTION

    config = load_config("balance", warn=False) if config is None else config
    contact = contact or MujocoContact()
    urdf = ET.fromstring(urdf_text(config))
    links = {link.get("name"): link for link in urdf.findall("link")}
    joints = [j for j in urdf.findall("joint")]
    children: dict[str, list] = {}
    parent_of = {}
    for j in joints:
        children.setdefault(j.find("parent").get("link"), []).append(j)
        parent_of[j.find("child").get("link")] = j
    roots = [name for name in links if name not in parent_of]
    if roots != ["head"]:
        raise ValueError(f"models/diablo.urdf: expected the one root link 'head', got {roots}")
    terrain_mu = TERRAIN_FRICTION[1]  # discrete solvers use the dynamic coefficient
    wheel_mu = None if config.robot.wheel_friction is None else float(config.robot.wheel_friction)

    root = ET.Element("mujoco", model="diablo")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(root, "option", timestep=repr(contact.timestep_s),
                  integrator=contact.integrator, cone=contact.cone, gravity="0 0 -9.81")
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", solref=_fmt(contact.contact_solref),
                  solimp=_fmt(contact.contact_solimp), condim="3")
    ET.SubElement(default, "equality", solref=_fmt(contact.loop_solref),
                  solimp=_fmt(contact.loop_solimp))
    ET.SubElement(default, "joint", solreflimit=_fmt(contact.limit_solref))
    world = ET.SubElement(root, "worldbody")
    _add_terrain(world, config.terrain, terrain_mu)

    sites = {}  # link name -> list of (site name, position)
    loops = []  # (site A, site B) per ball constraint
    for c in urdf.findall(f"{_DRAKE_NS}ball_constraint"):
        a = c.find(f"{_DRAKE_NS}ball_constraint_body_A").get("name")
        b = c.find(f"{_DRAKE_NS}ball_constraint_body_B").get("name")
        p_a = _floats(c.find(f"{_DRAKE_NS}ball_constraint_p_AP").get("value"))
        p_b = _floats(c.find(f"{_DRAKE_NS}ball_constraint_p_BQ").get("value"))
        sites.setdefault(a, []).append((f"{a}_loop_pin", p_a))
        sites.setdefault(b, []).append((f"{b}_loop_pin", p_b))
        loops.append((f"{a}_loop_pin", f"{b}_loop_pin"))
    frames = {f.get("link"): f for f in urdf.findall("frame")}

    def add_body(parent_el, name, joint):
        link = links[name]
        attrs = {"name": name}
        if joint is not None:
            origin = joint.find("origin")
            xyz = _floats(None if origin is None else origin.get("xyz"))
            rpy = _floats(None if origin is None else origin.get("rpy"))
            attrs["pos"] = _fmt(xyz)
            attrs["quat"] = _fmt(_quat(_rpy_matrix(rpy)))
        body = ET.SubElement(parent_el, "body", **attrs)
        if joint is None:
            ET.SubElement(body, "freejoint", name="floating_base")
        elif joint.get("type") in ("revolute", "continuous"):
            j = {"name": joint.get("name"), "type": "hinge",
                 "axis": _fmt(_floats(joint.find("axis").get("xyz")))}
            limit = joint.find("limit")
            if joint.get("type") == "revolute" and limit is not None \
                    and limit.get("lower") is not None:
                j["range"] = f"{float(limit.get('lower'))!r} {float(limit.get('upper'))!r}"
            ET.SubElement(body, "joint", **j)
        elif joint.get("type") != "fixed":
            raise ValueError(f"joint {joint.get('name')}: type {joint.get('type')!r} is not "
                             "in the model's vocabulary (revolute, continuous, fixed)")
        inertial = link.find("inertial")
        origin = inertial.find("origin")
        R = _rpy_matrix(_floats(origin.get("rpy")))
        I = inertial.find("inertia")
        ixx, iyy, izz, ixy, ixz, iyz = (float(I.get(k)) for k in
                                        ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"))
        I_C = R @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ R.T
        ET.SubElement(body, "inertial", pos=_fmt(_floats(origin.get("xyz"))),
                      mass=repr(float(inertial.find("mass").get("value"))),
                      fullinertia=_fmt([I_C[0, 0], I_C[1, 1], I_C[2, 2], I_C[0, 1],
                                        I_C[0, 2], I_C[1, 2]]))
        for col in link.findall("collision"):
            _add_collision(body, col, terrain_mu, wheel_mu if name.endswith("_wheel") else None)
        for site_name, p in sites.get(name, []):
            ET.SubElement(body, "site", name=site_name, pos=_fmt(p), size="0.005")
        if name in frames:
            f = frames[name]
            ET.SubElement(body, "site", name=f.get("name"), pos=_fmt(_floats(f.get("xyz"))),
                          quat=_fmt(_quat(_rpy_matrix(_floats(f.get("rpy"))))), size="0.01")
        for child_joint in children.get(name, []):
            add_body(body, child_joint.find("child").get("link"), child_joint)

    add_body(world, "head", None)
    if config.payload_kg > 0:
        _add_payload(root.find("worldbody/body"), float(config.payload_kg))
    equality = ET.SubElement(root, "equality")
    for a, b in loops:
        ET.SubElement(equality, "connect", name=a.replace("_loop_pin", "_loop"),
                      site1=a, site2=b)
    actuators = ET.SubElement(root, "actuator")
    for name, joint in zip(ACTUATORS.names, MOTOR_JOINTS, strict=True):
        effort = next(j for j in joints if j.get("name") == joint).find("limit").get("effort")
        ET.SubElement(actuators, "motor", name=name, joint=joint, gear="1",
                      ctrlrange=f"-{float(effort)!r} {float(effort)!r}")
    sensor = ET.SubElement(root, "sensor")
    ET.SubElement(sensor, "gyro", name="gyro", site="imu")
    ET.SubElement(sensor, "accelerometer", name="accelerometer", site="imu")
    for name, joint in zip(ACTUATORS.names, MOTOR_JOINTS, strict=True):
        ET.SubElement(sensor, "jointpos", name=f"{name}_angle", joint=joint)
    for name, joint in zip(ACTUATORS.names, MOTOR_JOINTS, strict=True):
        ET.SubElement(sensor, "jointvel", name=f"{name}_rate", joint=joint)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def _add_collision(body, col, terrain_mu, wheel_mu):
    origin = col.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"))
    rpy = _floats(None if origin is None else origin.get("rpy"))
    shape = col.find("geometry")[0]
    props = col.find(f"{_DRAKE_NS}proximity_properties")
    mu = float(props.find(f"{_DRAKE_NS}mu_dynamic").get("value"))
    pair = wheel_mu if wheel_mu is not None else _drake_pair_friction(mu, terrain_mu)
    attrs = dict(name=col.get("name"), pos=_fmt(xyz), quat=_fmt(_quat(_rpy_matrix(rpy))),
                 friction=f"{pair!r} 0 0", priority="1", contype=str(_ROBOT_BITS),
                 conaffinity=str(_TERRAIN_BITS), rgba="0.3 0.3 0.35 1")
    if shape.tag == "sphere":
        attrs.update(type="sphere", size=repr(float(shape.get("radius"))))
    elif shape.tag == "box":
        attrs.update(type="box", size=_fmt(_floats(shape.get("size")) / 2))
    else:
        raise ValueError(f"collision {col.get('name')}: shape {shape.tag!r} not handled")
    ET.SubElement(body, "geom", **attrs)


def _add_payload(head, mass_kg: float) -> None:
    """The station's payload (``station.add_payload``): a uniform box on the head, mass
    only (no collision geometry, as in Drake)."""
    from diablo_drake.params import Geometry
    from diablo_drake.station import PAYLOAD_SIZE_M, payload_height_m

    x, y, z = PAYLOAD_SIZE_M
    k = mass_kg / 12.0
    body = ET.SubElement(head, "body", name="payload",
                         pos=_fmt([0.0, 0.0, payload_height_m(Geometry())]))
    ET.SubElement(body, "inertial", pos="0 0 0", mass=repr(mass_kg),
                  diaginertia=_fmt([k * (y * y + z * z), k * (x * x + z * z),
                                    k * (x * x + y * y)]))


def _add_terrain(world, terrain, terrain_mu):
    """:func:`diablo_drake.model.terrain.add_terrain`'s shapes, as world geoms."""
    from diablo_drake.model.terrain import terrain_boxes

    common = dict(friction=f"{terrain_mu!r} 0 0", contype=str(_TERRAIN_BITS),
                  conaffinity=str(_ROBOT_BITS), rgba="0.55 0.55 0.52 1")
    ET.SubElement(world, "geom", name="ground", type="plane", size="0 0 1", **common)
    for name, X, size in terrain_boxes(terrain):
        ET.SubElement(world, "geom", name=name, type="box", pos=_fmt(X.translation()),
                      quat=_fmt(_quat(X.rotation().matrix())),
                      size=_fmt(np.asarray(size) / 2), **common)


# --------------------------------------------------------------------------------------------
# The two engines' states
# --------------------------------------------------------------------------------------------
@dc.dataclass
class StateMap:
    """Index maps between a Drake plant's ``[q; v]`` (floating base ``floating_base``:
    quaternion w x y z, then x y z; velocities angular then linear, both in the world) and
    MuJoCo's ``qpos``/``qvel`` (free joint: x y z, quaternion w x y z; velocities linear in
    the world, angular in the body), the hinge joints matched by name."""

    nq: int
    nv: int
    drake_q: np.ndarray  # Drake position index of each MuJoCo hinge (qpos order after 7)
    drake_v: np.ndarray
    mj_q: np.ndarray
    mj_v: np.ndarray
    drake_base_q: int
    drake_base_v: int

    @classmethod
    def build(cls, plant, model) -> StateMap:
        import mujoco

        drake_q, drake_v, mj_q, mj_v = [], [], [], []
        base = plant.GetJointByName("floating_base")
        for j in range(model.njnt):
            if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                continue
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            dj = plant.GetJointByName(name)
            drake_q.append(dj.position_start())
            drake_v.append(dj.velocity_start())
            mj_q.append(model.jnt_qposadr[j])
            mj_v.append(model.jnt_dofadr[j])
        if plant.num_positions() != model.nq or plant.num_velocities() != model.nv:
            raise ValueError(f"the MJCF has {model.nq} positions / {model.nv} velocities, the "
                             f"plant {plant.num_positions()} / {plant.num_velocities()}")
        return cls(plant.num_positions(), plant.num_velocities(), np.array(drake_q),
                   np.array(drake_v), np.array(mj_q), np.array(mj_v),
                   base.position_start(), base.velocity_start())

    def qpos(self, q_drake) -> np.ndarray:
        """MuJoCo's qpos of a Drake plant's positions."""
        q = np.zeros(self.nq)
        b = self.drake_base_q
        q[3:7] = q_drake[b:b + 4]
        q[0:3] = q_drake[b + 4:b + 7]
        q[self.mj_q] = np.asarray(q_drake)[self.drake_q]
        return q

    def drake_state(self, qpos, qvel) -> np.ndarray:
        """A Drake plant's ``[q; v]`` of MuJoCo's qpos and qvel."""
        import mujoco

        q, v = np.zeros(self.nq), np.zeros(self.nv)
        b = self.drake_base_q
        q[b:b + 4] = qpos[3:7]
        q[b + 4:b + 7] = qpos[0:3]
        q[self.drake_q] = qpos[self.mj_q]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, np.ascontiguousarray(qpos[3:7]))
        bv = self.drake_base_v
        v[bv:bv + 3] = R.reshape(3, 3) @ qvel[3:6]  # body angular velocity -> world
        v[bv + 3:bv + 6] = qvel[0:3]
        v[self.drake_v] = qvel[self.mj_v]
        return np.concatenate([q, v])


def drake_plant(config):
    """The Drake plant (floating base, loops closed, the config's terrain, head and payload)
    that the MJCF mirrors: ``(plant, scene_graph, handles)``, finalised."""
    from diablo_drake.model import robot
    from diablo_drake.station import add_payload

    _, plant, scene_graph, handles = robot.build_plant(
        terrain=config.terrain, finalize=False, **robot.head_options(config.robot))
    if config.payload_kg > 0:
        add_payload(plant, handles, config.payload_kg)
    plant.Finalize()
    return plant, scene_graph, handles


__all__ = ["MOTOR_JOINTS", "MujocoContact", "StateMap", "drake_plant", "mjcf", "urdf_text"]
