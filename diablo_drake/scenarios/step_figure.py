"""The step reflex's figure: the robot's height and its wheels' speed at the edge, and when
the reflex fired (``obstacle``'s run; ``columns`` as ``SimulationResult.columns()``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _edge_window(columns, before_s=0.4, after_s=1.2):
    """From before the reflex fired (or the run's start) to after it."""
    t = columns["t"]
    fired = np.asarray(columns.get("step_reflex", np.zeros_like(t))) > 0.5
    if not fired.any():
        return np.ones_like(t, bool), None
    t_fire = float(t[np.argmax(fired)])
    return (t >= t_fire - before_s) & (t <= t_fire + after_s), t_fire


def plot_step_reflex(columns: dict, path) -> Path:
    """Head and hip height over the floor, leg length, wheel clearance, and the wheels'
    estimated and true speed against the command, around the moment the reflex fired."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from diablo_drake.control.modes import MODE, PHASE

    w, t_fire = _edge_window(columns)
    t = columns["t"][w]
    fig, (ax_h, ax_v) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    leg = 0.5 * (columns["leg_length_left_m"] + columns["leg_length_right_m"])[w]
    ax_h.plot(t, columns["head_height_m"][w], label="head z (world)")
    ax_h.plot(t, leg, label="leg length (mean)")
    ax_h.plot(t, columns["wheel_clearance_m"][w], label="wheel clearance over the ground")
    ax_h.axhline(0.08, color="0.5", ls=":", lw=1, label="8 cm")
    ax_h.set_ylabel("m")
    ax_h.legend(loc="upper left", fontsize=8)
    ax_h.set_title("Step reflex: rolling into the 8 cm step (obstacle)")
    ax_v.plot(t, columns["speed_cmd_mps"][w], "k--", label="command (shaped)")
    ax_v.plot(t, columns["est_speed_mps"][w], label="wheels (estimate)")
    ax_v.plot(t, columns["speed_mps"][w], label="true", alpha=0.7)
    ax_v.set_ylabel("speed (m/s)")
    ax_v.set_xlabel("t (s)")
    # the jump's phases as bands, the reflex's firing as a line
    mode, phase = columns["mode"][w], columns["mode_phase"][w]
    for name, color in (("thrust", "tab:orange"), ("flight", "tab:green"),
                        ("landing", "tab:purple")):
        inside = (np.round(mode) == MODE["jump"]) & (np.round(phase) == PHASE[name])
        if inside.any():
            for ax in (ax_h, ax_v):
                ax.fill_between(t, 0, 1, where=inside, color=color, alpha=0.15,
                                transform=ax.get_xaxis_transform(), label=None)
            ax_v.plot([], [], color=color, alpha=0.4, lw=6, label=name)
    if t_fire is not None:
        for ax in (ax_h, ax_v):
            ax.axvline(t_fire, color="tab:red", lw=1.2)
        ax_h.annotate(f"reflex fired {t_fire:.3f} s", (t_fire, 0.6), color="tab:red",
                      xycoords=("data", "axes fraction"), xytext=(4, 0),
                      textcoords="offset points", fontsize=8, va="top")
    ax_v.legend(loc="lower right", fontsize=8, ncol=2)
    for ax in (ax_h, ax_v):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["plot_step_reflex"]
