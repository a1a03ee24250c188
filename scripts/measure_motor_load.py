"""The energy and heat table of docs/results.md ("What a run costs the motors"): each
scenario run once (noise on), its motor-load metrics (scenarios/motor_load.py) as a
markdown table on stdout, and the duty cycle's losses repeated for 3 h.

    PYTHONPATH=. python scripts/measure_motor_load.py [SCENARIO ...]
"""

from __future__ import annotations

import sys

from diablo_drake.scenarios import thermal_claims as tc
from diablo_drake.scenarios.reproduce import run_one

DEFAULT = ("balance", "straight-2ms", "crawl-80kg", "duty-cycle")


def main(names) -> None:
    print("| scenario | ambient (C) | run (s) | distance (m) | energy (J) | copper share | "
          "energy per m (J/m) | mean bus current, all six (A) | largest motor's mean bus "
          "current (A, rated 12) | hottest winding (C) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        run = run_one(name)
        m = run.metrics
        per_m = "n/a (under 0.5 m)" if m["energy_per_m_j"] is None \
            else f"{m['energy_per_m_j']:.0f}"
        print(f"| `{name}` | {m['ambient_c']:.0f} | {m['simulated_s']:.1f} | "
              f"{m['distance_m']:.2f} | {m['electrical_energy_j']:.0f} | "
              f"{m['copper_loss_j'] / m['electrical_energy_j']:.0%} | {per_m} | "
              f"{m['mean_bus_current_a']:.2f} | {m['max_motor_mean_bus_current_a']:.2f} | "
              f"{m['max_winding_c_any']:.2f} |", flush=True)
        if name == "duty-cycle":
            d = tc.duty_estimate(name, run.columns, 1.0)
            print(f"<!-- duty cycle repeated 3 h: peak {d['peak_winding_c']:.1f} C "
                  f"({d['hottest']}), limit {d['limit_c']:.0f} C, time to limit "
                  f"{d['time_to_limit_s']}, per motor {d['per_motor']} -->", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or DEFAULT)
