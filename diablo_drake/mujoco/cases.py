"""The cross-checked scenarios (:data:`SCENARIOS`, and the ones the cross-check defines
over ``balance``: :data:`PUSHES`, :data:`DELAY`, :data:`FAULT_CASES`) and the differences
docs/crosscheck.md measures and explains (:data:`KNOWN_DIFFERENCES`)."""

from __future__ import annotations

#: The cross-checked scenarios: the built-ins of the same names, ``pushes``, the fault cases
#: (:data:`FAULT_CASES`) and ``delay-10ms``. Any other built-in or YAML file runs as well.
SCENARIOS = ("balance", "straight-2ms", "yaw-turn", "slope-single-leg", "height-change",
             "pushes", "payload", "jump", "obstacle", "obstacle-jump", "step-2cm", "step-3cm",
             "recovery", "stand-up", "sit-down", "fault-imu-dropout", "fault-imu-stuck",
             "fault-imu-nan", "fault-encoder-stuck", "fault-motor-weak", "fault-motors-off",
             "delay-10ms")

#: ``pushes``: a balancing robot pushed and left to recover (``recovery`` knocks it over for
#: the modes to stand it up). This is ``balance`` started at rest with three shoves on the
#: head of the Monte Carlo's largest push (60 N for 0.1 s, analysis/montecarlo.py),
#: forward, backward and sideways.
PUSHES = {
    "name": "pushes", "duration_s": 6.0, "initial": {"pendulum_rad": 0.0},
    "pushes": [{"t": 1.0, "duration_s": 0.1, "force_n": [60.0, 0.0, 0.0]},
               {"t": 2.5, "duration_s": 0.1, "force_n": [-60.0, 0.0, 0.0]},
               {"t": 4.0, "duration_s": 0.1, "force_n": [0.0, 60.0, 0.0]}],
}

#: The fault scenarios: ``diablo-drake faults``' cases of these labels
#: (:data:`diablo_drake.analysis.faults.CASES`: ``balance``, 3 s, the fault at 1 s).
FAULT_CASES = {
    "fault-imu-dropout": "IMU dropout 0.5 s",
    "fault-imu-stuck": "IMU stuck 0.5 s",
    "fault-imu-nan": "IMU NaN 1 ms",
    "fault-encoder-stuck": "left wheel encoder stuck 0.5 s",
    "fault-motor-weak": "left wheel at 30 % torque 0.5 s",
    "fault-motors-off": "all motors off 0.5 s",
}

#: ``delay-10ms``: ``pushes`` with the Monte Carlo's largest sensor delay (10 ms).
DELAY = {**PUSHES, "name": "delay-10ms", "sensors": {"delay_s": 0.01}}


def scenario_overrides(scenario: str) -> dict | None:
    """The overrides of ``balance`` that make a cross-check scenario of its own
    (``pushes``, ``delay-10ms``, a fault case), or None for a built-in or YAML file."""
    import yaml

    from diablo_drake.analysis.faults import CASES, FAULT_T_S

    if scenario == "pushes":
        return PUSHES
    if scenario == "delay-10ms":
        return DELAY
    if scenario in FAULT_CASES:
        fault = dict(CASES)[FAULT_CASES[scenario]]
        return {"name": scenario, "duration_s": 3.0,
                "faults": [{"t": FAULT_T_S, **yaml.safe_load(fault)}]}
    return None


#: Where the engines' known differences are explained.
DIFFERENCES_DOC = 'docs/crosscheck.md, "What differs, and why"'
#: The metrics outside tolerance that docs/crosscheck.md measures and explains, by scenario
#: (at the default contact; with ``--contact-time-constant 0.005`` yaw-turn and
#: slope-single-leg fall within). ``fell``, ``safe_mode_entered`` and ``modes`` count as
#: metrics here.
_OBSTACLE = ("the 8 cm hop at 1 m/s: on MuJoCo the edge throws the wheels back harder, the "
             "rods lean further into the thrust and the head goes down, not up; the robot "
             "stays in front of the step and safe mode latches")
