"""The text of the 3D closed loop's report, from its JSON-ready dict.

One formatter for ``diablo-drake analyze --model 3d`` and ``ClosedLoopAnalysis.report()``
(:mod:`~diablo_drake.analysis.closed_loop` builds the dict). A section is printed when its
keys are there: the design comparison and the margins at the balance torque exist only for
the built-in two-output balance law, and the dict's ``left_out`` line says what was left out
and why.
"""

from __future__ import annotations


def _fmt_s(s) -> str:
    re, im = s
    return f"{re:+9.3f}{im:+9.3f}j" if abs(im) > 1e-9 else f"{re:+9.3f}         "


def _describe(m: dict) -> str:
    s = m["continuous_rad_s"]
    parts = ", ".join(f"{name} {value:+.2f}" for name, value in m["components"].items())
    return (f"|lambda| {m['magnitude']:.6f} (s = {s[0]:+.4f}{s[1]:+.4f}j rad/s) "
            f"{m['label']!r}" + (f": largest states {parts}" if parts else ""))


def verdict(r: dict) -> str:
    """``stable``, or ``NOT STABLE`` and how many modes are not accounted for."""
    if r["closed_loop_stable"]:
        return "stable"
    return f"NOT STABLE: {len(r.get('unaccounted_modes', []))} mode(s) not accounted for"


def _header(r: dict) -> list[str]:
    fp = r["fixed_point_residual"]
    newton = ", ".join(f"{v:.1e}" for v in fp["newton_history_max_abs"])
    return [
        f"DIABLO 3D closed loop (whole diagram, {r['state_dimension']} discrete states) "
        f"standing at leg length {r['leg_length_m']:.3f} m, period {r['dt_s'] * 1e3:g} ms",
        f"Fixed point: |f(x*) - x*| = {fp['max_abs']:.2e} (after {fp['settle_s']:g} s settling "
        f"{fp['after_settling_max_abs']:.2e}, Newton {newton})",
    ]


def _modes(r: dict) -> list[str]:
    lines = ["", f"Neutral modes (|lambda| = 1, {len(r['neutral_modes'])}; invariance error "
                 f"{r['neutral_invariance_error']:.1e}):"]
    lines += [f"  {m['label']:<48s} |(Phi-I)n|/|n| = {m['residual']:.1e}"
              for m in r["neutral_modes"]]
    for c in r.get("rejected_neutral_candidates", []):
        lines.append(f"  not neutral: {c['label']}: {c['reason']}")
    lines += ["", f"Every other mode: spectral radius {r['closed_loop_spectral_radius']:.6f} "
                  f"({verdict(r)})"]
    lines += [f"  not accounted for: {_describe(m)}" for m in r.get("unaccounted_modes", [])]
    lines.append("Dominant modes:   |lambda|    s = log(lambda)/dt (rad/s)   sagittal  label")
    for m in r["closed_loop_dominant_eigenvalues"]:
        lines.append(f"  {m['magnitude']:.6f}  {_fmt_s(m['continuous_rad_s'])}   "
                     f"{m['sagittal_share']:6.2f}    {m['label']}")
    return lines


def _design(r: dict) -> list[str]:
    lines = []
    for title, key in (("Design slow modes vs the 3D loop", "design_sagittal_modes"),
                       ("... with the attitude filter taken out (gyro-only pitch)",
                        "design_sagittal_modes_gyro_only_attitude")):
        if key not in r:
            continue
        lines += ["", f"{title} (rad/s):",
                  "  design                 delayed design         3D                     "
                  "error   tol     label"]
        for d in r[key]:
            lines.append(
                f"  {_fmt_s(d['design_rad_s'])}  {_fmt_s(d['delayed_design_rad_s'])}  "
                f"{_fmt_s(d['matched_3d_rad_s'])}  {d['error_rad_s']:6.3f}  "
                f"{d['tolerance_rad_s']:6.3f}  {d['matched_3d_label']}"
                + ("" if d["within_tolerance"] else "  OUT OF TOLERANCE"))
    return lines


def _controllability(r: dict) -> list[str]:
    c = r["plant_controllability"]
    lines = [
        "",
        f"Plant controllability: {c['full_dimension']} states, reduced to "
        f"{c['reduced_dimension']} (|lambda| > {c['reduction_threshold']}; equilibrium "
        f"residual {c['equilibrium_residual']:.1e}); rank {c['rank']} of "
        f"{c['reduced_dimension']} (Krylov gap {c['krylov_rank_gap'][0]:.1e} / "
        f"{c['krylov_rank_gap'][1]:.1e})",
        "Uncontrollable:",
    ]
    lines += [f"  {u['label']:<34s} lambda {u['eigenvalue'][0]:.6f}: {u['reason']}"
              for u in c["uncontrollable_modes"]]
    lines.append("Weakly controllable (only through SAP's regularised friction):")
    for w in c["weakly_controllable"]:
        combo = " ".join(f"{v:+.2f} {k}" for k, v in w["functional"].items())
        lines.append(f"  Gramian {w['relative_gramian']:.1e} of max: {combo}")
    return lines


def _margins(r: dict) -> list[str]:
    lines = ["", "Margins at the balance torque (loop at a time; 3D diagram vs 2D design):"]
    for name, c3 in r["margins"]["channels"].items():
        c2 = r["design_margins"]["channels"][name]
        lines.append(
            f"  {name:6s} gain x[{c3['gain_margin'][0]:.3f}, {c3['gain_margin'][1]:.3f}] "
            f"(2D x[{c2['gain_margin'][0]:.3f}, {c2['gain_margin'][1]:.3f}])  phase "
            f"{c3['phase_margin_deg']:.1f} deg ({c2['phase_margin_deg']:.1f})  delay "
            f"{c3['delay_margin_s'] * 1e3:.2f} ms ({c2['delay_margin_s'] * 1e3:.2f})"
            + ("" if c3["eigenvalue_check"] else "  EIGENVALUE CHECK FAILED"))
    d3, d2 = r["margins"]["disk_margin"], r["design_margins"]["disk_margin"]
    lines.append(f"  both   disk alpha {d3['alpha']:.3f} (2D {d2['alpha']:.3f})")
    return lines


def format_3d(report: dict) -> str:
    """The report's text: the sections its dict holds (see the module docstring)."""
    r = report
    lines = _header(r) + _modes(r) + _design(r)
    if "plant_controllability" in r:
        lines += _controllability(r)
    if "margins" in r and "design_margins" in r:
        lines += _margins(r)
    if r.get("left_out"):
        lines += ["", f"Left out: {r['left_out']}"]
    if "wall_s" in r:
        lines.append(f"(analysis {r['wall_s']:.1f} s)")
    return "\n".join(lines)
