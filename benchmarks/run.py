"""Speed and scale of the simulation, the analysis and the campaign engine: ``make bench``.

Outside the test suite (no timing is ever asserted). Writes ``benchmarks/results.json`` (every
sample, the machine and its load) and ``benchmarks/results.md`` (the table). Each figure is
the median of ``--repeat`` runs; a comparison (closed loop / plant alone, 2 workers / 1) is a
ratio of runs made in the same repeat, interleaved, so that a load that comes and goes (the
cores are shared) hits both sides alike. Two trees are compared by ``benchmarks/ab.py``
(interleaved in one run), not by two files of this one.

    .venv/bin/python benchmarks/run.py [--repeat N] [--quick] [--only SECTION ...]
    .venv/bin/python benchmarks/run.py --render benchmarks/results.json   # the table again
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
VENV_BIN = Path(sys.executable).parent
SIM_S = 10.0  # every real-time factor is over 10 s of simulated time
SCENARIOS = ("balance", "straight-2ms")  # straight-2ms (6 s) runs to 10 s: 2 m/s held on
SECTIONS = ("realtime", "per_tick", "analysis", "cli", "montecarlo", "engines")


def median(values):
    return float(statistics.median(values))


def load() -> list[float]:
    return [round(v, 2) for v in os.getloadavg()]


def quiet():
    """Drake's one-line warning about half spaces and deformables, and scenario warnings."""
    import logging

    import pydrake.common  # noqa: F401  (installs the "drake" logger first)

    logging.getLogger("drake").setLevel(logging.ERROR)
    warnings.simplefilter("ignore")


