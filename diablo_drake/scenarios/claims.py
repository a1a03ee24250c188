"""The paper's claims (and ours beyond it) as rows of `diablo-drake reproduce`.

Each :class:`Claim` names a built-in scenario, the quantity measured on its run and the
bound read from the paper (or ours, where the paper gives no number). Rows are grouped by
the capability they check; :data:`ALL_CLAIMS` is the report's order.
"""

# Size: about 490 lines, above the package's ~450: the rows are data, one table the
# report prints in this order, and each row's measure sits beside its bound and its note.

from __future__ import annotations

import dataclasses as dc
import functools
import math
from collections.abc import Callable

import numpy as np

#: Speed tracking: within 5 % of the 2 m/s command over the hold (ours: the paper shows the
#: track in its Fig. 7 without a number).
SPEED_TOLERANCE_MPS = 0.1


@dc.dataclass(frozen=True)
class Claim:
    """A published claim, checked on one scenario's run.

    ``measure(cols, metrics)`` returns the value; the claim holds when ``lo <= value <= hi``
    and the robot did not fall."""

    key: str
    figure: str  # where the paper shows it
    scenario: str
    claim: str  # the paper's claim, in short
    quantity: str  # what we measure
    unit: str
    lo: float
    hi: float
    measure: Callable
    bound_source: str = "paper"  # "paper" or "ours..." (the paper gives no number)
    note: str = ""  # what we found, printed under the table when the row fails
    allow_fall: bool = False  # the scenario falls on purpose (recovery)


def _window(cols, t0, t1=math.inf):
    t = cols["t"]
    return (t >= t0) & (t <= t1)


def _max_abs(a):
    return float(np.max(np.abs(a))) if len(a) else float("nan")


def _pendulum_extremes(cols, mask=None):
    mask = np.ones_like(cols["t"], bool) if mask is None else mask
    both = np.concatenate([cols["pendulum_left_rad"][mask], cols["pendulum_right_rad"][mask]])
    return both


def _speed_error(cols, t0, t1):
    w = _window(cols, t0, t1)
    return _max_abs(cols["speed_mps"][w] - cols["speed_cmd_mps"][w])


def _past_step(scenario: str):
    """How far past the step's far side the robot (its wheels' midpoint) ends: crossing it,
    up and down again, puts it on the flat beyond."""
    from diablo_drake.scenarios.config import load_scenario

    terrain = load_scenario(scenario, warn=False).terrain
    far_side = terrain.start_x_m + terrain.length

    def measure(cols, metrics):
        return float(cols["x_m"][-1] - far_side)
    return measure


