"""The planned lean (issue 14.4): the design model's flat output and the law that tracks it.

Oracles independent of ``design.lean_plan_map``'s null-space route: the nonlinear planar
model's equilibrium under a constant acceleration (scipy's root finder), and the linear
model integrated by scipy under the planned torques, which must follow the planned states.
"""

import numpy as np
import pytest
import scipy.integrate
import scipy.optimize

from diablo_drake.control import design
from diablo_drake.control.balance import (
    BalanceLaw,
    BalanceSchedule,
    LeanPlanning,
    PlannedBalanceLaw,
)
from diablo_drake.model import planar
from diablo_drake.params import Motor
from diablo_drake.signals import COMMAND, ESTIMATE


@pytest.mark.parametrize("leg_length_m", [0.10, 0.20, 0.26])
def test_lean_per_accel_is_the_nonlinear_models_steady_lean(leg_length_m):
    # The nonlinear model accelerating at a constant a with the head held and the rod at a
    # constant lean: q'' = [0, 0, a], q' = [0, 0, v] (no rate: the model has no damping).
    p = planar.lumped_parameters(leg_length_m)
    eq = planar.trim(p)

    def steady(a):
        def residual(z):
            theta, tau_H, tau_w = z
            qdd = planar.forward_dynamics(np.array([0.0, theta, 0.0]), np.zeros(3),
                                          np.array([tau_H, tau_w]), p)
            return qdd - np.array([0.0, 0.0, a])
        return scipy.optimize.fsolve(residual, [eq.q[1], eq.u[0], 0.0], xtol=1e-13)

    a = 0.01
    slope = (steady(a) - steady(-a)) / (2 * a)  # d[theta, tau_H, tau_w] / da at the trim
    m = design.lean_plan_map(p)
    assert m.lean_per_accel == pytest.approx(slope[0], rel=1e-4)
    np.testing.assert_allclose(m.torque_per_accel, slope[1:], rtol=1e-4, atol=1e-6)
    # at 0.20 m: 0.179 rad per m/s^2, as the balance's acceleration feed-forward
    if leg_length_m == 0.20:
        assert m.lean_per_accel == pytest.approx(0.1793, abs=1e-4)


def _septic(t, T, dv):
    """y' rising by dv over T with zero acceleration, jerk and snap at both ends:
    (y', y'', y''', y'''')."""
    s = np.clip(t / T, 0.0, 1.0)
    inside = (t > 0) & (t < T)
    u = -20 * s**7 + 70 * s**6 - 84 * s**5 + 35 * s**4
    du = (-140 * s**6 + 420 * s**5 - 420 * s**4 + 140 * s**3) / T
    ddu = (-840 * s**5 + 2100 * s**4 - 1680 * s**3 + 420 * s**2) / T**2
    dddu = (-4200 * s**4 + 8400 * s**3 - 5040 * s**2 + 840 * s) / T**3
    return dv * u, dv * du * inside, dv * ddu * inside, dv * dddu * inside


def test_the_linear_model_follows_the_plan_under_the_planned_torques():
    # Start on the plan at rest and drive the linear model (scipy's integrator) with the
    # plan's torques only: the states stay on the plan (theta = k_theta y'',
    # x = y + k_x y''). A reference the LQR sees no error in.
    p = planar.lumped_parameters(0.20)
    A, B, _ = planar.linearize_first_order(p)
    m = design.lean_plan_map(p)
    T, dv = 1.0, 1.0

    def u(t):
        _, y2, _, y4 = _septic(np.array(t), T, dv)
        return m.torque_per_accel * y2 + m.torque_per_snap * y4

    sol = scipy.integrate.solve_ivp(lambda t, z: A @ z + B @ u(t), (0.0, T), np.zeros(6),
                                    rtol=1e-10, atol=1e-12, dense_output=True)
    for t in np.linspace(0.1, T, 10):
        y1, y2, y3, _ = _septic(np.array(t), T, dv)
        y = scipy.integrate.quad(lambda s: _septic(np.array(s), T, dv)[0], 0.0, t)[0]
        z = sol.sol(t)
        assert z[0] == pytest.approx(0.0, abs=1e-6)  # the head held
        assert z[1] == pytest.approx(m.lean_per_accel * y2, abs=1e-6)
        assert z[2] == pytest.approx(y + m.wheel_per_accel * y2, abs=1e-6)
        assert z[5] == pytest.approx(y1 + m.wheel_per_accel * y3, abs=1e-6)
    # the wheel first rolls back while the rod leans ahead: k_x < 0
    assert m.wheel_per_accel < 0