# -- Real-time factor: the closed loop and the plant alone -----------------------------------------
def plant_only_simulator():
    """The plant of the diagram (same config: SAP, 1 ms, flat terrain) with zero torques and
    the robot resting in its crawl pose, started: the floor every closed-loop run stands
    on."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import ConstantVectorSource

    from diablo_drake.model import robot

    builder, plant, _, handles = robot.build_plant()
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuated_dofs())))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    robot.crawling_state(plant, plant.GetMyMutableContextFromRoot(context), handles)
    simulator.Initialize()
    return simulator


def plant_only_wall(duration_s: float, clock=time.perf_counter) -> float:
    """:func:`plant_only_simulator` run for ``duration_s``: seconds of ``clock`` (wall by
    default; ``time.process_time`` for CPU)."""
    simulator = plant_only_simulator()
    t0 = clock()
    simulator.AdvanceTo(duration_s)
    return clock() - t0


def _balance_after(t_s: float):
    """The balance diagram (noise on), started and simulated to ``t_s``: (built, simulator,
    root context)."""
    from diablo_drake.simulation import DiabloSimulation

    sim = DiabloSimulation("balance")
    sim.simulator.AdvanceTo(t_s)
    return sim.built, sim.simulator, sim.context


def plant_standing_us_per_tick(bursts: int) -> float:
    """The plant alone in the closed loop's own state (standing, after 1 s of balance) with
    the torques of that tick held: what the plant step costs when the robot stands on its
    wheels. Open loop the robot starts to fall, so in bursts of 50 ms from that state."""
    from pydrake.systems.analysis import Simulator

    from diablo_drake.model import robot

    built, _, root = _balance_after(1.0)
    state = built.plant.GetMyContextFromRoot(root).get_discrete_state_vector().CopyToVector()
    torque = built.plant.get_actuation_input_port().Eval(built.plant.GetMyContextFromRoot(root))
    builder, plant, _, _ = robot.build_plant()
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.get_actuation_input_port().FixValue(plant_context, torque)
    burst_s, walls = 0.05, []
    for _ in range(bursts):
        context.SetTime(0.0)
        plant_context.SetDiscreteState(state)
        simulator.Initialize()
        t0 = time.perf_counter()
        simulator.AdvanceTo(burst_s)
        walls.append(time.perf_counter() - t0)
    return 1e6 * median(walls) / (burst_s / 1e-3)


def closed_loop_run(name: str, duration_s: float) -> dict:
    from diablo_drake.scenarios.config import load_scenario
    from diablo_drake.scenarios.run import run_scenario

    result = run_scenario(load_scenario(name, warn=False), duration=duration_s)
    m = result.metrics
    return {"wall_s": result.wall_time_s, "build_s": m.get("build_time_s"),
            "fell": bool(m["fell"]), "simulated_s": m["simulated_s"]}


def bench_realtime(repeat: int, duration_s: float) -> dict:
    samples = {"plant_only": [], **{name: [] for name in SCENARIOS}}
    runs = {name: [] for name in SCENARIOS}
    plant_only_wall(0.1)  # imports and first-use costs out of the first sample
    for _ in range(repeat):
        samples["plant_only"].append(plant_only_wall(duration_s))
        for name in SCENARIOS:
            run = closed_loop_run(name, duration_s)
            runs[name].append(run)
            samples[name].append(run["wall_s"])
    ticks = duration_s / 1e-3
    standing = [plant_standing_us_per_tick(5 if duration_s < SIM_S else 20)
                for _ in range(repeat)]
    out = {"duration_s": duration_s, "repeat": repeat, "wall_s": samples, "runs": runs,
           "plant_standing": {"us_per_tick": median(standing), "samples_us": standing},
           "plant_only": {"rtf": duration_s / median(samples["plant_only"]),
                          "us_per_tick": 1e6 * median(samples["plant_only"]) / ticks}}
    for name in SCENARIOS:
        ratios = [p / c for p, c in zip(samples["plant_only"], samples[name], strict=True)]
        out[name] = {"rtf": duration_s / median(samples[name]),
                     "us_per_tick": 1e6 * median(samples[name]) / ticks,
                     "ratio_to_plant_only": median(ratios),
                     "build_s": median([r["build_s"] for r in runs[name]]),
                     "fell": any(r["fell"] for r in runs[name])}
    return out


# -- Per-tick cost of each LeafSystem, in isolation ------------------------------------------------
def _leaf_systems(system, prefix=""):
    from pydrake.systems.framework import Diagram

    for sub in system.GetSystems():
        name = f"{prefix}{sub.get_name()}"
        if isinstance(sub, Diagram):
            yield from _leaf_systems(sub, prefix=f"{name}/")
        else:
            yield name, sub


class Isolated:
    """A leaf system's own context: the state and parameters it had in the running diagram,
    every input fixed to the value it read there. ``invalidate`` marks everything out of date
    (time, discrete state, each input) so that the next Eval recomputes."""

    def __init__(self, system, root_context):
        sub = system.GetMyContextFromRoot(root_context)
        self.system = system
        self.context = system.CreateDefaultContext()
        self.context.SetTimeStateAndParametersFrom(sub)
        self.fixed = []
        for i in range(system.num_input_ports()):
            port = system.get_input_port(i)
            if not port.HasValue(sub):
                continue
            self.fixed.append(port.FixValue(self.context, port.EvalAbstract(sub).Clone()))
        self.t = self.context.get_time()

    def invalidate(self):
        self.context.SetTime(self.t)
        if self.context.num_discrete_state_groups():
            self.context.get_mutable_discrete_state()
        for fixed in self.fixed:
            fixed.GetMutableData()


def _time_per_call(fn, invalidate, iterations: int) -> float:
    """µs per call of ``fn`` after ``invalidate``, less the cost of ``invalidate`` alone."""
    for _ in range(20):
        invalidate()
        fn()
    t0 = time.perf_counter()
    for _ in range(iterations):
        invalidate()
        fn()
    total = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(iterations):
        invalidate()
    harness = time.perf_counter() - t0
    return 1e6 * max(total - harness, 0.0) / iterations


class CallCounter:
    """Python callbacks by (system, function name), through ``sys.setprofile``: which
    function an output's Eval calls, and how often the running loop calls each."""

    def __init__(self, systems):
        self.ids = {id(system): name for name, system in systems}
        self.calls = {}

    def _hook(self, frame, event, arg):
        if event == "call":
            owner = frame.f_locals.get("self")
            name = self.ids.get(id(owner)) if owner is not None else None
            if name is not None:
                key = (name, frame.f_code.co_name)
                self.calls[key] = self.calls.get(key, 0) + 1

    def __enter__(self):
        self.calls = {}
        sys.setprofile(self._hook)
        return self

    def __exit__(self, *exc):
        sys.setprofile(None)


