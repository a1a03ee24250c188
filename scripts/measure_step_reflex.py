"""Re-measure the step reflex's figures of docs/results.md ("The step reflex, and small
steps") and control/step_reflex.py, and print the envelope bounds of
analysis/envelope_bounds.py that the same file quotes:

* the impact, reflex off (``modes.step_reflex.enabled: false``), seed 0, steps of 2, 3, 4,
  6 and 8 cm at 0.8 and 1.0 m/s: 8 ms after the wheels touch the edge, the wheels' measured
  speed (``est_speed_mps``, the odometry the reflex reads) short of the shaped command (the
  loss, against ``speed_loss_fraction`` 0.42), and the odometry over its speed just before
  the impact (the mean of the 5 samples before it), against the model ``1 - h/R``;
* the outcome with the reflex on, seed 0: 8 cm at 0.5 .. 1.0 m/s and 6 cm at 0.5 .. 1.0
  m/s: fell, stopped at the edge or crossed (the wheels' true x on the step), and whether
  (and where) the reflex fired;
* the standing payload bound at the peak and at the continuous torque at 0.20 m, the leg
  length from which 4 kg fits under the continuous bound (bisection), and the yaw rate on
  the spot at no load and with each wheel keeping its rated torque.

Every run is the ``obstacle`` scenario (``step-2cm`` is the same scenario with a 2 cm step
at 0.8 m/s) with the step's height and the speed command overridden; a run lasts until
0.3 s (impact) or 2.5 s (outcome) after the wheels should reach the edge.

The contact time is found from the speed drop: the last 1 ms sample before the wheels'
true horizontal speed (``speed_mps``) falls by more than 20 mm/s in one sample (speeding
up and cruising it changes by under 5 mm/s a sample); the wheels touch the edge within the
next millisecond, so the figures can be a millisecond early (the odometry moves by up to
0.05 m/s a millisecond just after the impact).
The wheels' x there is printed with where a wheel of radius R first meets an edge of height
h, ``start_x_m - sqrt(2 R h - h^2)`` (not ``start_x_m - R``, which only an edge of R or
more is met at). "8 ms after" is the sample 8 ms after that one. The log's default 5 ms
period is too coarse for that (an 8 cm impact takes the wheels past the fraction in
4-8 ms), and no option of DiabloSimulation changes it: as for the 1 ms measurements the
module docstring quotes, each worker sets ``diablo_drake.diagram.LOG_PERIOD_S`` to 1 ms
before it builds a diagram (the motion does not depend on it: 8 and 6 cm at 0.7 m/s give the
same wheel x at 3.5 s to the last digit with the 5 ms log).

The outcome is read at the run's end: ``result.fell`` (the metrics' fall check) is "fell",
else the wheels' true x more than 5 cm past the edge is "crossed", else "stopped at the
edge"; "fired" is the first sample with ``step_reflex`` set.

Run: ``.venv/bin/python scripts/measure_step_reflex.py`` (under a minute on 2 cores: 22
runs of 2.6-6.4 simulated seconds, two at a time).
"""

import math
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import diablo_drake as dd
from diablo_drake.control.modes import MODE

R = 0.0935  # m, the wheel radius (params.Geometry.wheel_radius_m)
START_X = 1.5  # m, the obstacle scenario's step (terrain.start_x_m)
LOG_S = 0.001
DROP_MPS = 0.02  # a fall of the true speed in one 1 ms sample that marks the impact
AFTER_S = 0.008
IMPACT = [(h, v) for h in (0.02, 0.03, 0.04, 0.06, 0.08) for v in (0.8, 1.0)]
OUTCOME = [(0.08, v) for v in (0.5, 0.6, 0.65, 0.7, 0.75, 0.8, 1.0)] \
    + [(0.06, v) for v in (0.5, 0.6, 0.7, 0.8, 1.0)]


def arrival_s(speed: float) -> float:
    """About when the wheels reach the edge: the command ramps from 0 at 0.2 s to
    ``speed`` at 1.7 s (0.75 s x speed travelled), then cruises (about 7 % slow)."""
    return 1.7 + (START_X - R - 0.75 * speed) / (0.93 * speed)


def run(height_m: float, speed: float, reflex: bool, duration_s: float) -> dict:
    import diablo_drake.diagram

    warnings.simplefilter("ignore")
    diablo_drake.diagram.LOG_PERIOD_S = LOG_S  # read when the loggers are built
    commands = [dict(t=0.0, speed_mps=0.0, yaw_rate_radps=0.0, leg_length_m=0.20,
                     pitch_rad=0.0, roll_rad=0.0, split_rad=0.0),
                dict(t=0.2, speed_mps=0.0), dict(t=1.7, speed_mps=speed)]
    overrides = {"commands": commands, "duration_s": duration_s,
                 "terrain": {"height_m": height_m, "start_x_m": START_X},
                 "modes": {"step_reflex": {"enabled": reflex}}}
    config = dd.load_config("obstacle", overrides, warn=False)
    result = dd.DiabloSimulation(config).run()
    cols = result.columns()
    keep = ("t", "x_m", "speed_mps", "est_speed_mps", "speed_cmd_mps", "step_reflex", "mode")
    return dict(height_m=height_m, speed=speed, reflex=reflex,
                far_x=config.terrain.start_x_m + config.terrain.length,
                fell=result.fell, fell_time_s=result.metrics["fell_time_s"],
                fell_reason=result.metrics["fell_reason"],
                cols={k: np.asarray(cols[k]) for k in keep})


