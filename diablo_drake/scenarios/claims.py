"""The paper's claims (and ours beyond it) as rows of `diablo-drake reproduce`.

Each :class:`Claim` names a built-in scenario, the quantity measured on its run and the
bound read from the paper (or ours, where the paper gives no number). Rows are grouped by
the capability they check; :data:`ALL_CLAIMS` is the report's order.
"""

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
          "max |head pitch|", "rad", 0.0, 0.02, lambda c, m: _max_abs(c["pitch_rad"])),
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
          "max |split| during the wave (4.5 s on)", "rad", 0.475, math.inf,
          lambda c, m: _max_abs(c["split_rad"][_window(c, 4.5)]), "ours: 0.5 rad less 5 %"),
    Claim("spacewalk_speed", "Fig. 10", "spacewalk", "... while maintaining 2 m/s",
          "max |speed - command| during the wave (4.5 s on)", "m/s", 0.0,
          SPEED_TOLERANCE_MPS, lambda c, m: _speed_error(c, 4.5, math.inf), "ours",
          "At 2 m/s the wheels turn at 93 % of the motors' no-load speed (2.15 m/s) and the "
          "envelope leaves 1.2 N m per wheel for driving. Swinging the split at 1 Hz moves "
          "each wheel +-0.31 m/s about the robot's speed: one would need 2.31 m/s, past the "
          "no-load speed, and the robot falls. Holding a split needs no wheel torque: the "
          "hips hold it against gravity, about +-4 N m each at 0.5 rad (the split's gravity "
          "feed-forward, -16.2 N m/rad at 0.20 m; without it the split PD's static gain is "
          "1.43 and the wheels ended up holding the excess). A 0.5 Hz wave completes at 2 m/s "
          "(max split 0.503 rad: `simulate spacewalk --set split_wave.frequency_hz=0.5`); "
          "the paper gives no frequency. At 1 m/s (`spacewalk-1ms`) the 1 Hz wave tracks."),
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
          "The wheel (R = 0.0935 m) meets an 8 cm edge at 82 deg from vertical. Rolling up it "
          "quasi-statically needs each leg to push about 0.9 times its wheel load "
          "horizontally into the edge, a lean of about 40 deg; the balance controller cannot "
          "produce that, and momentum alone does not carry the robot up: approached at 1 m/s "
          "it trips and falls forward, at 0.5 m/s it stops at the edge (`simulate obstacle` "
          "with the speed edited). The real robot's claim likely uses its legs (a hop), "
          "which is the jump controller's job: `obstacle-jump` crosses the same step with "
          "a running jump."),
    Claim("obstacle_jump", "Sec. III-A (running jump)", "obstacle-jump",
          "traverses an 8 cm step, with a jump timed by the operator",
          "distance past the step's far side at the end (no fall)", "m", 0.3, math.inf,
          _past_step("obstacle-jump"), "ours"),
)


@functools.cache
def jump_target_m() -> float:
    """70 % of the envelope's best wheel clearance at the apex, legs pulled in during the
    flight (:func:`diablo_drake.analysis.jump_limit.jump_limit`, docs/jump.md)."""
    from diablo_drake.analysis.jump_limit import jump_limit

    return 0.7 * jump_limit().retracted.clearance_retracted_m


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
          "jumps: >= 70 % of the envelope's best wheel clearance (docs/jump.md)",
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


#: The step reflex and small steps (issue 14.3).
STEP_CLAIMS: tuple[Claim, ...] = ()

#: Tilt recovery, crawling payload, standing payload and yaw-rate bounds (issue 14.4).
ENVELOPE_CLAIMS: tuple[Claim, ...] = ()

#: Acceleration: the shortest ramp and the planned-lean ramp (issue 14.4).
RAMP_CLAIMS: tuple[Claim, ...] = ()

#: The spacewalk's frequency x speed map (issue 14.2).
SPACEWALK_CLAIMS: tuple[Claim, ...] = ()

ALL_CLAIMS = (CLAIMS + SPACEWALK_CLAIMS + RAMP_CLAIMS + ENVELOPE_CLAIMS + STEP_CLAIMS
              + BEYOND_CLAIMS)