def _output_calls_per_tick(built, simulator, root, python_systems, ticks: int = 200):
    """How many times a balancing tick evaluates each Python output port: the function its
    Eval calls (found on an isolated context), counted over ``ticks`` ticks of the loop. An
    output behind a switch that does not select it (the supervisor's safe torque, the
    command shaper and the mode torque in balance) counts 0."""
    counter = CallCounter(python_systems)
    entry = {}
    for name, system in python_systems:
        iso = Isolated(system, root)
        for i in range(system.num_output_ports()):
            port = system.get_output_port(i)
            iso.invalidate()
            with counter:
                port.EvalAbstract(iso.context)
            first = [key for key in counter.calls if key[0] == name]
            entry[(name, port.get_name())] = first[0] if first else None
    with counter:
        simulator.AdvanceTo(root.get_time() + ticks * built.config.dt_s)
    return {port: (counter.calls.get(key, 0) / ticks if key else 1.0)
            for port, key in entry.items()}


def bench_per_tick(repeat: int, iterations: int) -> dict:
    """Every leaf system of the balance diagram (noise on) but the plant and the scene graph,
    from its state after 0.7 s of balance (0.5 s, then the 200 ticks in which the calls are
    counted): µs per periodic discrete update and per output calculation. A tick runs each
    1 kHz update once; a Python output counts as often as the running loop evaluates it
    (:func:`_output_calls_per_tick`), a C++ one once."""
    built, simulator, root = _balance_after(0.5)
    python_systems = [(name, system) for name, system in _leaf_systems(built.diagram)
                      if type(system).__module__.startswith("diablo_drake")]
    calls = _output_calls_per_tick(built, simulator, root, python_systems)
    rows = {}
    for name, system in _leaf_systems(built.diagram):
        if system is built.plant or system is built.scene_graph:
            continue
        iso = Isolated(system, root)
        python = type(system).__module__.startswith("diablo_drake")
        entry = {"python": python, "update_us": None, "outputs_us": {}}
        attribute = system.GetUniquePeriodicDiscreteUpdateAttribute()
        has_update = attribute is not None and iso.context.num_discrete_state_groups() > 0
        if has_update:
            entry["update_us"] = median([_time_per_call(
                lambda s=system, c=iso.context: s.EvalUniquePeriodicDiscreteUpdate(c),
                iso.invalidate, iterations) for _ in range(repeat)])
        entry["output_calls_per_tick"] = {}
        for i in range(system.num_output_ports()):
            port = system.get_output_port(i)
            per_tick = calls.get((name, port.get_name()), 1.0)
            entry["output_calls_per_tick"][port.get_name()] = per_tick
            entry["outputs_us"][port.get_name()] = per_tick * median([_time_per_call(
                lambda p=port, c=iso.context: p.EvalAbstract(c), iso.invalidate, iterations)
                for _ in range(repeat)])
        # an update at a slower period than the 1 kHz tick (the supervisor's checks) counts
        # per tick by its share of the ticks
        entry["update_every_ticks"] = 1 if not has_update else \
            max(1, round(attribute.period_sec() / built.config.dt_s))
        entry["total_us"] = (entry["update_us"] or 0.0) / entry["update_every_ticks"] \
            + sum(entry["outputs_us"].values())
        rows[name] = entry
    python_total = sum(r["total_us"] for r in rows.values() if r["python"])
    return {"iterations": iterations, "repeat": repeat, "systems": rows,
            "python_systems_us_per_tick": python_total,
            "all_systems_us_per_tick": sum(r["total_us"] for r in rows.values())}


