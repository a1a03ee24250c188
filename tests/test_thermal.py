"""The motors' thermal network (hardware/thermal.py) against independent computations: its
steady state against a linear solve of A x = -B P, its time constants against the 2 x 2
characteristic polynomial, its stepping against scipy's matrix exponential and an ODE
solver, and the rated point's steady state against the limit."""

import dataclasses as dc
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from diablo_drake.hardware.thermal import (
    ThermalNetwork,
    derate_scale,
    motor_constants,
    time_to_thermal_limit,
    winding_temperatures,
)
from diablo_drake.params import Motor


@pytest.fixture(scope="module")
def net():
    return ThermalNetwork.from_motor(Motor())


def _expm_steps(net, power, dt, x0=(0.0, 0.0)):
    """x_{k+1} = e^(A dt) x_k + A^-1 (e^(A dt) - I) B P_k: the exact ZOH, by scipy."""
    A, B = net.A, net.B
    Phi = expm(A * dt)
    Gam = np.linalg.solve(A, (Phi - np.eye(2)) @ B)
    xs = [np.asarray(x0, float)]
    for p in power:
        xs.append(Phi @ xs[-1] + Gam * p)
    return np.array(xs).T


def test_steady_state_is_the_linear_solve(net):
    P = 87.0
    x_ss = np.linalg.solve(net.A, -net.B * P)
    assert np.allclose(net.steady_rise_k(P), x_ss, rtol=1e-12)


def test_rated_point_settles_at_the_limit_at_the_rating_ambient(net):
    motor = Motor()
    P = float(net.copper_loss_w(motor.rated_torque_nm))
    winding = motor.thermal.rating_ambient_c + np.linalg.solve(net.A, -net.B * P)[0]
    assert winding == pytest.approx(motor.thermal.limit_c, rel=1e-12)
    # The rated point reaches the limit only asymptotically (its steady state equals it), so
    # the time to the limit is None there by construction, not by a tolerance.
    assert net.time_to_limit_s(P, motor.thermal.rating_ambient_c) is None
    # and the continuous torque at the rating ambient is the rated torque
    assert net.continuous_torque_nm(motor.thermal.rating_ambient_c) == \
        pytest.approx(motor.rated_torque_nm, rel=1e-12)


def test_continuous_torque_settles_at_the_limit(net):
    for ambient in (-10.0, 34.0, 40.0):
        tau = net.continuous_torque_nm(ambient)
        x_ss = np.linalg.solve(net.A, -net.B * float(net.copper_loss_w(tau)))
        assert ambient + x_ss[0] == pytest.approx(net.limit_c, rel=1e-12)


def test_time_constants_are_the_characteristic_roots(net):
    A = net.A
    tr, det = np.trace(A), np.linalg.det(A)
    roots = np.array([(tr - math.sqrt(tr**2 - 4 * det)) / 2, (tr + math.sqrt(tr**2 - 4 * det)) / 2])
    assert np.allclose(net.time_constants_s(), -1.0 / roots, rtol=1e-10)
    # and the node time constants are the configured ones
    th = Motor().thermal
    assert net.r_winding_k_per_w * net.c_winding_j_per_k == \
        pytest.approx(th.winding_time_constant_s)
    assert net.r_housing_k_per_w * net.c_housing_j_per_k == \
        pytest.approx(th.housing_time_constant_s)


def test_simulate_is_the_exact_zero_order_hold(net):
    rng = np.random.default_rng(1)
    power = rng.uniform(0.0, 200.0, 400)
    dt = 0.5
    x0 = np.array([12.0, 5.0])
    ours = net.simulate(power, dt, x0=x0)
    assert np.allclose(ours, _expm_steps(net, power, dt, x0), rtol=1e-10, atol=1e-9)
    # batched over motors, the same per row
    batch = net.simulate(np.stack([power, 0.5 * power]), dt)
    assert np.allclose(batch[1], _expm_steps(net, 0.5 * power, dt), rtol=1e-10, atol=1e-9)