CLAIMS: tuple[Claim, ...] = (
    Claim("balance_settles", "Sec. V-A (no figure)", "balance",
          "balances, recovering from an initial tilt",
          "pendulum deviation from its final value in the last second", "rad", 0.0, 0.01,
          lambda c, m: m["settled_pendulum_deviation_rad"], "ours"),
    Claim("straight_speed", "Fig. 7", "straight-2ms", "tracks 2 m/s for 2 s (simulation)",
          "max |speed - command| over the 2 s hold (3.5-5.5 s)", "m/s", 0.0,
          SPEED_TOLERANCE_MPS, lambda c, m: _speed_error(c, 3.5, 5.5), "ours"),
    Claim("straight_pendulum", "Fig. 7C", "straight-2ms", "pendulum angle within 0.5 rad",
          "max |pendulum angle|, both legs", "rad", 0.0, 0.5,
          lambda c, m: _max_abs(_pendulum_extremes(c))),
    Claim("straight_pitch", "Fig. 7B", "straight-2ms", "head pitch within 0.02 rad",
          "max |head pitch| from the ramp's start (0.5 s on; before it, the standing start's "
          "settle)", "rad", 0.0, 0.02,
          lambda c, m: _max_abs(c["pitch_rad"][_window(c, 0.5)])),
    Claim("pitch_hold_pitch_lo", "Fig. 8C", "pitch-hold",
          "pitch 1.0 +- 0.15 rad while tracking 2 m/s (real robot)",
          "min head pitch once held (2.0 s on)", "rad", 0.85, 1.15,
          lambda c, m: float(np.min(c["pitch_rad"][_window(c, 2.0)]))),
    Claim("pitch_hold_pitch_hi", "Fig. 8C", "pitch-hold",
          "pitch 1.0 +- 0.15 rad while tracking 2 m/s (real robot)",
          "max head pitch once held (2.0 s on)", "rad", 0.85, 1.15,
          lambda c, m: float(np.max(c["pitch_rad"][_window(c, 2.0)]))),
    Claim("pitch_hold_pendulum_lo", "Fig. 8D", "pitch-hold", "pendulum within -0.5 .. 0.3 rad",
          "min pendulum angle, both legs", "rad", -0.5, 0.3,
          lambda c, m: float(np.min(_pendulum_extremes(c)))),
    Claim("pitch_hold_pendulum_hi", "Fig. 8D", "pitch-hold", "pendulum within -0.5 .. 0.3 rad",
          "max pendulum angle, both legs", "rad", -0.5, 0.3,
          lambda c, m: float(np.max(_pendulum_extremes(c)))),
    Claim("pitch_hold_speed", "Fig. 8", "pitch-hold", "tracking 2 m/s with the head at 1 rad",
          "max |speed - command| at 2 m/s (5.0-7.0 s)", "m/s", 0.0, SPEED_TOLERANCE_MPS,
          lambda c, m: _speed_error(c, 5.0, 7.0), "ours"),
    Claim("slope_roll", "Fig. 9", "slope-single-leg",
          "roll variation within 0.1 rad, one wheel over a 30 deg slope",
          "max - min roll", "rad", 0.0, 0.1, lambda c, m: float(np.ptp(c["roll_rad"]))),
    Claim("spacewalk_split", "Fig. 10", "spacewalk", "split angle reaches 0.5 rad at 2 m/s",
          "max |split| during the 0.2 Hz wave (4.5 s on)", "rad", 0.475, math.inf,
          lambda c, m: _max_abs(c["split_rad"][_window(c, 4.5)]), "ours: 0.5 rad less 5 %"),
    Claim("spacewalk_speed", "Fig. 10", "spacewalk", "... while maintaining 2 m/s",
          "max |speed - command| during the 0.2 Hz wave (4.5 s on)", "m/s", 0.0,
          SPEED_TOLERANCE_MPS, lambda c, m: _speed_error(c, 4.5, math.inf), "ours",
          "The paper gives no frequency; the row runs 0.2 Hz, the only frequency of the "
          "spacewalk map (`scripts/spacewalk_map.py`, docs/reproduction/spacewalk_map.png: "
          "0.2 .. 1 Hz x 1 .. 2 m/s) that completes at 2 m/s, two full periods, with the "
          "heading held. At "
          "2 m/s the wheels turn at 93 % of the motors' no-load speed (2.15 m/s) and Table "
          "II's envelope leaves 1.44 N m per wheel for driving. The split moves each wheel "
          "+-L cos(theta) s'/2 about the robot, and its motor turns relative to the shin, "
          "which turns with the rod (s'/2): at 0.2 Hz +-0.06 m/s, the motor at 97 % of "
          "no-load (99 % measured); at 0.3 Hz 99 % (it falls at 12.2 s, in the second "
          "period); at 0.5 Hz the wheel needs 2.16 m/s, 104 % at the motor (one period "
          "completes, the second falls at 9.2 s); at 1 Hz 114 % (`spacewalk-1hz`). Holding "
          "a split needs no wheel torque: the hips hold it against gravity (the split's "
          "gravity feed-forward). The head counter-yaw (`controllers.yaw.head_counter_yaw`) "
          "keeps the wheels' ground speeds equal in principle and never falls in the map, "
          "but the split then stays at 0.40 rad: with the wheels split fore and aft the yaw "
          "slides the tyres sideways and their friction resists it (control/yaw.py). At "
          "1 m/s (`spacewalk-1ms`) the 1 Hz wave tracks."),
    Claim("spacewalk_1ms_split", "Fig. 10 (at 1 m/s)", "spacewalk-1ms",
          "split angle reaches 0.5 rad (at half the paper's speed)",
          "max |split| during the wave (3.5 s on)", "rad", 0.475, math.inf,
          lambda c, m: _max_abs(c["split_rad"][_window(c, 3.5)]), "ours: 0.5 rad less 5 %"),
    Claim("spacewalk_1ms_speed", "Fig. 10 (at 1 m/s)", "spacewalk-1ms",
          "... while maintaining the speed (1 m/s)",
          "max |speed - command| during the wave (3.5 s on)", "m/s", 0.0,
          SPEED_TOLERANCE_MPS, lambda c, m: _speed_error(c, 3.5, math.inf), "ours"),
    Claim("yaw_standing", "Sec. V-B (no figure)", "yaw-turn", "yaw-rate tracking (LQR)",
          "RMS yaw-rate error turning on the spot, 1.5-4.0 s", "rad/s", 0.0, 0.1,
          lambda c, m: _rms_yaw(c, 1.5, 4.0), "ours"),
    Claim("yaw_moving", "Sec. V-B (no figure)", "yaw-turn", "yaw-rate tracking at 1 m/s",
          "RMS yaw-rate error at 1 m/s, 6.5-9.0 s", "rad/s", 0.0, 0.1,
          lambda c, m: _rms_yaw(c, 6.5, 9.0), "ours"),
    Claim("height_low", "Sec. V-B (no figure)", "height-change",
          "leg length down to the creeping range and back while balancing",
          "min leg length reached", "m", 0.0, 0.07,
          lambda c, m: float(np.min([c["leg_length_left_m"], c["leg_length_right_m"]])),
          "ours: within 1 cm of 0.06 m"),
    Claim("height_back", "Sec. V-B (no figure)", "height-change", "... and back",
          "|leg length - 0.20 m| at the end", "m", 0.0, 0.01,
          lambda c, m: abs(0.5 * (c["leg_length_left_m"][-1] + c["leg_length_right_m"][-1])
                           - 0.20), "ours"),
    Claim("payload", "Sec. III-A", "payload", "carries 4 kg standing",
          "pendulum deviation in the last second (moving at 1 m/s)", "rad", 0.0, 0.05,
          lambda c, m: m["settled_pendulum_deviation_rad"], "ours"),
    Claim("obstacle", "Sec. III-A", "obstacle", "easily traverses obstacles up to 8 cm",
          "distance past the step's far side at the end (no fall)", "m", 0.3, math.inf,
          _past_step("obstacle"), "ours",
          "The wheel (R = 0.0935 m) meets an 8 cm edge at 82 deg from vertical: rolling alone "
          "it trips at 1 m/s (quasi-statically each leg would have to push about 0.9 times "
          "its wheel load into the edge). The step reflex (control/step_reflex.py) feels the "
          "wheels lose 70 % of their speed within 8 ms while the head pitches over them, and "
          "hops at once (an almost empty crouch: a deep one lays the head on the step)."),
    Claim("obstacle_jump", "Sec. III-A (running jump)", "obstacle-jump",
          "traverses an 8 cm step, with a jump timed by the operator",
          "distance past the step's far side at the end (no fall)", "m", 0.3, math.inf,
          _past_step("obstacle-jump"), "ours"),
)


