"""Region of attraction: the certificate's pieces against independent computations, and
the certified set against simulations of the true nonlinear 2D model with saturation."""

import math

import numpy as np
import pytest

from diablo_drake import cli
from diablo_drake.analysis import roa
from diablo_drake.analysis import roa_certificate as roa_cert
from diablo_drake.control import design
from diablo_drake.control.balance import BalanceLimits
from diablo_drake.hardware.motor import TorqueEnvelope, available_torque
from diablo_drake.model import planar
from diablo_drake.params import DiabloParams

LEG = 0.20


@pytest.fixture(scope="module")
def model():
    result = design.design_balance(LEG)
    return (roa_cert.polynomial_model(result),
            roa_cert.limits(DiabloParams(), result.parameters))


def _true_field(result, z, du):
    """z' of the exact 2D model (deviations), deviation torque du."""
    eq = result.trim
    qdd = planar.forward_dynamics(eq.q + z[:3], z[3:6], eq.u + du, result.parameters)
    return np.concatenate([z[3:6], qdd, [z[0], z[2]]])


def _poly_field(m: roa_cert.PolynomialModel, z, du):
    y = z / roa_cert.STATE_SCALE
    env = {m.y[i]: y[i] for i in range(8)}
    out = [m.drift[k].Evaluate(env) + sum(m.input_columns[j][k].Evaluate(env) * du[j]
                                          for j in range(2)) for k in range(8)]
    return np.asarray(out) * roa_cert.STATE_SCALE


def test_cubic_model_matches_the_exact_dynamics_to_fourth_order(model):
    m, _ = model
    rng = np.random.default_rng(0)
    direction = rng.normal(size=8) * roa_cert.STATE_SCALE
    du = np.array([1.0, -2.0])
    errors = []
    for s in (0.2, 0.1):
        z = s * direction
        errors.append(np.abs(_true_field(m.design, z, s * du) - _poly_field(m, z, s * du)).max())
    assert errors[1] < errors[0] / 12  # halving z shrinks a 4th-order remainder 16x


def test_unsaturated_set_never_saturates(model):
    m, lim = model
    rho = roa_cert.unsaturated_rho(m, lim)
    rng = np.random.default_rng(1)
    L = np.linalg.cholesky(np.linalg.inv(m.S))
    worst = 0.0
    for _ in range(2000):  # points on the boundary z' S z = rho
        d = rng.normal(size=8)
        z = math.sqrt(rho) * L @ (d / np.linalg.norm(d))
        u = m.u_trim - m.K @ z
        w = lim.speed_rows @ z
        # Table II's envelope: the ceiling, and the line through the rated point
        ceiling = np.abs(u) / lim.torque_nm
        line = (np.abs(u) + lim.slope * np.abs(w)) / (lim.slope * lim.no_load_radps)
        worst = max(worst, np.maximum(ceiling, line).max())
    assert worst <= 1.0 + 1e-9
    assert worst > 0.9  # and the bound is not loose (random points come close to it)


def test_unsaturated_sos_bound_holds_on_the_exact_dynamics(model):
    m, _ = model
    rho = roa_cert.unsaturated_sos_rho(m)
    assert rho > roa_cert.unsaturated_rho(*model)  # saturation, not the dynamics, limits first
    rng = np.random.default_rng(2)
    L = np.linalg.cholesky(np.linalg.inv(m.S))
    for _ in range(500):  # V' < 0 inside the set, exact model, no saturation
        d = rng.normal(size=8)
        z = math.sqrt(rho) * rng.uniform(0.05, 1.0) * L @ (d / np.linalg.norm(d))
        assert 2 * z @ m.S @ _true_field(m.design, z, -m.K @ z) < 0.0


