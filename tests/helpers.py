"""Helpers shared by the tests (imported as a top-level module; see conftest.py)."""

import subprocess
import sys

import numpy as np
import pytest

from diablo_drake.scenarios.config import load_scenario
from diablo_drake.yaml_io import ConfigError


def run_cli(*args, timeout=300):
    """``python -m diablo_drake ARGS`` in a fresh process, output captured as text."""
    return subprocess.run([sys.executable, "-m", "diablo_drake", *args],
                          capture_output=True, text=True, timeout=timeout)


def error_lines(stderr):
    """stderr without Drake's own log lines."""
    return [line for line in stderr.splitlines() if not line.startswith(("WARNING:drake",
                                                                         "INFO:drake"))]


def assert_scenario_error(tmp_path, text, match):
    """Loading a scenario file holding ``text`` is one ConfigError line matching ``match``."""
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as err:
        load_scenario(path)
    assert "\n" not in str(err.value)


def delayed_spectral_radius(Ad, Bd, K, ticks):
    """Spectral radius of x_{k+1} = Ad x_k - Bd K x_{k - ticks} (a shift register of states):
    the design in the diagram's pipeline (estimator, controller)."""
    n = Ad.shape[0]
    A = np.zeros((n * (ticks + 1), n * (ticks + 1)))
    A[:n, :n] = Ad
    A[:n, n * ticks:] -= Bd @ K
    for i in range(ticks):
        A[n * (i + 1):n * (i + 2), n * i:n * (i + 1)] = np.eye(n)
    return np.abs(np.linalg.eigvals(A)).max()