# -- Analysis and command-line latency -------------------------------------------------------------
def _subprocess_wall(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   cwd=ROOT)
    return time.perf_counter() - t0


def bench_analysis(repeat: int) -> dict:
    from diablo_drake.analysis.closed_loop import linearize_closed_loop, operating_point

    cli = str(VENV_BIN / "diablo-drake")
    analyze = [_subprocess_wall([cli, "analyze", "--json"]) for _ in range(repeat)]
    t0 = time.perf_counter()
    op = operating_point(leg_length_m=0.20)
    op_wall = time.perf_counter() - t0
    linearize = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        linearize_closed_loop(op.built, op.context)
        linearize.append(time.perf_counter() - t0)
    return {"analyze_2d_s": median(analyze), "analyze_2d_samples_s": analyze,
            "operating_point_s": op_wall,
            "linearize_closed_loop_s": median(linearize), "linearize_samples_s": linearize}


def bench_cli(repeat: int) -> dict:
    cli = str(VENV_BIN / "diablo-drake")
    python = str(VENV_BIN / "python")
    help_ = [_subprocess_wall([cli, "--help"]) for _ in range(repeat)]
    bare = [_subprocess_wall([python, "-c", "pass"]) for _ in range(repeat)]
    return {"help_s": median(help_), "help_samples_s": help_, "python_startup_s": median(bare)}


# -- Monte Carlo throughput ------------------------------------------------------------------------
def bench_montecarlo(repeat: int, n: int, duration_s: float) -> dict:
    """Campaigns of ``n`` runs of ``duration_s`` of balance on a LocalCluster, 1 and 2
    workers, wall time from the cluster's start to the last row (start-up included: that is
    what a user waits for)."""
    from diablo_drake.analysis.montecarlo import run_campaign
    from diablo_drake.scenarios.config import load_scenario

    scenario = load_scenario("balance", warn=False)
    walls = {1: [], 2: []}
    for _ in range(repeat):
        for workers in (1, 2):
            t0 = time.perf_counter()
            rows, _ = run_campaign(scenario, n, duration_s=duration_s, workers=workers)
            walls[workers].append(time.perf_counter() - t0)
            assert len(rows) == n
    rpm = {w: [60.0 * n / s for s in walls[w]] for w in walls}
    return {"runs": n, "duration_s": duration_s, "repeat": repeat, "wall_s": walls,
            "runs_per_min_1": median(rpm[1]), "runs_per_min_2": median(rpm[2]),
            "scaling_2_over_1": median([b / a for a, b in zip(rpm[1], rpm[2], strict=True)])}


