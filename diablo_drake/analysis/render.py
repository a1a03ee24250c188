"""`diablo-drake render`: the diagram graphs as Graphviz ``.dot`` and ``.svg``.

``diablo.dot`` is the top-level simulation diagram (``GetGraphvizString(max_depth=1)``: the
station and the controller as one box each), ``station.dot`` the robot's side (plant,
sensors, motors), ``controller.dot`` the controller (estimator, five controllers, mixer,
modes, supervisor). The SVGs come from Graphviz's ``dot`` program.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

from diablo_drake.errors import InputError


class RenderError(InputError):
    """Rendering cannot proceed; the message says why (the CLI exits 2)."""


def canonical_ids(dot_text: str) -> str:
    """Drake names graph nodes by system id (``s126``, ``cluster126diagram``), which depends on
    how many systems the process built before; renumber them by first appearance so the
    committed graphs do not change from run to run."""
    ids: dict[str, str] = {}

    def renumber(match: re.Match) -> str:
        return match.group(1) + ids.setdefault(match.group(2), str(len(ids)))

    return re.sub(r"(\bs|\bdigraph _|\bcluster|\bclusters)(\d+)", renumber, dot_text)


def _quote(text: str) -> str:
    return '"' + str(text).replace('"', r'\"') + '"'


def _kind(system) -> str:
    """A system's class without the scalar-type suffix (``BalanceController_[float]``)."""
    name = type(system).__name__
    return re.sub(r"_?\W*float\W*$|_𝓣.*$", "", name)


def _layers(nodes, edges, first=()) -> dict:
    """Longest-path layer of each node from the sources, feedback edges (those closing a
    cycle, found depth first from ``first``, then the other sources) left out."""
    succ = {n: [] for n in nodes}
    for a, b in edges:
        succ[a].append(b)
    back, state = set(), {}

    def visit(n):
        state[n] = 1
        for m in succ[n]:
            if state.get(m) == 1:
                back.add((n, m))
            elif m not in state:
                visit(m)
        state[n] = 2

    # from the sources (the diagram's inputs, then systems fed by nothing), so that the
    # edge closing a loop is the one that goes back toward them (e.g. a status fed back)
    has_input = {b for _, b in edges}
    for n in sorted(nodes, key=lambda n: (n not in first, n in has_input)):
        if n not in state:
            visit(n)
    layer = dict.fromkeys(nodes, 0)
    for _ in nodes:  # relax: at most len(nodes) passes on a DAG
        changed = False
        for a, b in edges:
            if (a, b) not in back and layer[b] < layer[a] + 1:
                layer[b], changed = layer[a] + 1, True
        if not changed:
            break
    return layer, back


