"""The step reflex: an edge the wheels cannot climb, told from proprioception, and a hop.

Rolling into a step of height h, a wheel of radius R meets the edge at ``acos(1 - h/R)``
from vertical and keeps roughly ``1 - h/R`` of its speed through the impact (measured on
the 3D robot at 0.8 and 1.0 m/s, 8 ms after contact: 2 cm loses 24 %, 3 cm 33 %, 8 cm 71-73
% of the commanded speed). At the same time the body, still moving, pitches nose-down over
the stopped wheels. So the reflex fires when, while driving, the wheels' measured speed
falls short of the command by more than ``speed_loss_fraction`` and the head pitches
forward faster than ``min_pitch_rate_radps``, both for ``confirm_s``. It reads only the
estimator's wheel speed and pitch rate and the shaped command (no map, no contact truth).
And the loss must come at once, as an impact's does (within ``onset_s`` of the wheels
being on speed): climbing a 2 cm sill at 0.5 m/s slows the wheels past the fraction too,
but over 120 ms.

The response is the jump of :mod:`diablo_drake.control.modes` with an almost empty crouch:
the trip leans the legs into the edge within 0.15 s, and a crouch (0.5 s, to 0.07 m) then
lays the head on the step; thrusting at once, with the rods leaning 0.2-0.3 rad forward,
throws the robot up and onto the step.
"""

# No `from __future__ import annotations`: Drake's YAML loader reads the config dataclass's
# real types (diablo_drake/config.py).

import dataclasses as dc

from diablo_drake.systems import value_of


@dc.dataclass
class StepReflexConfig:
    """When the step reflex hops; each number says where it comes from."""

    enabled: bool = True
    # Only this fast: the hop rides on the body's momentum, which leans the legs into the
    # edge; slower, a wheel climbing a 3 cm step slows past the fraction within the onset
    # (measured at 0.5 m/s), and an 8 cm edge stops the robot without a fall (CLAIMS note).
    min_speed_mps: float = 0.65
    # 4 cm (h/R = 0.43) is the smallest step the wheels did not climb at 0.8 m/s (it tripped
    # the robot); 3 cm loses 33 % of the speed and is climbed, 8 cm loses 71-73 %.
    speed_loss_fraction: float = 0.42
    # The head pitching over the stopped wheels: 0.2-0.3 rad/s 8 ms after an 8 cm impact at
    # 0.8-1.0 m/s; standing and cruising the gyro reads within +-0.05.
    min_pitch_rate_radps: float = 0.1
    # The 8 cm impact takes the wheels from on speed (loss under half the fraction) past the
    # fraction in 4-8 ms; a slow climb takes 100 ms and more.
    onset_s: float = 0.02
    # Both signs held this long (two ticks: no single noisy sample fires it).
    confirm_s: float = 0.002
    # The hop's crouch: barely any (see the module docstring); hopped at 6 ms after the
    # impact it crosses 8 cm at 1 m/s, a 0.1 s crouch to 0.15 m lays the head on the step.
    crouch_leg_m: float = 0.19
    crouch_s: float = 0.03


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
