"""The wheel motor split into stator and rotor. Oracles: Drake's own spatial inertias of the
nominal and the split plants (the composite is the maker's wheel; the robot's mass and CoM
are unchanged), and the stator disc's spin inertia 1/2 m_s r_s^2 (model/wheel_rotor.py)."""

import numpy as np
import pytest

from diablo_drake.model import robot
from diablo_drake.model.wheel_rotor import STATOR_RADIUS_M

WHEEL_MASS, WHEEL_IZZ = 2.9494, 0.012567  # models/diablo.urdf, each wheel link


def _plant(fraction):
    builder, plant, _, handles = robot.build_plant(terrain=None,
                                                   spinning_mass_fraction=fraction)
    context = plant.CreateDefaultContext()
    robot.standing_state(plant, context, handles, leg_length_m=0.2, pendulum_rad=0.1,
                         pitch_rad=0.05)
    return plant, context, handles


@pytest.mark.parametrize("fraction", [0.4, 0.75])
def test_the_split_keeps_the_makers_mass_and_moves_only_what_spins(fraction):
    nominal, ctx0, h0 = _plant(1.0)
    split, ctx, h = _plant(fraction)
    q = nominal.GetPositions(ctx0)
    split.SetPositions(ctx, q)  # the same joints: a fixed joint adds no coordinate
    assert split.CalcTotalMass(ctx) == pytest.approx(nominal.CalcTotalMass(ctx0), rel=1e-12)
    np.testing.assert_allclose(split.CalcCenterOfMassPositionInWorld(ctx),
                               nominal.CalcCenterOfMassPositionInWorld(ctx0), atol=1e-12)
    for side in robot.SIDES:
        leg0, leg = h0.leg(side), h.leg(side)
        assert leg0.stator_link is None and leg.stator_link is not None
        both = split.CalcSpatialInertia(ctx, leg.wheel_link.body_frame(),
                                        [leg.wheel_link.index(), leg.stator_link.index()])
        lumped = nominal.CalcSpatialInertia(ctx0, leg0.wheel_link.body_frame(),
                                            [leg0.wheel_link.index()])
        assert both.get_mass() == pytest.approx(lumped.get_mass(), rel=1e-12)
        np.testing.assert_allclose(both.CalcRotationalInertia().CopyToFullMatrix3(),
                                   lumped.CalcRotationalInertia().CopyToFullMatrix3(),
                                   atol=1e-12)
        rotor = leg.wheel_link.default_spatial_inertia()
        assert rotor.get_mass() == pytest.approx(fraction * WHEEL_MASS)
        spin = WHEEL_IZZ - 0.5 * (1 - fraction) * WHEEL_MASS * STATOR_RADIUS_M**2
        assert rotor.CalcRotationalInertia()[2, 2] == pytest.approx(spin, rel=1e-9)
        assert rotor.CalcRotationalInertia().CouldBePhysicallyValid()


def test_the_lumped_model_moves_the_stator_into_the_leg():
    from diablo_drake.model.lumped import lumped_planar_parameters

    p1 = lumped_planar_parameters(0.2)
    p = lumped_planar_parameters(0.2, spinning_mass_fraction=0.5)
    stator = 0.5 * WHEEL_MASS
    assert p["m_wheel"] == pytest.approx(p1["m_wheel"] - 2 * stator)
    assert p["m_leg"] == pytest.approx(p1["m_leg"] + 2 * stator)
    assert p["I_wheel"] == pytest.approx(p1["I_wheel"] - 2 * 0.5 * stator * STATOR_RADIUS_M**2)
    assert p["m_head"] == p1["m_head"]


def test_the_default_is_the_makers_file():
    assert robot.varied_model_text() is None
    from diablo_drake.config import load_config

    config = load_config({}, warn=False)
    assert config.robot.wheel.spinning_mass_fraction == 1.0
    assert robot.varied_model_text(**robot.head_options(config.robot)) is None
