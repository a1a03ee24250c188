"""The balance design model's slow modes against the whole diagram's, with the tolerance each
is held to (``analyze --model 3d``'s design comparison; :func:`compare_with_design`).

It reads only modes' continuous-time eigenvalues, sagittal shares and labels (the
:class:`~diablo_drake.analysis.closed_loop.Mode` fields).
"""

from __future__ import annotations

import numpy as np

from diablo_drake.analysis.margins import delayed_design_loop


def _continuous(z: complex, dt: float) -> complex:
    return complex(np.log(complex(z)) / dt) if z != 0 else complex(-np.inf)


# --------------------------------------------------------------------------------------------
# The design model, with and without the diagram's pipeline
# --------------------------------------------------------------------------------------------
#: Slow design modes (|lambda| above this) are compared with the 3D loop.
SLOW_MODE_MAGNITUDE = 0.9
#: Relative tolerance on a slow mode (continuous time) when the estimator's attitude filter is
#: taken out of the 3D loop: computed shifts are 0.6 % (pipeline delay, design model) and at
#: most 3 % (each lumped parameter off by 3 %). The 3D robot adds what the rigid design
#: model lacks (compliant legs under the height PD, tyres, two legs): the measured residual
#: is up to 11 % on the position-loop cluster (-2.1 +- 0.9j, -3.8 rad/s; 20 % before the
#: odometry used the tyre's rolling radius). 25 % was set when that residual was 20 %, and
#: kept. See ``analyze_3d``'s ``design_sagittal_modes``.
RELATIVE_TOLERANCE = 0.25


def _nearest(s: complex, candidates: list[complex]) -> int:
    return int(np.argmin([abs(s - c) for c in candidates]))


def compare_with_design(modes: list, result, attitude_time_constant_s: float | None
                        ) -> list[dict]:
    """Each slow design mode, its delayed-design counterpart and the nearest sagittal 3D
    mode (continuous time, rad/s), with the tolerance it is held to: ``RELATIVE_TOLERANCE``
    of |s| plus, when the estimator's attitude filter is in the loop, its bandwidth
    1 / tau (a filter pole that couples to a design pole can pull it at most about that
    far when the two merge, as the -2 rad/s filter pole does with the -2.1 +- 0.9j, -3.8
    position cluster)."""
    dt = result.dt_s
    design_ev = np.linalg.eigvals(result.Ad - result.Bd @ result.K)
    delayed = [_continuous(z, dt) for z in np.linalg.eigvals(delayed_design_loop(result))]
    sag = [m for m in modes if m.sagittal > 0.5]
    filter_bw = 0.0 if attitude_time_constant_s is None else 1.0 / attitude_time_constant_s
    out = []
    for z in sorted(design_ev, key=lambda z: (-abs(z), np.imag(z))):
        if abs(z) <= SLOW_MODE_MAGNITUDE:
            continue
        s = _continuous(z, dt)
        d = delayed[_nearest(s, delayed)]
        m = sag[_nearest(s, [mode.continuous for mode in sag])]
        tol = RELATIVE_TOLERANCE * abs(s) + filter_bw
        out.append({
            "design_rad_s": [s.real, s.imag], "design_magnitude": float(abs(z)),
            "delayed_design_rad_s": [d.real, d.imag], "delay_shift_rad_s": abs(d - s),
            "matched_3d_rad_s": [m.continuous.real, m.continuous.imag],
            "matched_3d_label": m.label, "error_rad_s": abs(m.continuous - s),
            "relative_error": abs(m.continuous - s) / abs(s), "tolerance_rad_s": tol,
            "within_tolerance": bool(abs(m.continuous - s) <= tol),
        })
    return out