def bench_engines(repeat: int, n: int, duration_s: float, workers: int = 2) -> dict:
    """The same campaign (``n`` runs of ``duration_s`` of balance, the same seeds and draws)
    on Drake and on MuJoCo (``montecarlo --engine``), interleaved in each repeat, on
    ``workers`` workers; wall time from the cluster's start to the last row. Skipped (None)
    without the mujoco package."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return None
    from diablo_drake.analysis.montecarlo import run_campaign
    from diablo_drake.scenarios.config import load_scenario

    scenario = load_scenario("balance", warn=False)
    walls = {"drake": [], "mujoco": []}
    for _ in range(repeat):
        for engine in walls:
            t0 = time.perf_counter()
            rows, _ = run_campaign(scenario, n, duration_s=duration_s, workers=workers,
                                   engine=engine)
            walls[engine].append(time.perf_counter() - t0)
            assert len(rows) == n
    rpm = {e: [60.0 * n / s for s in walls[e]] for e in walls}
    return {"runs": n, "duration_s": duration_s, "workers": workers, "repeat": repeat,
            "wall_s": walls, "runs_per_min_drake": median(rpm["drake"]),
            "runs_per_min_mujoco": median(rpm["mujoco"]),
            "mujoco_over_drake": median([b / a for a, b in zip(rpm["drake"], rpm["mujoco"],
                                                                strict=True)])}


# -- Report ----------------------------------------------------------------------------------------
def machine() -> dict:
    from importlib.metadata import version

    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, cwd=ROOT).stdout.strip()
    except OSError:
        commit = ""
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "drake": version("drake"), "commit": commit,
            "numpy": np.__version__}


def _rows(r: dict) -> list[tuple[str, float | None, str]]:
    """(figure, value, unit) in the table's order."""
    out = []
    rt = r.get("realtime")
    if rt:
        out.append(("plant alone (crawl pose, zero torque): real-time factor",
                    rt["plant_only"]["rtf"], "x"))
        for name in SCENARIOS:
            out.append((f"closed loop `{name}` (noise on): real-time factor", rt[name]["rtf"],
                        "x"))
            out.append((f"closed loop `{name}` / plant alone", rt[name]["ratio_to_plant_only"],
                        ""))
        out.append(("plant step, crawl pose (the floor above)", rt["plant_only"]["us_per_tick"],
                    "µs/tick"))
        out.append(("plant step, standing in the closed loop's state, torques held",
                    rt["plant_standing"]["us_per_tick"], "µs/tick"))
        out.append(("closed-loop tick (`balance`)", rt["balance"]["us_per_tick"], "µs/tick"))
        out.append(("diagram build + start (`balance`)", rt["balance"]["build_s"], "s"))
    pt = r.get("per_tick")
    if pt:
        out.append(("our Python systems, sum", pt["python_systems_us_per_tick"], "µs/tick"))
        for name, e in sorted(pt["systems"].items(), key=lambda kv: -kv[1]["total_us"]):
            if e["total_us"] <= 0.0:  # loggers: they publish every 5 ms, not at the tick
                continue
            kind = "Python" if e["python"] else "C++"
            out.append((f"&nbsp;&nbsp;`{name}` ({kind})", e["total_us"], "µs/tick"))
    an = r.get("analysis")
    if an:
        out.append(("`diablo-drake analyze` (2D design, whole command)", an["analyze_2d_s"],
                    "s"))
        out.append(("`linearize_closed_loop` (AutoDiff, one period)",
                    an["linearize_closed_loop_s"], "s"))
        out.append(("`operating_point` (settle 3 s + Newton, one run)",
                    an["operating_point_s"], "s"))
    cl = r.get("cli")
    if cl:
        out.append(("`diablo-drake --help`", cl["help_s"], "s"))
    mc = r.get("montecarlo")
    if mc:
        what = f"{mc['runs']} runs x {mc['duration_s']:g} s of `balance`"
        out.append((f"Monte Carlo, 1 worker ({what})", mc["runs_per_min_1"], "runs/min"))
        out.append((f"Monte Carlo, 2 workers ({what})", mc["runs_per_min_2"], "runs/min"))
        out.append(("Monte Carlo scaling, 2 workers / 1", mc["scaling_2_over_1"], ""))
    en = r.get("engines")
    if en:
        what = (f"{en['runs']} runs x {en['duration_s']:g} s of `balance`, "
                f"{en['workers']} workers")
        out.append((f"Monte Carlo on Drake ({what})", en["runs_per_min_drake"], "runs/min"))
        out.append((f"Monte Carlo on MuJoCo (`--engine mujoco`, {what})",
                    en["runs_per_min_mujoco"], "runs/min"))
        out.append(("Monte Carlo, MuJoCo / Drake (interleaved)", en["mujoco_over_drake"], ""))
    return out


def _fmt(v):
    if v is None:
        return "n/a"
    return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"