def contact_index(cols: dict) -> int | None:
    """The last sample before the impact's speed drop (near the edge), or None."""
    near = cols["x_m"][:-1] > START_X - R - 0.05
    k = np.flatnonzero(near & (np.diff(cols["speed_mps"]) < -DROP_MPS))
    return int(k[0]) if len(k) else None


def impact_line(r: dict) -> str:
    c, h, v = r["cols"], r["height_m"], r["speed"]
    head = f"{100 * h:.0f} cm at {v:.1f} m/s:"
    k = contact_index(c)
    if k is None:
        return f"{head} no impact found in the run"
    j = int(np.argmin(np.abs(c["t"] - (c["t"][k] + AFTER_S))))
    before = float(np.mean(c["est_speed_mps"][k - 4:k + 1]))
    odo, cmd = float(c["est_speed_mps"][j]), float(c["speed_cmd_mps"][j])
    first_touch = START_X - math.sqrt(2 * R * h - h * h)
    return (f"{head} contact after t = {c['t'][k]:.3f} s (wheels at x = {c['x_m'][k]:.4f} m; "
            f"first touch by geometry {first_touch:.4f}); at t = {c['t'][j]:.3f} s the "
            f"odometry {odo:.3f} m/s against the command {cmd:.3f}: loss "
            f"{100 * (cmd - odo) / cmd:.0f} %; over the speed before ({before:.3f}) "
            f"{odo / before:.2f} (model 1 - h/R {1 - h / R:.2f})")


def outcome_line(r: dict) -> str:
    c, h, v = r["cols"], r["height_m"], r["speed"]
    head = f"{100 * h:.0f} cm at {v:.2f} m/s, reflex on:"
    fired = np.flatnonzero(c["step_reflex"] > 0.5)
    hop = (f"the reflex fired at t = {c['t'][fired[0]]:.3f} s, x = {c['x_m'][fired[0]]:.3f} m"
           if len(fired) else "the reflex did not fire")
    x_end = float(c["x_m"][-1])
    if r["fell"]:
        what = f"fell at {r['fell_time_s']:.2f} s ({r['fell_reason']})"
    elif x_end > START_X + 0.05:
        where = "past the far side" if x_end > r["far_x"] else "on the step"
        what = f"crossed (wheels {where}, x = {x_end:.2f} m)"
    else:
        what = f"stopped at the edge (x = {x_end:.3f} m)"
    balancing = "balancing" if round(float(c["mode"][-1])) == MODE["balance"] else "not balancing"
    return f"{head} {what}; {hop}; {balancing} at t = {c['t'][-1]:.2f} s"


def envelope_lines() -> list[str]:
    from diablo_drake.analysis import envelope_bounds as eb

    s = eb.summary()
    lo, hi = eb.STANDING_LEG_M, 0.26
    for _ in range(50):  # the continuous bound grows as the leg straightens
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if eb.standing_payload_bound("continuous", mid).payload_kg < 4.0 \
            else (lo, mid)
    return [
        f"standing payload at 0.20 m: {s['standing_payload_peak_kg']:.2f} kg at the peak "
        f"(17 N m), {s['standing_payload_continuous_kg']:.2f} kg at the continuous 9.6 N m "
        f"(the knee first; unloaded knee {s['unloaded_knee_nm']:.2f} N m, hip "
        f"{s['unloaded_hip_nm']:.2f} N m)",
        f"4 kg fits under the continuous bound from a leg length of {hi:.4f} m",
        f"yaw rate on the spot: {s['yaw_rate_no_load_radps']:.2f} rad/s at no load, "
        f"{s['yaw_rate_rated_torque_radps']:.2f} rad/s with each wheel keeping its rated "
        f"torque; at 3 rad/s each wheel keeps {s['wheel_torque_left_at_3radps_nm']:.1f} N m",
    ]


if __name__ == "__main__":
    t0 = time.perf_counter()
    jobs = [(h, v, False, arrival_s(v) + 0.3) for h, v in IMPACT] \
        + [(h, v, True, arrival_s(v) + 2.5) for h, v in OUTCOME]
    with ProcessPoolExecutor(2) as pool:
        futures = [pool.submit(run, *job) for job in jobs]
        for line in envelope_lines():
            print(line)
        results = [f.result() for f in futures]
    print("impact, reflex off (1 ms log, 8 ms after the contact):")
    for r in results[:len(IMPACT)]:
        print("  " + impact_line(r))
    print("outcome, reflex on (1 ms log):")
    for r in results[len(IMPACT):]:
        print("  " + outcome_line(r))
    print(f"wall time {time.perf_counter() - t0:.0f} s")
