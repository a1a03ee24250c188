"""The LQR balance design against scipy and python-control."""

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from helpers import delayed_spectral_radius

from diablo_drake.control import design
from diablo_drake.params import DiabloParams


@pytest.mark.parametrize("leg_length", [0.06, 0.14, 0.20, 0.2681])
def test_design_is_controllable_and_stable(leg_length):
    d = design.design_balance(leg_length)
    assert design.controllability_rank(d.A, d.B) == 8
    assert design.controllability_rank(d.Ad, d.Bd) == 8
    assert np.abs(d.closed_loop_eigenvalues).max() < 1.0


def test_zoh_matches_scipy():
    d = design.design_balance(0.2)
    Ad, Bd, *_ = scipy.signal.cont2discrete((d.A, d.B, np.eye(8), np.zeros((8, 2))), d.dt_s)
    np.testing.assert_allclose(d.Ad, Ad, atol=1e-12)
    np.testing.assert_allclose(d.Bd, Bd, atol=1e-14)


def test_gain_matches_scipy_and_python_control():
    d = design.design_balance(0.2)
    P = scipy.linalg.solve_discrete_are(d.Ad, d.Bd, d.Q, d.R)
    K_scipy = np.linalg.solve(d.R + d.Bd.T @ P @ d.Bd, d.Bd.T @ P @ d.Ad)
    K_control, _, _ = control.dlqr(d.Ad, d.Bd, d.Q, d.R)
    scale = np.abs(K_scipy).max()
    assert np.abs(d.K - K_scipy).max() < 1e-6 * scale
    assert np.abs(d.K - K_control).max() < 1e-6 * scale


def test_closed_loop_pitch_tracks_the_continuous_lqr_time_scale():
    """Discrete design at 1 kHz vs the continuous LQR: the slow poles coincide."""
    d = design.design_balance(0.2)
    K_c, _, _ = control.lqr(d.A, d.B, d.Q / d.dt_s, d.R / d.dt_s)
    slow_c = np.sort(np.abs(np.linalg.eigvals(d.A - d.B @ K_c)))[:3]
    slow_d = np.sort(np.abs(np.log(d.closed_loop_eigenvalues.astype(complex)) / d.dt_s))[:3]
    np.testing.assert_allclose(slow_d, slow_c, rtol=0.05)


def test_gain_schedule_fit():
    schedule = design.gain_schedule()
    assert schedule.leg_lengths_m.size == 50
    assert schedule.max_fit_error < 1e-3
    # Mid-grid: compare with an exact design not used by the fit.
    L = 0.5 * (schedule.leg_lengths_m[10] + schedule.leg_lengths_m[11])
    K = design.design_balance(L).K
    assert np.abs(schedule.gain(L) - K).max() <= 1e-3 * np.abs(K).max()


def test_bad_inputs_are_named():
    with pytest.raises(design.DesignError, match="leg_length_m=0.5"):
        design.design_balance(0.5)
    with pytest.raises(design.DesignError, match="leg_length_m=nan"):
        design.design_balance(float("nan"))
    with pytest.raises(design.DesignError, match="Q must be symmetric positive semidefinite"):
        design.design_balance(0.2, Q=-np.eye(8))
    with pytest.raises(design.DesignError, match="R must be symmetric positive definite"):
        design.design_balance(0.2, R=np.zeros((2, 2)))
    with pytest.raises(design.DesignError, match="dt_s"):
        design.design_balance(0.2, dt_s=0.0)


def test_uncontrollable_pair_is_reported(monkeypatch):
    params = DiabloParams()
    real = design.balance_state_space

    def broken(p, pitch_rad=0.0):  # drop the wheel input: x can no longer be steered
        A, B, eq = real(p, pitch_rad)
        B = B.copy()
        B[:, 1] = 0.0
        return A, B, eq

    monkeypatch.setattr(design, "balance_state_space", broken)
    with pytest.raises(design.DesignError, match="not controllable"):
        design.design_balance(0.2, params)


@pytest.mark.parametrize("leg_length", [0.06, 0.20, 0.2681])
def test_design_tolerates_the_pipeline_delay(leg_length):
    d = design.design_balance(leg_length)
    assert delayed_spectral_radius(d.Ad, d.Bd, d.K, 2) < 1.0


@pytest.mark.parametrize("leg_length", [0.08, 0.20, 0.2681])
def test_acceleration_feedforward_accelerates_the_nonlinear_model(leg_length):
    """At the lean and torques fed forward for a_d, the nonlinear 2D model accelerates at a_d
    with the head and rod still (to first order in a_d)."""
    from diablo_drake.control.balance import acceleration_feedforward
    from diablo_drake.model import planar

    p = planar.lumped_parameters(leg_length)
    eq = planar.trim(p)
    dtheta, dtau_H, dtau_w = acceleration_feedforward(p)
    residuals = []
    for a_d in (0.02, 0.01):
        q = eq.q + np.array([0.0, dtheta * a_d, 0.0])
        u = eq.u + np.array([dtau_H, dtau_w]) * a_d
        qdd = planar.forward_dynamics(q, np.zeros(3), u, p)
        np.testing.assert_allclose(qdd, [0.0, 0.0, a_d], atol=0.02 * abs(a_d))
        residuals.append(np.abs(qdd - [0.0, 0.0, a_d]).max())
    assert residuals[1] < 0.3 * residuals[0]  # second order: halving a_d quarters it
