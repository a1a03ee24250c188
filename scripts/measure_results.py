"""Re-measure two figures of docs/results.md that no subcommand prints:

* ``recovery``: when the robot balances again after standing up (the mode log);
* ``obstacle-jump``: which jump-request times cross the 8 cm step (seed 0);
* ``balance`` over 60 s, seeds 0..2: the heading drift (rad/min) with the gyro's z bias
  refined, and the split PD's static gain without its gravity feed-forward (the design);
* close calls: a commanded stop at once (from 1.5 m/s without the speed shaper, from 1.5 and
  2 m/s with it: the rods' peak lean and the overshoot), and a 120 N sideways push (the
  hip and knee torques against the 17 N m stall).

Run: ``.venv/bin/python scripts/measure_results.py`` (about a minute on 2 cores).
"""

import warnings

import numpy as np

import diablo_drake as dd
from diablo_drake.control.modes import MODE

START = dict(t=0.0, speed_mps=0.0, yaw_rate_radps=0.0, leg_length_m=0.20, pitch_rad=0.0,
             roll_rad=0.0, split_rad=0.0)


def recovery_time() -> float | None:
    cols = dd.DiabloSimulation("recovery").run().columns()
    t, mode = cols["t"], cols["mode"]
    stood = np.flatnonzero(mode == MODE["stand_up"])
    if not len(stood):
        return None
    back = np.flatnonzero((mode == MODE["balance"]) & (t > t[stood[-1]]))
    return float(t[back[0]]) if len(back) else None


def crosses(jump_t: float) -> bool:
    """The obstacle-jump scenario with the jump asked at ``jump_t`` (>= 1.0 s)."""
    commands = [START, dict(t=0.2, speed_mps=0.0), dict(t=1.0, speed_mps=1.0)]
    if jump_t == 1.0:
        commands[-1] = dict(commands[-1], mode="jump")
    else:
        commands.append(dict(t=jump_t, mode="jump"))
    config = dd.load_config("obstacle-jump", {"commands": commands}, warn=False)
    return not dd.DiabloSimulation(config).run().fell


def stop(v0: float, shaped: bool) -> tuple[float, float]:
    """(the rods' peak |lean| after the stop, the overshoot m) of a stop at once from v0."""
    from diablo_drake.scenarios.stop import stop_margins, stop_scenario

    return stop_margins(dd.DiabloSimulation(stop_scenario(v0, shaped)).run())


def side_push(force_n: float = 120.0) -> float:
    """The largest |hip or knee torque| (N m) under a 0.1 s sideways push on the head."""
    config = dd.load_config("balance", {
        "duration_s": 3.0, "pushes": [{"t": 1.0, "duration_s": 0.1,
                                       "force_n": [0.0, force_n, 0.0]}]}, warn=False)
    return dd.DiabloSimulation(config).run().metrics["max_abs_joint_torque_nm"]


if __name__ == "__main__":
    warnings.simplefilter("ignore")
    print(f"recovery: balancing again at {recovery_time()} s")
    for jump_t in (1.02, 1.03, 1.04, 1.05, 1.06, 1.07, 1.08, 1.09, 1.10):
        print(f"obstacle-jump, jump asked at {jump_t:.2f} s: "
              f"{'crosses' if crosses(jump_t) else 'falls'}")
    for v0, shaped in ((1.5, False), (1.5, True), (2.0, True)):
        peak, overshoot = stop(v0, shaped)
        print(f"stop at once from {v0} m/s, speed shaper {'on' if shaped else 'off'}: rods "
              f"peak {peak:.3f} rad (trip 0.8), overshoot {overshoot:.2f} m")
    print(f"120 N sideways push: largest hip/knee torque {side_push():.2f} N m (stall 17)")
    from diablo_drake.control.antisymmetric import design_antisymmetric

    d = design_antisymmetric(0.20)
    print(f"split PD at 0.20 m: static gain {d.split_kp / (d.split_kp + d.split_kg):.2f} "
          f"without the feed-forward, kg {d.split_kg:.1f} N m/rad")
    for seed in (0, 1, 2):
        config = dd.load_config("balance", {"seed": seed, "duration_s": 60.0}, warn=False)
        drift = dd.DiabloSimulation(config).run().metrics["heading_drift_radpm"]
        print(f"balance 60 s, seed {seed}: heading drift {drift:+.4f} rad/min")
