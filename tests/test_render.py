"""`diablo-drake render`: the graphs are written, readable by Graphviz, and the committed ones
under diagrams/ are the current diagram's (same nodes and edges, in any order)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from diablo_drake.analysis.render import RenderError, graphs, render

ROOT = Path(__file__).resolve().parents[1]


def test_graphs_name_the_systems():
    g = graphs()
    for name in ("station", "controller", "commands"):
        assert f"name={name}" in g["diablo"]
    for name in ("plant", "motors", "imu", "encoders"):  # inside the station diagram
        assert f"name={name}" in g["station"]
    for name in ("estimator", "balance_controller", "height_controller", "roll_controller",
                 "yaw_controller", "split_controller", "mixer"):
        assert f"name={name}" in g["controller"]


@pytest.mark.parametrize("name", ["diablo", "station", "controller", "overview",
                                  "controller_overview", "station_overview"])
def test_committed_diagrams_are_current(name):
    committed = (ROOT / "diagrams" / f"{name}.dot").read_text().splitlines()
    current = graphs()[name].splitlines()
    assert sorted(committed) == sorted(current), "run: diablo-drake render --out diagrams"
    assert (ROOT / "diagrams" / f"{name}.svg").stat().st_size > 1000


@pytest.mark.skipif(shutil.which("dot") is None, reason="graphviz is not installed")
def test_cli_render_writes_svg(tmp_path):
    done = subprocess.run([sys.executable, "-m", "diablo_drake", "render", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    for name in ("diablo", "controller"):
        svg = (tmp_path / f"{name}.svg").read_text()
        assert svg.lstrip().startswith("<?xml") and "<svg" in svg


def test_render_errors_are_clear(tmp_path):
    file = tmp_path / "a_file"
    file.write_text("")
    with pytest.raises(RenderError, match="not a folder"):
        render(file)
    with pytest.raises(RenderError, match="graphviz"):
        render(tmp_path / "x", dot_program=str(tmp_path / "no_dot_here"))


@pytest.mark.parametrize("name", ["overview", "controller_overview", "station_overview"])
def test_overviews_fit_a_page(tmp_path, name):
    """The views for people render at most ~1600 px wide at 96 dpi (dot's PNG default)."""
    import shutil
    import struct
    import subprocess

    if shutil.which("dot") is None:
        pytest.skip("Graphviz's dot is not installed")
    dot_path = tmp_path / f"{name}.dot"
    dot_path.write_text(graphs()[name])
    png = tmp_path / f"{name}.png"
    subprocess.run(["dot", "-Tpng", str(dot_path), "-o", str(png)], check=True)
    with open(png, "rb") as f:
        f.read(16)
        width, _ = struct.unpack(">II", f.read(8))
    assert width <= 1600
