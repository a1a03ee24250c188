"""Injected faults and bad input: the fault systems against the fault's definition, strict
validation of ``faults:`` and of commands, and the closed loop under faults (it rides
through or enters safe mode; never a non-finite torque or a simulator failure)."""

import math

import numpy as np
import pytest
from helpers import assert_scenario_error, error_lines, run_cli

from diablo_drake.control.supervisor import SupervisorConfig
from diablo_drake.hardware.faults import Fault, MotorFaults, SensorFaults
from diablo_drake.scenarios.config import ScenarioWarning, command_profile, load_scenario
from diablo_drake.signals import ACTUATORS, IMU, JOINTS

DT = 0.001
RNG = np.random.default_rng(11)


def _drive(system, frames, t0=0.0):
    """Tick the sensor-fault system through frames (IMU + JOINTS); return its outputs."""
    ctx = system.CreateDefaultContext()
    system.prime(ctx, frames[0][:IMU.size], frames[0][IMU.size:])
    out = []
    for k, u in enumerate(frames):
        ctx.SetTime(t0 + k * DT)
        system.GetInputPort("imu").FixValue(ctx, u[:IMU.size])
        system.GetInputPort("joints").FixValue(ctx, u[IMU.size:])
        out.append(np.concatenate([system.GetOutputPort("imu").Eval(ctx),
                                   system.GetOutputPort("joints").Eval(ctx)]))
        ctx.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(ctx))
    return np.array(out)


FRAMES = RNG.normal(size=(30, IMU.size + JOINTS.size))
T_FAULT, N_FAULT = 0.010, 8  # ticks 10..17
INSIDE = np.arange(30)[(np.arange(30) >= 10) & (np.arange(30) < 18)]
OUTSIDE = np.setdiff1d(np.arange(30), INSIDE)


@pytest.mark.parametrize("kind, target", [
    ("imu_dropout", "all"), ("imu_stuck", "gyro"), ("imu_nan", "accel"),
    ("encoder_stuck", "left_knee"), ("encoder_stuck", "all")])
def test_sensor_fault_does_what_it_says_inside_its_interval(kind, target):
    fault = Fault(kind=kind, t=T_FAULT, duration_s=N_FAULT * DT - 1e-9, target=target)
    out = _drive(SensorFaults([fault], DT), FRAMES)
    np.testing.assert_array_equal(out[OUTSIDE], FRAMES[OUTSIDE])
    channels = {"all": range(6), "gyro": range(3), "accel": range(3, 6)}
    expected = FRAMES[INSIDE].copy()
    last = FRAMES[INSIDE[0] - 1]  # the frame read just before the fault
    if kind.startswith("imu"):
        for i in channels[target]:
            expected[:, i] = {"imu_dropout": 0.0, "imu_nan": math.nan,
                              "imu_stuck": last[i]}[kind]
    else:
        names = ACTUATORS.names if target == "all" else [target]
        for name in names:
            a = IMU.size + JOINTS[f"{name}_angle"]
            expected[:, a] = last[a]
            expected[:, IMU.size + JOINTS[f"{name}_rate"]] = 0.0
    np.testing.assert_array_equal(out[INSIDE], expected)


def test_imu_fault_targets_are_the_named_channels():
    from diablo_drake.hardware.faults import IMU_TARGETS

    named = {target: [IMU.names[i] for i in channels]
             for target, channels in IMU_TARGETS.items()}
    assert named == {"all": IMU.names, "gyro": ["gyro_x", "gyro_y", "gyro_z"],
                     "accel": ["accel_x", "accel_y", "accel_z"]}


def test_weak_motor_is_limited_to_its_fraction_of_stall():
    stall = 17.0
    fault = Fault(kind="motor_weak", t=1.0, duration_s=0.5, target="right_wheel",
                  fraction=0.25)
    system = MotorFaults([fault], stall)
    ctx = system.CreateDefaultContext()
    tau = np.array([10.0, -12.0, 3.0, -3.0, 9.0, -9.0])
    system.GetInputPort("torque").FixValue(ctx, tau)
    for t, limited in ((0.5, False), (1.2, True), (1.5, False)):
        ctx.SetTime(t)
        expected = tau.copy()
        if limited:
            expected[ACTUATORS["right_wheel"]] = -0.25 * stall
        np.testing.assert_array_equal(system.GetOutputPort("torque").Eval(ctx), expected)


def test_fault_systems_convert_to_autodiff():
    faults = [Fault("imu_stuck", 0.0, 1.0), Fault("motor_weak", 0.0, 1.0, "all", 0.5)]
    SensorFaults(faults, DT).ToAutoDiffXd()
    MotorFaults(faults, 17.0).ToAutoDiffXd()


