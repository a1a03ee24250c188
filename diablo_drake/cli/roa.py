"""``diablo-drake roa``: the region of attraction, certified and simulated, at one leg length
or three (:mod:`diablo_drake.analysis.roa`)."""

from __future__ import annotations

import json

from diablo_drake.cli.options import add_subcommand, check_workers, quiet_flag
from diablo_drake.params import DiabloParams
from diablo_drake.progress import progress_for


def add_parser(sub) -> None:
    roa = add_subcommand(sub, "roa", "region of attraction: certified (SOS, 2D) and simulated "
                                     "(3D diagram)")
    roa.add_argument("--leg-length", type=float, default=None, metavar="M",
                     help="one leg length in m (default: three, 0.10, 0.20 and 0.26 m, a few "
                          "minutes each)")
    roa.add_argument("--json", action="store_true", help="print one JSON object")
    roa.add_argument("--workers", type=int, default=None, metavar="N",
                     help="processes for the certificate and the simulated ranges (default 2; "
                          "1: one after the other)")
    quiet_flag(roa)
    roa.set_defaults(func=run)


def run(args) -> int:
    from diablo_drake.analysis.roa import (
        LEG_LENGTHS_M,
        check_leg_length_flag,
        format_roa,
        roa_report,
        roa_steps,
        roa_work,
    )

    params = DiabloParams()
    if args.leg_length is not None:
        check_leg_length_flag(args.leg_length, params)
        legs = [float(args.leg_length)]
    else:
        legs = list(LEG_LENGTHS_M)
    if args.workers is not None:
        check_workers(args.workers)
    # minutes per leg length: a line per SOS program and per 3D run, with the time left
    with progress_for("roa", unit="steps", quiet=args.quiet) as p:
        p.expect(len(legs) * roa_steps(), len(legs) * roa_work())
        rows = [roa_report(L, params, progress=p, workers=args.workers) for L in legs]
        p.finish()
    if args.json:
        if len(rows) == 1:
            print(json.dumps(rows[0]))
        else:  # the same keys, one list entry per leg length, and the full rows
            keys = ("leg_length_m", "certified_pendulum_rad", "simulated_pendulum_rad", "rho")
            out = {k: [r[k] for r in rows] for k in keys}
            print(json.dumps(dict(out, method=rows[0]["method"], solver=rows[0]["solver"],
                                  results=rows)))
    else:
        print(format_roa(rows))
    return 0
