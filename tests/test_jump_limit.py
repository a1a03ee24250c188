"""The jump bound (analysis/jump_limit.py) against independent computations."""

from __future__ import annotations

import dataclasses as dc
import json
import math

import pytest

from diablo_drake.analysis import jump_limit as jl
from diablo_drake.cli import main
from diablo_drake.model import kinematics
from diablo_drake.model.lumped import lumped_planar_parameters
from diablo_drake.params import DiabloParams

G = 9.81


@pytest.fixture(scope="module")
def nominal():
    return jl.jump_limit()


def _motor(**changes) -> DiabloParams:
    params = DiabloParams()
    params.motor = dc.replace(params.motor, **changes)
    return params


def test_masses_from_the_plant_match_the_lumped_model():
    masses = jl.mass_split()
    lumped = lumped_planar_parameters(0.2)
    total = lumped["m_head"] + lumped["m_leg"] + lumped["m_wheel"]
    assert masses.total_kg == pytest.approx(total, rel=1e-12)
    assert masses.total_kg == pytest.approx(DiabloParams().geometry.total_mass_kg, abs=1e-3)
    # The unsprung part is the lumped wheels plus the shins; the sprung part has the rest.
    shins = masses.unsprung_bodies["left_shin"] + masses.unsprung_bodies["right_shin"]
    assert masses.unsprung_kg == pytest.approx(lumped["m_wheel"] + shins, rel=1e-12)


def test_lever_is_the_leg_jacobian():
    lever = jl.parallelogram_lever(0.14)
    for L in (0.06, 0.12, 0.2, 0.2681):
        J = kinematics.leg_jacobian(kinematics.knee_from_leg_length(L))
        assert lever(L) == pytest.approx(abs(J[0, 1]), rel=1e-12)


def test_constant_force_thrust_has_the_closed_form():
    # Constant torque and lever: constant force, a = 2 tau / (m r) - g over the stroke s.
    m, tau, r, c, e = 16.0, 17.0, 0.1, 0.06, 0.25
    thrust = jl.integrate_thrust(m, c, e, torque=lambda _w: tau, lever=lambda _L: r, gravity=G)
    a = 2 * tau / (m * r) - G
    s = e - c
    leg, v, work = thrust.sol(thrust.duration_s)
    assert leg == pytest.approx(e, abs=1e-9)
    assert v == pytest.approx(math.sqrt(2 * a * s), rel=1e-8)
    assert thrust.duration_s == pytest.approx(math.sqrt(2 * s / a), rel=1e-8)
    assert work == pytest.approx(2 * tau / r * s, rel=1e-8)  # force x stroke
    # Flight: momentum shared with the unsprung mass, then the ballistic apex.
    masses = jl.MassSplit(m, 6.0, {}, {})
    case = jl._case(thrust, e, thrust.duration_s, masses, torque=lambda _w: tau,
                    lever=lambda _L: r, gravity=G, leg_min=0.06)
    v0 = m * math.sqrt(2 * a * s) / 22.0
    assert case.apex_rise_m == pytest.approx(v0**2 / (2 * G), rel=1e-8)
    assert case.clearance_locked_m == case.apex_rise_m


def test_constant_force_retraction_has_the_closed_form():
    # mu Lddot = -2 tau / r from rest: the leg shortens by tau t^2 / (mu r).
    mu, tau, r, t = 4.5, 2.0, 0.1, 0.05
    out = jl.integrate_retraction(mu, 0.25, 0.06, t, torque=lambda _w: tau, lever=lambda _L: r)
    assert out.by_apex_m == pytest.approx(tau * t**2 / (mu * r), rel=1e-8)


def test_stall_bound_is_the_knee_work_closed_form(nominal):
    # With stall torque everywhere each knee does tau * (change of knee angle): dL / r = dsigma.
    m_s, case = nominal.sprung_kg, nominal.stall_locked
    dsigma = (kinematics.knee_from_leg_length(case.takeoff_leg_m)
              - kinematics.knee_from_leg_length(case.crouch_leg_m))
    work = 2 * 17.0 * dsigma
    assert case.takeoff_leg_m == pytest.approx(nominal.leg_max_m)  # accelerates all the way
    assert case.knee_work_j == pytest.approx(work, rel=1e-7)
    lift = case.takeoff_leg_m - case.crouch_leg_m
    v = math.sqrt(2 * (work - m_s * G * lift) / m_s)
    assert case.takeoff_speed_mps == pytest.approx(v, rel=1e-7)
    v0 = m_s * v / nominal.total_kg
    assert case.clearance_locked_m == pytest.approx(v0**2 / (2 * G), rel=1e-6)


