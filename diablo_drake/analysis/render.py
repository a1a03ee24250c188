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


class RenderError(ValueError):
    """Rendering cannot proceed; the message says why (the CLI exits 2)."""


def canonical_ids(dot_text: str) -> str:
    """Drake names graph nodes by system id (``s126``, ``cluster126diagram``), which depends on
    how many systems the process built before; renumber them by first appearance so the
    committed graphs do not change from run to run."""
    ids: dict[str, str] = {}

    def renumber(match: re.Match) -> str:
        return match.group(1) + ids.setdefault(match.group(2), str(len(ids)))

    return re.sub(r"(\bs|\bdigraph _|\bcluster|\bclusters)(\d+)", renumber, dot_text)


def graphs(built=None) -> dict[str, str]:
    """{"diablo", "station", "controller"} -> dot text of a built diagram (default: the
    ``balance`` scenario's simulation build)."""
    if built is None:
        from diablo_drake.config import load_config
        from diablo_drake.diagram import build_diablo_diagram

        built = build_diablo_diagram(load_config("balance", warn=False))
    return {
        "diablo": canonical_ids(built.diagram.GetGraphvizString(max_depth=1)),
        "station": canonical_ids(built.station.GetGraphvizString(max_depth=1)),
        "controller": canonical_ids(built.controller.GetGraphvizString(max_depth=1)),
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


def cli_render(args) -> int:
    for path in render(args.out):
        print(path)
    return 0