_SEATED = ("the rollers carrying load with the balance stack in charge (stand-up, "
           "sit-down): MuJoCo's wheels slip and its wheel and knee torques chatter at the "
           "stall, Drake's roll through")
_FALLEN = ("after safe mode both robots fold onto their rollers at the same time; the "
           "estimate's error on the falling head and where the rods come to rest are each "
           "engine's impact")
_DELAYED = ("60 N shoves with a 10 ms sensor delay: near its delay margin the loop "
            "amplifies each engine's contact transients")
_COLLAPSE = ("all motors off: the legs fold on both engines; the collapse onto the rollers "
             "and the recovery's fold run through each engine's contact")
KNOWN_DIFFERENCES = {
    "yaw-turn": {"max_abs_split_rad": "the yaw-split mode's transients: the turn's onset "
                                      "excites the split, more on Drake's tyre"},
    "slope-single-leg": {"yaw_rate_rmse_radps": "the yaw-split mode's transients: the "
                                                "ramp's impact on one wheel, more on "
                                                "MuJoCo's tyre"},
    "obstacle": dict.fromkeys(
        ("max_abs_pitch_rad", "max_abs_pendulum_rad", "settled_pendulum_mean_rad",
         "speed_rmse_mps", "yaw_rate_rmse_radps", "max_abs_split_rad", "leg_length_rmse_m",
         "max_estimation_error_pitch_rad", "distance_m", "fell", "safe_mode_entered",
         "modes"), _OBSTACLE),
    "obstacle-jump": dict.fromkeys(
        ("max_abs_pitch_rad", "yaw_rate_rmse_radps", "max_abs_split_rad"),
        "the commanded jump's landing on the step: its impact, larger on MuJoCo"),
    "step-2cm": {"modes": "the 2 cm edge unloads the legs with the accelerometer near free "
                          "fall on both; on MuJoCo for the airborne gate's 10 ms (an "
                          "unplanned flight, landed 8 ms later), on Drake for 6 ms"},
    "step-3cm": dict.fromkeys(
        ("settled_pendulum_mean_rad", "max_estimation_error_pitch_rad"),
        "the reflex's hop onto 3 cm: the last second still holds the landing, an impact"),
    "recovery": {"max_abs_wheel_torque_nm": _SEATED,
                 "max_estimation_error_pitch_rad": _FALLEN},
    "stand-up": dict.fromkeys(("max_abs_wheel_torque_nm", "max_abs_joint_torque_nm",
                               "max_estimation_error_pitch_rad"), _SEATED),
    "sit-down": dict.fromkeys(("max_abs_wheel_torque_nm", "max_abs_joint_torque_nm",
                               "max_estimation_error_pitch_rad"), _SEATED),
    "fault-imu-dropout": {"max_estimation_error_pitch_rad": _FALLEN},
    "fault-imu-stuck": {"max_estimation_error_pitch_rad": _FALLEN},
    "fault-encoder-stuck": {"max_estimation_error_pitch_rad": _FALLEN},
    "fault-imu-nan": dict.fromkeys(("settled_pendulum_mean_rad",
                                    "max_estimation_error_pitch_rad"), _FALLEN),
    "fault-motors-off": dict.fromkeys(
        ("max_abs_pitch_rad", "max_abs_pendulum_rad", "settled_pendulum_mean_rad",
         "speed_rmse_mps", "yaw_rate_rmse_radps", "max_abs_split_rad",
         "max_abs_joint_torque_nm", "max_estimation_error_pitch_rad", "distance_m"),
        _COLLAPSE),
    "delay-10ms": dict.fromkeys(
        ("max_abs_pitch_rad", "settled_pendulum_mean_rad", "roll_variation_rad",
         "max_estimation_error_pitch_rad", "distance_m"), _DELAYED),
}