@functools.cache
def jump_target_m() -> float:
    """70 % of the envelope's highest wheel clearance over the flight, legs pulled in
    (:func:`diablo_drake.analysis.jump_limit.jump_limit`, docs/jump.md): the row measures
    the highest clearance of the run, so the bound is the flight's, not the apex's (which
    is lower: 0.143 against 0.167 m)."""
    from diablo_drake.analysis.jump_limit import jump_limit

    limit = jump_limit()
    return 0.7 * max(limit.locked.clearance_flight_max_m,
                     limit.retracted.clearance_flight_max_m)


def _final_mode(cols, name):
    from diablo_drake.control.modes import MODE

    return 1.0 if "mode" in cols and round(cols["mode"][-1]) == MODE[name] else 0.0


def _settled(cols, window_s=1.0):
    """Largest deviation of the mean rod angle from its final value in the last second."""
    w = cols["t"] >= cols["t"][-1] - window_s
    pend = 0.5 * (cols["pendulum_left_rad"][w] + cols["pendulum_right_rad"][w])
    return float(np.max(np.abs(pend - pend[-1])))


def _balanced_at_end(cols, m):
    """The settled deviation if the run ends balancing, else infinity (fails the bound)."""
    return _settled(cols) if _final_mode(cols, "balance") else math.inf


