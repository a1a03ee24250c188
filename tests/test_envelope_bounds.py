"""The envelope's bounds (analysis/envelope_bounds.py) against independent computations:
the standing statics against Drake's own static equilibrium of the full 3D plant (gravity
generalized forces, the parallelograms' ball-constraint Jacobians and the wheels' contact
Jacobians, solved for the six motor torques), the yaw-rate bound against Table II by hand."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import yaml
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.optimize import brentq

from diablo_drake.analysis import envelope_bounds as eb
from diablo_drake.config import builtin_dir
from diablo_drake.model import robot
from diablo_drake.params import Geometry
from diablo_drake.signals import ACTUATORS
from diablo_drake.station import add_payload

G = Geometry()
RPM = 2.0 * math.pi / 60.0


@functools.cache
def _plant(payload_kg: float):
    _, plant, _, h = robot.build_plant(terrain=None, finalize=False)
    if payload_kg > 0:
        add_payload(plant, h, payload_kg)
    plant.Finalize()
    return plant, h, plant.CreateDefaultContext()


def _pose(payload_kg, leg_length_m, rod_rad):
    plant, h, context = _plant(payload_kg)
    robot.standing_state(plant, context, h, leg_length_m=leg_length_m, pendulum_rad=rod_rad)
    return plant, h, context


def _wheel_axes_x(plant, h, context):
    return np.mean([plant.EvalBodyPoseInWorld(context, h.leg(s).wheel_link).translation()[0]
                    for s in robot.SIDES])


def drake_static_torques(payload_kg: float, leg_length_m: float):
    """(rod angle, the six motor torques in ACTUATORS order, residual) at rest on flat
    ground, head level: the rod angle puts Drake's CoM over the wheel axes; then
    ``B u + J_ball' lambda + J_contact' f = -tau_g`` solved by least squares."""
    def com_ahead(rod):
        plant, h, context = _pose(payload_kg, leg_length_m, rod)
        return plant.CalcCenterOfMassPositionInWorld(context)[0] - _wheel_axes_x(plant, h,
                                                                                 context)

    rod = brentq(com_ahead, -0.5, 0.5, xtol=1e-13)
    plant, h, context = _pose(payload_kg, leg_length_m, rod)
    world = plant.world_frame()
    tau_g = plant.CalcGravityGeneralizedForces(context)
    B = plant.MakeActuationMatrix() @ robot.actuation_matrix(plant, h)

    def J(frame, point):
        return plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, frame, np.asarray(point, float), world, world)

    columns = [B]
    for side in robot.SIDES:
        leg = h.leg(side)
        columns.append((J(leg.coupler_link.body_frame(), [G.coupler_length_m, 0, 0])
                        - J(leg.shin.body_frame(), [G.arm_length_m, 0, 0])).T)
        X_WW = plant.EvalBodyPoseInWorld(context, leg.wheel_link)
        p_contact = X_WW.inverse() @ (X_WW.translation() - [0, 0, G.wheel_radius_m])
        columns.append(J(leg.wheel_link.body_frame(), p_contact).T)
    A = np.hstack(columns)
    x, *_ = np.linalg.lstsq(A, -tau_g, rcond=None)
    residual = float(np.linalg.norm(A @ x + tau_g))
    # the motor torques are determined: no null direction of A moves them
    _, sv, Vt = np.linalg.svd(A)
    null = Vt[np.sum(sv > 1e-9 * sv[0]):]
    assert np.allclose(null[:, :6], 0.0, atol=1e-9)
    return rod, x[:6], residual


@pytest.mark.parametrize("payload_kg,leg_length_m", [(0.0, 0.20), (8.0, 0.20), (4.0, 0.25),
                                                     (15.7, 0.20)])
def test_standing_statics_match_drakes_equilibrium(payload_kg, leg_length_m):
    rod, u, residual = drake_static_torques(payload_kg, leg_length_m)
    assert residual < 1e-9 * (payload_kg + 23.0) * 9.81
    s = eb.standing_statics(payload_kg, leg_length_m)
    assert s.rod_rad == pytest.approx(rod, abs=1e-6)
    for side in robot.SIDES:
        assert u[ACTUATORS[f"{side}_knee"]] == pytest.approx(s.knee_nm, rel=1e-7)
        assert u[ACTUATORS[f"{side}_hip"]] == pytest.approx(s.hip_nm, rel=1e-7)
        assert u[ACTUATORS[f"{side}_wheel"]] == pytest.approx(0.0, abs=1e-7)


@pytest.mark.parametrize("limit", ["peak", "continuous"])
def test_the_knee_reaches_the_limit_first_at_the_bound(limit):
    bound = eb.standing_payload_bound(limit)
    _, u, _ = drake_static_torques(bound.payload_kg, bound.leg_length_m)
    knees = u[[ACTUATORS["left_knee"], ACTUATORS["right_knee"]]]
    hips = u[[ACTUATORS["left_hip"], ACTUATORS["right_hip"]]]
    assert bound.joint == "knee"
    np.testing.assert_allclose(knees, {"peak": 17.0, "continuous": 9.6}[limit], rtol=1e-5)
    assert np.all(np.abs(hips) < 0.2 * knees)
    # the knee's lever times half the payload's weight, per kg: g l |sin(sigma/2)| / 2
    knee = -2.0 * math.acos(bound.leg_length_m / (2 * G.thigh_length_m))
    per_kg = 9.81 * G.thigh_length_m * abs(math.sin(0.5 * knee)) / 2
    unloaded = eb.standing_statics(0.0).knee_nm
    # the payload also shifts the lean, so the knee's growth is within 1 % of linear
    assert bound.payload_kg == pytest.approx((bound.torque_nm - unloaded) / per_kg, rel=0.01)


def test_payload_max90_is_ninety_percent_of_the_peak_bound():
    text = (builtin_dir() / "payload-max90.yaml").read_text()
    payload = yaml.safe_load(text)["payload_kg"]
    assert payload == pytest.approx(0.9 * eb.standing_payload_bound("peak").payload_kg,
                                    abs=0.05)


def test_yaw_rate_bounds_by_hand():
    w, R = G.half_track_m, G.wheel_radius_m
    assert w == pytest.approx(0.18755 + 0.0537)
    # no torque left: the no-load speed, 220 rpm at 24 V
    assert eb.yaw_rate_bound().yaw_rate_radps == pytest.approx(220 * RPM * R / w, rel=1e-9)
    # the rated torque left: Table II's rated point lies on the curve, 115 rpm
    assert eb.yaw_rate_bound(9.6).yaw_rate_radps == pytest.approx(115 * RPM * R / w, rel=1e-6)
    # 3 rad/s: the line through (115 rpm, 9.6 N m) and (220 rpm, 0)
    omega_rpm = 3.0 * w / R / RPM
    assert eb.wheel_torque_left_at_yaw_rate(3.0) == pytest.approx(
        9.6 * (220 - omega_rpm) / (220 - 115), rel=1e-9)
    # the config's clamp on yaw-rate commands is the same bound
    from diablo_drake.config import DiabloConfig, _limits

    half_track, v_max = _limits(DiabloConfig())[3], _limits(DiabloConfig())[2]
    assert v_max / half_track == pytest.approx(eb.yaw_rate_bound().yaw_rate_radps, rel=1e-9)
