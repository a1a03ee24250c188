"""The yaw-split design model (from the plant) against hand-derived values, and its design."""

import math

import numpy as np
import pytest
from helpers import delayed_spectral_radius

from diablo_drake.control.antisymmetric import antisymmetric_model, design_antisymmetric
from diablo_drake.model import planar
from diablo_drake.params import Geometry

G = Geometry()


@pytest.mark.parametrize("leg_length", [0.12, 0.20, 0.2681])
def test_model_against_hand_derivation(leg_length):
    """Virtual work of the mixer's inputs, and the inertia of rods and rolling wheels."""
    m = antisymmetric_model(leg_length)
    p = planar.lumped_parameters(leg_length)
    theta = planar.trim(p).q[1]
    R, L = p.R, p.L
    y_w = G.hip_offset_y_m + G.wheel_offset_y_m
    # Q_psi = 2 dtau y_w / R; Q_a = -2 dtau (L cos(theta) / R + 1) + Delta.
    expected_B = np.array([[2 * y_w / R, 0.0], [-2 * (L * math.cos(theta) / R + 1), 1.0]])
    np.testing.assert_allclose(m.B, expected_B, atol=1e-9)
    # Rods about the hips plus the wheels rolling with them (their mass and spin).
    wheel = p.m_wheel + p.I_wheel / R**2
    M_aa = p.I_leg + p.m_leg * p.L_w**2 + wheel * (L * math.cos(theta)) ** 2
    assert m.M[1, 1] == pytest.approx(M_aa, rel=0.03)  # leg CoMs sit off the rod and hips
    assert m.M[0, 1] == pytest.approx(-wheel * y_w * L * math.cos(theta), rel=0.1)
    # Gravity: each leg carries half the head, so the symmetric rod stiffness.
    _, b, _, _ = planar.linearize_second_order(p)
    assert m.K[1, 1] == pytest.approx(b[1, 1])
    A, _ = m.state_space()
    assert np.max(np.linalg.eigvals(A).real) > 5.0  # the split is open-loop unstable


def test_design_is_stable_with_the_pipeline_delay():
    d = design_antisymmetric(0.2)
    k = d.yaw_gain
    K = np.array([[k[0], 2 * k[1], k[2], 2 * k[3]]])  # back to [psi, a, psi', a']
    assert np.abs(np.linalg.eigvals(d.Ad - d.Bd @ K)).max() < 1
    assert delayed_spectral_radius(d.Ad, d.Bd, K, 2) < 1
    # The split PD places a's poles at 25 rad/s, damping 0.7 (psi free).
    A, _ = d.model.state_space(d.split_kp, d.split_kd)
    poles = np.linalg.eigvals(A)
    fast = poles[np.abs(poles) > 1.0]
    np.testing.assert_allclose(np.abs(fast), 25.0, rtol=1e-6)
    np.testing.assert_allclose(-fast.real / np.abs(fast), 0.7, rtol=1e-6)


def test_schedule_interpolates_the_design_between_grid_points():
    """Linear interpolation of the gains at the midpoints between grid leg lengths against
    the design done at that leg length: within 3 % (the gains are smooth in L)."""
    from diablo_drake.control.antisymmetric import AntisymmetricSchedule, design_antisymmetric

    schedule = AntisymmetricSchedule.design()
    grid = np.array(schedule.leg_lengths_m)
    for L in 0.5 * (grid[1:] + grid[:-1]):
        direct = design_antisymmetric(float(L))
        kp, kd = schedule.split_gains(L)
        assert kp == pytest.approx(direct.split_kp, rel=0.03)
        assert kd == pytest.approx(direct.split_kd, rel=0.03)
        np.testing.assert_allclose(schedule.yaw_gains(L), direct.yaw_gain,
                                   atol=0.03 * np.abs(direct.yaw_gain).max())
    # at the grid points it is the design itself
    d0 = design_antisymmetric(float(grid[0]))
    assert schedule.split_gains(grid[0]) == pytest.approx((d0.split_kp, d0.split_kd))