BEYOND = "beyond the paper"

BEYOND_CLAIMS: tuple[Claim, ...] = (
    Claim("stand_up_balanced", BEYOND, "stand-up", "stands up from crawling and balances",
          "rod deviation in the last second, balancing at the end", "rad", 0.0, 0.01,
          _balanced_at_end, "ours"),
    Claim("stand_up_head_clear", BEYOND, "stand-up", "... without the head striking the ground",
          "lowest point of the head box and hips over the ground", "m", 0.0, math.inf,
          lambda c, m: m["min_body_clearance_m"], "ours"),
    Claim("sit_down_crawl", BEYOND, "sit-down", "sits down onto its rollers and crawls",
          "1 if the run ends in crawl mode", "-", 1.0, 1.0,
          lambda c, m: _final_mode(c, "crawl"), "ours"),
    Claim("sit_down_head_clear", BEYOND, "sit-down", "... without the head striking the ground",
          "lowest point of the head box and hips over the ground", "m", 0.0, math.inf,
          lambda c, m: m["min_body_clearance_m"], "ours"),
    Claim("jump_clearance", BEYOND, "jump",
          "jumps: >= 70 % of the envelope's highest wheel clearance in flight (docs/jump.md)",
          "highest wheel clearance over the ground", "m", jump_target_m, math.inf,
          lambda c, m: m["max_wheel_clearance_m"], "ours: 0.7 x jump-limit"),
    Claim("jump_landing", BEYOND, "jump", "... and lands balanced",
          "rod deviation in the last second, balancing at the end", "rad", 0.0, 0.02,
          _balanced_at_end, "ours"),
    Claim("recovery", BEYOND, "recovery",
          "after a fall onto the rollers: fold, stand up, balance",
          "rod deviation in the last second, balancing at the end", "rad", 0.0, 0.01,
          _balanced_at_end, "ours", allow_fall=True),
)


def _rms_yaw(cols, t0, t1):
    w = _window(cols, t0, t1)
    e = cols["yaw_rate_radps"][w] - cols["yaw_rate_cmd_radps"][w]
    return float(np.sqrt(np.mean(e**2)))


def _hops(cols) -> float:
    """1 if the step reflex fired during the run (``step_reflex`` column), else 0."""
    return 1.0 if "step_reflex" in cols and np.any(cols["step_reflex"] > 0.5) else 0.0


def _past_step_after_reflex(scenario: str, hopped: bool):
    """Distance past the step's far side, or -infinity (fails the bound) unless the reflex
    fired (``hopped``) or stayed quiet (not ``hopped``) as the claim says."""
    past = _past_step(scenario)

    def measure(cols, metrics):
        return past(cols, metrics) if _hops(cols) == float(hopped) else -math.inf
    return measure


#: The step reflex and small steps.
STEP_CLAIMS: tuple[Claim, ...] = (
    Claim("obstacle_reflex", "Sec. III-A (step reflex)", "obstacle",
          "traverses an 8 cm step, the hop fired by the reflex (no jump commanded)",
          "distance past the step's far side at the end, reflex fired (no fall)", "m", 0.3,
          math.inf, _past_step_after_reflex("obstacle", True), "ours"),
    Claim("step_2cm", "beyond the paper", "step-2cm",
          "rolls over a 2 cm sill at 0.8 m/s without a hop",
          "distance past the step's far side at the end, reflex quiet (no fall)", "m", 0.3,
          math.inf, _past_step_after_reflex("step-2cm", False), "ours"),
    Claim("step_3cm", "beyond the paper", "step-3cm",
          "rolls over a 3 cm step at 0.8 m/s without a hop",
          "distance past the step's far side at the end, reflex quiet (no fall)", "m", 0.3,
          math.inf, _past_step_after_reflex("step-3cm", False), "ours"),
)