def test_envelope_thrust_conserves_energy(nominal):
    for case in (nominal.locked, nominal.retracted):
        m_s, v = nominal.sprung_kg, case.takeoff_speed_mps
        kinetic = 0.5 * m_s * v**2
        potential = m_s * G * (case.takeoff_leg_m - case.crouch_leg_m)
        assert case.knee_work_j == pytest.approx(kinetic + potential, rel=1e-7)
        lost = kinetic - 0.5 * nominal.total_kg * case.liftoff_speed_mps**2
        assert case.pickup_loss_j == pytest.approx(lost, rel=1e-9)


def test_envelope_optimum_takes_off_where_thrust_meets_weight(nominal):
    # The locked jump wants the peak takeoff speed: there the legs' force just carries the
    # sprung weight (acceleration zero).
    case = nominal.locked
    assert nominal.leg_min_m < case.takeoff_leg_m < nominal.leg_max_m
    assert 2 * case.leg_force_n == pytest.approx(nominal.sprung_kg * G, rel=1e-3)
    assert 0.0 < case.knee_speed_radps < nominal.no_load_speed_radps


def test_retraction_and_bounds_order(nominal):
    assert nominal.locked.clearance_locked_m < nominal.retracted.clearance_retracted_m
    assert nominal.retracted.clearance_retracted_m <= nominal.stall_retracted.clearance_retracted_m
    assert nominal.locked.clearance_locked_m < nominal.stall_locked.clearance_locked_m
    # Retraction by the apex never exceeds the stroke to the shortest leg.
    r = nominal.retracted
    assert r.retract_gain_m <= r.retract_gain_unlimited_m + 1e-12
    assert r.clearance_flight_max_m >= r.clearance_retracted_m
    # Stall torque retracts within the flight to apex: the whole stroke's gain.
    s = nominal.stall_retracted
    assert s.retract_time_s < s.time_to_apex_s
    assert s.retract_gain_m == pytest.approx(s.retract_gain_unlimited_m, rel=1e-12)


def test_deepest_crouch_is_best(nominal):
    shallow = jl.jump_limit(crouch_leg_m=0.12)
    assert shallow.locked.clearance_locked_m < nominal.locked.clearance_locked_m
    assert shallow.retracted.clearance_retracted_m < nominal.retracted.clearance_retracted_m


def test_stronger_motor_jumps_higher(nominal):
    # a higher current ceiling, and a fresher battery (the whole line moves to higher
    # speeds; a higher no-load speed with the same rated point would tilt it instead)
    for params in (_motor(stall_torque_nm=20.0), _motor(bus_voltage_v=28.0)):
        strong = jl.jump_limit(params)
        assert strong.locked.clearance_locked_m > nominal.locked.clearance_locked_m
        assert strong.retracted.clearance_retracted_m > nominal.retracted.clearance_retracted_m


def test_fixed_lengths_and_bad_input():
    fixed = jl.jump_limit(crouch_leg_m=0.08, takeoff_leg_m=0.2)
    assert fixed.locked.crouch_leg_m == 0.08
    assert fixed.locked.takeoff_leg_m == pytest.approx(0.2, abs=1e-9)
    with pytest.raises(ValueError, match="crouch_leg_m"):
        jl.jump_limit(crouch_leg_m=0.01)
    with pytest.raises(ValueError, match="must exceed"):
        jl.jump_limit(crouch_leg_m=0.2, takeoff_leg_m=0.1)


def test_cli_json(capsys, nominal):
    assert main(["jump-limit", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["retracted"]["clearance_retracted_m"] == pytest.approx(
        nominal.retracted.clearance_retracted_m)
    assert set(out["envelope_cost"]) == {"locked", "retracted"}
