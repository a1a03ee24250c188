"""How the thermal rows of `diablo-drake reproduce` move with the network's parameters:
docs/reproduction/thermal_sensitivity.png (and the numbers as JSON on stdout).

Runs the three thermal scenarios once (`payload-standing-34c`, `duty-cycle`,
`stand-0.10m`), then re-evaluates each row with one parameter of `robot.motor.thermal` swept
and the others at their defaults: the rating ambient (25-40 C), the limit (100-155 C), the
winding's and the housing's time constants. The network alone is re-run on the logged
losses: no further simulation.

    PYTHONPATH=. python scripts/thermal_sensitivity.py [--out PNG]
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import math
from pathlib import Path

import numpy as np

from diablo_drake.params import Motor
from diablo_drake.scenarios import thermal_claims as tc
from diablo_drake.scenarios.reproduce import run_one

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = {
    "rating_ambient_c": [25.0, 28.0, 31.0, 34.0, 37.0, 40.0],
    "limit_c": [100.0, 110.0, 120.0, 130.0, 140.0, 155.0],
    "winding_time_constant_s": [30.0, 45.0, 60.0, 90.0, 120.0],
    "housing_time_constant_s": [450.0, 600.0, 900.0, 1200.0, 1800.0],
}
LABELS = {"rating_ambient_c": "rating ambient (C)", "limit_c": "winding limit (C)",
          "winding_time_constant_s": "winding time constant (s)",
          "housing_time_constant_s": "housing time constant (s)"}


def rows(runs: dict, motor: Motor) -> dict:
    """The four thermal rows' values with ``motor``'s thermal parameters."""
    payload, duty, crouch = (runs[n].columns for n in
                             ("payload-standing-34c", "duty-cycle", "stand-0.10m"))

    def minutes(t):
        return math.inf if t is None else t / 60.0

    return {
        "payload_34c_time_to_limit_min": minutes(tc.duty_estimate(
            "payload-standing-34c", payload, 3.0, 6.0, motor=motor)["time_to_limit_s"]),
        "payload_34c_leg_length_m": tc.shortest_continuous_leg_m(payload, motor=motor),
        "duty_3h_34c_peak_c": tc.duty_estimate("duty-cycle", duty, 1.0,
                                               motor=motor)["peak_winding_c"],
        "duty_limit_c": motor.thermal.limit_c,
        "stand_010m_time_to_limit_min": minutes(tc.duty_estimate(
            "stand-0.10m", crouch, 1.0, motor=motor)["time_to_limit_s"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs/reproduction/thermal_sensitivity.png"))
    args = parser.parse_args()
    runs = {n: run_one(n) for n in ("payload-standing-34c", "duty-cycle", "stand-0.10m")}
    base = Motor()
    table = {"defaults": rows(runs, base)}
    for name, values in SWEEPS.items():
        table[name] = [dict(value=v, **rows(runs, dc.replace(
            base, thermal=dc.replace(base.thermal, **{name: v})))) for v in values]
    print(json.dumps(table, indent=1, default=str))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = (("payload_34c_time_to_limit_min", "4 kg at 0.20 m, 34 C:\ntime to limit (min)"),
            ("payload_34c_leg_length_m", "4 kg, 34 C: shortest\ncontinuous leg (m)"),
            ("duty_3h_34c_peak_c", "duty cycle 3 h, 34 C:\npeak winding (C)"),
            ("stand_010m_time_to_limit_min", "0.10 m, 25 C:\ntime to limit (min)"))
    fig, axes = plt.subplots(len(keys), len(SWEEPS), figsize=(11, 8), sharex="col",
                             constrained_layout=True)
    for j, (name, values) in enumerate(SWEEPS.items()):
        for i, (key, label) in enumerate(keys):
            ax = axes[i, j]
            y = np.array([r[key] for r in table[name]], float)
            ax.plot(values, np.where(np.isfinite(y), y, np.nan), "o-", lw=1)
            if key == "duty_3h_34c_peak_c":
                ax.plot(values, [r["duty_limit_c"] for r in table[name]], "k--", lw=0.8,
                        label="limit")
                ax.legend(fontsize=6)
            for v, yy in zip(values, y, strict=True):
                if not np.isfinite(yy):  # never reaches the limit / no leg holds
                    ax.annotate("never" if "min" in key else "none", (v, 0), fontsize=6,
                                xycoords=("data", "axes fraction"), ha="center", va="bottom")
            ax.axvline(getattr(base.thermal, name), color="0.4", lw=0.8, ls=":")
            ax.ticklabel_format(axis="y", useOffset=False)
            finite = y[np.isfinite(y)]
            if finite.size and np.ptp(finite) < 1e-3 * abs(finite.mean()):  # flat: say so
                ax.set_ylim(0.9 * finite.mean(), 1.1 * finite.mean())
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
            if j == 0:
                ax.set_ylabel(label, fontsize=7)
            if i == len(keys) - 1:
                ax.set_xlabel(LABELS[name], fontsize=8)
    fig.suptitle("Thermal rows against the network's parameters (dotted: the default)",
                 fontsize=9)
    fig.savefig(args.out, dpi=80)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
