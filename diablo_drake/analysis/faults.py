"""The faults tried on the 3D diagram, and what happened: the table of docs/results.md.

``diablo-drake faults [--duration S]`` runs each case of :data:`CASES`
(the robot standing at 0.20 m with noise on, one fault at t = 1 s) and prints a Markdown
table: whether the supervisor entered safe mode (when, why), whether the robot fell (the
truth metric: in safe mode it sits down on its rollers, which reads as fallen), the
largest true |pitch|, and whether every torque stayed finite and the simulator ran on.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

FAULT_T_S = 1.0  # after the start-up transient of the estimator

#: (label, fault YAML mapping without t)
CASES = (
    ("none", None),
    ("IMU dropout 5 ms", "{duration_s: 0.005, kind: imu_dropout}"),
    ("IMU dropout 0.5 s", "{duration_s: 0.5, kind: imu_dropout}"),
    ("IMU stuck 0.5 s", "{duration_s: 0.5, kind: imu_stuck}"),
    ("gyro stuck 10 ms", "{duration_s: 0.01, kind: imu_stuck, target: gyro}"),
    ("IMU NaN 1 ms", "{duration_s: 0.001, kind: imu_nan}"),
    ("accelerometer NaN 0.5 s", "{duration_s: 0.5, kind: imu_nan, target: accel}"),
    ("left knee encoder stuck 0.5 s",
     "{duration_s: 0.5, kind: encoder_stuck, target: left_knee}"),
    ("left wheel encoder stuck 0.5 s",
     "{duration_s: 0.5, kind: encoder_stuck, target: left_wheel}"),
    ("left wheel at 30 % torque 0.5 s",
     "{duration_s: 0.5, kind: motor_weak, target: left_wheel, fraction: 0.3}"),
    ("left hip at 10 % torque 0.5 s",
     "{duration_s: 0.5, kind: motor_weak, target: left_hip, fraction: 0.1}"),
    ("all motors off 0.5 s", "{duration_s: 0.5, kind: motor_weak, target: all, fraction: 0.0}"),
)


def run_case(fault: str | None, duration_s: float, directory: Path) -> dict:
    from diablo_drake.scenarios.config import load_scenario
    from diablo_drake.scenarios.run import run_scenario

    faults = f"[{{t: {FAULT_T_S}, {fault[1:]}]" if fault else "[]"
    path = directory / "fault.yaml"
    path.write_text(f"name: fault\nduration_s: {duration_s}\nfaults: {faults}\n")
    return run_scenario(load_scenario(path)).metrics


def table(duration_s: float = 3.0, cases=CASES) -> str:
    rows = ["| fault (at t = 1 s) | safe mode | fell | max true pitch (rad) | torques finite, "
            "simulator ran |", "|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for label, fault in cases:
            m = run_case(fault, duration_s, Path(tmp))
            safe = (f"at {m['safe_mode_time_s']:.3f} s: {m['safe_mode_reason']}"
                    if m["safe_mode_entered"] else "no")
            fell = f"at {m['fell_time_s']:.3f} s" if m["fell"] else "no"
            ok = "yes" if m["torques_finite"] and not m["simulator_error"] else "**no**"
            rows.append(f"| {label} | {safe} | {fell} | {m['max_abs_pitch_rad']:.3f} | {ok} |")
            print(rows[-1], file=sys.stderr, flush=True)
    return "\n".join(rows)
