"""Would a C++ system be cheaper than our Python one? The mixer's law, both ways.

The same map (``control/mixer.py: mix``: six motor torques from the controllers' eight
outputs and the two knee angles) as our Python ``Mixer`` and as a C++
``SymbolicVectorSystem`` built by that function itself on symbolic variables (behind a C++
``Multiplexer`` that gathers its one input vector, counted in its figure), each fed by C++
sources and evaluated once per 1 ms tick (a logger of its six torques at 1 kHz), in one
process, after a warm-up, in turn round by round with the order rotated. Also an empty
diagram (the sources and a logger of six values alone), so that the figures are each
system's own cost per tick (``variants.measure`` and its lower quartiles). It also says whether the
two give the same torques bit for bit, on 1000 random inputs.

    .venv/bin/python benchmarks/symbolic_cost.py [--rounds 12]

Writes ``benchmarks/symbolic_cost.json``. Outside the test suite; no timing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TICK_S = 0.001  # the loggers' period: one evaluation per tick
CHUNK_S = 0.5


def _diagram(kind: str):
    from pydrake.symbolic import MakeVectorVariable
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import (
        ConstantVectorSource,
        LogVectorOutput,
        SymbolicVectorSystem,
    )

    from diablo_drake.control import mixer
    from diablo_drake.params import Geometry
    from diablo_drake.signals import ESTIMATE

    builder = DiagramBuilder()
    sizes = [size for _, size in mixer.MIXER_INPUTS]
    rng = np.random.default_rng(0)
    laws = [builder.AddSystem(ConstantVectorSource(rng.normal(size=n))) for n in sizes]
    estimate = np.zeros(ESTIMATE.size)
    estimate[ESTIMATE["knee_left"]] = estimate[ESTIMATE["knee_right"]] = 1.2
    knees = builder.AddSystem(ConstantVectorSource(estimate))
    link = Geometry().thigh_length_m
    if kind == "python":
        system = builder.AddSystem(mixer.Mixer(Geometry()))
        for source, port in zip(laws, range(len(sizes)), strict=True):
            builder.Connect(source.get_output_port(), system.get_input_port(port))
        builder.Connect(knees.get_output_port(), system.GetInputPort("estimate"))
        out = system.get_output_port()
    elif kind == "symbolic":
        from pydrake.systems.primitives import Multiplexer

        u = MakeVectorVariable(sum(sizes) + ESTIMATE.size, "u")
        parts, k = [], 0
        for n in sizes:
            parts.append(list(u[k:k + n]))
            k += n
        # mix itself on symbolic variables (numpy's sin of an Expression is Drake's)
        expressions = mixer.mix(*parts, list(u[k:]), link)
        system = builder.AddSystem(SymbolicVectorSystem(input=u, output=expressions))
        mux = builder.AddSystem(Multiplexer([*sizes, ESTIMATE.size]))
        for port, source in enumerate([*laws, knees]):
            builder.Connect(source.get_output_port(), mux.get_input_port(port))
        builder.Connect(mux.get_output_port(), system.get_input_port())
        out = system.get_output_port()
    else:  # the sources and a logger of six values alone
        out = builder.AddSystem(ConstantVectorSource(np.zeros(6))).get_output_port()
    LogVectorOutput(out, builder, TICK_S)
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    return simulator


def compare_torques(samples: int):
    """(bit-identical?, the largest difference in N m) of the two systems' torques on
    ``samples`` random inputs (knees between 0.3 and 2.8 rad)."""
    from pydrake.symbolic import MakeVectorVariable
    from pydrake.systems.primitives import SymbolicVectorSystem

    from diablo_drake.control import mixer
    from diablo_drake.params import Geometry
    from diablo_drake.signals import ESTIMATE

    sizes = [size for _, size in mixer.MIXER_INPUTS]
    python = mixer.Mixer(Geometry())
    u = MakeVectorVariable(sum(sizes) + ESTIMATE.size, "u")
    parts, k = [], 0
    for n in sizes:
        parts.append(list(u[k:k + n]))
        k += n
    symbolic = SymbolicVectorSystem(input=u, output=mixer.mix(
        *parts, list(u[k:]), Geometry().thigh_length_m))
    py_context, sym_context = python.CreateDefaultContext(), symbolic.CreateDefaultContext()
    rng = np.random.default_rng(1)
    a, b = [], []
    for _ in range(samples):
        laws = [rng.normal(scale=10.0, size=n) for n in sizes]
        estimate = rng.normal(size=ESTIMATE.size)
        estimate[[ESTIMATE["knee_left"], ESTIMATE["knee_right"]]] = rng.uniform(0.3, 2.8, 2)
        for port, value in enumerate(laws):
            python.get_input_port(port).FixValue(py_context, value)
        python.GetInputPort("estimate").FixValue(py_context, estimate)
        symbolic.get_input_port().FixValue(sym_context, np.concatenate([*laws, estimate]))
        a.append(python.get_output_port().Eval(py_context).copy())
        b.append(symbolic.get_output_port().Eval(sym_context).copy())
    a, b = np.array(a), np.array(b)
    return a.tobytes() == b.tobytes(), float(np.abs(a - b).max())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=12)
    parser.add_argument("--out", type=Path, default=HERE / "symbolic_cost.json")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    import run
    import variants

    run.quiet()
    simulators = {kind: _diagram(kind) for kind in ("empty", "python", "symbolic")}
    samples = variants.measure(simulators, args.rounds, CHUNK_S, warmup_s=CHUNK_S)
    quartile = {kind: variants.lower_quartile(v) for kind, v in samples.items()}
    empty = quartile["empty"]
    own = {kind: q - empty for kind, q in quartile.items() if kind != "empty"}
    same, largest = compare_torques(1000)
    result = {"rounds": args.rounds, "load": os.getloadavg(), "samples_us": samples,
              "own_us_per_tick": own, "bit_identical": same, "largest_difference_nm": largest,
              "machine": run.machine()}
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"the mixer's law, its own cost per tick: Python Mixer {own['python']:.1f} µs, "
          f"C++ SymbolicVectorSystem {own['symbolic']:.1f} µs (the sources and the logger "
          f"alone: {empty:.1f} µs); the torques "
          + ("bit-identical" if same else f"differ, by at most {largest:.3g} N m"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
