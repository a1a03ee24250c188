"""The spacewalk map (issue 14.2): the head counter-yaw's kinematics (control/yaw.py) against
the plant's forward kinematics, the law's use of it, and a one-cell sweep."""

import math

import numpy as np
import pytest

from diablo_drake.control.yaw import YawLaw, counter_yaw
from diablo_drake.params import Geometry
from diablo_drake.signals import COMMAND, ESTIMATE


def _split_plant(split_rad, leg_length_m=0.20, pendulum_rad=-0.083):
    """A floating plant standing at ``leg_length_m``, its rods at ``pendulum_rad`` -+ half
    the split (left, right), turned by the hip joints alone, and the hips' sign (d rod /
    d hip) and measured (L, rod angle) per side."""
    from diablo_drake.model import lumped, robot

    _, plant, _, handles, root = lumped._plant()
    ctx = plant.GetMyMutableContextFromRoot(root)
    robot.standing_state(plant, ctx, handles, leg_length_m=leg_length_m,
                         pendulum_rad=pendulum_rad)
    hip = handles.leg("right").hip
    before = robot.leg_from_plant(plant, ctx, handles, "right")[1]
    hip.set_angle(ctx, hip.get_angle(ctx) + 1e-4)
    sign = round((robot.leg_from_plant(plant, ctx, handles, "right")[1] - before) / 1e-4)
    hip.set_angle(ctx, hip.get_angle(ctx) - 1e-4)
    assert abs(sign) == 1  # the rod turns with the hip at a fixed knee
    for side, half in (("left", -0.5), ("right", 0.5)):
        joint = handles.leg(side).hip
        joint.set_angle(ctx, joint.get_angle(ctx) + sign * half * split_rad)
    legs = {s: robot.leg_from_plant(plant, ctx, handles, s) for s in robot.SIDES}
    assert legs["right"][1] - legs["left"][1] == pytest.approx(split_rad, abs=1e-9)
    return plant, ctx, handles, sign, legs


def _wheel_centres(plant, ctx, handles):
    """Each wheel centre's position and velocity in the world (the head's yaw is 0 here, so
    world x is the heading)."""
    out = {}
    for side in ("left", "right"):
        body = handles.leg(side).wheel_link
        out[side] = (plant.EvalBodyPoseInWorld(ctx, body).translation(),
                     plant.EvalBodySpatialVelocityInWorld(ctx, body).translational())
    return out


@pytest.mark.parametrize("split", [0.0, 0.2, 0.5, -0.35])
def test_counter_yaw_angle_is_the_wheels_fore_aft_offset_over_the_track(split):
    plant, ctx, handles, _, legs = _split_plant(split)
    centres = _wheel_centres(plant, ctx, handles)
    head = plant.EvalBodyPoseInWorld(ctx, handles.head).translation()
    # the half track from the plant: the wheel centres' lateral offsets from the head
    w = 0.5 * (centres["left"][0][1] - centres["right"][0][1])
    assert w == pytest.approx(Geometry().half_track_m, abs=1e-9)
    assert centres["left"][0][1] - head[1] == pytest.approx(w, abs=1e-9)
    leg = 0.5 * (legs["left"][0] + legs["right"][0])
    mean = 0.5 * (legs["left"][1] + legs["right"][1])
    psi, _ = counter_yaw(split, 0.0, leg, mean, Geometry().half_track_m)
    # psi = (x_l - x_r) / (2 w), x the wheel centre's forward offset (the hips are at x = 0)
    dx = centres["left"][0][0] - centres["right"][0][0]
    assert psi == pytest.approx(dx / (2 * w), abs=1e-9)


@pytest.mark.parametrize("split,split_rate", [(0.0, 3.14), (0.3, -2.0), (0.5, 1.0),
                                              (-0.45, 2.5)])
