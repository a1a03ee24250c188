"""Margins of the balance loop against python-control and against eigenvalues."""

import math

import control
import numpy as np
import pytest

from diablo_drake.analysis import margins as mg
from diablo_drake.analysis.closed_loop import delayed_design_loop
from diablo_drake.control import design


@pytest.fixture(scope="module")
def loop():
    result = design.design_balance(0.20)
    return result, mg.balance_loop(result)


def _siso_ss(s: mg.Loop):
    return control.ss(s.A, s.B, -s.C, np.zeros((1, 1)), s.dt)


def test_broken_loop_closes_to_the_delayed_design_loop(loop):
    result, lp = loop
    closed = np.sort(np.abs(np.linalg.eigvals(lp.closed())))
    reference = np.sort(np.abs(np.linalg.eigvals(delayed_design_loop(result))))
    np.testing.assert_allclose(closed, reference, atol=1e-9)


@pytest.mark.parametrize("channel", [0, 1])
def test_loop_at_a_time_margins_match_python_control(loop, channel):
    _, lp = loop
    s = mg.channel_loop(lp, channel)
    ours = mg.siso_margins(s)
    # python-control on its own frequency response (its polynomial path is ill-conditioned
    # for a 16-state discrete loop)
    w = np.logspace(-3, math.log10(0.999 * math.pi / s.dt), 20000)
    gm, pm, _, _, wgc, _ = control.stability_margins(
        control.FrequencyResponseData(_siso_ss(s), w), returnall=True)
    assert min(abs(np.asarray(gm) - ours.gain_margin[0])) < 1e-4 * ours.gain_margin[0] + 1e-7
    assert min(abs(np.asarray(gm) - ours.gain_margin[1])) < 1e-4 * ours.gain_margin[1]
    assert min(pm) == pytest.approx(ours.phase_margin_deg, abs=0.05)
    nearest = min(wgc, key=lambda x: abs(x - ours.crossover_rad_s))
    assert ours.crossover_rad_s == pytest.approx(nearest, rel=1e-3)


@pytest.mark.parametrize("channel", [0, 1])
def test_gain_margins_are_where_eigenvalues_cross(loop, channel):
    _, lp = loop
    m = mg.siso_margins(mg.channel_loop(lp, channel))
    assert mg.gain_interval_by_eigenvalues(lp, channel, *m.gain_margin) == (True, True, True)


def _input_delayed(lp: mg.Loop, channel: int, ticks: int) -> np.ndarray:
    """Closed loop with ``ticks`` whole periods of delay on one plant input (shift register)."""
    n = lp.A.shape[0]
    A = np.zeros((n + ticks, n + ticks))
    A[:n, :n] = lp.A + np.outer(lp.B[:, 1 - channel], lp.C[1 - channel])
    A[:n, n + ticks - 1] = lp.B[:, channel]  # the oldest sample drives the plant
    A[n, :n] = lp.C[channel]
    for k in range(1, ticks):
        A[n + k, n + k - 1] = 1.0
    return A


@pytest.mark.parametrize("channel", [0, 1])
def test_delay_margin_brackets_the_whole_tick_delay(loop, channel):
    _, lp = loop
    m = mg.siso_margins(mg.channel_loop(lp, channel))
    ticks = m.delay_margin_s / lp.dt
    below, above = math.floor(ticks), math.ceil(ticks)
    assert mg.spectral_radius(_input_delayed(lp, channel, below)) < 1.0
    assert mg.spectral_radius(_input_delayed(lp, channel, above)) > 1.0


@pytest.mark.parametrize("channel", [0, 1])
def test_siso_disk_margin_matches_python_control(loop, channel):
    _, lp = loop
    s = mg.channel_loop(lp, channel)
    ours = mg.siso_disk_margin(s)
    dm, dgm, dpm = control.disk_margins(_siso_ss(s), mg._grid(s.dt))
    assert ours.alpha == pytest.approx(dm, rel=1e-9)
    assert ours.phase_deg == pytest.approx(dpm, rel=1e-9)
    assert 20 * math.log10(ours.gain_range[1]) == pytest.approx(dgm, rel=1e-9)


def test_mimo_disk_margin_is_a_simultaneous_guarantee(loop):
    _, lp = loop
    disk = mg.disk_margin(lp)
    alone = [mg.siso_disk_margin(mg.channel_loop(lp, i)).alpha for i in range(2)]
    assert disk.alpha <= min(alone) + 1e-9  # unstructured: no more than either loop alone
    lo, hi = disk.gain_range
    phase = math.radians(disk.phase_deg)
    for gains in ([lo * 1.01] * 2, [hi * 0.99] * 2, [lo * 1.01, hi * 0.99],
                  [np.exp(1j * 0.99 * phase)] * 2, [np.exp(-1j * 0.99 * phase)] * 2):
        assert mg.spectral_radius(lp.closed(gains)) < 1.0


def test_simultaneous_delay_margin(loop):
    result, _ = loop
    n = mg.simultaneous_delay_ticks(result)
    assert n >= 1  # the design tolerates at least one more tick than its pipeline
    assert mg.spectral_radius(mg.balance_loop(result, n).closed()) < 1.0
    assert mg.spectral_radius(mg.balance_loop(result, n + 1).closed()) >= 1.0