def _estimate(speed=0.0):
    e = np.zeros(ESTIMATE.size)
    e[ESTIMATE["leg_length_left"]] = e[ESTIMATE["leg_length_right"]] = 0.20
    e[ESTIMATE["speed"]] = speed
    return e.tolist()


def _command(speed=0.0, accel=0.0):
    c = np.zeros(COMMAND.size)
    c[COMMAND["leg_length"]], c[COMMAND["speed"]], c[COMMAND["speed_accel"]] = 0.20, speed, accel
    c[COMMAND["mode"]] = -1.0
    return c.tolist()


def test_planned_law_at_a_steady_command_is_the_base_law():
    schedule = BalanceSchedule.from_params()
    base = BalanceLaw(schedule)
    planned = PlannedBalanceLaw.for_motor(schedule, LeanPlanning(enabled=True), Motor(),
                                          0.0935)
    for speed in (0.0, 1.0):
        e, c = _estimate(speed), _command(speed)
        u0, m0 = base.step(e, c, [0.01, -0.02, 0.05])
        u1, m1 = planned.step(e, c, [0.01, -0.02, 0.05, speed, 0.0, 0.0])
        np.testing.assert_allclose(u1, u0, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(m1[:3], m0, rtol=1e-12, atol=1e-12)
    # V: where Table II's line, 9.6 N m / 105 rpm, leaves the 1 N m reserve: R (w0 - 1 / k)
    rpm = 2 * np.pi / 60
    k = 9.6 / (105 * rpm)
    assert planned.wheel_speed_limit_mps == pytest.approx(0.0935 * (220 * rpm - 1.0 / k),
                                                          rel=1e-9)


def test_the_plan_never_asks_the_wheels_past_their_limit():
    # The plan alone (its filter and limits, the law's memory) driven by the 1.5 s
    # smoothstep ramp to 2 m/s: the wheel joint's planned speed R w = y' - c y''' stays
    # at or under V plus the reserve's speed (the no-load line), and y' settles at 2 m/s.
    schedule = BalanceSchedule.from_params()
    law = PlannedBalanceLaw.for_motor(schedule, LeanPlanning(enabled=True), Motor(), 0.0935)
    c_, beta, _ = law.wheel_limits(0.20)
    memory, dt, worst, T = [0.0] * 6, schedule.dt_s, -np.inf, 1.5
    for k in range(int(4.0 / dt)):
        s = min(k * dt / T, 1.0)
        v, a = 2.0 * (3 * s**2 - 2 * s**3), (12.0 / T) * s * (1 - s)
        y1, y2, j, _ = law.plan_step(0.20, _command(v, a), memory)
        if y2 > 0:
            worst = max(worst, y1 - c_ * j + y2 / beta)
        _, memory = law.step(_estimate(), _command(v, a), memory)
    assert np.isfinite(worst)  # the ramp did accelerate the plan
    assert worst <= law.wheel_speed_limit_mps + law.reserve_speed_mps + 1e-6
    assert memory[3] == pytest.approx(2.0, abs=0.01)


def test_planned_lean_is_off_by_default():
    from diablo_drake.config import load_config
    from diablo_drake.controller import _balance_law

    assert type(_balance_law(load_config("straight-2ms", warn=False))) is BalanceLaw
    planned = load_config("ramp-1.5s-planned", warn=False)
    assert isinstance(_balance_law(planned), PlannedBalanceLaw)


def test_ramp_of_1_5_s_with_the_planned_lean_balances():
    # The closed loop, 3D robot, noise on (about 10 s of wall time): the 1.5 s ramp to
    # 2 m/s that falls with the default controller balances with the planned lean, inside
    # Fig. 7's bounds.
    from diablo_drake.scenarios.claims import RAMP_CLAIMS
    from diablo_drake.scenarios.reproduce import evaluate, run_one

    run = run_one("ramp-1.5s-planned")
    assert not run.metrics["fell"]
    rows = [evaluate(c, run) for c in RAMP_CLAIMS if c.scenario == "ramp-1.5s-planned"]
    assert rows and all(r["pass"] for r in rows), [(r["key"], r["measured"]) for r in rows]
