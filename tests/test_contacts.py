"""The obstacle metrics from the contacts at each plant step. Oracles: contact sequences
written out here (onsets, bounces, a roll-off, the top), the step's geometry (a wheel of
radius R meets an edge of height h when its centre is sqrt(R^2 - (R - h)^2) in front of
it), and the same run without the monitor (the logs do not change)."""

import math

import numpy as np
import pytest

from diablo_drake.model.terrain import TerrainConfig
from diablo_drake.scenarios.contacts import DEBOUNCE_S, obstacle_metrics

STEP = TerrainConfig(kind="step", height_m=0.08, start_x_m=1.5)


class Recorded:
    """A recorder's arrays, written out: 1 ms steps."""

    def __init__(self, touch, slip=None):
        touch = np.asarray(touch, dtype=int)
        self._arrays = (np.arange(len(touch)) * 1e-3, touch,
                        np.zeros(len(touch)) if slip is None else np.asarray(slip, float))

    def arrays(self):
        return self._arrays


def _sequence(*segments):
    """(left, right, steps) segments -> the touch array."""
    return [(left, right) for left, right, n in segments for _ in range(n)]


def test_an_edge_hit_its_bounce_a_landing_on_top_and_a_roll_off():
    bounce = round(DEBOUNCE_S * 1e3) - 5  # ms: within the debounce
    touch = _sequence((0, 0, 100), (1, 1, 6), (0, 0, bounce), (1, 0, 3), (0, 0, 200),
                      (2, 2, 700), (1, 2, 2), (0, 0, 100))
    m = obstacle_metrics(Recorded(touch), STEP, fell=False, safe_mode=False)
    assert m["impacts"] == 2  # one per wheel: the bounce and the roll-off are not impacts
    assert m["first_impact_s"] == pytest.approx(0.100) and m["last_impact_s"] == \
        pytest.approx(0.100)
    assert m["crossed"] and not m["safe_stop"]  # 0.7 s on the top together


def test_a_later_hit_counts_and_a_short_top_is_not_a_crossing():
    touch = _sequence((0, 0, 100), (1, 1, 5), (0, 0, 200), (1, 1, 5), (0, 0, 100),
                      (2, 2, 400), (0, 0, 10))
    m = obstacle_metrics(Recorded(touch), STEP, fell=False, safe_mode=False)
    assert m["impacts"] == 4 and m["last_impact_s"] == pytest.approx(0.305)
    assert not m["crossed"]  # 0.4 s < 0.5 s


@pytest.mark.parametrize("impacts, slip_late, fell, safe, expected", [
    (1, 0.05, False, False, True),
    (1, 0.15, False, False, False),  # still slipping
    (2, 0.05, True, False, False),  # fell
    (2, 0.05, False, True, False),  # safe mode
    (3, 0.05, False, False, False),  # too many impacts
])
def test_a_safe_stop_is_in_front_balancing_quiet_and_not_slipping(impacts, slip_late, fell,
                                                                   safe, expected):
    segments = [(0, 0, 100)]
    for _ in range(impacts):
        segments += [(1, 0, 5), (0, 0, 100)]
    touch = _sequence(*segments, (0, 0, 1000))
    slip = np.zeros(len(touch))
    last = 100 + (impacts - 1) * 105
    slip[last:last + 400] = 1.0  # the shove, within 0.5 s of the impact: not counted
    slip[last + 600:] = slip_late
    m = obstacle_metrics(Recorded(touch, slip), STEP, fell=fell, safe_mode=safe)
    assert m["impacts"] == impacts and m["max_slip_mps"] == 1.0
    assert m["slip_after_impacts_mps"] == pytest.approx(slip_late)
    assert m["safe_stop"] is expected and m["crossed"] is False


def test_no_recorder_no_metrics():
    assert set(obstacle_metrics(None, STEP, fell=False, safe_mode=False).values()) == {None}


@pytest.fixture(scope="module")
def obstacle_runs():
    from diablo_drake.simulation import DiabloSimulation

    with_monitor = DiabloSimulation("obstacle")
    plain = DiabloSimulation("obstacle")
    plain.simulator.clear_monitor()
    return with_monitor.run(2.5), plain.run(2.5), with_monitor.config


def test_the_first_impact_is_where_the_geometry_puts_it(obstacle_runs):
    result, _, config = obstacle_runs
    from diablo_drake.params import Geometry

    m = result.metrics
    assert m["impacts"] == 2  # each wheel meets the edge once
    R, h = Geometry().wheel_radius_m, config.terrain.height_m
    x_touch = config.terrain.start_x_m - math.sqrt(R**2 - (R - h) ** 2)
    x = np.interp(m["first_impact_s"], result.logs["state"].times, result.truth["x"])
    # the wheel centre at the first contact (the tyre sinks ~1 mm: a mm earlier)
    assert x == pytest.approx(x_touch, abs=3e-3)


def test_the_monitor_changes_no_log(obstacle_runs):
    with_monitor, plain, _ = obstacle_runs
    for name, log in with_monitor.logs.items():
        np.testing.assert_array_equal(log.data, plain.logs[name].data, err_msg=name)
    assert plain.metrics["impacts"] == 0  # nothing recorded without it


def test_the_obstacle_map_cells_load_and_classify():
    """Each cell is a valid scenario: the step at the cell's distance and height with a 2 m
    top, the speed commanded, and the run long enough to reach the step plus AFTER_S."""
    from diablo_drake.analysis.obstacle_map import (
        AFTER_S,
        COMMAND_S,
        TOP_LENGTH_M,
        Cell,
        cell_overrides,
        outcome,
    )
    from diablo_drake.config import load_config

    cell = Cell(0.06, 0.3, 2.0)
    config = load_config("obstacle", cell_overrides(cell, seed=3), warn=False)
    t = config.terrain
    assert (t.kind, t.height_m, t.start_x_m, t.length_m) == ("step", 0.06, 2.0, TOP_LENGTH_M)
    assert config.commands[-1].speed_mps == 0.3 and config.seed == 3
    assert config.duration_s == pytest.approx(COMMAND_S + 2.0 / 0.3 + AFTER_S, abs=1e-3)
    base = dict(crossed=False, safe_stop=False, fell=False)
    assert outcome({**base, "crossed": True}) == "crossed"
    assert outcome({**base, "safe_stop": True}) == "safe stop"
    assert outcome({**base, "fell": True}) == "fell"
    assert outcome(base) == "neither"
