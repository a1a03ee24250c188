"""The plant-derived 2D parameters against an independent lumping: the maker's published
link mass properties composed by plane geometry of the parallelogram (parallel-axis
theorem), with no MultibodyPlant involved."""

import math

import numpy as np
import pytest
from maker_facts import Inertial, MassProperties

from diablo_drake.model import kinematics, planar
from diablo_drake.params import Geometry


def _in_plane(inertial: Inertial) -> tuple[float, float, float]:
    """Link-frame in-plane CoM (along, across) and the inertia about the joint axis (z)."""
    return inertial.com[0], inertial.com[1], inertial.inertia[2]


def analytic_lumped_parameters(leg_length_m: float) -> planar.PlanarParameters:
    """Lump the 3D robot's links into the 2D model at a leg length (rod vertical, head level).

    Each leg link's in-plane CoM is placed by the parallelogram kinematics; the composite
    leg CoM and inertia follow from the parallel-axis theorem.
    """
    geo, mass = Geometry(), MassProperties()
    knee = float(kinematics.knee_from_leg_length(leg_length_m, geo.thigh_length_m))
    shin_angle, thigh_angle = -0.5 * knee, 0.5 * knee  # rod vertical, head level

    def axes(angle):  # link x (along) and in-plane y (= robot +y cross x) in world (x, z)
        along = np.array([-math.sin(angle), -math.cos(angle)])
        return along, np.array([along[1], -along[0]])

    points = kinematics.leg_points(0.0, shin_angle, knee, geo)
    links = [  # (inertial, link angle, link origin)
        (mass.hip_motor_link, shin_angle, np.zeros(2)),
        (mass.thigh, thigh_angle, np.zeros(2)),
        (mass.shin, shin_angle, points["knee"]),
        (mass.coupler, thigh_angle, points["arm_pin"]),
    ]
    masses, coms, spins = [], [], []
    for inertial, angle, origin in links:
        along, across = axes(angle)
        a, b, izz = _in_plane(inertial)
        masses.append(inertial.mass)
        coms.append(origin + a * along + b * across)
        spins.append(izz)
    masses, coms = np.array(masses), np.array(coms)
    m_side = masses.sum()
    com = masses @ coms / m_side
    I_side = sum(spins) + float(np.sum(masses * np.sum((coms - com) ** 2, axis=1)))

    # Head: maker's base link + battery + rollers (their mass only: a roller's spin is a
    # free joint, so its own inertia does not turn with the head).
    head_parts = [(mass.head.mass, np.array(mass.head.com)[[0, 2]], mass.head.inertia[1]),
                  (mass.battery.mass, np.array(mass.battery.com)[[0, 2]], mass.battery.inertia[1])]
    for x_r in geo.roller_x_m:
        head_parts += [(mass.roller.mass, np.array([x_r, geo.roller_z_m]), 0.0)] * 2
    m_head = sum(m for m, _, _ in head_parts)
    c_head = sum(m * c for m, c, _ in head_parts) / m_head
    I_head = sum(i + m * float(np.sum((c - c_head) ** 2)) for m, c, i in head_parts)

    return planar.PlanarParameters(
        m_head=m_head,
        m_leg=float(2 * m_side),
        m_wheel=2 * mass.wheel.mass,
        I_head=I_head,
        I_leg=2 * I_side,
        I_wheel=2 * mass.wheel.inertia[2],
        L=float(leg_length_m),
        L_w=float(-com[1]),
        l=float(np.hypot(*c_head)),
        phi=float(math.atan2(c_head[1], c_head[0])),
        R=geo.wheel_radius_m,
        g=9.81,
        leg_com_perp_m=float(com[0]),
    )


@pytest.mark.parametrize("leg_length", [0.06, 0.14, 0.20, 0.2681])
def test_plant_lumping_matches_plane_geometry(leg_length):
    plant = planar.lumped_parameters(leg_length).as_dict()
    oracle = analytic_lumped_parameters(leg_length).as_dict()
    for key, value in oracle.items():
        if key == "I_head":  # the plant's composite adds the rollers' spin (4 x Iyy)
            value += 4 * MassProperties().roller.inertia[1]
        assert plant[key] == pytest.approx(value, abs=1e-9, rel=1e-6), key