def test_bad_leg_length_is_exit_2(capsys):
    assert cli.main(["roa", "--leg-length", "0.5"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--leg-length" in err and "[0.06, 0.2681]" in err and "\n" not in err


def _field(s, u, p):
    return np.concatenate([s[3:], planar.forward_dynamics(s[:3], s[3:], u, p)])


def simulate_2d(result, z0, duration_s=3.0, substeps=2):
    """The exact 2D model from z0 under the deployed loop: 1 ms ZOH, the two-tick pipeline,
    the controller's torque clamp and integral clamps, the motors' speed envelope (RK4)."""
    p, eq, K, dt = result.parameters, result.trim, result.K, result.dt_s
    envelope, lim = TorqueEnvelope.from_motor(DiabloParams().motor), BalanceLimits()
    x = np.concatenate([eq.q, np.zeros(3)]) + z0[:6]
    ints = z0[6:8].copy()
    held_est = x.copy()
    held_u = np.asarray(eq.u, dtype=float)
    for _ in range(int(duration_s / dt)):
        # the plant runs on the torque computed from the previous tick's estimate
        speeds = [x[3] - x[4], x[5] / p.R - x[4]]
        u = np.array([2 * available_torque(held_u[i] / 2, speeds[i], envelope)
                      for i in range(2)])
        est = held_est
        z = np.concatenate([est - np.concatenate([eq.q, np.zeros(3)]), ints])
        command = np.clip(eq.u - K @ z, -lim.max_torque_nm, lim.max_torque_nm)
        ints = np.clip(ints + dt * np.array([z[0], z[2]]),
                       [-lim.max_integral_pitch, -lim.max_integral_x],
                       [lim.max_integral_pitch, lim.max_integral_x])
        held_est, held_u = x.copy(), command
        h = dt / substeps
        for _ in range(substeps):
            k1 = _field(x, u, p)
            k2 = _field(x + 0.5 * h * k1, u, p)
            k3 = _field(x + 0.5 * h * k2, u, p)
            k4 = _field(x + h * k3, u, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if abs(x[1]) > 1.2:
            break
    return np.concatenate([x - np.concatenate([eq.q, np.zeros(3)]), ints])


@pytest.fixture(scope="module")
def certificate():
    return roa_cert.certify(LEG, steps=3)  # fewer bisection steps: a smaller set, as valid


@pytest.mark.slow
def test_certified_set_lies_between_its_floor_and_ceiling(certificate):
    c = certificate
    assert c.rho_unsaturated <= c.rho <= c.rho_unsaturated_sos
    assert c.rho > 2 * c.rho_unsaturated  # the sector handling buys something


@pytest.mark.slow
def test_certified_boundary_converges_in_the_exact_2d_loop(certificate):
    c = certificate
    result = design.design_balance(LEG)
    rng = np.random.default_rng(3)
    L = np.linalg.cholesky(np.linalg.inv(c.S))
    starts = [np.eye(8)[1] * c.pendulum_half_width_rad * s for s in (1.0, -1.0)]
    for _ in range(4):
        d = rng.normal(size=8)
        starts.append(math.sqrt(c.rho) * L @ (d / np.linalg.norm(d)))
    for z0 in starts:
        assert z0 @ c.S @ z0 == pytest.approx(c.rho, rel=1e-6)
        z = simulate_2d(result, z0)
        assert z @ c.S @ z < 0.05 * c.rho, z0  # back near the trim after 3 s


@pytest.mark.slow
def test_certified_tilts_are_recovered_by_the_3d_diagram(certificate):
    lo, hi = certificate.pendulum_range_rad
    assert roa.survives(LEG, lo) and roa.survives(LEG, hi)


def test_fast_run_stops_at_the_fall_with_the_full_runs_outcome():
    """survives' fast path (one reused diagram, stopped when the fall metric's tests flag)
    gives the original path's outcome: a fall beyond the supervisor's trip, a recovery."""
    key = (LEG, True, False)  # the reused diagram: leg length, supervisor, noise
    assert roa.survives(LEG, 0.9) is roa.survives(LEG, 0.9, fast=False) is False
    sim, _ = roa._SIMULATIONS[key]
    assert sim.context.get_time() < 1.0  # the fall ended its run early ...
    assert roa.survives(LEG, -0.6) is roa.survives(LEG, -0.6, fast=False) is True
    assert roa._SIMULATIONS[key][0] is sim  # (the same diagram, reset)
    assert sim.context.get_time() == pytest.approx(roa.SIM_DURATION_S)  # ... a hold's did not


@pytest.mark.slow
def test_fast_sos_program_decides_as_the_original(model):
    """The reduced, split program (sos_feasible's default) certifies where the original
    single program does, and refuses where it refuses."""
    m, lim = model
    lo, hi = roa_cert.unsaturated_rho(m, lim), roa_cert.unsaturated_sos_rho(m)
    for rho in (lo, hi):
        ok, H = roa_cert.sos_feasible(m, lim, rho)
        assert ok == roa_cert.sos_feasible(m, lim, rho, fast=False)[0]
        assert (H is not None) == ok
    assert roa_cert.sos_feasible(m, lim, lo)[0] and not roa_cert.sos_feasible(m, lim, hi)[0]
