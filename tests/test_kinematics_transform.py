"""The joint-to-controller-state transform and leg length, against plane geometry."""

import numpy as np
import pytest

from diablo_drake.model import kinematics
from diablo_drake.params import Geometry

GEO = Geometry()


def test_leg_length_matches_the_points():
    rng = np.random.default_rng(0)
    for _ in range(20):
        pitch, hip = rng.uniform(-0.5, 0.5, 2)
        knee = rng.uniform(GEO.knee_angle_crawl_rad, GEO.knee_angle_standing_rad)
        pts = kinematics.leg_points(pitch, hip, knee)
        assert np.linalg.norm(pts["wheel"]) == pytest.approx(kinematics.leg_length(knee), abs=1e-12)
        # rod angle: the hip sits at L (sin theta, cos theta) above the wheel
        theta = np.arctan2(-pts["wheel"][0], -pts["wheel"][1])
        _, theta_t, _ = kinematics.joint_to_controller_state(pitch, hip, knee, 0.0)
        assert theta == pytest.approx(theta_t, abs=1e-12)
        # parallelogram: the coupler keeps its length L3
        coupler = np.linalg.norm(pts["shin_pin"] - pts["arm_pin"])
        assert coupler == pytest.approx(GEO.coupler_length_m, abs=1e-12)
        height = kinematics.hip_height_over_wheel(kinematics.leg_length(knee), theta)
        assert height == pytest.approx(-pts["wheel"][1], abs=1e-12)


def test_crawl_and_standing_poses():
    assert kinematics.leg_length(GEO.knee_angle_crawl_rad) == pytest.approx(0.0375, abs=2e-4)
    assert kinematics.leg_length(GEO.knee_angle_standing_rad) == pytest.approx(0.268, abs=1e-3)


def test_round_trips():
    rng = np.random.default_rng(2)
    for _ in range(20):
        gamma, theta, x = rng.uniform(-1, 1, 3)
        L = rng.uniform(0.04, 0.27)
        joints = kinematics.controller_to_joint_state(gamma, theta, x, L)
        back = kinematics.joint_to_controller_state(*joints)
        np.testing.assert_allclose(back, [gamma, theta, x], atol=1e-12)
        assert kinematics.leg_length(joints[2]) == pytest.approx(L, abs=1e-12)
        M = kinematics.joint_to_controller_matrix()
        np.testing.assert_allclose(M @ np.array(joints), back, atol=1e-12)


def test_rolling_moves_x_by_R_per_radian_of_absolute_wheel_turn():
    # Wheel absolute angle = shin angle + wheel joint; x must be R times it.
    pitch, hip, knee, wheel = 0.1, 0.3, -1.0, 2.0
    _, _, x = kinematics.joint_to_controller_state(pitch, hip, knee, wheel)
    assert x == pytest.approx(GEO.wheel_radius_m * (pitch + hip + wheel))


def test_unreachable_leg_length():
    with pytest.raises(ValueError, match="leg_length_m=0.3"):
        kinematics.knee_from_leg_length(0.3)


def test_leg_jacobian_by_finite_differences():
    knee, hip, h = -1.2, 0.2, 1e-6

    def f(hip, knee):
        return np.array([kinematics.leg_length(knee),
                         kinematics.joint_to_controller_state(0.0, hip, knee, 0.0)[1]])

    J_fd = np.column_stack([(f(hip + h, knee) - f(hip - h, knee)) / (2 * h),
                            (f(hip, knee + h) - f(hip, knee - h)) / (2 * h)])
    np.testing.assert_allclose(kinematics.leg_jacobian(knee), J_fd, atol=1e-8)
