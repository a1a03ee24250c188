"""The 2D simplified model as a Drake MultibodyPlant: the independent check of planar.py.

Rolling is folded into a prismatic x joint carrying the wheels' mass plus their spin
inertia over R^2 (the kinetic energy of rolling without slip); the rod hangs on a revolute
"pendulum" joint, the head on a revolute "hip" joint. Drake's coordinates are
[x, theta, beta] with beta = gamma - theta the hip angle; its actuation is
[F_x, tau_pendulum, tau_hip], which the paper's [tau_H, tau_w] reach through
F_x = tau_w / R, tau_pendulum = -tau_w, tau_hip = tau_H.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PrismaticJoint,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
)

from diablo_drake.model.planar import PlanarParameters

_TINY = 1e-6  # rotational inertia of a body whose rotation is locked by its joint


@dc.dataclass
class PlanarMultibody:
    plant: MultibodyPlant
    # Maps between the paper's coordinates and Drake's: q_paper = T q_drake (and so for
    # velocities); u_drake = U u_paper.
    T: np.ndarray
    U: np.ndarray


def _inertia(mass, com, Iyy):
    # Rotation about x and z is locked by the joints; equal moments keep the inertia valid.
    Iyy = max(Iyy, _TINY)
    rot = RotationalInertia(Iyy, Iyy, Iyy)
    return SpatialInertia.MakeFromCentralInertia(mass, com, rot)


def build_planar_multibody(p: PlanarParameters) -> PlanarMultibody:
    plant = MultibodyPlant(0.0)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -p.g])
    carriage = plant.AddRigidBody(
        "carriage", _inertia(p.m_wheel + p.I_wheel / p.R**2, np.zeros(3), _TINY)
    )
    rod = plant.AddRigidBody("rod", _inertia(p.m_leg, [0.0, 0.0, p.L - p.L_w], p.I_leg))
    head = plant.AddRigidBody(
        "head", _inertia(p.m_head, [p.l * np.cos(p.phi), 0.0, p.l * np.sin(p.phi)], p.I_head)
    )
    slide = plant.AddJoint(PrismaticJoint(
        "x", plant.world_frame(), carriage.body_frame(), [1.0, 0.0, 0.0]))
    pendulum = plant.AddJoint(RevoluteJoint(
        "pendulum", carriage.body_frame(), rod.body_frame(), [0.0, 1.0, 0.0]))
    hip_frame = plant.AddFrame(
        FixedOffsetFrame("hip", rod.body_frame(), RigidTransform([0.0, 0.0, p.L])))
    hip = plant.AddJoint(RevoluteJoint("hip", hip_frame, head.body_frame(), [0.0, 1.0, 0.0]))
    for joint in (slide, pendulum, hip):
        plant.AddJointActuator(joint.name(), joint)
    plant.Finalize()

    # Rows: paper's [gamma, theta, x]; columns: Drake's position order.
    T = np.zeros((3, 3))
    T[0, hip.position_start()] = 1.0
    T[0, pendulum.position_start()] = 1.0
    T[1, pendulum.position_start()] = 1.0
    T[2, slide.position_start()] = 1.0
    U = np.zeros((3, 2))
    for name, row in (("x", [0.0, 1.0 / p.R]), ("pendulum", [0.0, -1.0]), ("hip", [1.0, 0.0])):
        U[plant.GetJointActuatorByName(name).input_start()] = row
    return PlanarMultibody(plant, T, U)


def linearize_planar_multibody(p: PlanarParameters, q_paper, u_paper):
    """Drake's Linearize of the multibody model at (q_paper, 0, u_paper), returned in the
    paper's coordinates as (A, B) of the 6-state model, and the state derivative there."""
    from pydrake.systems.primitives import Linearize

    model = build_planar_multibody(p)
    plant = model.plant
    context = plant.CreateDefaultContext()
    T_inv = np.linalg.inv(model.T)
    plant.SetPositions(context, T_inv @ np.asarray(q_paper, dtype=float))
    plant.get_actuation_input_port().FixValue(context, model.U @ np.asarray(u_paper))
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    lin = Linearize(
        plant, context,
        input_port_index=plant.get_actuation_input_port().get_index(),
        output_port_index=plant.get_state_output_port().get_index(),
    )
    S = np.kron(np.eye(2), model.T)  # state map, positions and velocities alike
    S_inv = np.kron(np.eye(2), T_inv)
    return S @ lin.A() @ S_inv, S @ lin.B() @ model.U, S @ xdot
