"""Scenarios: YAML loading and its errors, the command profile, `simulate` outputs, and the
closed loop under sensor noise measured on the true plant state."""

import csv
import dataclasses as dc
import json
import math

import numpy as np
import pytest
from helpers import assert_scenario_error, error_lines, run_cli

from diablo_drake.scenarios import metrics as mx
from diablo_drake.scenarios.config import (
    ScenarioWarning,
    list_scenarios,
    load_scenario,
    to_diagram_config,
)
from diablo_drake.yaml_io import ConfigError

CONTRACT_JSON = {
    "scenario", "fell", "duration_s", "wall_time_s", "realtime_factor", "max_abs_pitch_rad",
    "max_abs_pitch_error_rad", "max_abs_pendulum_rad", "max_abs_roll_rad",
    "roll_variation_rad", "speed_rmse_mps", "max_speed_mps", "max_abs_split_rad",
    "yaw_rate_rmse_radps", "max_abs_wheel_torque_nm", "max_abs_joint_torque_nm",
    "max_estimation_error_pitch_rad", "max_loop_closure_error_m",
    "settled_pendulum_deviation_rad", "final_pendulum_rad",
}
CONTRACT_CSV = [
    "t", "speed_mps", "speed_cmd_mps", "pitch_rad", "pitch_cmd_rad", "roll_rad",
    "yaw_rate_radps", "yaw_rate_cmd_radps", "pendulum_left_rad", "pendulum_right_rad",
    "leg_length_left_m", "leg_length_right_m", "split_rad", "head_height_m", "x_m",
    "tau_left_hip", "tau_right_hip", "tau_left_knee", "tau_right_knee", "tau_left_wheel",
    "tau_right_wheel",
]


def _simulate(*args):
    return run_cli("simulate", *args)


# --------------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, named", [
    ("name: x\nbogus_key: 1\n", "bogus_key"),
    ("initial: {pendulum: 0.1}\n", "initial.pendulum"),
])
def test_unknown_key_exits_2_naming_it(tmp_path, text, named):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = _simulate(str(path))
    assert out.returncode == 2
    lines = error_lines(out.stderr)
    assert len(lines) == 1, out.stderr
    assert named in lines[0] and lines[0].startswith("diablo-drake simulate: error:")
    assert "Traceback" not in out.stderr


def test_negative_duration_exits_2_naming_it(tmp_path):
    path = tmp_path / "neg.yaml"
    path.write_text("duration_s: -1.0\n")
    out = _simulate(str(path))
    assert out.returncode == 2
    lines = error_lines(out.stderr)
    assert len(lines) == 1 and "duration_s=-1.0" in lines[0] and "(0, " in lines[0]
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize("text, match", [
    ("duration_s: 0\n", r"duration_s=0.*allowed range \(0, "),
    ("initial: {leg_length_m: 0.3}\n", r"initial.leg_length_m=0.3: allowed range \[0.06, 0.2681\]"),
    ("commands: [{t: 0.0, leg_length_m: 0.05}]\n", r"commands\[0\].leg_length_m=0.05"),
    ("commands: [{t: 0.5}]\n", r"commands\[0\].t=0.5: the first breakpoint must be at t = 0"),
    ("commands: [{t: 0.0}, {t: 2.0}, {t: 1.0}]\n", r"commands\[2\].t=1.0: .*sorted"),
    ("payload_kg: .nan\n", r"payload_kg=nan"),
    ("pushes: [{t: 1.0, force_n: [1.0, .inf, 0.0]}]\n", r"pushes\[0\].force_n\[1\]=inf"),
    ("terrain: {kind: hill}\n", r"terrain.kind='hill': allowed"),
    ("seed: -3\n", r"seed=-3"),
    ("duration_s: abc\n", r"duration_s='abc': expected a number"),
])
def test_invalid_fields_name_field_value_and_range(tmp_path, text, match):
    assert_scenario_error(tmp_path, text, match)


def test_speed_beyond_no_load_warns_but_loads(tmp_path):
    path = tmp_path / "fast.yaml"
    path.write_text("commands: [{t: 0.0}, {t: 1.0, speed_mps: 3.0}]\n")
    with pytest.warns(ScenarioWarning, match=r"commands\[1\].speed_mps=3.0.*2.15 m/s"):
        scenario = load_scenario(path)
    assert scenario.commands[1].speed_mps == 3.0