def test_with_the_counter_yaw_rate_both_wheels_move_at_the_same_ground_speed(split, split_rate):
    """The plant's velocity kinematics: the head moving forward at 2 m/s and yawing at
    psi_c', the rods turning apart at the split rate (hips only, knees fixed): the two wheel
    centres' forward speeds agree; with the heading held they differ by the split's
    L cos(theta) cos(s/2) s'."""
    plant, ctx, handles, sign, legs = _split_plant(split)
    leg = 0.5 * (legs["left"][0] + legs["right"][0])
    mean = 0.5 * (legs["left"][1] + legs["right"][1])
    _, rate = counter_yaw(split, split_rate, leg, mean, Geometry().half_track_m)
    base = handles.base_joint
    speeds = {}
    for yaw_rate in (rate, 0.0):
        v = np.zeros(plant.num_velocities())
        v[base.velocity_start() + 2] = yaw_rate  # about world z
        v[base.velocity_start() + 3] = 2.0  # the head origin's world x velocity
        v[handles.leg("right").hip.velocity_start()] = sign * 0.5 * split_rate
        v[handles.leg("left").hip.velocity_start()] = -sign * 0.5 * split_rate
        plant.SetVelocities(ctx, v)
        centres = _wheel_centres(plant, ctx, handles)
        speeds[yaw_rate] = {s: float(centres[s][1][0]) for s in centres}
    assert speeds[rate]["left"] == pytest.approx(speeds[rate]["right"], abs=1e-9)
    held = speeds[0.0]
    # the independent check that the rods really turn: the held heading's difference
    expected = leg * math.cos(mean) * math.cos(split / 2) * split_rate
    assert held["left"] - held["right"] == pytest.approx(expected, rel=1e-6, abs=1e-12)
    # and the counter-yaw leaves the robot's (the wheels' mean) speed alone
    assert 0.5 * (speeds[rate]["left"] + speeds[rate]["right"]) == pytest.approx(
        0.5 * (held["left"] + held["right"]), abs=1e-9)


def test_the_law_yaws_its_reference_by_psi_c_only_when_asked():
    gain = (10.0, 0.0, 1.0, 0.0)  # on the yaw and yaw-rate errors only
    estimate = np.zeros(ESTIMATE.size)
    estimate[ESTIMATE["leg_length_left"]] = estimate[ESTIMATE["leg_length_right"]] = 0.2
    estimate[ESTIMATE["pendulum"]] = -0.08
    command = np.zeros(COMMAND.size)
    command[COMMAND["split"]], command[COMMAND["split_rate"]] = 0.4, 2.0
    psi, rate = counter_yaw(0.4, 2.0, 0.2, -0.08, Geometry().half_track_m)
    held = YawLaw(gain=gain)
    free = YawLaw(gain=gain, head_counter_yaw=True, half_track_m=Geometry().half_track_m)
    (tau_held,), (yaw_d_held,) = held.step(estimate, command, [0.0])
    (tau_free,), (yaw_d_free,) = free.step(estimate, command, [0.0])
    assert tau_held == 0.0
    assert tau_free == pytest.approx(10.0 * psi + 1.0 * rate, rel=1e-12)
    assert yaw_d_free == yaw_d_held == 0.0  # the heading itself stays where it was
    assert psi == pytest.approx(0.2 * math.cos(-0.08) / 0.24125 * math.sin(0.2), rel=1e-12)


def test_counter_yaw_is_a_config_field_off_by_default():
    import diablo_drake as dd

    assert dd.load_config("spacewalk").controllers.yaw.head_counter_yaw is False
    on = dd.load_config("spacewalk", {"controllers": {"yaw": {"head_counter_yaw": True}}})
    from diablo_drake.controller import _yaw_law

    assert _yaw_law(on).head_counter_yaw and not _yaw_law(dd.load_config("spacewalk")) \
        .head_counter_yaw


def test_one_cell_at_1_hz_and_2_mps_with_the_heading_held(tmp_path):
    """The cell the spacewalk-1hz row shows: the wheel would need more than its no-load
    speed; the sweep's row says so and the map draws it (about 10 s)."""
    from diablo_drake.analysis.spacewalk_map import Cell, plot_spacewalk_map, run_cell

    row = run_cell(Cell(1.0, 2.0, "held"), periods=1)
    assert row["fell"] and row["outcome"] == "fell"
    assert row["peak_wheel_ground_speed_ratio"] > 1.0  # a wheel past the no-load speed
    assert row["max_abs_split_rad"] < 0.475
    png = plot_spacewalk_map([row], tmp_path / "map.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_chosen_frequency_is_the_highest_that_passes_with_every_lower_one():
    from diablo_drake.analysis.spacewalk_map import MARGIN, highest_passing_frequency

    def row(f, outcome, err=0.03, motor=0.9):
        return {"frequency_hz": f, "speed_mps": 2.0, "yaw_mode": "held", "outcome": outcome,
                "max_speed_error_mps": err, "peak_wheel_motor_speed_ratio": motor}

    rows = [row(0.2, "pass"), row(0.3, "pass", motor=0.99), row(0.5, "fell"), row(0.7, "pass")]
    assert highest_passing_frequency(rows, 2.0) == 0.3  # 0.7 does not count past a fall
    assert highest_passing_frequency(rows, 2.0, **MARGIN) == 0.2
    assert highest_passing_frequency(rows, 1.0) is None
    assert highest_passing_frequency([row(0.2, "short")], 2.0) is None