def markdown(r: dict) -> str:
    m, lo = r["machine"], r["load"]
    head = (f"Measured {r['date']} at commit `{m['commit']}`: {m['cpu']}, {m['cores']} cores "
            f"shared with other jobs (1-min load average {lo['start'][0]} at the start, "
            f"{lo['end'][0]} at the end), Python {m['python']}, Drake {m['drake']}. Each "
            f"figure is the median of {r['repeat']} runs; ratios are taken within a run.\n\n")
    lines = ["| figure | value | unit |", "|---|---:|---|"]
    lines += [f"| {name} | {_fmt(v)} | {unit} |" for name, v, unit in _rows(r)]
    pt = r.get("per_tick")
    if pt:
        lines += ["", "Per system (µs per tick: an update per call, an output per call times "
                  "the calls a balancing tick makes): " + "; ".join(
            f"`{name}` " + ", ".join(
                ([f"update {e['update_us']:.1f}"
                  + (f" every {e['update_every_ticks']} ticks"
                     if e.get("update_every_ticks", 1) > 1 else "")]
                 if e["update_us"] is not None else [])
                + [f"{k} {v:.1f}" for k, v in e["outputs_us"].items()])
            for name, e in sorted(pt["systems"].items(), key=lambda kv: -kv[1]["total_us"])
            if e["total_us"] > 0.05) + "."]
    cmd = f"`make bench` (`{' '.join(r['argv'])}`)"
    return head + "\n".join(lines) + f"\n\nProduced by {cmd}.\n"


def dump(r: dict) -> str:
    """The results as JSON, a section a line (the samples are for programs, not for diffs)."""
    return "{\n" + ",\n".join(f"{json.dumps(k)}: {json.dumps(v)}" for k, v in r.items()) \
        + "\n}\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure (median)")
    parser.add_argument("--quick", action="store_true",
                        help="fewer iterations and shorter runs (a smoke test of the harness)")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--out", default=str(HERE / "results"), help="path stem of the output")
    parser.add_argument("--render", default=None, metavar="JSON",
                        help="only rewrite the markdown of an existing results JSON")
    args = parser.parse_args(argv)
    if args.render:
        r = json.loads(Path(args.render).read_text())
        Path(args.out).with_suffix(".md").write_text(markdown(r))
        return 0
    quiet()
    quick = args.quick
    r = {"date": time.strftime("%Y-%m-%d %H:%M"), "argv": ["benchmarks/run.py",
                                                            *(argv or sys.argv[1:])],
         "repeat": args.repeat, "machine": machine(), "load": {"start": load()}}
    t_start = time.perf_counter()
    steps = {
        "realtime": lambda: bench_realtime(args.repeat, 1.0 if quick else SIM_S),
        "per_tick": lambda: bench_per_tick(args.repeat, 200 if quick else 2000),
        "analysis": lambda: bench_analysis(args.repeat),
        "cli": lambda: bench_cli(max(args.repeat, 5)),
        # 6 runs of 2 s: a campaign long against the cluster's start-up, short enough to
        # repeat; 6 splits evenly over 1 and 2 workers.
        "montecarlo": lambda: bench_montecarlo(args.repeat, 2 if quick else 6,
                                               0.5 if quick else 2.0),
        # the same campaign on both engines, 10 runs of 5 s (the default length)
        "engines": lambda: bench_engines(args.repeat, 2 if quick else 10,
                                         0.5 if quick else 5.0),
    }
    for section in SECTIONS:
        if section in args.only:
            t0 = time.perf_counter()
            print(f"bench: {section} ...", file=sys.stderr, flush=True)
            r[section] = steps[section]()
            r["load"][section] = load()
            print(f"bench: {section} done in {time.perf_counter() - t0:.0f} s, load "
                  f"{load()}", file=sys.stderr, flush=True)
    r["load"]["end"] = load()
    r["total_s"] = time.perf_counter() - t_start
    out = Path(args.out)
    out.with_suffix(".json").write_text(dump(r))
    out.with_suffix(".md").write_text(markdown(r))
    print(markdown(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