def test_unknown_scenario_name_lists_builtins():
    assert "balance" in list_scenarios()
    with pytest.raises(ConfigError, match="not a built-in.*balance"):
        load_scenario("no_such_scenario")


# --------------------------------------------------------------------------------------------
# Commands
# --------------------------------------------------------------------------------------------
def test_commands_carry_fields_forward(tmp_path):
    path = tmp_path / "cmd.yaml"
    path.write_text(
        "initial: {leg_length_m: 0.15, pitch_rad: 0.05}\n"
        "commands:\n"
        "  - {t: 0.0, speed_mps: 0.5}\n"
        "  - {t: 1.0, speed_mps: 1.0, roll_rad: 0.1}\n"
        "  - {t: 3.0, leg_length_m: 0.20}\n"
        "split_wave: {amplitude_rad: 0.1, frequency_hz: 2.0, start_s: 1.0}\n"
        "pushes: [{t: 2.0, duration_s: 0.1, force_n: [40.0, 0.0, 0.0]},\n"
        "         {t: 9.0, duration_s: 0.1, force_n: [40.0, 0.0, 0.0]}]\n"
        "sensors: {noise: false}\n")
    config = to_diagram_config(load_scenario(path), duration=5.0)
    profile = config.command_profile()
    assert profile.times == (0.0, 1.0, 3.0)
    v = profile.values
    assert v["speed_mps"] == (0.5, 1.0, 1.0)  # kept after t = 1
    assert v["roll_rad"] == (0.0, 0.1, 0.1)  # 0 until set, then kept
    assert v["leg_length_m"] == (0.15, 0.15, 0.20)  # the initial pose until set
    assert v["pitch_rad"] == (0.05, 0.05, 0.05)
    assert v["yaw_rate_radps"] == (0.0, 0.0, 0.0) and v["split_rad"] == (0.0, 0.0, 0.0)
    assert profile.split_amplitude_rad == 0.1 and profile.split_start_s == 1.0
    assert [p.t for p in config.pushes] == [2.0]  # the push after 5 s never acts
    assert config.pushes[0].force_n == [40.0, 0.0, 0.0]
    assert config.noise.enabled is False
    from diablo_drake.signals import COMMAND

    c = profile.evaluate(1.0)  # the carried value is the breakpoint's: the ramp starts here
    assert c[COMMAND["speed"]] == pytest.approx(1.0)
    assert c[COMMAND["leg_length"]] == pytest.approx(0.15)
    c = profile.evaluate(2.0)  # speed held, leg length halfway along its ramp to 0.20
    assert c[COMMAND["speed"]] == pytest.approx(1.0)
    assert c[COMMAND["leg_length"]] == pytest.approx(0.175)


def test_terrain_maps_to_terrain_config(tmp_path):
    path = tmp_path / "step.yaml"
    path.write_text("terrain: {kind: step, height_m: 0.05, start_x_m: 0.8}\n")
    terrain = to_diagram_config(load_scenario(path)).terrain
    assert (terrain.kind, terrain.height_m, terrain.start_x_m) == ("step", 0.05, 0.8)
    from diablo_drake.params import Geometry

    h = mx.terrain_height(terrain, Geometry(), np.array([0.0, 1.0, 1.4]), np.zeros(3))
    np.testing.assert_allclose(h, [0.0, 0.05, 0.0])


