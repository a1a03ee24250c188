"""`diablo-drake render`: the diagram graphs as Graphviz ``.dot`` and ``.svg``.

``diablo.dot`` is the top-level simulation diagram (``GetGraphvizString(max_depth=1)``: the
controller subdiagram as one box), ``controller.dot`` the controller subdiagram (estimator,
five controllers, mixer). The SVGs come from Graphviz's ``dot`` program.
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


def graphs() -> dict[str, str]:
    """{"diablo": dot text, "controller": dot text} of the simulation build."""
    from diablo_drake.analysis.closed_loop import standing_commands
    from diablo_drake.diagram import DiagramConfig, build_diablo_diagram

    built = build_diablo_diagram(DiagramConfig(commands=standing_commands(0.2)))
    return {
        "diablo": canonical_ids(built.diagram.GetGraphvizString(max_depth=1)),
        "controller": canonical_ids(built.systems["controller"].GetGraphvizString(max_depth=1)),
    }


def render(out_dir, dot_program: str | None = None) -> list[Path]:
    """Write ``diablo.dot/.svg`` and ``controller.dot/.svg`` into ``out_dir`` (created)."""
    dot = dot_program or shutil.which("dot")
    if dot is None or not Path(dot).exists():
        raise RenderError("Graphviz's `dot` program is missing (needed for the SVGs): "
                          "apt-get install graphviz")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise RenderError(f"--out={out_dir}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in graphs().items():
        dot_path, svg_path = out / f"{name}.dot", out / f"{name}.svg"
        dot_path.write_text(text)
        done = subprocess.run([dot, "-Tsvg", str(dot_path), "-o", str(svg_path)],
                              capture_output=True, text=True, timeout=120)
        if done.returncode != 0:
            first = (done.stderr.strip().splitlines() or ["no message"])[0]
            raise RenderError(f"dot failed on {dot_path}: {first}")
        written += [dot_path, svg_path]
    return written


def cli_render(args) -> int:
    for path in render(args.out):
        print(path)
    return 0
