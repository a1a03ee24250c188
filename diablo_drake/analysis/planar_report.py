"""`diablo-drake analyze` for the 2D design model: one JSON-ready dict, and its text form."""

from __future__ import annotations

import numpy as np

from diablo_drake.control import design
from diablo_drake.params import DiabloParams


def _rows(M) -> list[list[float]]:
    return np.asarray(M, dtype=float).tolist()


def _eig_pairs(values) -> list[list[float]]:
    values = sorted(np.asarray(values, dtype=complex), key=lambda z: (z.real, z.imag))
    return [[float(z.real), float(z.imag)] for z in values]


def analyze_planar(params: DiabloParams, leg_length_m: float, pitch_rad: float = 0.0,
                   measure_delay: bool = False, progress=None) -> dict:
    """``progress`` (a :class:`diablo_drake.progress.Progress`, None: silent) advances per
    3D run of ``measure_delay``."""
    from diablo_drake.analysis import delay_margin, margins

    result = design.design_balance(leg_length_m, params, pitch_rad=pitch_rad)
    loop_margins = margins.design_margins(leg_length_m, params, pitch_rad).as_dict()
    if measure_delay:  # 3D bisections of the sensor delay: 2 x 8 runs of 3 s
        if progress is not None:
            progress.expect(2 * delay_margin.delay_margin_runs())
        loop_margins["measured_delay_s"], loop_margins["measured_delay_fell_s"] = \
            delay_margin.measured_delay_margin(leg_length_m=leg_length_m, progress=progress)
        loop_margins["measured_delay_held_s"], loop_margins["measured_delay_not_held_s"] = \
            delay_margin.measured_delay_margin(leg_length_m=leg_length_m,
                                               pitch_bound=margins.PITCH_BOUND_RAD,
                                               progress=progress)
    a, b, c, _ = design.planar.linearize_second_order(result.parameters, pitch_rad)
    schedule = design.gain_schedule(params)
    p = result.parameters.as_dict()
    return {
        "model": "2d",
        "leg_length_m": result.leg_length_m,
        "pitch_rad": pitch_rad,
        "dt_s": result.dt_s,
        "state_names": design.STATE_NAMES,
        "input_names": design.INPUT_NAMES,
        "parameters": {k: float(v) for k, v in p.items()},
        "trim": {"q": result.trim.q.tolist(), "u": result.trim.u.tolist()},
        "a": _rows(a),
        "b": _rows(b),
        "c": _rows(c),
        "A": _rows(result.A),
        "B": _rows(result.B),
        "Ad": _rows(result.Ad),
        "Bd": _rows(result.Bd),
        "controllability_rank": design.controllability_rank(result.A, result.B),
        # The paper's output matrix is C = I: every state is measured or computed.
        "observability_rank": design.observability_rank(result.A, np.eye(8)),
        "open_loop_eigenvalues": _eig_pairs(np.linalg.eigvals(result.A)),
        "Q": _rows(result.Q),
        "R": _rows(result.R),
        "K": _rows(result.K),
        "closed_loop_eigenvalue_magnitudes": sorted(
            float(m) for m in np.abs(result.closed_loop_eigenvalues)
        ),
        "closed_loop_spectral_radius": float(np.abs(result.closed_loop_eigenvalues).max()),
        "gain_schedule": {
            "leg_lengths_m": schedule.leg_lengths_m.tolist(),
            "fit_degree": int(schedule.coefficients.shape[0] - 1),
            "max_fit_error": float(schedule.max_fit_error),
        },
        "margins": loop_margins,
    }


def format_planar(report: dict) -> str:
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    p = report["parameters"]
    lines = [
        f"DIABLO 2D balance design at leg length {report['leg_length_m']:.3f} m, "
        f"head pitch {report['pitch_rad']:.3f} rad, controller period {report['dt_s'] * 1e3:g} ms",
        "",
        "Lumped parameters (both sides):",
        f"  head  m={p['m_head']:.3f} kg  I={p['I_head']:.4f} kg m^2  l={p['l']:.4f} m  "
        f"phi={p['phi']:.3f} rad",
        f"  legs  m={p['m_leg']:.3f} kg  I={p['I_leg']:.4f} kg m^2  L={p['L']:.3f} m  "
        f"L_w={p['L_w']:.4f} m  (CoM {p['leg_com_perp_m'] * 1e3:.1f} mm off the rod, not modelled)",
        f"  wheel m={p['m_wheel']:.3f} kg  I={p['I_wheel']:.4f} kg m^2  R={p['R']:.4f} m  "
        f"g={p['g']:.2f}",
        f"Trim: pendulum {report['trim']['q'][1]:+.4f} rad, hip torque "
        f"{report['trim']['u'][0]:+.3f} N m (CoM over the wheel)",
        "",
        "Open-loop eigenvalues (continuous): "
        + ", ".join(f"{re:+.3f}{im:+.3f}j" if im else f"{re:+.3f}"
                    for re, im in report["open_loop_eigenvalues"]),
        f"Controllability rank {report['controllability_rank']} of 8, observability rank "
        f"{report['observability_rank']} of 8 (C = I)",
        "",
        "LQR gain K (u = u_trim + K (X_d - X)); columns " + ", ".join(report["state_names"]) + ":",
        str(np.array(report["K"])),
        "Closed-loop |eig| (discrete): "
        + ", ".join(f"{m:.4f}" for m in report["closed_loop_eigenvalue_magnitudes"]),
        f"Spectral radius {report['closed_loop_spectral_radius']:.5f} (< 1: stable)",
        "",
        f"Gain schedule: {len(report['gain_schedule']['leg_lengths_m'])} leg lengths "
        f"{report['gain_schedule']['leg_lengths_m'][0]:.3f}..."
        f"{report['gain_schedule']['leg_lengths_m'][-1]:.3f} m, degree-"
        f"{report['gain_schedule']['fit_degree']} fit, worst error "
        f"{report['gain_schedule']['max_fit_error']:.2e} of max |K|",
    ]
    if "margins" in report:
        from diablo_drake.analysis.margins import format_margins

        lines += ["", format_margins(report["margins"])]
    return "\n".join(lines)