# --------------------------------------------------------------------------------------------
# Truth and fall detection
# --------------------------------------------------------------------------------------------
def test_truth_matches_the_encoder_kinematics_at_any_yaw():
    from diablo_drake.model import robot
    from diablo_drake.model.terrain import FLAT_TERRAIN

    builder, plant, scene_graph, handles = robot.build_plant()
    evaluator = mx.TruthEvaluator(plant, scene_graph, handles, FLAT_TERRAIN)
    context = plant.CreateDefaultContext()
    robot.standing_state(plant, context, handles, leg_length_m=0.18, pendulum_rad=0.1,
                         pitch_rad=0.05)
    truth = evaluator.evaluate(plant.GetPositionsAndVelocities(context)[:, None])
    for side in robot.SIDES:
        L, theta = robot.leg_from_joints(plant, context, handles, side)  # encoder kinematics
        assert truth[f"pendulum_{side}"][0] == pytest.approx(theta, abs=1e-12)
        assert truth[f"leg_length_{side}"][0] == pytest.approx(L, abs=1e-12)
    assert truth["pitch"][0] == pytest.approx(0.05, abs=1e-12)
    # Turned by a yaw, the robot's rod angles (heading frame) must not change.
    from pydrake.math import RigidTransform, RollPitchYaw

    X = handles.base_joint.GetPose(context)
    handles.base_joint.SetPose(context, RigidTransform(
        RollPitchYaw(0.0, 0.05, 1.2).ToRotationMatrix(), X.translation()))
    yawed = evaluator.evaluate(plant.GetPositionsAndVelocities(context)[:, None])
    for side in robot.SIDES:
        assert yawed[f"pendulum_{side}"][0] == pytest.approx(truth[f"pendulum_{side}"][0])
    # Standing at 0.18 m: the rollers are the lowest part, well clear of the ground.
    assert 0.1 < truth["clearance"][0] < 0.2


def test_simulator_failure_is_reported_as_a_fall():
    n = 3
    truth = {k: np.zeros(n) for k in ("pitch", "pendulum", "pendulum_left", "pendulum_right")}
    truth.update(clearance=np.full(n, 0.15), leg_length_left=np.full(n, 0.2),
                 leg_length_right=np.full(n, 0.2))
    times = np.array([0.0, 0.005, 0.01])
    assert mx.fall_check(times, truth) == (False, None, None)
    fell, t, reason = mx.fall_check(times, truth, failure=(0.012, "RuntimeError: SAP failed"))
    assert fell and t == 0.012 and "SAP failed" in reason
    truth["clearance"][2] = 0.0
    assert mx.fall_check(times, truth)[:2] == (True, 0.01)


# --------------------------------------------------------------------------------------------
# The balance scenario through the CLI (noise on, seed 0)
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def balance_cli(tmp_path_factory):
    folder = tmp_path_factory.mktemp("balance")
    log, png = folder / "balance.csv", folder / "balance.png"
    out = _simulate("balance", "--json", "--log", str(log), "--plot", str(png))
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout), log, png


def test_balance_json_holds_the_contract_and_settles(balance_cli):
    metrics, _, _ = balance_cli
    assert metrics.keys() >= CONTRACT_JSON
    assert metrics["scenario"] == "balance" and metrics["duration_s"] == 5.0
    assert metrics["fell"] is False
    # Settled: both legs' mean rod angle within 0.01 rad of its mean over the last second,
    # and at the 2D design model's trim (head CoM 2 cm ahead of the hips), to the same 0.01
    # rad: the 3D robot and the drawn IMU bias move it by a few mrad.
    from diablo_drake.model import planar

    trim = float(planar.trim(planar.lumped_parameters(0.20)).q[1])
    assert metrics["settled_pendulum_deviation_rad"] < 0.01
    assert abs(metrics["final_pendulum_rad"] - trim) < 0.01, (metrics["final_pendulum_rad"],
                                                              trim)
    assert metrics["max_abs_pitch_rad"] < 0.05
    assert metrics["max_loop_closure_error_m"] < 1e-4
    assert metrics["max_abs_wheel_torque_nm"] <= 17.0 + 1e-9
    assert metrics["realtime_factor"] > 0


def test_balance_log_has_the_contract_header_and_rows(balance_cli):
    _, log, _ = balance_cli
    with open(log) as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert set(CONTRACT_CSV) <= set(header)
    data = np.array(rows[1:], dtype=float)
    t = data[:, header.index("t")]
    assert t[0] == 0.0 and t[-1] == pytest.approx(5.0)
    assert np.all(np.diff(t) > 0) and np.max(np.diff(t)) <= 0.010 + 1e-9
    assert np.all(np.isfinite(data))
    tau = data[:, [header.index(f"tau_{n}") for n in ("left_wheel", "right_wheel")]]
    assert np.max(np.abs(tau)) <= 17.0 + 1e-6


