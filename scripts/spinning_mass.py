"""How the wheel motor's spinning share moves the design and the main rows
(:mod:`diablo_drake.model.wheel_rotor`, ``robot.wheel.spinning_mass_fraction``).

For each fraction f: the 2D model at 0.20 m lumped from the split plant (the wheels' mass and
spin inertia, the leg's mass with the stators, its open-loop fall rate), the LQR designed
on it (K's pitch and pendulum gains on the wheel torque, the balance's closed-loop poles as
continuous rates), the nominal controller's gain (the maker's lumped wheel, what the
controllers use) on that model (its poles), and ``balance``, ``straight-2ms``,
``obstacle`` and ``jump`` run with the split plant and the nominal controller.

Run: ``.venv/bin/python scripts/spinning_mass.py`` (16 runs); prints a Markdown table.
"""

import sys
import warnings

import numpy as np

FRACTIONS = (0.4, 0.6, 0.8, 1.0)
ROWS = {"balance": ("max_abs_pitch_rad", "max_abs_pendulum_rad"),
        "straight-2ms": ("speed_rmse_mps", "max_abs_pendulum_rad"),
        "obstacle": ("max_abs_pendulum_rad", "max_wheel_clearance_m"),
        "jump": ("max_wheel_clearance_m", "max_abs_pitch_rad")}


def design(fraction: float, K_nominal=None):
    from diablo_drake.control import design as ds
    from diablo_drake.model.lumped import lumped_planar_parameters
    from diablo_drake.model.planar import PlanarParameters
    from diablo_drake.params import DiabloParams

    b = DiabloParams().balance
    p = PlanarParameters(**lumped_planar_parameters(0.2, spinning_mass_fraction=fraction))
    A, B, _ = ds.balance_state_space(p)
    Ad, Bd = ds.discretize_zoh(A, B, b.dt_s)
    K, _ = ds.dlqr(Ad, Bd, np.diag(b.Q_diag), np.diag(b.R_diag))

    def poles(gain):  # the balance's poles as continuous rates (1/s): the pitch-pendulum
        # pair and the next one, past the two integrators' -0.5 (unmoved by f)
        rates = np.log(np.linalg.eigvals(Ad - Bd @ gain).astype(complex)) / b.dt_s
        rates = sorted(rates, key=lambda z: -z.real)[2:5]
        pair = next(z for z in rates if z.imag > 0)
        real = next(z for z in rates if abs(z.imag) < 1e-9)
        return f"{real.real:.2f}, {pair.real:.2f} +- {pair.imag:.2f}j"

    fall = float(np.max(np.linalg.eigvals(A).real))  # the open loop's fall rate
    return p, K, fall, poles(K), (poles(K_nominal) if K_nominal is not None else None)


def main() -> int:
    from diablo_drake.config import load_config
    from diablo_drake.simulation import DiabloSimulation

    warnings.simplefilter("ignore")
    K_nominal = design(1.0)[1]
    header = ["f", "I_wheel (kg m^2)", "m_wheel (kg)", "open-loop fall rate (1/s)",
              "K wheel<-pitch", "K wheel<-pendulum", "poles, own K (1/s)",
              "poles, nominal K (1/s)"]
    header += [f"{name}: {key}" for name, keys in ROWS.items() for key in keys]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for f in FRACTIONS:
        p, K, fall, own, nominal = design(f, K_nominal)
        cells = [f"{f:g}", f"{p.I_wheel:.4f}", f"{p.m_wheel:.2f}", f"{fall:.2f}",
                 f"{K[1, 0]:.1f}", f"{K[1, 1]:.1f}", own, nominal]
        for name, keys in ROWS.items():
            config = load_config(name, {"robot": {"wheel": {"spinning_mass_fraction": f}}},
                                 warn=False)
            m = DiabloSimulation(config).run().metrics
            cells += ["fell" if m["fell"] else f"{m[k]:.3f}" for k in keys]
            print(f"  f={f:g} {name} done", file=sys.stderr, flush=True)
        print("| " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
