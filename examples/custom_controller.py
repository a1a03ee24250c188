"""Replace the balance law by your own, through the controller's registration, and compare.

Written with the documented names only (``docs/custom-controller.md``): a law subclasses
``diablo_drake.ControlLaw`` (``dt_s``, ``output_name``, ``output_fields``,
``memory_fields`` and ``step(estimate, command, memory) -> (output, memory)``), reads the
``ESTIMATE`` and ``COMMAND`` fields by name, and is registered with a ``ControllerSpec``
(``make_law``, what its output drives). The stack wraps it as a held, AutoDiff-capable
Drake system, so a custom law is simulated *and* linearised like the built-in one.

Here: a fixed-gain LQR (one design at the standing leg length, no gain schedule, no
acceleration feed-forward), designed with ``diablo_drake.balance_design`` with the default
Q and with the speed error weighted 16x harder. The three (the built-in law first) run the
same drive (stand, then ramp to 0.5 m/s) and their speed tracking and the 3D closed loop's
spectral radius are compared: the re-weighted Q tracks better than the default Q, and the
built-in law, which leans into the ramp (acceleration feed-forward), better than both.

    python examples/custom_controller.py [--duration 4] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import functools
import warnings
from typing import ClassVar

import numpy as np

from diablo_drake import (
    COMMAND,
    ESTIMATE,
    ControlLaw,
    ControllerSpec,
    DiabloSimulation,
    balance_design,
    default_controllers,
    load_config,
)
from diablo_drake.control import Coordinate, as_array, clamp, value_of

E = ESTIMATE.i  # names -> indices of the estimate the law reads
C = COMMAND.i


@dc.dataclass(frozen=True)
class FixedGainLQR(ControlLaw):
    """u = u_trim + K (X_d - X) on the design model's 8 states, one K for all leg lengths.

    Memory: int(pitch - pitch_d), int(x - x_d) and the position reference x_d, which
    integrates the speed command. Written with ``clamp``/``as_array``/``value_of`` so that
    it also runs on AutoDiffXd (``DiabloSimulation.linearize``)."""

    K: np.ndarray  # (2, 8), columns in diablo_drake.control.BALANCE_STATE order
    theta_trim: float  # rod lean that puts the CoM over the wheels, rad
    tau_H_trim: float  # hip torque that holds the head level, N m
    dt_s: float
    max_torque_nm: float = 34.0  # two motors at stall
    max_position_error_m: float = 0.3
    output_name: ClassVar[str] = "torque"
    output_fields: ClassVar[tuple] = ("tau_H", "tau_w")
    memory_fields: ClassVar[tuple] = ("int_pitch", "int_x", "x_d")
    # Optional, for the closed-loop analysis: x_d is read only as x_d - x, so shifting
    # both is a neutral mode (the robot's position along flat ground).
    coordinates: ClassVar[dict] = {"x_d": Coordinate("x reference", 1, reference_of="x")}

    def step(self, estimate, command, memory):
        e, c, dt = estimate, command, self.dt_s
        int_pitch, int_x, x_d = memory
        lim = self.max_position_error_m
        error = as_array([
            c[C["pitch"]] - e[E["pitch"]],
            self.theta_trim - e[E["pendulum"]],
            clamp(x_d - e[E["x"]], -lim, lim),
            -e[E["pitch_rate"]],
            -e[E["pendulum_rate"]],
            c[C["speed"]] - e[E["speed"]],
            -int_pitch,
            -int_x,
        ])
        u = self.K @ error + np.array([self.tau_H_trim, 0.0])
        u = [clamp(ui, -self.max_torque_nm, self.max_torque_nm) for ui in u]
        int_pitch = clamp(int_pitch - dt * error[0], -0.5, 0.5)
        int_x = clamp(int_x - dt * error[2], -0.5, 0.5)
        if value_of(c[C["hold"]]) > 0.5:  # another mode drives the motors: start afresh
            return u, [0.0 * int_pitch, 0.0 * int_x, e[E["x"]]]
        x = value_of(e[E["x"]])
        x_d = clamp(x_d + dt * c[C["speed"]], x - lim, x + lim)
        return u, [int_pitch, int_x, x_d]


def make_fixed_gain_lqr(config, speed_weight: float = 16.0) -> FixedGainLQR:
    """The law for a config: re-weighted Q, designed at the standing leg length."""
    Q = np.diag(config.controllers.balance.Q_diag)
    Q[5, 5] *= speed_weight  # the speed error
    gains = balance_design(config, 0.20, Q=Q)
    return FixedGainLQR(K=gains.K, theta_trim=gains.theta_trim_rad,
                        tau_H_trim=gains.tau_H_trim_nm, dt_s=gains.dt_s)


def drive_config(duration_s: float):
    return load_config("balance", overrides={
        "name": "drive", "duration_s": duration_s,
        "initial": {"pendulum_rad": 0.0},
        "commands": [{"t": 0.0, "speed_mps": 0.0, "leg_length_m": 0.2},
                     {"t": 0.5, "speed_mps": 0.0}, {"t": 1.5, "speed_mps": 0.5}]})


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=4.0, help="seconds (default 4)")
    parser.add_argument("--quick", action="store_true", help="a 2.5 s run, no linearisation")
    args = parser.parse_args(argv)
    duration = 2.5 if args.quick else args.duration
    config = drive_config(duration)

    runs = {"built-in (scheduled LQR)": None}
    for label, weight in (("fixed-gain, default Q", 1.0), ("fixed-gain, speed x16", 16.0)):
        specs = default_controllers()  # name -> ControllerSpec; replace the balance entry
        # the law drives what the built-in balance law drives ([tau_H, tau_w] into the
        # rods and wheels); drives={...} would declare a map of its own
        specs["balance"] = ControllerSpec(
            functools.partial(make_fixed_gain_lqr, speed_weight=weight),
            mixer_input="balance_torque")
        runs[label] = specs
    print(f"drive: stand, ramp 0 -> 0.5 m/s over 0.5 .. 1.5 s, hold; {duration:g} s")
    print(f"{'controller':26s} {'fell':>5s} {'speed rmse':>11s} {'max |pitch|':>12s} "
          f"{'max |rod|':>10s} {'spectral r.':>12s}")
    results = {}
    for name, controllers in runs.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sim = DiabloSimulation(config, controllers=controllers)
        law = sim.built.systems["balance"].law
        result = sim.run()
        radius = "-" if args.quick else f"{sim.linearize(settle_s=2.0).spectral_radius:.6f}"
        m = result.metrics
        results[name] = m
        print(f"{name:26s} {m['fell']!s:>5s} {m['speed_rmse_mps']:9.4f} m/s "
              f"{m['max_abs_pitch_rad']:8.4f} rad {m['max_abs_pendulum_rad']:6.3f} rad "
              f"{radius:>12s}   ({type(law).__name__})")
    builtin, plain, weighted = results.values()
    print(f"custom laws balanced: {not plain['fell'] and not weighted['fell']}; re-weighting "
          f"Q changed the speed rmse by "
          f"{weighted['speed_rmse_mps'] - plain['speed_rmse_mps']:+.4f} m/s; the built-in law "
          f"tracks best ({builtin['speed_rmse_mps']:.4f} m/s)")
    return 1 if any(m["fell"] for m in results.values()) else 0


if __name__ == "__main__":
    raise SystemExit(main())
