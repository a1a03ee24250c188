"""kinematics.py (sagittal leg kinematics, VMC Jacobian, joint -> controller map) against the
3D plant's own kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator

from diablo_drake.model import kinematics, robot
from diablo_drake.params import Geometry

G = Geometry()
RNG = np.random.default_rng(20240611)
N_RANDOM = 25


def _random_configs(n=N_RANDOM):
    for _ in range(n):
        yield {
            "pitch": RNG.uniform(-0.8, 0.8),
            "hip": RNG.uniform(-1.5, 1.5),
            "knee": RNG.uniform(G.knee_angle_crawl_rad, G.knee_angle_standing_rad),
            "wheel": RNG.uniform(-math.pi, math.pi),
        }


@pytest.fixture(scope="module")
def rig():
    builder, plant, _, handles = robot.build_plant(terrain=None)
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    return plant, handles, plant.GetMyMutableContextFromRoot(root)


def _set(plant, context, h, q, x=0.3, z=0.7):
    robot.set_base_pose(plant, context, h, x_m=x, z_m=z, pitch_rad=q["pitch"])
    for side in robot.SIDES:
        robot.set_leg(plant, context, h, side, hip_rad=q["hip"], knee_rad=q["knee"],
                      wheel_rad=q["wheel"])


def _xz(p):
    return np.array([p[0], p[2]])


def _point(plant, context, frame, p=(0.0, 0.0, 0.0), in_frame=None):
    in_frame = plant.world_frame() if in_frame is None else in_frame
    return plant.CalcPointsPositions(context, frame, np.array(p), in_frame)[:, 0]


@pytest.mark.parametrize("side", robot.SIDES)
def test_leg_points_match_plant(rig, side):
    """Knee, wheel axis, arm pin and shin pin relative to the hip (world axes, with pitch) as
    kinematics.leg_points gives them, and the loop closes where it says."""
    plant, h, context = rig
    leg = h.leg(side)
    sign = 1.0 if side == "left" else -1.0
    for q in _random_configs():
        _set(plant, context, h, q)
        pts = kinematics.leg_points(q["pitch"], q["hip"], q["knee"])
        hip = _point(plant, context, leg.hip.frame_on_child())
        measured = {
            "knee": _point(plant, context, leg.knee_passive.frame_on_child()),
            "wheel": _point(plant, context, leg.wheel.frame_on_child()),
            "arm_pin": _point(plant, context, leg.coupler.frame_on_child()),
            "shin_pin": _point(plant, context, leg.shin.body_frame(), (G.arm_length_m, 0, 0)),
        }
        for key, p in measured.items():
            np.testing.assert_allclose(_xz(p - hip), pts[key], atol=1e-12, err_msg=key)
        # frames stay in the leg's plane, the wheel 0.0537 m outboard
        y_hip = hip[1]
        assert measured["knee"][1] == pytest.approx(y_hip, abs=1e-12)
        assert measured["wheel"][1] - y_hip == pytest.approx(sign * G.wheel_offset_y_m, abs=1e-12)
        coupler_end = _point(plant, context, leg.coupler_link.body_frame(),
                             (G.coupler_length_m, 0, 0))
        np.testing.assert_allclose(coupler_end, measured["shin_pin"], atol=1e-12)


@pytest.mark.parametrize("side", robot.SIDES)
def test_leg_length_and_rod_angle_match_plant(rig, side):
    plant, h, context = rig
    for q in _random_configs():
        _set(plant, context, h, q)
        L_plant, theta_plant = robot.leg_from_plant(plant, context, h, side)
        assert kinematics.leg_length(q["knee"]) == pytest.approx(L_plant, abs=1e-12)
        gamma, theta, _ = kinematics.joint_to_controller_state(q["pitch"], q["hip"], q["knee"],
                                                               q["wheel"])
        assert math.remainder(theta - theta_plant, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
        assert gamma == pytest.approx(robot.head_pitch(plant, context, h), abs=1e-12)
        L_joints, theta_joints = robot.leg_from_joints(plant, context, h, side)
        assert L_joints == pytest.approx(L_plant, abs=1e-12)
        assert math.remainder(theta_joints - theta_plant, 2 * math.pi) == pytest.approx(
            0.0, abs=1e-12)
        # hip height over the wheel axis
        d = robot.wheel_from_hip(plant, context, h, side, "world")
        assert kinematics.hip_height_over_wheel(L_plant, theta) == pytest.approx(-d[2], abs=1e-12)


def _loop_columns(h, side):
    """Velocity indices of one leg; on the loop manifold d(knee_passive) = -d(knee) and
    d(coupler) = d(knee)."""
    leg = h.leg(side)
    return {k: getattr(leg, k).velocity_start() for k in robot.LEG_JOINTS}


@pytest.mark.parametrize("side", robot.SIDES)
def test_vmc_jacobian_matches_plant(rig, side):
    """kinematics.leg_jacobian = d(L, theta)/d(hip, knee) at fixed pitch, from the plant's
    CalcJacobianTranslationalVelocity of the wheel axis in the head frame."""
    plant, h, context = rig
    leg = h.leg(side)
    head = h.head.body_frame()
    col = _loop_columns(h, side)
    for q in _random_configs():
        _set(plant, context, h, q)
        J = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, leg.wheel.frame_on_child(), np.zeros(3), head, head)
        # the coupler is not on the hip -> thigh -> shin -> wheel path
        assert np.abs(J[:, col["coupler"]]).max() == 0.0
        J_hip = J[:, col["hip"]]
        J_knee = J[:, col["knee"]] - J[:, col["knee_passive"]] + J[:, col["coupler"]] * 0.0
        p = robot.wheel_from_hip(plant, context, h, side, "head")
        px, pz = p[0], p[2]
        L = math.hypot(px, pz)

        def d_leg(v, px=px, pz=pz, L=L):
            return np.array([(px * v[0] + pz * v[2]) / L, (pz * v[0] - px * v[2]) / L**2])

        J_plant = np.column_stack([d_leg(J_hip), d_leg(J_knee)])
        np.testing.assert_allclose(kinematics.leg_jacobian(q["knee"]), J_plant, atol=1e-9)


@pytest.mark.parametrize("side", robot.SIDES)
def test_rolling_row_matches_plant(rig, side):
    """x = R (pitch + hip + wheel): R times the wheel's absolute spin rate about +y, per unit
    rate of [pitch, hip, knee (on the loop manifold), wheel], equals the matrix's x row; and
    the finite version: the wheel's absolute rotation about +y is pitch + hip + wheel."""
    plant, h, context = rig
    leg = h.leg(side)
    col = _loop_columns(h, side)
    base_wy = h.base_joint.velocity_start() + 1  # QuaternionFloatingJoint v = [w_WB, v_WB]
    M = kinematics.joint_to_controller_matrix()
    R_ref = None
    for q in _random_configs():
        _set(plant, context, h, q)
        Jw = plant.CalcJacobianAngularVelocity(context, JacobianWrtVariable.kV,
                                               leg.wheel_link.body_frame(), plant.world_frame(),
                                               plant.world_frame())[1]
        row = G.wheel_radius_m * np.array([
            Jw[base_wy], Jw[col["hip"]],
            Jw[col["knee"]] - Jw[col["knee_passive"]] + Jw[col["coupler"]], Jw[col["wheel"]]])
        np.testing.assert_allclose(row, M[2], atol=1e-12)
        np.testing.assert_allclose(
            M @ [q["pitch"], q["hip"], q["knee"], q["wheel"]],
            kinematics.joint_to_controller_state(q["pitch"], q["hip"], q["knee"], q["wheel"]),
            atol=1e-12)
        # absolute wheel angle relative to its all-zero orientation
        R_WW = plant.EvalBodyPoseInWorld(context, leg.wheel_link).rotation()
        if R_ref is None:
            zero = {"pitch": 0.0, "hip": 0.0, "knee": 0.0, "wheel": 0.0}
            _set(plant, context, h, zero)
            R_ref = plant.EvalBodyPoseInWorld(context, leg.wheel_link).rotation()
            _set(plant, context, h, q)
        dR = (R_WW @ R_ref.inverse()).matrix()  # a rotation about world y
        angle = math.atan2(dR[0, 2], dR[0, 0])
        x = kinematics.joint_to_controller_state(q["pitch"], q["hip"], q["knee"], q["wheel"])[2]
        assert math.remainder(G.wheel_radius_m * angle - x, 2 * math.pi * G.wheel_radius_m) \
            == pytest.approx(0.0, abs=1e-12)


