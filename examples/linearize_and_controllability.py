"""Linearise DIABLO two ways and check controllability.

1. The paper's 2D design model (wheel + rod + head, ``PlanarDiablo``) with Drake's own
   tools: ``Linearize`` about the trim, ``IsControllable`` / ``ControllabilityMatrix``,
   ``LinearQuadraticRegulator`` (continuous) and ``DiscreteTimeLinearQuadraticRegulator``
   on its zero-order-hold discretisation, compared with the gain that
   ``diablo_drake.control.design`` designs for the controller.
2. The whole 3D closed loop (plant, sensors, estimator, five controllers, mixer), through
   ``DiabloSimulation.linearize()`` and ``.controllability()``.

    python examples/linearize_and_controllability.py [--leg-length 0.2] [--quick]
"""

from __future__ import annotations

import argparse

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.controllers import (
    DiscreteTimeLinearQuadraticRegulator,
    LinearQuadraticRegulator,
)
from pydrake.systems.primitives import (
    ControllabilityMatrix,
    IsControllable,
    Linearize,
    LinearSystem,
)

from diablo_drake import DiabloSimulation, load_config
from diablo_drake.control import design
from diablo_drake.model import planar
from diablo_drake.params import DiabloParams


def planar_design(leg_length_m: float) -> dict:
    """The 2D model at a leg length, linearised and LQR-designed with Drake."""
    p = planar.lumped_parameters(leg_length_m)
    trim = planar.trim(p)
    system = planar.PlanarDiablo(p)
    context = system.CreateDefaultContext()
    context.SetContinuousState(np.concatenate([trim.q, np.zeros(3)]))
    system.get_input_port().FixValue(context, trim.u)
    lin = Linearize(system, context)  # AutoDiff through the nonlinear model
    A6, B6, _ = planar.linearize_first_order(p)  # the package's closed-form-ish version
    print(f"2D model at L = {leg_length_m:.3f} m: trim rod angle {trim.q[1]:+.4f} rad, "
          f"hip torque {trim.u[0]:+.3f} N m")
    print(f"  Linearize: A {lin.A().shape}, B {lin.B().shape}; "
          f"max |A - A_package| = {np.abs(lin.A() - A6).max():.1e}, "
          f"max |B - B_package| = {np.abs(lin.B() - B6).max():.1e}")
    rank6 = np.linalg.matrix_rank(ControllabilityMatrix(lin))
    print(f"  IsControllable: {IsControllable(lin)} (controllability matrix rank {rank6} of 6)")
    print(f"  open-loop poles (rad/s): {_fmt(np.linalg.eigvals(lin.A()))}")

    # The balance design's state adds int(pitch error) and int(x error): 8 states.
    A = np.zeros((8, 8))
    A[:6, :6] = lin.A()
    A[6, 0] = A[7, 2] = 1.0
    B = np.vstack([lin.B(), np.zeros((2, 2))])
    b = DiabloParams().balance
    Q, R = np.diag(b.Q_diag), np.diag(b.R_diag)
    K_cont, _ = LinearQuadraticRegulator(A, B, Q, R)
    augmented = LinearSystem(A, B, np.eye(8), np.zeros((8, 2)))
    discrete = DiscreteTimeApproximation(augmented, b.dt_s)  # zero-order hold
    K_disc, _ = DiscreteTimeLinearQuadraticRegulator(discrete.A(), discrete.B(), Q, R)
    ours = design.design_balance(leg_length_m)
    scale = np.abs(ours.K).max()
    closed = np.linalg.eigvals(discrete.A() - discrete.B() @ K_disc)
    print(f"  augmented (8 states) controllable: {IsControllable(discrete)}")
    print(f"  discrete LQR at {1e3 * b.dt_s:g} ms vs design.design_balance: max |dK| / max|K| "
          f"= {np.abs(K_disc - ours.K).max() / scale:.1e}")
    print(f"  continuous LQR vs the discrete one: max |dK| / max|K| "
          f"= {np.abs(K_cont - K_disc).max() / scale:.1e}")
    print(f"  closed-loop spectral radius (discrete): {np.abs(closed).max():.6f}")
    with np.printoptions(precision=2, suppress=True, linewidth=110):
        print("  K (rows tau_H, tau_w; columns " + ", ".join(design.STATE_NAMES) + "):")
        print("   " + str(K_disc).replace("\n", "\n   "))
    return {"K": K_disc, "K_design": ours.K, "controllable": IsControllable(lin)}


def closed_loop_3d(leg_length_m: float, settle_s: float) -> None:
    """The 3D diagram's closed loop, linearised at its balancing fixed point."""
    config = load_config("balance", overrides={"initial": {"leg_length_m": leg_length_m}})
    sim = DiabloSimulation(config)
    analysis = sim.linearize(settle_s=settle_s)
    print(f"3D closed loop at L = {leg_length_m:.3f} m: {analysis!r}")
    print(f"  Phi {analysis.Phi.shape}; stable: {analysis.stable}")
    print("  slowest modes (continuous, rad/s):")
    for mode in analysis.modal.modes[:4]:
        s = mode.continuous
        print(f"    {s.real:+8.3f} {s.imag:+8.3f}j  {mode.label}")
    print(f"  neutral modes ({len(analysis.neutral_modes)}), e.g.:")
    for mode in analysis.neutral_modes[:3]:
        print(f"    {mode.label} - {mode.reason}")
    plant = sim.controllability(settle_s=settle_s)
    print(f"  plant controllability: rank {plant.rank} of the {plant.reduced_dimension} "
          f"states left after removing the fast ones ({plant.A.shape[0]} in all)")
    groups = sorted({u["group"] for u in plant.uncontrollable})
    print(f"  uncontrollable: {len(plant.uncontrollable)} modes, groups {groups}")


def _fmt(values) -> str:
    values = sorted(values, key=lambda z: (z.real, z.imag))
    return ", ".join(f"{z.real:+.2f}" + (f"{z.imag:+.2f}j" if abs(z.imag) > 1e-9 else "")
                     for z in values)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--leg-length", type=float, default=0.20, help="m (default 0.20)")
    parser.add_argument("--quick", action="store_true", help="a shorter settle for 3D")
    args = parser.parse_args(argv)
    out = planar_design(args.leg_length)
    print()
    closed_loop_3d(args.leg_length, settle_s=1.5 if args.quick else 3.0)
    return 0 if out["controllable"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
