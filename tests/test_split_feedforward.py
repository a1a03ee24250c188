"""The split's gravity fed forward (issue 14, part 2): the antisymmetric mode is a
gravity-unstable pendulum, and a PD alone holds a commanded split with static gain 1.43."""

import numpy as np
import pytest

import diablo_drake as dd


def _hold_split(feedforward: bool, speed_mps: float = 2.0, envelope: str = "table2"):
    commands = [dict(t=0.0, speed_mps=0.0, yaw_rate_radps=0.0, leg_length_m=0.20,
                     pitch_rad=0.0, roll_rad=0.0, split_rad=0.0), dict(t=0.5, speed_mps=0.0),
                dict(t=3.5, speed_mps=speed_mps), dict(t=4.0, split_rad=0.0),
                dict(t=5.0, split_rad=0.5)]
    cfg = dd.load_config("balance", {
        "commands": commands, "duration_s": 8.0, "initial": {"pendulum_rad": -0.08},
        "controllers": {"split": {"gravity_feedforward": feedforward}},
        "robot": {"motor": {"envelope": envelope}}}, warn=False)
    return dd.DiabloSimulation(cfg).run()


def _late_wheel_torques(result, after_s=6.0):
    cols = result.columns()
    late = np.asarray(cols["t"]) > after_s
    return (float(np.mean(np.asarray(cols["tau_left_wheel"])[late])),
            float(np.mean(np.asarray(cols["tau_right_wheel"])[late])))


def test_feedforward_is_the_static_balance_of_the_antisymmetric_model():
    from diablo_drake.control.antisymmetric import antisymmetric_model, design_antisymmetric

    for leg in (0.06, 0.20, 0.2681):
        model = antisymmetric_model(leg)
        design = design_antisymmetric(leg)
        # K a = B [dtau, Delta] with the yaw held (row 0 = 0): solve for Delta at a = 1/2
        # (a unit split s = 2a)
        K, B = model.K, model.B
        dtau_delta = np.linalg.solve(B, K @ np.array([0.0, 0.5]))
        assert design.split_kg == pytest.approx(dtau_delta[1], rel=1e-12)
        # with it the PD's static gain is 1: kp (s_d - s) + kg s_d = kg s at s = s_d
        assert design.split_kg < 0  # gravity pulls the split open


def test_a_split_held_at_2_mps_stays_where_commanded():
    r = _hold_split(True)
    late = r.times > 6.0
    assert not r.fell
    assert np.mean(r.truth["split"][late]) == pytest.approx(0.5, abs=0.03)  # measured 0.508


@pytest.mark.slow
def test_without_the_feedforward_the_wheels_hold_the_split():
    """Without it the PD's static gain (1.43) leaves the excess to the wheels: at 2 m/s they
    hold it with about 1.1 N m each of the 1.44 N m Table II's envelope leaves them there
    (0.873 N m s/rad x (23.04 - 21.39) rad/s); with the earlier straight-line envelope's
    1.22 N m they cannot, and the split runs away and the robot falls."""
    held = _hold_split(False)
    assert not held.fell
    left, right = _late_wheel_torques(held)  # measured -1.08 / +1.11 N m
    assert min(abs(left), abs(right)) > 0.75 and left * right < 0
    with_ff = _late_wheel_torques(_hold_split(True))  # measured 0.09 / -0.04 N m
    assert max(abs(t) for t in with_ff) < 0.25
    runaway = _hold_split(False, envelope="linear")
    assert runaway.metrics["max_abs_split_rad"] > 0.6  # measured 0.666, then the fall
    assert runaway.fell
