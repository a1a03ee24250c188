"""The 3D closed loop as an input-output model: command -> speed Bode plot, and its step
response against the nonlinear simulation.

``DiabloSimulation.linearize(inputs=[...], outputs=[...])`` linearises the whole diagram (plant,
sensors, estimator, five controllers, mixer, motors) at standing balance with named inputs
and outputs; ``to_control()`` gives a python-control ``StateSpace`` of it with the neutral
modes deflated (positions, heading, offsets: the speed does not see them). The nonlinear
response is the simulation build's, a small step on its exported command minus the same run
without the step; the speed shaper is off (it is jerk-limited, nonlinear even for small
steps). Writes out/closed_loop_bode.png.

    python examples/closed_loop_bode.py [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from diablo_drake import DiabloSimulation, command_vector, load_config

STEP_MPS = 0.05


def nonlinear_step(config, settle_s: float, duration_s: float, amplitude: float):
    """(times from the step, true speed) of the simulation build, the step on the command."""
    sim = DiabloSimulation(config, export_command=True)
    port = sim.command_port()
    port.FixValue(sim.context, command_vector(leg_length_m=config.initial.leg_length_m))
    sim.run(settle_s)
    t0 = sim.context.get_time()
    port.FixValue(sim.context, command_vector(leg_length_m=config.initial.leg_length_m,
                                              speed_mps=amplitude))
    result = sim.run(duration_s)
    keep = result.times >= t0 - 1e-9
    return result.times[keep] - t0, result.truth["speed"][keep]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter settle and step")
    args = parser.parse_args(argv)
    import control
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settle, duration = (1.5, 1.5) if args.quick else (3.0, 3.0)
    config = load_config("balance", overrides={
        "controllers": {"speed_shaping": {"enabled": False}}, "sensors": {"noise": False},
        "initial": {"pendulum_rad": 0.0}})
    analysis = DiabloSimulation(config).linearize(
        settle_s=settle, inputs=["command.speed"], outputs=["speed", "pitch"])
    sys = analysis.to_control()  # deflated: the neutral modes the outputs do not see
    print(f"{analysis!r}")
    print(f"python-control: {sys.nstates} states (of {len(analysis.state_names)}), inputs "
          f"{sys.input_labels}, outputs {sys.output_labels}, dt {sys.dt} s")
    speed = sys[0, 0]  # command.speed -> speed
    print(f"command -> speed DC gain {float(np.real(speed.dcgain())):.4f}")

    w = np.logspace(-1, np.log10(np.pi / sys.dt), 400)
    response = control.frequency_response(speed, w)
    mag, phase = np.squeeze(response.magnitude), np.unwrap(np.squeeze(response.phase))
    bandwidth = w[np.argmax(mag < mag[0] / np.sqrt(2))]
    print(f"command -> speed bandwidth (-3 dB) {bandwidth:.2f} rad/s")

    t_lin, y_lin = analysis.step_response("command.speed", duration, STEP_MPS)
    t, stepped = nonlinear_step(config, settle, duration, STEP_MPS)
    _, still = nonlinear_step(config, settle, duration, 0.0)
    nonlinear = stepped - still
    linear = np.interp(t, t_lin, y_lin["speed"])
    error = np.abs(nonlinear - linear).max() / np.abs(linear).max()
    print(f"step {STEP_MPS} m/s: linear vs nonlinear speed, max |difference| {error:.1%} of "
          "the peak")

    fig, (ax_mag, ax_phase, ax_step) = plt.subplots(3, 1, figsize=(7, 9))
    ax_mag.semilogx(w, 20 * np.log10(mag))
    ax_mag.set_ylabel("|speed / command| (dB)")
    ax_mag.set_title("3D closed loop, command.speed -> true speed (standing, 0.20 m)")
    ax_phase.semilogx(w, np.degrees(phase))
    ax_phase.set_ylabel("phase (deg)")
    ax_phase.set_xlabel("frequency (rad/s)")
    for ax in (ax_mag, ax_phase):
        ax.grid(True, which="both", alpha=0.3)
    ax_step.plot(t, nonlinear, label="nonlinear diagram (simulation build)")
    ax_step.plot(t_lin, y_lin["speed"], "--", label="linear model")
    ax_step.set_xlabel(f"time after a {STEP_MPS} m/s speed command step (s)")
    ax_step.set_ylabel("speed (m/s)")
    ax_step.legend()
    ax_step.grid(True, alpha=0.3)
    fig.tight_layout()
    out = Path("out") / "closed_loop_bode.png"
    out.parent.mkdir(exist_ok=True)
    fig.savefig(out, dpi=100)
    print(f"wrote plot: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