# --------------------------------------------------------------------------------------------
# Bad input: one line naming the field, exit 2
# --------------------------------------------------------------------------------------------
BAD_FAULTS = [
    ("{t: 1, duration_s: 0.1, kind: imu_melt}", r"faults\[0\]\.kind='imu_melt'.*imu_dropout"),
    ("{t: 1, duration_s: 0.1, kind: imu_nan, colour: red}", r"unknown key 'faults\[0\]\.colour'"),
    ("{t: 1, duration_s: 0.1, kind: encoder_stuck, target: left_elbow}",
     r"faults\[0\]\.target='left_elbow'.*left_knee"),
    ("{t: 1, duration_s: 0.1, kind: motor_weak, target: left_hip}",
     r"faults\[0\]\.fraction=None.*\[0, 1\]"),
    ("{t: 1, duration_s: 0.1, kind: motor_weak, fraction: 1.5}", r"fraction=1\.5"),
    ("{t: 1, duration_s: 0.1, kind: imu_stuck, fraction: 0.5}", r"only motor_weak"),
    ("{t: 1, duration_s: 0.0, kind: imu_stuck}", r"faults\[0\]\.duration_s=0\.0"),
    ("{t: .nan, duration_s: 0.1, kind: imu_stuck}", r"faults\[0\]\.t=nan"),
    ("{t: 1, duration_s: 0.1, kind: [imu_stuck]}", r"faults\[0\]\.kind=.*expected a string"),
]


@pytest.mark.parametrize("text, message", BAD_FAULTS)
def test_bad_fault_is_one_clear_error(tmp_path, text, message):
    assert_scenario_error(tmp_path, f"faults: [{text}]\n", message)


@pytest.mark.parametrize("text, message", [
    ("commands: [{t: 0, leg_length_m: 0.3}]",
     r"commands\[0\]\.leg_length_m=0\.3.*\[0\.06, 0\.2681\]"),
    ("commands: [{t: 0, leg_length_m: 0.05}]", r"leg_length_m=0\.05.*\[0\.06, 0\.2681\]"),
    ("commands: [{t: 0, speed_mps: .inf}]", r"commands\[0\]\.speed_mps=inf"),
    ("commands: [{t: 0, pitch_rad: .nan}]", r"commands\[0\]\.pitch_rad=nan"),
    ("faults: [{t: 1, duration_s: 0.1, kind: imu_melt}]", r"faults\[0\]\.kind"),
])
def test_cli_rejects_bad_commands_and_faults_with_exit_2(tmp_path, text, message):
    import re

    path = tmp_path / "bad.yaml"
    path.write_text(text + "\n")
    run = run_cli("simulate", str(path), timeout=120)
    lines = error_lines(run.stderr)
    assert run.returncode == 2, run.stderr
    assert len(lines) == 1 and re.search(message, lines[0]), lines


def test_too_fast_commands_are_clamped_with_a_warning(tmp_path):
    from diablo_drake.params import DiabloParams

    p = DiabloParams()
    v_max = p.motor.no_load_speed_radps * p.geometry.wheel_radius_m  # independent: 2.15 m/s
    half_track = p.geometry.hip_offset_y_m + p.geometry.wheel_offset_y_m
    path = tmp_path / "fast.yaml"
    path.write_text("commands: [{t: 0, speed_mps: 0.0}, {t: 1, speed_mps: -3.0, "
                    "yaw_rate_radps: 20.0}]\n")
    with pytest.warns(ScenarioWarning) as caught:
        scenario = load_scenario(path)
    text = " ".join(str(w.message) for w in caught)
    assert "speed_mps=-3.0" in text and f"clamped to +-{v_max:.2f} m/s" in text
    assert "yaw_rate_radps=20.0" in text and f"+-{v_max / half_track:.2f} rad/s" in text
    profile = command_profile(scenario)
    assert profile.values["speed_mps"][1] == pytest.approx(-v_max)
    assert profile.values["yaw_rate_radps"][1] == pytest.approx(v_max / half_track)


# --------------------------------------------------------------------------------------------
# The closed loop under faults
# --------------------------------------------------------------------------------------------
def _run(tmp_path, fault, duration=1.5):
    from diablo_drake.scenarios.run import run_scenario

    path = tmp_path / "fault.yaml"
    path.write_text(f"duration_s: {duration}\ninitial: {{pendulum_rad: 0.0}}\n"
                    f"faults: [{fault}]\n")
    result = run_scenario(load_scenario(path))
    assert result.metrics["simulator_error"] is None
    assert result.metrics["torques_finite"]
    assert np.all(np.isfinite(result.logs["state"].data))
    return result.metrics


def test_nan_imu_enters_safe_mode_with_finite_torques(tmp_path):
    m = _run(tmp_path, "{t: 0.8, duration_s: 0.002, kind: imu_nan}")
    assert m["safe_mode_entered"] and m["safe_mode_reason"] == "estimate not finite"
    # the NaN frame is read at the first tick of the fault; from then the drives refuse the
    # non-finite commands (torques_finite above) until the supervisor's next check (every
    # check_period_s), one tick after the frame at the earliest, latches the damped mode
    period = SupervisorConfig().check_period_s
    assert 0.8 <= m["safe_mode_time_s"] <= 0.8 + period + 2 * DT + 1e-9


