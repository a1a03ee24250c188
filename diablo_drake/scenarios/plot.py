"""The ``--plot`` figure, in the spirit of the paper's Figs. 7-8: head pitch (true,
estimated, command), rod angle per leg, forward speed against its command, wheel torques
against the motors' 17 N m limit, and the legs (length per side, roll, split)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from diablo_drake.signals import ACTUATORS, COMMAND, ESTIMATE


def _has_display() -> bool:
    if sys.platform != "linux":  # macOS, Windows: a GUI backend can always start
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _needs_agg() -> bool:
    """No display, and no backend chosen yet (``MPLBACKEND``, ``matplotlib.use``, a
    matplotlibrc) or an interactive one that cannot start. A chosen non-interactive
    backend (a notebook's inline one, svg, pdf) is left alone."""
    import matplotlib

    if _has_display():
        return False
    get = getattr(matplotlib.rcParams, "_get_backend_or_none", None)
    chosen = get() if get is not None else None
    if chosen is None:
        return True
    try:
        from matplotlib.backends import BackendFilter, backend_registry

        interactive = backend_registry.list_builtin(BackendFilter.INTERACTIVE)
    except ImportError:  # matplotlib < 3.9
        from matplotlib.rcsetup import interactive_bk as interactive
    return chosen.lower() in {name.lower() for name in interactive}


#: pyplot was first imported by :func:`plot_result` (not by its caller): nobody shows its
#: figures, so the written ones are closed.
_own_pyplot = False


def plot_result(result, path: str | Path | None = None):
    """The figure of a :class:`~diablo_drake.simulation.SimulationResult`, written to
    ``path`` when one is given; returns the ``matplotlib.figure.Figure``.

    The backend is left alone when pyplot is already imported (a notebook's inline
    figures keep working); only a process that has not imported pyplot yet and has no
    display gets Agg (unless it chose a non-interactive backend itself). The figure stays open in
    pyplot (for the notebook or ``plt.show()``), except a written one when pyplot was
    imported by this function rather than by the caller (a script, the CLI).
    """
    global _own_pyplot
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        _own_pyplot = True
        if _needs_agg():
            matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from diablo_drake.params import DiabloParams

    limit = DiabloParams().motor.stall_torque_nm
    t = result.times
    truth = result.truth
    est = result.logs["estimate"].data
    cmd = result.logs["command"].data
    tau = result.logs["torque"].data
    m = result.metrics

    fig, axes = plt.subplots(5, 1, figsize=(9, 13), sharex=True, constrained_layout=True)
    state = (f"fell at {m['fell_time_s']:.2f} s" if m["fell"] else "did not fall")
    rtf = m.get("realtime_factor")
    speed = "" if rtf is None else f"; {rtf:.2f}x real time"
    fig.suptitle(f"DIABLO scenario '{m['scenario']}' ({state}{speed})")

    ax = axes[0]
    ax.plot(t, truth["pitch"], label="true", color="C0")
    ax.plot(t, est[ESTIMATE["pitch"]], label="estimated", color="C1", lw=0.8, alpha=0.8)
    ax.plot(t, cmd[COMMAND["pitch"]], label="command", color="k", ls="--", lw=1)
    ax.set_ylabel("head pitch (rad)")
    ax.set_title("Head pitch")

    ax = axes[1]
    ax.plot(t, truth["pendulum_left"], label="left, true", color="C0")
    ax.plot(t, truth["pendulum_right"], label="right, true", color="C2")
    ax.plot(t, est[ESTIMATE["pendulum"]], label="estimated (mean)", color="C1", lw=0.8,
            alpha=0.8)
    ax.set_ylabel("rod angle (rad)")
    ax.set_title("Pendulum (rod) angle, + = hips ahead of the wheels")

    ax = axes[2]
    ax.plot(t, truth["speed"], label="true (wheel-axle midpoint)", color="C0")
    ax.plot(t, est[ESTIMATE["speed"]], label="estimated", color="C1", lw=0.8, alpha=0.8)
    ax.plot(t, cmd[COMMAND["speed"]], label="command", color="k", ls="--", lw=1)
    ax.set_ylabel("forward speed (m/s)")
    ax.set_title("Speed")

    ax = axes[3]
    for name, color in (("left_wheel", "C0"), ("right_wheel", "C2")):
        ax.plot(t, tau[ACTUATORS[name]], label=name.replace("_", " "), color=color, lw=0.8)
    for sign in (1, -1):
        ax.axhline(sign * limit, color="r", ls=":", lw=1,
                   label=f"±{limit:g} N m limit" if sign > 0 else None)
    ax.set_ylabel("torque (N m)")
    ax.set_ylim(-1.15 * limit, 1.15 * limit)
    ax.set_title("Wheel motor torques")

    ax = axes[4]
    ax.plot(t, truth["leg_length_left"], label="leg length left", color="C0")
    ax.plot(t, truth["leg_length_right"], label="leg length right", color="C2")
    ax.plot(t, cmd[COMMAND["leg_length"]], label="leg length command", color="k", ls="--",
            lw=1)
    ax.set_ylabel("leg length (m)")
    ax.set_xlabel("time (s)")
    ax.set_title("Legs")
    right = ax.twinx()
    right.plot(t, truth["roll"], label="roll", color="C4", lw=0.8)
    right.plot(t, truth["split"], label="split (right - left rod)", color="C5", lw=0.8)
    right.set_ylabel("roll, split (rad)")
    lines = ax.get_legend_handles_labels()
    more = right.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="upper right", fontsize=8, ncol=2)

    for ax in axes[:4]:
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if m["fell"] and m["fell_time_s"] is not None:
            ax.axvline(m["fell_time_s"], color="r", lw=1, alpha=0.5)
    axes[-1].set_xlim(float(np.min(t)), float(np.max(t)))
    if path is not None:
        fig.savefig(path, dpi=110)
        if _own_pyplot:
            plt.close(fig)
    return fig