def test_step_response_against_an_ode_solver(net):
    P = 150.0
    t_end = 3000.0
    sol = solve_ivp(lambda t, x: net.A @ x + net.B * P, (0.0, t_end), [0.0, 0.0],
                    rtol=1e-10, atol=1e-10, dense_output=True)
    n = 300
    ours = net.simulate(np.full(n, P), t_end / n)
    assert np.allclose(ours[:, -1], sol.y[:, -1], rtol=1e-7)
    # the time to the limit: where the ODE's winding crosses it
    ambient = 34.0
    t_lim = net.time_to_limit_s(P, ambient)
    assert sol.sol(t_lim)[0] + ambient == pytest.approx(net.limit_c, abs=1e-6)


def test_repeat_equals_the_tiled_cycle(net):
    rng = np.random.default_rng(2)
    cycle = rng.uniform(0.0, 160.0, 50)
    dt, cycles, ambient = 0.2, 37, 34.0
    duration = cycles * len(cycle) * dt - 3 * dt  # a partial last cycle too
    tiled = np.tile(cycle, cycles)[:int(round(duration / dt))]
    winding = ambient + _expm_steps(net, tiled, dt)[0]
    out = net.repeat(cycle, dt, duration, ambient)
    assert out["peak_winding_c"] == pytest.approx(float(np.max(winding)), rel=1e-10)
    assert out["final_winding_c"] == pytest.approx(float(winding[-1]), rel=1e-10)
    hot = dc.replace(net, limit_c=float(winding[len(winding) // 2]) - 1e-9)
    crossing = hot.repeat(cycle, dt, duration, ambient)["time_to_limit_s"]
    t = np.arange(len(winding)) * dt
    j = int(np.argmax(winding >= hot.limit_c))
    assert t[j - 1] <= crossing <= t[j]


def test_resistance_readings_of_the_table():
    kt, r = motor_constants(Motor())
    ke = 24.0 / (220 * 2 * math.pi / 60)
    slope = 9.6 / ((220 - 115) * 2 * math.pi / 60)
    assert kt == pytest.approx(17.0 / 15.5)
    assert r == pytest.approx(kt * ke / slope)
    assert r == pytest.approx(1.31, abs=0.005)
    # the straight stall-to-no-load line gives the other reading, 24 V / 15.5 A
    assert motor_constants(Motor(envelope="linear"))[1] == pytest.approx(24.0 / 15.5)


def test_winding_temperatures_from_a_log(net):
    times = np.arange(0.0, 20.0, 0.005)
    torque = np.zeros((6, len(times)))
    torque[2] = 12.0
    motor = Motor()
    temps = winding_temperatures(times, torque, motor, 30.0)
    ref = 30.0 + _expm_steps(net, net.copper_loss_w(torque[2, :-1]), 0.005)[0]
    assert np.allclose(temps[2], ref, rtol=1e-10)
    assert np.all(temps[0] == 30.0)
    # an uneven log: each interval stepped on its own
    uneven = np.sort(np.concatenate([times[::3], times[1::7] + 1e-4]))
    t2 = winding_temperatures(uneven, np.full((6, len(uneven)), 12.0), motor, 30.0)
    const = 30.0 + net.simulate(np.full(1, float(net.copper_loss_w(12.0))),
                                float(uneven[-1] - uneven[0]))[0, -1]
    assert t2[2, -1] == pytest.approx(const, rel=1e-9)
    assert time_to_thermal_limit(times, temps, net.limit_c) is None


def test_derate_scale():
    th = Motor().thermal
    assert derate_scale(th.limit_c - th.derate_margin_c, th) == 1.0
    assert derate_scale(th.limit_c + 5.0, th) == th.derate_floor
    assert derate_scale(th.limit_c - th.derate_margin_c / 2, th) == \
        pytest.approx(0.5 * (1.0 + th.derate_floor))
