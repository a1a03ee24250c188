"""The package as a user installs it: a wheel in a fresh venv simulates `balance` from another
folder, with the robot model loaded from the installed package data; `--version`; the
optional `montecarlo` extra's message; `roa --help` says what `roa` runs."""

import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from helpers import run_cli

import diablo_drake
from diablo_drake.cli import main

ROOT = Path(__file__).resolve().parents[1]
#: The environment of a user's shell in the fresh venv: nothing that points into this project.
CLEAN_ENV = {k: v for k, v in os.environ.items()
             if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONSTARTUP")}
# What a build from the working tree must not pick up (a stale build/ would go into the wheel).
NOT_SOURCE = (".venv", ".git", "build", "dist", "out", "*.egg-info", "__pycache__",
              ".pytest_cache", ".ruff_cache")


def _run(cmd, timeout=600, **kw):
    out = subprocess.run([str(c) for c in cmd], capture_output=True, text=True,
                         timeout=timeout, **kw)
    assert out.returncode == 0, f"{cmd}:\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"
    return out


def venv_site(venv: Path) -> Path:
    (site,) = (venv / "lib").glob("python3*/site-packages")
    return site


@pytest.fixture(scope="module")
def fresh_venv(tmp_path_factory):
    """A venv with only the wheel of this tree installed (no editable install), which sees the
    project venv's third-party packages (drake, numpy, ...) through a .pth line."""
    tmp = tmp_path_factory.mktemp("packaging")
    src, dist, venv = tmp / "src", tmp / "dist", tmp / "venv"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*NOT_SOURCE))
    _run([sys.executable, "-m", "pip", "wheel", src, "--no-deps", "-w", dist, "-q"])
    (wheel,) = dist.glob("diablo_drake-*.whl")
    shutil.rmtree(src)
    _run([sys.executable, "-m", "venv", "--without-pip", venv])
    python = venv / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "-q", wheel])
    site = venv_site(venv)
    # A plain path line: the project's site-packages joins sys.path, but its own .pth files
    # (the editable install's finder among them) are not run.
    (site / "project_venv.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return tmp, venv


@pytest.mark.slow
def test_the_installed_package_is_the_wheel_not_the_source_tree(fresh_venv):
    tmp, venv = fresh_venv
    probe = ("import json, sys, diablo_drake\n"
             "from diablo_drake.model import robot\n"
             "print(json.dumps({'file': diablo_drake.__file__, 'models': str(robot.MODELS_DIR),"
             " 'urdf': (robot.MODELS_DIR / 'diablo.urdf').is_file(),"
             " 'xml': robot.PACKAGE_XML.is_file(),"
             " 'finders': [repr(f) for f in sys.meta_path],"
             " 'modules': [m for m in sys.modules if 'editable' in m]}))")
    info = json.loads(_run([venv / "bin" / "python", "-c", probe], cwd=tmp,
                           env=CLEAN_ENV).stdout)
    assert Path(info["file"]).is_relative_to(venv), info["file"]
    assert Path(info["models"]).is_relative_to(venv), info["models"]
    assert info["urdf"] and info["xml"]
    assert not any("editable" in f.lower() for f in info["finders"]), info["finders"]
    assert info["modules"] == []


@pytest.mark.slow
def test_the_installed_cli_simulates_balance_from_another_folder(fresh_venv):
    tmp, venv = fresh_venv
    # PYTHONVERBOSE: the interpreter names the file of every module it imports, so the run
    # itself shows where diablo_drake.models (the package the model files are read from) was.
    out = _run([venv / "bin" / "diablo-drake", "simulate", "balance", "--duration", "0.3",
                "--json"], cwd=tmp, env=dict(CLEAN_ENV, PYTHONVERBOSE="1"))
    metrics = json.loads(out.stdout)
    assert metrics["fell"] is False
    loaded = {Path(p) for p in re.findall(r"(/[^\s']*?models/__init__\.py)", out.stderr)}
    ours = {p for p in loaded if "diablo" in str(p) or p.is_relative_to(ROOT)}
    assert ours == {venv_site(venv) / "diablo_drake" / "models" / "__init__.py"}, ours


def test_version_is_the_package_metadata():
    out = run_cli("--version", timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout == f"diablo-drake {diablo_drake.__version__}\n"
    assert importlib.metadata.version("diablo-drake") == diablo_drake.__version__


def test_montecarlo_without_dask_names_the_extra(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # `import` raises ImportError
    assert main(["montecarlo", "balance", "--n", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "pip install 'diablo-drake[montecarlo]'" in err[0]


def test_roa_help_names_the_leg_lengths_it_runs(capsys):
    from diablo_drake.analysis.roa import LEG_LENGTHS_M

    with pytest.raises(SystemExit):
        main(["roa", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default 0.2" not in text
    for L in LEG_LENGTHS_M:
        assert f"{L:.2f}" in text
