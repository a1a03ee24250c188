"""What Table II's motor envelope changed: the results that depend on the curve, run with
``robot.motor.envelope: table2`` (the model) and ``linear`` (the earlier straight line from
stall to no-load), in one run.

Run: ``.venv/bin/python scripts/motor_envelope_ab.py [--mc N]`` (about 3 minutes on 2 cores
with the default 16 Monte Carlo runs of 3 s). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from diablo_drake.config import load_config
from diablo_drake.scenarios.claims import ALL_CLAIMS
from diablo_drake.scenarios.reproduce import ScenarioRun
from diablo_drake.scenarios.run import run_scenario

SCENARIOS = ("straight-2ms", "pitch-hold", "spacewalk-1hz", "ramp-shortest")
ENVELOPES = ("linear", "table2")


def _override(envelope: str) -> dict:
    return {"robot": {"motor": {"envelope": envelope}}}


def scenario_rows(name: str) -> list[tuple[str, dict]]:
    """(row label, {envelope: value}) for each claim on ``name``, and its fall."""
    from diablo_drake.scenarios.reproduce import evaluate

    runs = {}
    for env in ENVELOPES:
        result = run_scenario(load_config(name, _override(env), warn=False))
        columns = {k: np.asarray(v) for k, v in result.columns().items()}
        runs[env] = ScenarioRun(name, result.metrics, columns, 0.0)
    rows = [(f"`{name}` fell at (s)",
             {e: r.metrics.get("fell_time_s") for e, r in runs.items()})]
    for claim in (c for c in ALL_CLAIMS if c.scenario == name):
        rows.append((f"`{claim.key}` ({claim.unit})",
                     {e: evaluate(claim, r)["measured"] for e, r in runs.items()}))
    return rows


def jump_rows() -> list[tuple[str, dict]]:
    import dataclasses as dc

    from diablo_drake.analysis.jump_limit import jump_limit
    from diablo_drake.params import DiabloParams

    out = {}
    for env in ENVELOPES:
        params = DiabloParams()
        params.motor = dc.replace(params.motor, envelope=env)
        out[env] = jump_limit(params)
    return [("jump-limit: wheel clearance, legs locked (m)",
             {e: r.locked.clearance_locked_m for e, r in out.items()}),
            ("jump-limit: wheel clearance, legs retracted (m)",
             {e: r.retracted.clearance_retracted_m for e, r in out.items()})]


def montecarlo_rows(n: int, duration_s: float) -> list[tuple[str, dict]]:
    from diablo_drake.analysis.montecarlo import run_campaign

    out = {}
    for env in ENVELOPES:
        _, summary = run_campaign(load_config("balance", _override(env), warn=False), n,
                                  duration_s=duration_s, workers=2)
        out[env] = summary
    return [(f"montecarlo balance, {n} x {duration_s:g} s: success rate",
             {e: s["success_rate"] for e, s in out.items()}),
            ("... falls", {e: s["fell_rate"] for e, s in out.items()})]


def _fmt(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return f"{x:.3f}" if isinstance(x, float) else str(x)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mc", type=int, default=16, help="Monte Carlo runs (0: none)")
    parser.add_argument("--mc-duration", type=float, default=3.0)
    args = parser.parse_args()
    rows = [row for name in SCENARIOS for row in scenario_rows(name)] + jump_rows()
    if args.mc:
        rows += montecarlo_rows(args.mc, args.mc_duration)
    print("| quantity | linear (before) | Table II (now) |")
    print("|---|---:|---:|")
    for label, values in rows:
        print(f"| {label} | {_fmt(values['linear'])} | {_fmt(values['table2'])} |")


if __name__ == "__main__":
    main()