def test_balance_plot_is_a_png(balance_cli):
    _, _, png = balance_cli
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


# --------------------------------------------------------------------------------------------
# The estimator under noise, against truth (seeds 1 and 2; seed 0 runs through the CLI)
# --------------------------------------------------------------------------------------------
# The complementary filter's steady pitch error is set by the BMI088's biases: a gyro bias
# b_gy integrates against the accelerometer's pull (time constant tau = 0.5 s) to tau b_gy,
# and an accelerometer bias b_ax tilts the measured gravity by -b_ax / g. With the sigmas of
# SensorNoise (0.005 rad/s, 0.05 m/s^2) that is 0.0057 rad (1 sigma), 0.017 rad (3 sigma).
# On top, the accelerometer reads the head's acceleration: the start from a 0.1 rad tilt
# accelerates the wheels hard, the compensation (derivative of the hip speed, 20 ms
# low-pass) lags it, and the filter then takes tau to forget the error: measured noise- and
# bias-free, 0.018 rad at 0.05 s, 0.0056 rad at 0.5 s. White noise adds < 1 mrad (the
# error's standard deviation over the last second was 0.2 mrad on seeds 0-7). Measured
# (seeds 0-7): the last second's mean error is within 0.5 mrad of tau b_gy - b_ax / g, and
# the largest error after 0.5 s is at most |tau b_gy - b_ax / g| + 0.005 rad.
BIAS_MODEL_TOLERANCE_RAD = 0.0015
TRANSIENT_ALLOWANCE_RAD = 0.0056 + 0.0019  # noise-free error at 0.5 s, plus noise margin
ENCODER_STEP_RAD = 2 * math.pi / 16384


@pytest.fixture(scope="module", params=[1, 2])
def noisy_balance(request):
    from diablo_drake.scenarios.run import run_scenario

    scenario = load_scenario("balance")
    return run_scenario(dc.replace(scenario, seed=request.param))


def _bias_pitch_error(seed):
    from diablo_drake.estimation.complementary import EstimatorConfig
    from diablo_drake.hardware.sensors import SensorNoise, draw_imu_bias

    bias = draw_imu_bias(SensorNoise(), np.random.default_rng(seed))  # as the diagram draws
    tau = EstimatorConfig().attitude_time_constant_s
    return tau * bias[1] - bias[3] / 9.81


def test_balance_under_noise_settles(noisy_balance):
    m = noisy_balance.metrics
    assert not m["fell"]
    assert m["settled_pendulum_deviation_rad"] < 0.01
    assert m["max_abs_split_rad"] < 0.01 and m["max_abs_roll_rad"] < 0.02


def test_estimator_tracks_truth_under_noise(noisy_balance):
    from diablo_drake.signals import ESTIMATE

    r = noisy_balance
    m = r.metrics
    predicted = _bias_pitch_error(r.scenario.seed)
    error = r.logs["estimate"].data[ESTIMATE["pitch"]] - r.truth["pitch"]
    last = r.times >= r.times[-1] - 1.0
    assert np.mean(error[last]) == pytest.approx(predicted, abs=BIAS_MODEL_TOLERANCE_RAD)
    assert m["estimation_window_start_s"] == pytest.approx(0.5)
    assert m["max_estimation_error_pitch_rad"] <= abs(predicted) + TRANSIENT_ALLOWANCE_RAD
    # The rod angle is pitch + hip + knee / 2: its error is the pitch's plus the encoders'
    # quantisation (half a count each of hip and knee / 2).
    assert m["max_estimation_error_pendulum_rad"] <= (m["max_estimation_error_pitch_rad"]
                                                      + 0.75 * ENCODER_STEP_RAD + 1e-6)


def test_html_replay_is_written(tmp_path):
    from diablo_drake.scenarios.run import run_scenario

    path = tmp_path / "replay.html"
    scenario = dc.replace(load_scenario("balance"), duration_s=0.2)
    run_scenario(scenario, html=path)
    text = path.read_text()
    assert text.lstrip().lower().startswith("<!doctype html") or "<html" in text[:500].lower()
    assert "animation" in text and path.stat().st_size > 100_000