#: "Rated time" at stall [ours: Table II gives none]: a joint may hold |torque| >= 99 % of the
#: envelope's ceiling (17 N m) for at most 1 s at a stretch. Stall draws the stall current,
#: 15.5 A against the rated (continuous) 12 A: (15.5 / 12)^2 = 1.67 times the rated copper
#: heat. A 2.6 kg motor's thermal time constant is minutes, so 1 s of it adds well under 1 %
#: of the rated temperature rise: a conservative peak time, which a reviewer can tighten.
STALL_FRACTION = 0.99
STALL_RATED_TIME_S = 1.0
_TORQUE_COLUMNS = tuple(f"tau_{side}_{joint}" for joint in ("hip", "knee", "wheel")
                        for side in ("left", "right"))


@functools.cache
def _envelope():
    from diablo_drake.hardware.motor import TorqueEnvelope
    from diablo_drake.params import Motor

    return TorqueEnvelope.from_motor(Motor())


def _stall_dwell_s(cols, m=None):
    """The longest stretch (s) any joint spends at |torque| >= STALL_FRACTION x the ceiling
    (each log row stands for its sample interval)."""
    t = cols["t"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    threshold = STALL_FRACTION * _envelope().ceiling_nm
    longest = 0
    for name in _TORQUE_COLUMNS:
        run = 0
        for at_stall in np.abs(cols[name]) >= threshold:
            run = run + 1 if at_stall else 0
            longest = max(longest, run)
    return longest * dt


def _max_rms_torque(cols, m=None):
    """The largest RMS torque of the six joints over the run (N m): the current's heating
    equivalent, held against the rated (continuous) torque."""
    return max(float(np.sqrt(np.mean(np.asarray(cols[n]) ** 2))) for n in _TORQUE_COLUMNS)


def _rolled_m(cols, m=None):
    return float(cols["x_m"][-1] - cols["x_m"][0])


@functools.cache
def _continuous_torque_nm() -> float:
    return _envelope().continuous_torque_nm


_TILT = "LQR balance within about 30 deg"

#: Tilt recovery, crawling payload, standing payload and yaw-rate bounds.
ENVELOPE_CLAIMS: tuple[Claim, ...] = (
    Claim("tilt_30deg_forward", "Sec. VI", "tilt-30deg-forward",
          _TILT + " (0.52 rad forward of vertical, 0.61 of the trim)",
          "rod deviation in the last second, balancing at the end", "rad", 0.0, 0.01,
          _balanced_at_end, "ours"),
    Claim("tilt_30deg_backward", "Sec. VI", "tilt-30deg-backward",
          _TILT + " (0.61 rad backward of vertical, 0.52 of the trim)",
          "rod deviation in the last second, balancing at the end", "rad", 0.0, 0.01,
          _balanced_at_end, "ours"),
    Claim("crawl_80kg_distance", "Sec. III-A", "crawl-80kg", "carries 80 kg crawling",
          "distance rolled on wheels and rollers with 80 kg on the head", "m", 1.0, math.inf,
          _rolled_m, "ours: 1 m"),
    Claim("crawl_80kg_stall", "Sec. III-A", "crawl-80kg",
          "... within the envelope, no joint at stall past its rated time",
          "longest stretch of a joint at >= 99 % of the 17 N m ceiling", "s", 0.0,
          STALL_RATED_TIME_S, _stall_dwell_s, "ours: 1 s (STALL_RATED_TIME_S)"),
    Claim("crawl_80kg_rms", "Sec. III-A", "crawl-80kg",
          "... and within the continuous (thermal) rating",
          "largest RMS joint torque over the run", "N m", 0.0, _continuous_torque_nm,
          _max_rms_torque, "ours: Table II rated torque 9.6 N m"),
    Claim("payload_max90_balanced", "Sec. III-A", "payload-max90",
          "stands with 90 % of the envelope's standing payload bound (envelope_bounds.py)",
          "rod deviation in the last second, balancing at the end", "rad", 0.0, 0.01,
          _balanced_at_end, "ours"),
    Claim("payload_max90_stall", "Sec. III-A", "payload-max90",
          "... no joint at stall past its rated time",
          "longest stretch of a joint at >= 99 % of the 17 N m ceiling", "s", 0.0,
          STALL_RATED_TIME_S, _stall_dwell_s, "ours: 1 s (STALL_RATED_TIME_S)"),
    Claim("yaw_3radps", "Sec. V-B (no figure)", "yaw-3radps",
          "yaw-rate tracking at 3 rad/s on the spot (envelope bound 8.9 rad/s)",
          "RMS yaw-rate error, 3.0-6.0 s (1 s after the ramp)", "rad/s", 0.0, 0.15,
          lambda c, m: _rms_yaw(c, 3.0, 6.0), "ours: 5 % of the 3 rad/s command"),
)

def _ramp_end_s(scenario: str) -> float:
    """When a ramp scenario's speed command reaches its top: its last breakpoint."""
    from diablo_drake.scenarios.config import load_scenario

    return float(load_scenario(scenario, warn=False).commands[-1].t)


def _ramp_start_s(scenario: str) -> float:
    """When a ramp scenario's speed command starts rising: its breakpoint before the last."""
    from diablo_drake.scenarios.config import load_scenario

    return float(load_scenario(scenario, warn=False).commands[-2].t)


def _ramp_pitch(scenario: str):
    """max |head pitch| from the ramp's start (the standing start's settle comes before)."""
    def measure(cols, metrics):
        return _max_abs(cols["pitch_rad"][_window(cols, _ramp_start_s(scenario))])
    return measure


def _ramp_speed_error(scenario: str):
    """max |speed - command| over the 2 s after the ramp's end (as straight-2ms's row)."""
    def measure(cols, metrics):
        t0 = _ramp_end_s(scenario)
        return _speed_error(cols, t0, t0 + 2.0)
    return measure


def _ramp_rows(scenario: str, what: str, notes: dict | None = None) -> tuple[Claim, ...]:
    """Fig. 7's three rows (speed tracked, pendulum, head pitch) on one ramp scenario."""
    notes = notes or {}
    key = scenario.replace("-", "_").replace(".", "_")
    return (
        Claim(f"{key}_speed", "Fig. 7 (ramp)", scenario, f"{what}: reaches and tracks 2 m/s",
              "max |speed - command| over the 2 s after the ramp's end", "m/s", 0.0,
              SPEED_TOLERANCE_MPS, _ramp_speed_error(scenario), "ours", notes.get("speed", "")),
        Claim(f"{key}_pendulum", "Fig. 7C (ramp)", scenario,
              f"{what}: pendulum angle within 0.5 rad", "max |pendulum angle|, both legs",
              "rad", 0.0, 0.5, lambda c, m: _max_abs(_pendulum_extremes(c)), "paper",
              notes.get("pendulum", "")),
        Claim(f"{key}_pitch", "Fig. 7B (ramp)", scenario,
              f"{what}: head pitch within 0.02 rad", "max |head pitch| from the ramp's start",
              "rad", 0.0, 0.02, _ramp_pitch(scenario), "paper", notes.get("pitch", "")),
    )


#: Acceleration: the shortest ramp and the planned-lean ramp.
RAMP_CLAIMS: tuple[Claim, ...] = (
    _ramp_rows("ramp-shortest", "0 -> 2 m/s in 2.5 s, the shortest ramp the default "
               "controller holds", {"speed": (
                   "Shorter ramps end with the wheels at their no-load speed. The default "
                   "reference leans the rod by 0.179 rad per m/s^2 but not the wheels' lead "
                   "that brings it back: the robot runs ahead of the command and overshoots "
                   "(2.09 m/s at 2.5 s, 2.16 at 2.25 s, where the wheel joints pass no-load, "
                   "2.15 m/s), the Table II line leaves 0.873 x (23.04 - 2.0 / 0.0935) = "
                   "1.44 N m per wheel at 2 m/s and none at 2.15; 2.2 s and shorter fall "
                   "forward, the wheels saturated for 0.5 to 1.2 s before the fall.")})
    + _ramp_rows("ramp-1.5s-planned", "0 -> 2 m/s in 1.5 s with the planned lean")
)

_SPACEWALK_1HZ_NOTE = (
    "What 1 Hz costs at 2 m/s, with the heading held: s' = 2 pi x 1 Hz x 0.5 rad = 3.14 rad/s, "
    "so each rod turns at +-1.57 rad/s and moves its wheel +-L cos(theta) s'/2 = +-0.20 x "
    "0.997 x 1.57 = +-0.31 m/s about the robot: one wheel needs 2.31 m/s, 107 % of the "
    "motors' 2.15 m/s no-load speed, and its motor, turning relative to the shin that turns "
    "with the rod, 2.31 / 0.0935 + 1.57 = 26.3 rad/s, 114 % of the no-load 23.0 rad/s. A "
    "wheel motor reaches its no-load speed at 5.0 s, half a second into the wave, the split "
    "stops at 0.37 rad and the robot falls at 5.7 s (docs/reproduction/spacewalk_map.png). "
    "With the head counter-yawing (`controllers.yaw.head_counter_yaw: true`) the wheels "
    "would need only the shin's turn, 2.00 / 0.0935 + 1.57 = 23.0 rad/s, 99.7 % of no-load: "
    "the robot does not fall, but the split reaches 0.41 rad (short of 0.475): the yaw "
    "slides the split tyres sideways (control/yaw.py).")

#: The spacewalk's frequency x speed map: the 1 Hz wave at 2 m/s, expected to
#: fall (the paper's 2 m/s at our sweep's top frequency; ``spacewalk`` runs 0.2 Hz).
SPACEWALK_CLAIMS: tuple[Claim, ...] = (
    Claim("spacewalk_1hz_split", "Fig. 10 (at 1 Hz)", "spacewalk-1hz",
          "split angle reaches 0.5 rad at 2 m/s, the wave at 1 Hz",
          "max |split| during the 1 Hz wave (4.5 s on)", "rad", 0.475, math.inf,
          lambda c, m: _max_abs(c["split_rad"][_window(c, 4.5)]), "ours: 0.5 rad less 5 %",
          _SPACEWALK_1HZ_NOTE),
    Claim("spacewalk_1hz_speed", "Fig. 10 (at 1 Hz)", "spacewalk-1hz",
          "... while maintaining 2 m/s",
          "max |speed - command| during the 1 Hz wave (4.5 s on)", "m/s", 0.0,
          SPEED_TOLERANCE_MPS, lambda c, m: _speed_error(c, 4.5, math.inf), "ours",
          _SPACEWALK_1HZ_NOTE),
)


def _distance_ratio(cols, metrics) -> float:
    """The distance the wheels covered over the commanded one (the speed command
    integrated over the run, trapezoids on the log's samples)."""
    t, cmd = cols["t"], cols["speed_cmd_mps"]
    commanded = float(np.sum(0.5 * (cmd[1:] + cmd[:-1]) * np.diff(t)))
    return float(cols["x_m"][-1] - cols["x_m"][0]) / commanded


#: Ours: covering the commanded distance within 10 % on uneven ground (a robot that balances
#: and tracks its speed covers it less a lag of a fraction of a second; one held up at an
#: edge, or thrown forward by a fall, does not).
DISTANCE_RATIO = (0.9, 1.1)
#: Fig. 7C's driving bound on the rods (0.5 rad), kept over the edges and the bumps.
_ROD_BOUND = 0.5


def _terrain_rows(key: str, scenario: str, what: str) -> tuple[Claim, ...]:
    return (
        Claim(f"{key}_distance", BEYOND, scenario, what,
              "distance covered / commanded distance (no fall)", "1", *DISTANCE_RATIO,
              _distance_ratio, "ours: within 10 %"),
        Claim(f"{key}_pendulum", BEYOND, scenario, "... balanced (the rods within Fig. 7C's "
              "0.5 rad)", "max |pendulum angle|, both legs, over the run", "rad", 0.0,
              _ROD_BOUND, lambda c, m: _max_abs(_pendulum_extremes(c)), "ours: Fig. 7C's"),
    )


#: The terrain kinds: a drop, stairs down and rough ground, no jump in the commands.
TERRAIN_CLAIMS: tuple[Claim, ...] = (
    _terrain_rows("drop_8cm", "drop-8cm", "drives off an 8 cm drop at 1 m/s and lands")
    + _terrain_rows("stairs_down", "stairs-down", "drives down three 5 cm stairs at 0.5 m/s")
    + _terrain_rows("rough_1cm", "rough-1cm", "drives 10 s over 1 cm rough ground at 1 m/s"))

ALL_CLAIMS = (CLAIMS + SPACEWALK_CLAIMS + RAMP_CLAIMS + ENVELOPE_CLAIMS + STEP_CLAIMS
              + BEYOND_CLAIMS + TERRAIN_CLAIMS)


