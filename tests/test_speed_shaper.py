"""The speed command limited to what the balance can follow (issue 13, close calls)."""

import pytest

import diablo_drake as dd


def _stop(v0, shaped):
    from diablo_drake.scenarios.stop import stop_margins, stop_scenario

    result = dd.DiabloSimulation(stop_scenario(v0, shaped)).run()
    return (*stop_margins(result), result)


def test_limits_come_from_the_design():
    from diablo_drake.control.balance import BalanceSchedule
    from diablo_drake.control.speed_shaper import SpeedShaper, SpeedShaping
    from diablo_drake.params import DiabloParams

    schedule = BalanceSchedule.from_params(DiabloParams())
    shaper = SpeedShaper(SpeedShaping(), schedule, 0.001)
    a_min, a_max, j_max = shaper.limits(0.20)
    lean = schedule.accel_feedforward(0.20)[0]
    trim = schedule.trim(0.20, 0.0)[0]
    budget = SpeedShaping().lean_budget_rad
    # the trim plus the lean at full braking / full acceleration is the budget either way
    assert trim + lean * a_min == pytest.approx(-budget)
    assert trim + lean * a_max == pytest.approx(budget)
    assert a_min > -a_max  # the trim leans back: braking is the tight side
    assert lean * j_max == pytest.approx(SpeedShaping().lean_rate_radps)


def test_a_commanded_stop_from_2_mps_stays_under_half_a_radian():
    peak, overshoot, result = _stop(2.0, shaped=True)
    assert not result.fell and not result.metrics["safe_mode_entered"]
    assert peak < 0.5  # the paper's pendulum bound (scripts/measure_results.py: 0.396)
    assert overshoot < 0.1


@pytest.mark.slow
def test_without_the_shaper_the_same_stop_from_1_5_mps_is_a_close_call():
    peak, overshoot, _ = _stop(1.5, shaped=False)
    assert peak > 0.6  # scripts/measure_results.py: 0.715 rad, 89 % of the 0.8 rad trip
    assert overshoot > 0.3