def test_rolling_on_the_ground():
    """Turn the wheels (hips and knees locked, planar base on flat ground): the wheel axes
    travel R times the change of pitch + hip + wheel, as joint_to_controller_state says, up to
    the tyre's compliance: the point contact rolls on the deflected radius (the axle height,
    about 1 mm less than R), which the last check accounts for."""
    builder, plant, _, h = robot.build_plant(planar=True)
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    context = plant.GetMyMutableContextFromRoot(root)
    robot.standing_state(plant, context, h, leg_length_m=0.2)
    for side in robot.SIDES:
        h.leg(side).hip.Lock(context)
        h.leg(side).knee.Lock(context)
    u = np.zeros(plant.num_actuators())
    for side in robot.SIDES:
        u[h.leg(side).actuators["wheel"].input_start()] = 1.0
    plant.get_actuation_input_port().FixValue(context, u)

    def state():
        q = robot.joint_angles(plant, context, h, "left")
        x = kinematics.joint_to_controller_state(q["pitch"], q["hip"], q["knee"], q["wheel"])[2]
        return x, plant.EvalBodyPoseInWorld(context, h.leg("left").wheel_link).translation()[0]

    x0, p0 = state()
    Simulator(diagram, root).AdvanceTo(0.3)
    x1, p1 = state()
    assert abs(p1 - p0) > 0.05  # it rolled
    assert (x1 - x0) == pytest.approx(p1 - p0, rel=0.02)
    axle_height = plant.EvalBodyPoseInWorld(context, h.leg("left").wheel_link).translation()[2]
    assert G.wheel_radius_m - 2e-3 < axle_height < G.wheel_radius_m
    assert (x1 - x0) * axle_height / G.wheel_radius_m == pytest.approx(p1 - p0, rel=5e-3)
