"""The command line: keys of `analyze --json`, exit codes on bad input, the description each
subcommand's --help opens with, and the library left free of the command line."""

import argparse
import json
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import run_cli

import diablo_drake
from diablo_drake.cli import build_parser, main
from diablo_drake.errors import InputError
from diablo_drake.yaml_io import ConfigError

ROOT = Path(__file__).resolve().parents[1]

KEYS = {
    "leg_length_m", "dt_s", "state_names", "input_names", "parameters", "A", "B",
    "controllability_rank", "observability_rank", "open_loop_eigenvalues", "Q", "R", "K",
    "closed_loop_eigenvalue_magnitudes", "gain_schedule",
}
PARAMETER_KEYS = {"m_head", "m_leg", "m_wheel", "I_head", "I_leg", "I_wheel", "L", "L_w", "l",
                  "phi", "R", "g"}


def _run(*args):
    return run_cli(*args, timeout=120)


def test_analyze_json_has_the_contract_keys():
    out = _run("analyze", "--leg-length", "0.15", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report.keys() >= KEYS
    assert report["parameters"].keys() >= PARAMETER_KEYS
    assert report["leg_length_m"] == 0.15
    assert np.array(report["A"]).shape == (8, 8) and np.array(report["B"]).shape == (8, 2)
    assert np.array(report["K"]).shape == (2, 8)
    assert report["controllability_rank"] == 8
    assert max(report["closed_loop_eigenvalue_magnitudes"]) < 1
    assert {"leg_lengths_m", "max_fit_error"} <= report["gain_schedule"].keys()
    assert all(len(z) == 2 for z in report["open_loop_eigenvalues"])


def test_analyze_human_report(capsys):
    assert main(["analyze"]) == 0
    assert "Spectral radius" in capsys.readouterr().out


def test_bad_leg_length_exits_2_with_one_line():
    out = _run("analyze", "--leg-length", "0.5")
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0
    assert "leg_length_m=0.5" in out.stderr and "Traceback" not in out.stderr


def test_bad_weights_and_unknown_keys_exit_2(tmp_path, capsys):
    bad_q = tmp_path / "q.yaml"
    bad_q.write_text("balance: {Q_diag: [-1, 1, 1, 1, 1, 1, 1, 1]}\n")
    assert main(["analyze", "--params", str(bad_q)]) == 2
    # the balance design's one validator: the same declared range as a scenario's
    assert "balance.Q_diag[0]=-1.0: allowed range [0, 1e+09]" in capsys.readouterr().err
    unknown = tmp_path / "u.yaml"
    unknown.write_text("balance: {q_diagonal: [1]}\n")
    assert main(["analyze", "--params", str(unknown)]) == 2
    assert "q_diagonal" in capsys.readouterr().err


@pytest.mark.parametrize("args, params, named", [
    (["analyze", "--pitch", "10"], None, "--pitch=10.0"),
    (["analyze", "--pitch", "nan"], None, "--pitch=nan"),
    (["analyze", "--model", "3d", "--pitch", "0.5"], None, "--model 2d only"),
    (["analyze"], "geometry: {wheel_radius_m: 0.2}\n", "geometry cannot be overridden"),
    (["analyze"], "gravity: 5.0\n", "gravity cannot be overridden"),
    (["analyze"], "balance: {schedule_points: 0}\n", "balance.schedule_points=0"),
    (["analyze"], "balance: {dt_s: 0.5}\n", "balance.dt_s=0.5"),
    (["analyze"], "", "the file is empty"),
    (["render", "--out", "/proc/no_such_dir/x"], None, "/proc/no_such_dir"),
    (["montecarlo", "balance", "--n", "2", "--workers", "1000"], None, "--workers=1000"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, params, named):
    if params is not None:
        path = tmp_path / "params.yaml"
        path.write_text(params)
        args = [*args, "--params", str(path)]
    main_out = _run(*args)
    lines = [line for line in main_out.stderr.splitlines() if not line.startswith("WARNING")]
    assert main_out.returncode == 2, main_out.stderr
    assert len(lines) == 1 and named in lines[0], main_out.stderr


def test_simulate_log_into_a_directory_exits_2(tmp_path):
    out = _run("simulate", "balance", "--duration", "0.01", "--log", str(tmp_path))
    assert out.returncode == 2 and str(tmp_path) in out.stderr and "Traceback" not in out.stderr


def test_analyze_refuses_params_that_are_not_a_mapping(tmp_path, capsys):
    path = tmp_path / "list.yaml"
    path.write_text("[1, 2]\n")
    assert main(["analyze", "--params", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == (f"diablo-drake analyze: error: --params {path}: expected a mapping of "
                   "DiabloConfig's fields\n")


def test_each_subcommand_help_opens_with_its_description():
    parser = build_parser()
    (choices,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    listed = {a.dest: a.help for a in choices._choices_actions}
    assert set(listed) == set(choices.choices)
    for name, sub in choices.choices.items():
        assert sub.description == listed[name] and "\n" not in sub.description, name
        opening = sub.format_help().split("\n\n")[1]  # after the usage lines
        assert " ".join(opening.split()) == sub.description, name


def test_bad_input_has_one_base_class():
    from diablo_drake.analysis.render import RenderError
    from diablo_drake.cli.options import UsageError
    from diablo_drake.control.design import DesignError
    from diablo_drake.mujoco.loop import UnsupportedConfigError

    for kind in (ConfigError, UsageError, DesignError, RenderError, UnsupportedConfigError):
        assert issubclass(kind, InputError) and issubclass(kind, ValueError), kind
    assert "InputError" in diablo_drake.__all__ and diablo_drake.InputError is InputError


def test_the_library_leaves_the_command_line_to_the_cli_package():
    """Outside diablo_drake/cli/ nothing imports the command line or takes its parsed
    arguments."""
    for path in (ROOT / "diablo_drake").rglob("*.py"):
        if "cli" in path.relative_to(ROOT / "diablo_drake").parts or path.name == "__main__.py":
            continue
        text = path.read_text()
        assert not re.search(r"^\s*(from|import) diablo_drake\.cli\b", text, re.M), path
        assert not re.search(r"\bdef cli_\w+\(|\bargs\.\w+", text), path
