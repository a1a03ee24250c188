"""Steps per second of ``DiabloEnv`` (``diablo_drake/DiabloBalance-v0``), the Gymnasium
environment, against the same closed loop without gym.

One run measures, interleaved ``--repeat`` times (the cores are shared: a load that comes
and goes hits every variant alike), each over ``--duration`` seconds of simulated time with
the standing action (speed 0, leg 0.20 m) on the episode of seed = the repeat's index:

* ``env.step`` at the default ``time_step`` 0.01 s (10 controller periods of 1 ms a step)
  and at 0.001 s (one controller period a step: the per-step overhead of the gym layer);
* the same config's diagram (``build_diablo_diagram(export_command=True)`` in a plain
  ``Simulator``, a constant command; no gym, no fall monitor, no reward): the floor the
  environment stands on;
* ``env.reset(seed=)``: the Monte Carlo draw and the diagram rebuild.

Writes ``benchmarks/gym_steps.json`` (every sample, the machine and its load) and
``benchmarks/gym_steps.md``. Outside the test suite; no timing is asserted anywhere.

    .venv/bin/python benchmarks/gym_steps.py [--repeat 3] [--duration 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TIME_STEPS = (0.01, 0.001)


def _env_run(env, seed: int, duration_s: float) -> dict:
    t0 = time.perf_counter()
    env.reset(seed=seed)
    reset_s = time.perf_counter() - t0
    action = env.neutral_action()
    steps = round(duration_s / env.time_step)
    fell = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:  # (not expected standing still) counted, and go on
            fell += 1
            env.reset(seed=seed)
    wall = time.perf_counter() - t0
    return {"steps": steps, "wall_s": wall, "steps_per_s": steps / wall,
            "rtf": duration_s / wall, "reset_s": reset_s, "episodes_ended": fell}


def _plain_run(config, duration_s: float) -> dict:
    from pydrake.systems.analysis import Simulator

    from diablo_drake.diagram import build_diablo_diagram, command_vector

    built = build_diablo_diagram(config, export_command=True)
    simulator = Simulator(built.diagram)
    built.diagram.GetInputPort("command").FixValue(simulator.get_mutable_context(),
                                                   command_vector())
    simulator.Initialize()
    t0 = time.perf_counter()
    simulator.AdvanceTo(duration_s)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "rtf": duration_s / wall}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="interleaved runs (median)")
    parser.add_argument("--duration", type=float, default=2.0,
                        help="simulated seconds per run")
    parser.add_argument("--out", default=str(HERE / "gym_steps"), help="path stem of the output")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    import run

    run.quiet()
    import diablo_drake.gym as dgym

    r = {"date": time.strftime("%Y-%m-%d %H:%M"),
         "argv": ["benchmarks/gym_steps.py", *(argv if argv is not None else sys.argv[1:])],
         "repeat": args.repeat, "duration_s": args.duration, "machine": run.machine(),
         "load": {"start": run.load()}}
    envs = {ts: dgym.DiabloEnv(time_step=ts) for ts in TIME_STEPS}
    t0 = time.perf_counter()
    envs[TIME_STEPS[0]].reset(seed=0)  # the first build designs the gain schedules
    r["first_reset_s"] = time.perf_counter() - t0
    for env in envs.values():
        env.reset(seed=0)
        env.step(env.neutral_action())
    samples = {f"env_{ts:g}": [] for ts in TIME_STEPS}
    samples["plain"] = []
    for k in range(args.repeat):
        for ts, env in envs.items():
            samples[f"env_{ts:g}"].append(_env_run(env, k, args.duration))
        samples["plain"].append(_plain_run(envs[TIME_STEPS[0]].config, args.duration))
        print(f"gym_steps: repeat {k + 1}/{args.repeat}, load {run.load()}", file=sys.stderr,
              flush=True)
    r["load"]["end"] = run.load()
    r["samples"] = samples
    dt = envs[TIME_STEPS[0]].base_config.dt_s
    summary = {}
    for ts in TIME_STEPS:
        s = samples[f"env_{ts:g}"]
        summary[f"env_{ts:g}"] = {
            "time_step_s": ts, "controller_periods_per_step": round(ts / dt),
            "steps_per_s": run.median([x["steps_per_s"] for x in s]),
            "rtf": run.median([x["rtf"] for x in s]),
            "ratio_to_plain": run.median([x["rtf"] / p["rtf"]
                                          for x, p in zip(s, samples["plain"], strict=True)]),
            "episodes_ended": sum(x["episodes_ended"] for x in s)}
    summary["plain"] = {"rtf": run.median([p["rtf"] for p in samples["plain"]])}
    summary["reset_s"] = run.median([x["reset_s"] for ts in TIME_STEPS
                                     for x in samples[f"env_{ts:g}"]])
    summary["controller_period_s"] = dt
    r["summary"] = summary
    out = Path(args.out)
    out.with_suffix(".json").write_text(json.dumps(r, indent=2) + "\n")
    out.with_suffix(".md").write_text(markdown(r))
    default = summary[f"env_{TIME_STEPS[0]:g}"]
    print(f"DiabloEnv: {default['steps_per_s']:.0f} steps/s at time_step {TIME_STEPS[0]:g} s "
          f"({default['controller_periods_per_step']} controller periods a step, real-time "
          f"factor {default['rtf']:.2f}, {default['ratio_to_plain']:.2f} of the plain closed "
          f"loop); reset {summary['reset_s'] * 1e3:.0f} ms")
    return 0


def markdown(r: dict) -> str:
    m, lo, s = r["machine"], r["load"], r["summary"]
    lines = [
        f"Measured {r['date']} at commit `{m['commit']}`: {m['cpu']}, {m['cores']} cores "
        f"shared with other jobs (1-min load average {lo['start'][0]} at the start, "
        f"{lo['end'][0]} at the end), Python {m['python']}, Drake {m['drake']}. Each figure "
        f"is the median of {r['repeat']} interleaved runs of {r['duration_s']:g} s simulated "
        "(standing action, the Monte Carlo episode of seeds 0, 1, ...); ratios are taken "
        "within a run.", "",
        "| figure | value | unit |", "|---|---:|---|"]
    for key in (f"env_{ts:g}" for ts in TIME_STEPS):
        e = s[key]
        what = (f"`DiabloEnv.step`, time_step {e['time_step_s']:g} s "
                f"({e['controller_periods_per_step']} controller period"
                f"{'s' if e['controller_periods_per_step'] != 1 else ''} a step)")
        lines += [f"| {what} | {e['steps_per_s']:.0f} | steps/s |",
                  f"| &nbsp;&nbsp;its real-time factor | {e['rtf']:.2f} | x |",
                  f"| &nbsp;&nbsp;/ the plain closed loop | {e['ratio_to_plain']:.2f} | |"]
    lines += [f"| plain closed loop (same diagram, plain `Simulator`): real-time factor | "
              f"{s['plain']['rtf']:.2f} | x |",
              f"| `DiabloEnv.reset(seed=)` (Monte Carlo draw + diagram rebuild) | "
              f"{s['reset_s'] * 1e3:.0f} | ms |",
              f"| first reset of a process (designs the gain schedules) | "
              f"{r['first_reset_s']:.2f} | s |"]
    cmd = " ".join(r["argv"])
    return "\n".join(lines) + f"\n\nProduced by `.venv/bin/python {cmd}`.\n"


if __name__ == "__main__":
    sys.exit(main())
