"""The sensor delay the 3D diagram survives, measured by simulation: the balance scenario
run with ``sensors.delay_s`` bisected (the linear margins are :mod:`diablo_drake.analysis.margins`).
"""

from __future__ import annotations

import math

from diablo_drake.config import DiabloConfig, Initial, Sensors
from diablo_drake.progress import bisection_steps, silent_if_none
from diablo_drake.scenarios.run import run_scenario

DELAY_TOL_S = 0.0005  # 3D bisection: half a controller period
DELAY_MAX_S = 0.05  # bracket top; the design margin is a few ms
DELAY_RUN_S = 3.0  # each 3D run (the balance scenario's 0.1 rad start, noise on)


def survives_delay(delay_s: float, duration_s: float = DELAY_RUN_S,
                   leg_length_m: float = 0.20, pitch_bound: float | None = None) -> bool:
    """The balance scenario (0.1 rad start, noise on) with a sensor delay: did it not fall
    (and, with ``pitch_bound``, keep |pitch| within it)?"""
    scenario = DiabloConfig(name="delay", duration_s=duration_s,
                        initial=Initial(pendulum_rad=0.1, leg_length_m=leg_length_m),
                        sensors=Sensors(noise=True, delay_s=float(delay_s)))
    m = run_scenario(scenario).metrics
    return not m["fell"] and (pitch_bound is None or m["max_abs_pitch_rad"] <= pitch_bound)


def delay_margin_runs(tol_s: float = DELAY_TOL_S, max_s: float = DELAY_MAX_S) -> int:
    """The 3D runs of one :func:`measured_delay_margin`: the bracket's top, then bisection."""
    return 1 + bisection_steps(max_s, tol_s)


def measured_delay_margin(tol_s: float = DELAY_TOL_S, max_s: float = DELAY_MAX_S,
                          leg_length_m: float = 0.20, pitch_bound: float | None = None,
                          progress=None) -> tuple[float, float]:
    """[survived, fell] sensor delays (s) bracketing the 3D diagram's delay margin.
    ``progress`` (a :class:`diablo_drake.progress.Progress`, None: silent) advances per run."""
    p = silent_if_none(progress)
    runs = delay_margin_runs(tol_s, max_s)
    p.expect(runs)
    what = "sensor delay" if pitch_bound is None else f"|pitch| <= {pitch_bound} rad, delay"

    def holds(delay_s):
        ok = survives_delay(delay_s, leg_length_m=leg_length_m, pitch_bound=pitch_bound)
        p.advance(status=f"{what} {delay_s * 1e3:.2f} ms: {'held' if ok else 'failed'}")
        return ok

    good, bad = 0.0, max_s
    if holds(max_s):
        p.advance(runs - 1)  # no bisection
        return max_s, math.inf
    while bad - good > tol_s:
        mid = 0.5 * (good + bad)
        if holds(mid):
            good = mid
        else:
            bad = mid
    return good, bad