def overview_dot(diagram, title: str | None = None) -> str:
    """A compact graph of one diagram level: a box per subsystem (its name and class), an
    arrow per connection labelled with the signal's name, the diagram's own inputs and
    outputs as small ellipses, laid out top to bottom in signal order (feedback arrows
    dashed). Readable at page width where Drake's full port tables are not. Loggers and
    constant sources are left out (``*_log``, ``no_*``).
    """
    from pydrake.systems.framework import InputPortIndex, OutputPortIndex

    def hidden(system):
        name = system.get_name()
        return name.endswith("_log") or name.startswith("no_")

    ids, node_lines = {}, []
    for k, system in enumerate(diagram.GetSystems()):
        if hidden(system):
            continue
        ids[system.get_name()] = f"n{k}"
        node_lines.append(f"n{k} [label=<<b>{system.get_name()}</b><br/>"
                          f"<font point-size='8'>{_kind(system)}</font>>];")
    edges = {}
    for (dst, _dst_port), (src, src_port) in diagram.connection_map().items():
        if hidden(src) or hidden(dst):
            continue
        key = (ids[src.get_name()], ids[dst.get_name()])
        edges.setdefault(key, []).append(src.get_output_port(int(src_port)).get_name())
    for i in range(diagram.num_input_ports()):
        name = diagram.get_input_port(i).get_name()
        node_lines.append(f'in{i} [label={_quote(name)}, shape=ellipse, fillcolor="#fff3d6"];')
        for dst, _ in diagram.GetInputPortLocators(InputPortIndex(i)):
            if not hidden(dst):
                edges.setdefault((f"in{i}", ids[dst.get_name()]), []).append("")
    for i in range(diagram.num_output_ports()):
        name = diagram.get_output_port(i).get_name()
        src, _ = diagram.get_output_port_locator(OutputPortIndex(i))
        if hidden(src):
            continue
        node_lines.append(f'out{i} [label={_quote(name)}, shape=ellipse, '
                          'fillcolor="#e3f5e1"];')
        edges.setdefault((ids[src.get_name()], f"out{i}"), []).append("")
    nodes = [line.split(" ", 1)[0] for line in node_lines]
    # The signal flow starts at the command (the controller) or the torque command (the
    # station): the loops are closed by what comes back (status, joint rates, sensors).
    first = [f"in{i}" for i in range(diagram.num_input_ports())
             if diagram.get_input_port(i).get_name() in ("command", "torque_command")]
    layer, back = _layers(nodes, sorted(edges), first)
    # size: at most 16.5 in (1584 px at 96 dpi) wide; graphviz scales down to fit
    lines = [f"digraph {_quote(title or diagram.get_name())} {{",
             "rankdir=TB; ranksep=0.45; nodesep=0.2; size=\"16.5,40\";",
             'node [shape=box, style="rounded,filled", fillcolor="#eef3fb", '
             'fontname="Helvetica", fontsize=11];',
             'edge [fontname="Helvetica", fontsize=9, color="#555555"];',
             f"label={_quote(title or diagram.get_name())}; labelloc=t; fontname=Helvetica;",
             *node_lines]
    for rank in sorted(set(layer.values())):
        same = " ".join(n for n in nodes if layer[n] == rank)
        lines.append(f"{{rank=same; {same}}}")
    for (a, b), names in sorted(edges.items()):
        label = ", ".join(sorted({n for n in names if n}))
        attrs = [f"label={_quote(label)}"] if label else []
        if (a, b) in back:
            attrs += ["style=dashed", "constraint=false"]
        lines.append(f"{a} -> {b}" + (f" [{', '.join(attrs)}];" if attrs else ";"))
    lines.append("}")
    return "\n".join(lines) + "\n"


def graphs(built=None) -> dict[str, str]:
    """{"diablo", "station", "controller"} -> dot text of a built diagram (default: the
    ``balance`` scenario's simulation build)."""
    if built is None:
        from diablo_drake.config import load_config
        from diablo_drake.diagram import build_diablo_diagram

        built = build_diablo_diagram(load_config("balance", warn=False))
    return {
        # Drake's own graphs, every port (wide: for reading one system's wiring)
        "diablo": canonical_ids(built.diagram.GetGraphvizString(max_depth=1)),
        "station": canonical_ids(built.station.GetGraphvizString(max_depth=1)),
        "controller": canonical_ids(built.controller.GetGraphvizString(max_depth=1)),
        # the views for people: one box per system, page-width
        "overview": overview_dot(built.diagram, "DIABLO: station, controller, commands"),
        "controller_overview": overview_dot(built.controller, "controller"),
        "station_overview": overview_dot(built.station, "station"),
    }


def render_diagram(built, out_dir, *, formats=("svg",), dot_program: str | None = None
                   ) -> list[Path]:
    """Write ``NAME.dot`` and ``NAME.<format>`` of ``built``'s top level, station and
    controller into ``out_dir`` (created). Formats need Graphviz's ``dot``."""
    dot = dot_program or shutil.which("dot")
    if formats and (dot is None or not Path(dot).exists()):
        raise RenderError("Graphviz's `dot` program is missing (needed for the SVGs): "
                          "apt-get install graphviz")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise RenderError(f"--out={out_dir}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in graphs(built).items():
        dot_path = out / f"{name}.dot"
        dot_path.write_text(text)
        written.append(dot_path)
        for fmt in formats:
            path = out / f"{name}.{fmt}"
            done = subprocess.run([dot, f"-T{fmt}", str(dot_path), "-o", str(path)],
                                  capture_output=True, text=True, timeout=120)
            if done.returncode != 0:
                first = (done.stderr.strip().splitlines() or ["no message"])[0]
                raise RenderError(f"dot failed on {dot_path}: {first}")
            written.append(path)
    return written


def render(out_dir, dot_program: str | None = None, built=None) -> list[Path]:
    """Write the default diagram's (or ``built``'s) graphs into ``out_dir``: ``.dot`` and
    ``.svg``."""
    if built is None:
        from diablo_drake.config import load_config
        from diablo_drake.diagram import build_diablo_diagram

        built = build_diablo_diagram(load_config("balance", warn=False))
    return render_diagram(built, out_dir, dot_program=dot_program)
