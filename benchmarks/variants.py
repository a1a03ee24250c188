"""What each part of the closed-loop tick costs, measured in one process, interleaved.

Every variant is built twice in this process (it and its twin); then, round after round,
each is advanced ``--chunk`` s of simulated time (its CPU time per 1 ms tick recorded). A
variant's figure is the lower quartile of its samples, against the full diagram's: they ran
in the same rounds, interleaved, so the load of a shared host spreads over all of them far
more evenly than between processes (``benchmarks/ab.py``, which compares two trees, has to
run them apart). How far a variant and its twin fall apart is the harness's own noise: a
difference smaller than that is none.

Variants (of ``--scenario``, noise on, each with one change):

* ``full``: as shipped.
* ``manager_idle``: the mode manager's update does nothing (it returns ``DidNothing``): its
  work is left out. Its 1 kHz Python call remains, and so do the route's recomputation and
  what its state's invalidation costs downstream: in a diagram where other systems update
  at the same tick Drake applies the whole update, this state included
  (``tests/test_systems.py: test_an_update_that_did_nothing_is_applied_beside_a_busy_one``).
* ``manager_event_off``: no per-tick mode-manager event (the manager built with a 1000 s
  period): the mode systems and the routing in the graph, idle, and no Python call for
  them.
* ``no_modes``: ``modes: null``.
* ``no_supervisor``: ``supervisor: null``.
* ``teleop``: the ``diablo-drake teleop`` loop's diagram (a ``TeleopSource`` instead of the
  scenario's commands, unpaced, no Meshcat). Only for ``balance``: the operator asks for
  nothing, so it stands, which only ``balance`` does too.
* ``plant_alone``: the plant with zero torques in its crawl pose (``run.py``'s floor; the
  ratio "closed / plant" of ``make bench``).
* ``full_built_last`` (``--order-check``): the full diagram again, built after all the
  others: how much faster a later build runs (the drift the A B ... B~ A~ order cancels).

The first three change behaviour (no mode transitions, the contact estimate frozen):
figures of cost only, on a scenario that stays in balance. Outside the test suite; no
timing is asserted.

    .venv/bin/python benchmarks/variants.py [--scenario balance] [--rounds 40] [--chunk 0.2]

Writes ``--out`` (default ``benchmarks/variants.json``, not tracked).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TICK_S = 0.001
TWIN = "~"  # a variant's twin: the same diagram built again


def _simulation(scenario: str, edit=None, manager_update=None, manager_period_s=None,
                teleop: bool = False):
    """A started ``DiabloSimulation`` (or teleop's) of ``scenario`` with one change."""
    import dataclasses as dc

    import diablo_drake.controller as controller
    from diablo_drake.config import load_config
    from diablo_drake.control import modes
    from diablo_drake.simulation import DiabloSimulation

    config = load_config(scenario)
    if edit is not None:
        edit(config)
    manager = modes.ModeManager_[float]
    own_update, own_make = manager._update, controller.ModeManager
    try:  # the event handler and its period are bound at construction: patch, build, restore
        if manager_update is not None:
            manager._update = manager_update
        if manager_period_s is not None:
            controller.ModeManager = lambda modes_config, *args: own_make(
                dc.replace(modes_config, dt_s=manager_period_s), *args)
        if teleop:
            from diablo_drake.teleop import Teleop

            sim = Teleop(config).sim
        else:
            sim = DiabloSimulation(config)
    finally:
        manager._update = own_update
        controller.ModeManager = own_make
    return sim.simulator


def _idle_update(self, context, discrete_state):
    from pydrake.systems.framework import EventStatus

    return EventStatus.DidNothing()


def build_variants(scenario: str, twins: bool = True, order_check: bool = False) -> dict:
    """The variants by name; with ``twins``, each built twice (``name`` and ``name~``),
    so that the spread between a variant and its twin shows the harness's own noise, and
    the build order's drift cancels in their mean."""
    import run

    def set_none(field):
        return lambda config: setattr(config, field, None)

    makers = {
        "full": lambda: _simulation(scenario),
        "manager_idle": lambda: _simulation(scenario, manager_update=_idle_update),
        "manager_event_off": lambda: _simulation(scenario, manager_period_s=1000.0),
        "no_modes": lambda: _simulation(scenario, set_none("modes")),
        "no_supervisor": lambda: _simulation(scenario, set_none("supervisor")),
        **({"teleop": lambda: _simulation(scenario, teleop=True)}
           if scenario == "balance" else {}),
        "plant_alone": run.plant_only_simulator,
    }
    # Built in the order A B C ... C~ B~ A~: a diagram built later in a process may run a
    # little faster (--order-check measures it), and a variant's pair of builds then sits,
    # on average, where every other pair sits.
    out = {name: make() for name, make in makers.items()}
    if twins:
        for name in reversed(list(makers)):
            out[name + TWIN] = makers[name]()
    if order_check:  # the full diagram once more, built after all the others (and twice)
        out["full_built_last"] = makers["full"]()
        out["full_built_last" + TWIN] = makers["full"]()
    return out


def measure(simulators: dict, rounds: int, chunk_s: float, warmup_s: float) -> dict:
    """CPU µs per tick of each variant, round by round (variants in turn, the order
    rotated each round)."""
    for simulator in simulators.values():
        simulator.AdvanceTo(simulator.get_context().get_time() + warmup_s)
    names = list(simulators)
    samples = {name: [] for name in names}
    for k in range(rounds):
        order = names[k % len(names):] + names[:k % len(names)]
        for name in order:
            simulator = simulators[name]
            t = simulator.get_context().get_time()
            c0 = time.process_time()
            simulator.AdvanceTo(t + chunk_s)
            samples[name].append(1e6 * (time.process_time() - c0) / (chunk_s / TICK_S))
    return samples


def lower_quartile(values) -> float:
    return statistics.quantiles(values, n=4)[0]


SPIKE = 1.4  # a sample over this many times its variant's median counts as a spike


def summarize(samples: dict) -> dict:
    """Per variant: the lower quartile of its samples (CPU µs per tick) and the share of
    the full tick it leaves out, ``1 - q(variant) / q(full)``, with ``q(full)`` the mean of
    the full diagram's and its twin's quartiles. The lower quartile, not the median: on a
    shared host a sample is now and then two times too long (another tenant), never too
    short, and the interleaving already spreads the slow drifts over every variant.
    Beside it, the other statistic: the median over rounds of ``1 - v / f``, ``f`` the mean
    of the full diagram's and its twin's samples in that round."""
    twin = samples.get("full" + TWIN, samples["full"])
    full = 0.5 * (lower_quartile(samples["full"]) + lower_quartile(twin))
    full_rounds = [0.5 * (a + b) for a, b in zip(samples["full"], twin, strict=True)]
    out = {}
    for name, values in samples.items():
        q = lower_quartile(values)
        out[name] = {"us_per_tick": q, "median_us_per_tick": statistics.median(values),
                     "share_of_full_tick": 1.0 - q / full,
                     "share_by_median_of_ratios": statistics.median(
                         [1.0 - v / f for f, v in zip(full_rounds, values, strict=True)])}
    return out


def spiked_share(samples: dict) -> float:
    """The share of all samples over ``SPIKE`` times their variant's median."""
    spikes = sum(v > SPIKE * statistics.median(values)
                 for values in samples.values() for v in values)
    return spikes / sum(len(values) for values in samples.values())


def merged(summary: dict) -> dict:
    """A variant and its twin as one: the mean of their shares (both statistics), and the
    twins' difference (how far the harness's noise moves a share)."""
    out = {}
    for name, s in summary.items():
        if name.endswith(TWIN):
            continue
        twin = summary.get(name + TWIN, s)
        out[name] = {key: 0.5 * (s[key] + twin[key]) for key in (
            "us_per_tick", "share_of_full_tick", "share_by_median_of_ratios")}
        out[name]["twin_difference"] = abs(s["share_of_full_tick"]
                                           - twin["share_of_full_tick"])
    return out


def report(result: dict) -> None:
    both, full = result["variants"], result["variants"]["full"]["us_per_tick"]
    load = result["load"]
    print(f"{result['scenario']}: {result['rounds']} rounds of {result['chunk_s']} s, each "
          f"variant and its twin, load {load[0][0]:.2f} .. {load[1][0]:.2f}; full tick "
          f"{full:.0f} CPU µs; {100 * result['spiked_share']:.1f} % of the samples spiked "
          f"(over {SPIKE}x their variant's median)")
    for name, s in both.items():
        print(f"  {name:18s} {s['us_per_tick']:6.0f} µs/tick  leaves out "
              f"{100 * s['share_of_full_tick']:5.1f} % of the full tick (the twins "
              f"{100 * s['twin_difference']:.1f} points apart; by the median of per-round "
              f"ratios {100 * s['share_by_median_of_ratios']:.1f} %)")
    print(f"  closed / plant alone: {both['plant_alone']['us_per_tick'] / full:.3f} "
          "(lower quartiles)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="balance")
    parser.add_argument("--rounds", type=int, default=40)
    parser.add_argument("--chunk", type=float, default=0.2, help="simulated s per turn")
    parser.add_argument("--warmup", type=float, default=0.5)
    parser.add_argument("--order-check", action="store_true",
                        help="also the full diagram built last: the build order's drift")
    parser.add_argument("--out", type=Path, default=HERE / "variants.json")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    import run

    run.quiet()
    load_start = os.getloadavg()
    simulators = build_variants(args.scenario, order_check=args.order_check)
    samples = measure(simulators, args.rounds, args.chunk, args.warmup)
    summary = summarize(samples)
    result = {"scenario": args.scenario, "rounds": args.rounds, "chunk_s": args.chunk,
              "load": [load_start, os.getloadavg()], "machine": run.machine(),
              "variants": merged(summary), "each": summary,
              "spiked_share": spiked_share(samples), "samples_us": samples}
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    report(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
