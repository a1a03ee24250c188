"""The faults tried on the 3D diagram, and what happened: the table of docs/results.md.

``diablo-drake faults [--duration S]`` runs each case of :data:`CASES` and
:data:`MODE_CASES` (the robot standing at 0.20 m with noise on, one fault, at t = 1 s
unless its label says otherwise, in the mode the label names) and prints a Markdown table:
whether the supervisor entered safe mode (when, why), whether the robot fell (the truth
metric: in safe mode it sits down on its rollers, which reads as fallen), the largest true
|pitch|, and whether every torque stayed finite and the simulator ran on.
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
_KNEE_STUCK = "kind: encoder_stuck, target: left_knee"
#: The watchdog in every mode and from the start: (label, fault YAML mapping with its t,
#: scenario YAML lines that set the mode). The sit-down ramps from 0.5 s to 2.5 s, the jump
#: crouches from 1 s for 0.5 s, the stand-up ramps from 0.5 s to 2.5 s.
MODE_CASES = (
    ("left knee encoder stuck from t = 0", f"{{t: 0.0, duration_s: 10.0, {_KNEE_STUCK}}}", ""),
    ("left wheel encoder stuck from t = 0",
     "{t: 0.0, duration_s: 10.0, kind: encoder_stuck, target: left_wheel}", ""),
    ("left knee encoder stuck during the sit-down (1.5 s)",
     f"{{t: 1.5, duration_s: 10.0, {_KNEE_STUCK}}}",
     "commands: [{t: 0.0}, {t: 0.5, mode: sit_down}]"),
    ("left knee encoder stuck while crawling",
     f"{{t: 1.0, duration_s: 10.0, {_KNEE_STUCK}}}", "initial: {pose: crawl}"),
    ("left knee encoder stuck during the stand-up (1.5 s)",
     f"{{t: 1.5, duration_s: 10.0, {_KNEE_STUCK}}}",
     "initial: {pose: crawl}\ncommands: [{t: 0.0}, {t: 0.5, mode: stand_up}]"),
    ("left knee encoder stuck in the jump's crouch (1.2 s)",
     f"{{t: 1.2, duration_s: 10.0, {_KNEE_STUCK}}}",
     "commands: [{t: 0.0}, {t: 1.0, mode: jump}]"),
)


def latest_fault_s(cases=CASES + MODE_CASES) -> float:
    """The latest time a case's fault begins (a run must outlast it to show the fault)."""
    return max(_fault_t(fault) for _, fault, *_ in cases)


def _fault_t(fault: str | None) -> float:
    """When a case's fault begins: its own t, else FAULT_T_S."""
    from diablo_drake.yaml_io import load_yaml_text

    return float(load_yaml_text(fault, "fault").get("t", FAULT_T_S)) if fault else FAULT_T_S


def run_case(fault: str | None, duration_s: float, directory: Path, setting: str = "",
             ) -> dict:
    """One case's metrics: ``fault`` a YAML mapping, at FAULT_T_S unless it has its own t;
    ``setting``: more scenario YAML lines (the mode)."""
    from diablo_drake.scenarios.config import load_scenario
    from diablo_drake.scenarios.run import run_scenario
    from diablo_drake.yaml_io import load_yaml_text

    if fault and "t" not in load_yaml_text(fault, "fault"):
        fault = f"{{t: {FAULT_T_S}, {fault[1:]}"
    path = directory / "fault.yaml"
    path.write_text(f"name: fault\nduration_s: {duration_s}\nfaults: [{fault or ''}]\n"
                    f"{setting}\n")
    return run_scenario(load_scenario(path)).metrics


def table(duration_s: float = 3.0, cases=CASES + MODE_CASES) -> str:
    rows = ["| fault (at t = 1 s unless said) | safe mode | fell | max true pitch (rad) | "
            "torques finite, simulator ran |", "|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for label, fault, *setting in cases:
            m = run_case(fault, duration_s, Path(tmp), *setting)
            safe = (f"at {m['safe_mode_time_s']:.3f} s: {m['safe_mode_reason']}"
                    if m["safe_mode_entered"] else "no")
            fell = f"at {m['fell_time_s']:.3f} s" if m["fell"] else "no"
            ok = "yes" if m["torques_finite"] and not m["simulator_error"] else "**no**"
            rows.append(f"| {label} | {safe} | {fell} | {m['max_abs_pitch_rad']:.3f} | {ok} |")
            print(rows[-1], file=sys.stderr, flush=True)
    return "\n".join(rows)
