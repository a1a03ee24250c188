"""A stop commanded at once from speed: the close call of docs/results.md, with the speed
shaper on or off (:mod:`diablo_drake.control.speed_shaper`), and what it costs."""

import numpy as np

from diablo_drake.config import load_config


def stop_scenario(speed_mps: float, shaped: bool = True):
    """The close call of docs/results.md: up to ``speed_mps`` by 3 s, held, then a stop
    commanded at once at 5 s (breakpoints 1 ms apart), 8 s in all, with the shaper on or
    off. A :class:`~diablo_drake.config.DiabloConfig`."""
    start = dict(t=0.0, speed_mps=0.0, yaw_rate_radps=0.0, leg_length_m=0.20, pitch_rad=0.0,
                 roll_rad=0.0, split_rad=0.0)
    commands = [start, dict(t=0.5, speed_mps=0.0), dict(t=3.0, speed_mps=speed_mps),
                dict(t=5.0, speed_mps=speed_mps), dict(t=5.001, speed_mps=0.0)]
    return load_config("balance", {
        "name": f"stop-{speed_mps:g}mps", "commands": commands, "duration_s": 8.0,
        "initial": {"pendulum_rad": -0.08},
        "controllers": {"speed_shaping": {"enabled": bool(shaped)}}}, warn=False)


def stop_margins(result, stop_t: float = 5.0) -> tuple[float, float]:
    """(the rods' peak |lean| after the stop, rad; the overshoot past where it ends, m)."""
    late = result.times > stop_t
    rods = np.concatenate([result.truth["pendulum_left"][late],
                           result.truth["pendulum_right"][late]])
    x = result.truth["x"]
    return float(np.abs(rods).max()), float(x[late].max() - x[-1])
