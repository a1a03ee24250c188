"""examples/: each script runs in quick mode (in a fresh process, in a scratch folder) and
prints or writes what it says; examples/quickstart.ipynb executes headless; plot_result
returns its figure and leaves a chosen backend alone."""

import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name, *args, cwd, timeout=300):
    env = dict(os.environ)
    env.pop("DISPLAY", None)  # headless, as in CI
    env.pop("WAYLAND_DISPLAY", None)
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{name} exited {done.returncode}:\n{done.stdout}\n" \
                                 f"{done.stderr[-3000:]}"
    return done.stdout


def test_simulate_and_plot(tmp_path):
    out = run_example("simulate_and_plot.py", "--quick", cwd=tmp_path)
    assert "<SimulationResult 'yaw-turn': 1.50 s, did not fall" in out
    assert re.search(r"fell\s+False", out)
    assert "wrote plot: out/yaw-turn.png (6 axes)" in out
    png = tmp_path / "out" / "yaw-turn.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20_000


def test_crosscheck(tmp_path):
    pytest.importorskip("mujoco")
    out = run_example("crosscheck.py", "--quick", cwd=tmp_path)
    assert "balance: within tolerance: True" in out
    # both engines' wheel torques peak at the same clamp (the motors' envelope) at the start
    drake, mujoco = re.search(r"max_abs_wheel_torque_nm\s+(\S+)\s+(\S+)\s.*ok", out).groups()
    assert drake == mujoco
    assert "MuJoCo alone, yaw gain x0.5: fell False" in out
    png = tmp_path / "out" / "crosscheck.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_linearize_and_controllability(tmp_path):
    out = run_example("linearize_and_controllability.py", "--quick", cwd=tmp_path)
    assert "IsControllable: True (controllability matrix rank 6 of 6)" in out
    assert "augmented (8 states) controllable: True" in out
    # Drake's Linearize agrees with the package's model, and Drake's discrete LQR with
    # the controller's design.
    a_error, b_error = (float(v) for v in re.search(
        r"max \|A - A_package\| = (\S+), max \|B - B_package\| = (\S+)", out).groups())
    assert a_error < 1e-8 and b_error < 1e-8
    k_error = float(re.search(r"vs design.design_balance: max \|dK\| / max\|K\| = (\S+)",
                              out).group(1))
    assert k_error < 1e-8
    assert "3D closed loop at L = 0.200 m: <ClosedLoopAnalysis: " in out
    assert "stable: True" in out
    assert re.search(r"plant controllability: rank \d+ of the \d+ states", out)
    assert "groups ['rollers']" in out  # only the free rollers are uncontrollable


def test_custom_controller(tmp_path):
    out = run_example("custom_controller.py", "--quick", cwd=tmp_path)
    rows = {}
    for line in out.splitlines():
        match = re.match(r"(.+?)\s+(True|False)\s+([\d.]+) m/s", line)
        if match:
            rows[match.group(1)] = (match.group(2), float(match.group(3)))
    assert set(rows) == {"built-in (scheduled LQR)", "fixed-gain, default Q",
                         "fixed-gain, speed x16"}
    assert all(fell == "False" for fell, _ in rows.values())  # every law balances
    assert "(FixedGainLQR)" in out  # the registered law is the one that ran
    # the re-weighted speed error tracks the speed better than the default Q
    assert rows["fixed-gain, speed x16"][1] < rows["fixed-gain, default Q"][1]
    assert "custom laws balanced: True" in out


def test_closed_loop_bode(tmp_path):
    pytest.importorskip("control")
    out = run_example("closed_loop_bode.py", "--quick", cwd=tmp_path)
    assert "(stable), inputs ['command.speed'], outputs ['speed', 'pitch']>" in out
    dc_gain = float(re.search(r"command -> speed DC gain (\S+)", out).group(1))
    assert abs(dc_gain - 1.0) < 5e-3  # the integral action: speed follows the command
    error = float(re.search(r"max \|difference\| (\S+)% of the peak", out).group(1))
    assert error < 10.0  # tests/test_io_model.py states the bound
    png = tmp_path / "out" / "closed_loop_bode.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_monte_carlo(tmp_path):
    pytest.importorskip("distributed")
    out = run_example("monte_carlo.py", "--quick", cwd=tmp_path)
    assert "montecarlo balance on drake: 2 runs of 1 s" in out
    assert "software errors: 0" in out
    kind = "DataFrame" if _has("pandas") else "csv rows"
    assert f"wrote table: out/montecarlo.csv; read back as {kind}, 2 rows:" in out
    lines = (tmp_path / "out" / "montecarlo.csv").read_text().splitlines()
    assert lines[0].startswith("seed,") and len(lines) == 3
    assert (tmp_path / "out" / "montecarlo.csv.summary.json").exists()
    header = out.splitlines()[out.splitlines().index(next(
        line for line in out.splitlines() if line.startswith("wrote table"))) + 1]
    assert header.split()[:3] == ["seed", "head_mass_scale", "wheel_friction"]