def test_a_nan_frame_leaves_the_controller_only_until_the_trip(tmp_path):
    """The controller's own torque command (before the station's drives) is non-finite only
    from the NaN frame to the supervisor's trip, and finite from the trip on; the torque the
    motors apply is finite throughout, zero on a motor whose command is not."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from diablo_drake.diagram import build_diablo_diagram
    from diablo_drake.scenarios.run import to_diagram_config

    path = tmp_path / "fault.yaml"
    path.write_text("duration_s: 0.5\ninitial: {pendulum_rad: 0.0}\n"
                    "faults: [{t: 0.3, duration_s: 0.002, kind: imu_nan}]\n")
    config = to_diagram_config(load_scenario(path), 0.5)
    builder = DiagramBuilder()
    built = build_diablo_diagram(config, builder=builder)
    logs = {name: LogVectorOutput(port, builder, DT) for name, port in (
        ("command", built.controller.GetOutputPort("torque_command")),
        ("applied", built.station.GetOutputPort("torque")),
        ("status", built.controller.GetOutputPort("status")))}
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.5)
    ctx = simulator.get_context()
    t = logs["command"].FindLog(ctx).sample_times()
    command = logs["command"].FindLog(ctx).data()
    applied = logs["applied"].FindLog(ctx).data()
    safe = logs["status"].FindLog(ctx).data()[0]
    tripped = t[np.argmax(safe > 0.5)]
    assert safe[-1] == 1.0 and 0.3 < tripped <= 0.3 + SupervisorConfig().check_period_s + DT
    bad = ~np.isfinite(command)
    assert bad.any()  # the NaN frame does reach the controller's output...
    bad_times = t[bad.any(axis=0)]
    assert bad_times.min() >= 0.3 and bad_times.max() < tripped  # ...only until the trip
    assert np.all(np.isfinite(applied))
    np.testing.assert_array_equal(applied[bad], 0.0)  # the drives refuse it


def test_short_dropout_rides_through(tmp_path):
    m = _run(tmp_path, "{t: 0.8, duration_s: 0.005, kind: imu_dropout}")
    assert not m["safe_mode_entered"] and not m["fell"]


@pytest.mark.parametrize("fault, safe", [
    ("{t: 0.8, duration_s: 0.5, kind: imu_stuck}", "imu stale"),
    ("{t: 0.8, duration_s: 0.5, kind: encoder_stuck, target: left_knee}",
     "left_knee encoder stale"),
    ("{t: 0.8, duration_s: 0.5, kind: motor_weak, target: left_wheel, fraction: 0.3}", None),
    ("{t: 0.8, duration_s: 0.5, kind: motor_weak, target: all, fraction: 0.0}",
     "head near the ground"),
])
def test_faults_ride_through_or_enter_safe_mode(tmp_path, fault, safe):
    m = _run(tmp_path, fault, duration=2.0)
    assert m["safe_mode_reason"] == safe
    if safe is None:
        assert not m["fell"]


@pytest.mark.parametrize("case", range(6))
def test_a_stuck_encoder_is_caught_in_every_mode_and_from_the_start(tmp_path, case):
    """The faults table's mode rows: the watchdog names the stuck encoder stale_s after the
    fault (the supervisor's own periods: the first check at or after the fault sees the
    first stuck frame, then stale_ticks repeats), in balance, sit-down, crawl, stand-up and
    the jump's crouch."""
    import re

    from diablo_drake.analysis.faults import MODE_CASES, run_case
    from diablo_drake.control.supervisor import SupervisorConfig

    label, fault, setting = MODE_CASES[case]
    t_fault = float(re.search(r"t: ([0-9.]+)", fault).group(1))
    cfg = SupervisorConfig()
    m = run_case(fault, t_fault + 0.3, tmp_path, setting)
    motor = re.search(r"target: (\w+)", fault).group(1)
    assert m["safe_mode_reason"] == f"{motor} encoder stale", label
    assert m["safe_mode_time_s"] == pytest.approx(
        t_fault + cfg.stale_ticks * cfg.check_period, abs=1e-9), label
    assert m["torques_finite"] and m["simulator_error"] is None


def test_without_noise_a_stuck_encoder_at_rest_is_not_told_from_a_joint_at_rest(tmp_path):
    """The stated condition: noise-free drivers repeat their rates at rest too, so the
    staleness checks are off without noise (the robot rides on the frozen reading)."""
    path = tmp_path / "fault.yaml"
    path.write_text("duration_s: 1.0\nsensors: {noise: false}\n"
                    "faults: [{t: 0.5, duration_s: 0.5, kind: encoder_stuck, "
                    "target: left_knee}]\n")
    from diablo_drake.scenarios.run import run_scenario

    m = run_scenario(load_scenario(path)).metrics
    assert not m["safe_mode_entered"]
