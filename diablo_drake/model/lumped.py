"""The 2D design model's parameters, lumped from the 3D plant (both sides together).

Nothing here is re-typed from params.py: the masses, centres of mass, inertias, wheel radius
and gravity are read from the MultibodyPlant built from ``models/diablo.urdf``, in the
standing configuration (both rods vertical, head at the given pitch, wheels on the ground).

Bodies: ``head`` = head + battery + the four rollers (they ride with the head);
``leg`` = hip-motor links + thighs + shins + couplers; ``wheel`` = the wheels (each carries
its whole wheel motor, as in the maker's model).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from pydrake.geometry import Sphere

from diablo_drake.model import robot


@functools.lru_cache(maxsize=2)
def _plant(spinning_mass_fraction: float = 1.0):
    """A floating-base plant (no terrain) built once per wheel-motor split; its diagram
    context is reused."""
    builder, plant, scene_graph, handles = robot.build_plant(
        terrain=None, spinning_mass_fraction=spinning_mass_fraction)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return diagram, plant, scene_graph, handles, context


def body_groups(handles) -> dict[str, list]:
    """Bodies of the three lumped parts, by name through the handles."""
    legs = [handles.leg(s) for s in robot.SIDES]
    return {
        "head": [handles.head, handles.battery, *handles.roller_links.values()],
        # a split wheel motor's stator turns with the shin (model/wheel_rotor.py)
        "leg": [b for leg in legs for b in (leg.hip_link, leg.thigh, leg.shin, leg.coupler_link,
                                            leg.stator_link) if b is not None],
        "wheel": [leg.wheel_link for leg in legs],
    }


def _iyy_about_com(plant, context, frame, bodies) -> tuple[float, np.ndarray, float]:
    """(mass, CoM in ``frame``, Iyy about the composite CoM along ``frame``'s y)."""
    M = plant.CalcSpatialInertia(context, frame, [b.index() for b in bodies])
    com = M.get_com()
    I_com = M.Shift(com).CalcRotationalInertia().CopyToFullMatrix3()
    return float(M.get_mass()), np.asarray(com), float(I_com[1, 1])


def _wheel_radius(plant, scene_graph, wheel_body) -> float:
    inspector = scene_graph.model_inspector()
    for gid in plant.GetCollisionGeometriesForBody(wheel_body):
        shape = inspector.GetShape(gid)
        if isinstance(shape, Sphere):
            return float(shape.radius())
    raise RuntimeError(f"{wheel_body.name()} has no sphere collision geometry")


def lumped_planar_parameters(leg_length_m: float, pitch_rad: float = 0.0, *,
                             spinning_mass_fraction: float = 1.0) -> dict[str, float]:
    """Parameters of the 2D wheel-leg-head model at leg length ``leg_length_m`` (m).

    Keys (SI units, angles in rad):

    * ``m_head``, ``I_head``: mass of head + battery + rollers, and their Iyy about their
      joint CoM.
    * ``l``, ``phi``: that CoM in the head frame relative to the hip axis,
      ``l (cos phi, sin phi)`` in the head frame's (x, z).
    * ``m_leg``, ``I_leg``: hip-motor links, thighs, shins and couplers of both legs; Iyy about
      their composite CoM (rod vertical, so the rod frame is the world frame).
    * ``L``: leg length (hip axis to wheel axis, measured on the plant).
    * ``L_w``: leg CoM's distance from the hip axis along the rod (towards the wheel).
    * ``leg_com_perp_m``: its component perpendicular to the rod (+x forward), reported,
      not part of the 2D model.
    * ``m_wheel``, ``I_wheel``: both wheels' mass and spin inertia (about their own axes).
    * ``R``: wheel (collision sphere) radius; ``g``: gravity magnitude.

    The leg's shape relative to the rod does not depend on the head pitch, so ``pitch_rad``
    changes nothing but the configuration it is evaluated in (kept for checks).
    ``spinning_mass_fraction``: the wheel motor's split (:mod:`diablo_drake.model.
    wheel_rotor`; its stator is then part of the leg). The controllers' design takes the
    model file's lumped wheel (1).
    """
    return dict(_lumped(float(leg_length_m), float(pitch_rad), float(spinning_mass_fraction)))


@functools.lru_cache(maxsize=256)
def _lumped(leg_length_m: float, pitch_rad: float, spinning_mass_fraction: float = 1.0
            ) -> tuple:
    _, plant, scene_graph, handles, root_context = _plant(spinning_mass_fraction)
    context = plant.GetMyMutableContextFromRoot(root_context)
    robot.standing_state(plant, context, handles, leg_length_m=leg_length_m,
                         pendulum_rad=0.0, pitch_rad=pitch_rad)
    groups = body_groups(handles)
    head_frame, world = handles.head.body_frame(), plant.world_frame()

    m_head, com_H, I_head = _iyy_about_com(plant, context, head_frame, groups["head"])
    # The hip axis passes through the head origin (hip joints at (0, +-y, 0)).
    l, phi = math.hypot(com_H[0], com_H[2]), math.atan2(com_H[2], com_H[0])

    m_leg, c_leg, I_leg = _iyy_about_com(plant, context, world, groups["leg"])
    p_hip = plant.EvalBodyPoseInWorld(context, handles.head).translation()
    L, theta = (np.mean(v) for v in zip(
        *(robot.leg_from_plant(plant, context, handles, s) for s in robot.SIDES), strict=True))
    u = np.array([-math.sin(theta), 0.0, -math.cos(theta)])  # rod direction, hip -> wheel
    e = np.array([math.cos(theta), 0.0, -math.sin(theta)])  # perpendicular, +x forward
    d = c_leg - p_hip

    m_wheel = I_wheel = 0.0
    for wheel in groups["wheel"]:
        m, _, _ = _iyy_about_com(plant, context, world, [wheel])
        M = plant.CalcSpatialInertia(context, wheel.body_frame(), [wheel.index()])
        spin = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()[2, 2]
        m_wheel, I_wheel = m_wheel + m, I_wheel + float(spin)  # wheel frame z = spin axis

    R = _wheel_radius(plant, scene_graph, groups["wheel"][0])
    g = float(-plant.gravity_field().gravity_vector()[2])
    out = {
        "m_head": m_head, "I_head": I_head, "l": l, "phi": phi,
        "m_leg": m_leg, "I_leg": I_leg, "L": float(L), "L_w": float(d @ u),
        "leg_com_perp_m": float(d @ e),
        "m_wheel": m_wheel, "I_wheel": I_wheel, "R": R, "g": g,
    }
    return tuple(out.items())
