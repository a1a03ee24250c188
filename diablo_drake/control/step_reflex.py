"""The step reflex: an edge the wheels cannot climb, told from proprioception, and a hop.

Rolling into a step of height h, a wheel of radius R meets the edge at ``acos(1 - h/R)``
from vertical and, pivoting about it, keeps the velocity component across the edge's
normal: its spin (the wheels' odometry) keeps ``1 - h/R`` of the speed, its centre's
horizontal speed ``(1 - h/R)^2``. Measured on the 3D robot (reflex off, 1 ms log, 8 ms
after the impact, odometry over the speed before it) at 0.8 and 1.0 m/s: 2 cm keeps 0.78
/ 0.83 (model 0.79), 3 cm 0.70 / 0.73 (0.68), 4 cm 0.62 / 0.63 (0.57), 6 cm 0.42 / 0.43
(0.36), 8 cm 0.30 / 0.30 (0.14): the model within 0.04 to 3 cm, 0.05 above it at 4 cm;
higher, the wheels, still driven, spin against the edge and keep more. Against the
command (what the reflex reads, the robot cruising 7 % slow) 2 cm loses 27 / 23 %, 3 cm
35 / 33 %, 4 cm 43 / 42 %, 6 cm 61 / 60 %, 8 cm 73 / 74 %. At 0.5 m/s the loss is slower
and does not tell edges apart (15 ms after the impact the odometry keeps 0.62 of the
speed at 3 cm, 0.55 .. 0.53 at 4 .. 8 cm). At the same time the body, still moving,
pitches nose-down over the stopped wheels. So the reflex fires when, while driving, the
wheels' measured speed falls short of the command by more than ``speed_loss_fraction``
and the head pitches forward faster than ``min_pitch_rate_radps``, both for
``confirm_s``. It reads only the estimator's wheel speed and pitch rate and the shaped
command (no map, no contact truth). And the loss must come at once, as an impact's does
(within ``onset_s`` of the wheels being on speed): climbing a 2 cm sill at 0.5 m/s slows
the wheels past the fraction too, but over 120 ms.

The response is the jump of :mod:`diablo_drake.control.modes` with an almost empty crouch:
the trip leans the legs into the edge within 0.15 s, and a crouch (0.5 s, to 0.07 m) then
lays the head on the step; thrusting at once, with the rods leaning 0.2-0.3 rad forward,
throws the robot up and onto the step.
"""

# No `from __future__ import annotations`: the config loader (diablo_drake.loader.load)
# reads the config dataclass's real types.

import dataclasses as dc

from diablo_drake.fields import at, spec
from diablo_drake.systems import value_of


@dc.dataclass
class StepReflexConfig:
    """When the step reflex hops; each number says where it comes from."""

    enabled: bool = True
    # Only this fast, commanded; measured, not derived (8 cm edge, 1 ms log, seed 0). With the
    # reflex off the edge stops the wheels and the robot stands at it balancing at 0.5 and 0.6
    # m/s; from 0.65 m/s (0.65, 0.7, 0.75, 0.8, 1.0) it trips over them and falls. With the
    # reflex on (scripts/measure_step_reflex.py) the hop crosses from 0.7 m/s (0.7, 0.75, 0.8,
    # 1.0; 0.75 in the first measurement); fired at 0.6 or 0.65 it falls. So below the floor
    # there is no fall to prevent at 8 cm, and a lower floor only adds falls: at 0.5 (floor
    # lowered to 0.5) a 3 cm step, which the wheels climb, loses 44 % of the command within 15
    # ms, past the fraction, the reflex hops and the robot falls; 8 cm at 0.6 hops and falls
    # instead of stopping. Left open: 8 cm at 0.65 m/s, and 6 cm at 0.6 (below the floor: it
    # trips; it stops at 0.5, its hop crosses from 0.7). A model gives the trip speed only
    # roughly: the wheels slip on the edge (their odometry runs on while the axles stand), so
    # the torque that can catch the body's pitch is friction's, mu W R = 0.8 x 225 N x 0.0935 m
    # = 17 N m, which absorbs 4.3 J before the lean it can no longer hold (0.52 rad); that is
    # the pitch energy of a body stopped at 0.64 m/s (1/2 I w^2, w = v / z, z = 0.20 m, I = 0.84
    # kg m^2 about the axles) or at 0.79 m/s (w from the angular momentum, M v z / I).
    # (speed_loss divides by the commanded speed once it is at least min_speed_mps)
    min_speed_mps: float = spec(0.65, lo=0.0, hi=10.0, lo_open=True)
    # An edge of h/R = 0.42 by the impact model (3.9 cm): 3 cm loses 33-35 % of the
    # command at 0.8-1.0 m/s and is climbed; 4 cm loses 42-43 %, at the fraction: the
    # wheels climb it (reflex off), with the reflex on it hops at 0.8 m/s and rolls at 1.0,
    # crossing both ways; 6 cm loses 60-61 % and trips the robot unless it hops, 8 cm 73-74 %.
    speed_loss_fraction: float = spec(0.42, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    # The head pitching over the stopped wheels: 0.2-0.3 rad/s 8 ms after an 8 cm impact at
    # 0.8-1.0 m/s; standing and cruising the gyro reads within +-0.05.
    min_pitch_rate_radps: float = spec(0.1, lo=0.0, hi=100.0)
    # The 8 cm impact takes the wheels from on speed (loss under half the fraction) past the
    # fraction in 4-8 ms; a slow climb takes 100 ms and more.
    onset_s: float = spec(0.02, lo=0.0, hi=1.0)
    # Both signs held this long (two ticks: no single noisy sample fires it).
    confirm_s: float = spec(0.002, lo=0.0, hi=1.0)
    # The hop's crouch: barely any (see the module docstring); hopped at 6 ms after the
    # impact it crosses 8 cm at 1 m/s, a 0.1 s crouch to 0.15 m lays the head on the step.
    crouch_leg_m: float = spec(
        0.19, lo=at("controllers.balance.leg_length_min_m",
                    label="controllers.balance.leg_length_min_m"),
        hi=at("controllers.balance.leg_length_max_m", label="leg_length_max_m"))
    crouch_s: float = spec(0.03, lo=0.0, hi=10.0, lo_open=True)


def speed_loss(config: StepReflexConfig, speed_cmd, speed) -> float:
    """The share of the commanded speed the wheels lack (0 when not driving)."""
    v_cmd, v = value_of(speed_cmd), value_of(speed)
    if not config.enabled or abs(v_cmd) < config.min_speed_mps:
        return 0.0
    return (v_cmd - v) / v_cmd


def edge_detected(config: StepReflexConfig, loss: float, speed_cmd, pitch_rate,
                  since_on_speed_s: float) -> bool:
    """Whether this tick looks like wheels stopped by an edge they cannot climb: the
    ``loss`` (:func:`speed_loss`) past the fraction, come within ``onset_s`` of the wheels
    being on speed, and the head pitching over them (forward for a forward drive)."""
    direction = 1.0 if value_of(speed_cmd) > 0.0 else -1.0
    # + pitch tips the nose down: the head pitches over wheels stopped ahead of it
    return loss > config.speed_loss_fraction and since_on_speed_s <= config.onset_s \
        and direction * value_of(pitch_rate) > config.min_pitch_rate_radps