def test_monte_carlo_table_without_pandas(tmp_path, monkeypatch):
    sys.path.insert(0, str(EXAMPLES))
    try:
        import monte_carlo
    finally:
        sys.path.remove(str(EXAMPLES))
    path = tmp_path / "t.csv"
    columns = monte_carlo.SHOWN
    path.write_text(",".join(columns) + "\n" + ",".join(["0.123456789"] * len(columns)) + "\n")
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas -> ImportError
    table = monte_carlo.read_table(path)
    assert isinstance(table, list) and len(table) == 1
    text = monte_carlo.show(table)
    assert text.splitlines()[0].split() == columns
    assert "0.1235" in text.splitlines()[1]


def _has(module):
    import importlib.util

    return importlib.util.find_spec(module) is not None


def test_quickstart_notebook(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    monkeypatch.setenv("DIABLO_MESHCAT_WAIT_S", "0")  # no browser: the live run skips
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's inline backend
    nb = nbformat.read(EXAMPLES / "quickstart.ipynb", as_version=4)
    assert all(not cell.get("outputs") for cell in nb.cells if cell.cell_type == "code"), \
        "commit the notebook without outputs"
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream") + "".join(
        o.data.get("text/plain", "") for o in outputs if "data" in o)
    assert "did not fall" in text
    assert "controllable: True rank 6 of 6" in text
    assert "<ClosedLoopAnalysis: " in text and "(stable)" in text
    assert "uncontrollable: " in text
    assert re.search(r"Meshcat could not start|no browser attached: skipped", text)
    kinds = [kind for o in outputs if "data" in o for kind in o.data]
    assert "image/png" in kinds  # the figure, inline
    if shutil.which("dot"):
        assert "image/svg+xml" in kinds  # the diagram
        assert (tmp_path / "out" / "diagrams" / "diablo.svg").exists()


PLOT_CHECK = textwrap.dedent("""
    import sys
    import matplotlib
    {before}
    from diablo_drake import DiabloSimulation
    from diablo_drake.scenarios.plot import plot_result

    result = DiabloSimulation("balance").run(0.2)
    fig = plot_result(result)
    fig2 = plot_result(result, sys.argv[1])
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure
    assert isinstance(fig, Figure) and isinstance(fig2, Figure)
    print(matplotlib.get_backend().lower(), len(plt.get_fignums()))
""")


@pytest.mark.parametrize("before, backend, open_figures", [
    # a script or the CLI: headless, pyplot not imported -> Agg; the written figure closed
    ("", "agg", 1),
    # a notebook or a session that chose its backend: left alone, both figures kept
    ("matplotlib.use('svg')\nimport matplotlib.pyplot", "svg", 2),
])
def test_plot_result_backend(tmp_path, before, backend, open_figures):
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MPLBACKEND")}
    path = tmp_path / "plot.png"
    done = subprocess.run([sys.executable, "-c", PLOT_CHECK.format(before=before), str(path)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split() == [backend, str(open_figures)]
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_teleop(tmp_path):
    out = run_example("teleop.py", "--quick", cwd=tmp_path)
    assert "after jump" in out and "jump |" in out  # the mode line shows the jump
    match = re.search(r"drove ([\d.]+) m, turned ([\d.-]+) rad, highest wheel clearance "
                      r"([\d.]+) m, fell: (\w+)", out)
    assert match, out
    drove, turned, clearance, fell = match.groups()
    assert float(drove) > 0.8 and float(turned) > 0.3 and float(clearance) > 0.03
    assert fell == "False"
