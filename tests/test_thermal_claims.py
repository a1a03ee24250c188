"""The thermal rows' arithmetic (scenarios/thermal_claims.py) on made-up logs whose answers
follow from the rating alone: a torque tau held at ambient T_a settles at
``T_a + (limit - rating_ambient) (tau / tau_rated)^2`` (the rated torque at the rating
ambient settles at the limit, and the rise goes with the loss, tau^2)."""

import math

import numpy as np
import pytest

from diablo_drake.params import Motor
from diablo_drake.scenarios import thermal_claims as tc
from diablo_drake.signals import ACTUATORS

TH = Motor().thermal
AMBIENT = 34.0  # payload-standing-34c's


def _torque_settling_at(temperature_c: float) -> float:
    return 9.6 * math.sqrt((temperature_c - AMBIENT) / (TH.limit_c - TH.rating_ambient_c))


def _cols(knee_by_hold):
    t = np.arange(0.0, 18.0, 0.005)
    knee = np.zeros_like(t)
    for (_, t0, t1), tau in zip(tc.PAYLOAD_HOLDS, knee_by_hold, strict=True):
        knee[(t >= t0) & (t < t1)] = tau
    cols = {"t": t}
    for name in ACTUATORS.names:
        cols[f"tau_{name}"] = knee if name.endswith("knee") else np.full_like(t, 1.0)
    return cols


def test_hold_steady_states_and_the_interpolated_leg_length():
    temps = [150.0, 130.0, 110.0, 90.0]
    cols = _cols([_torque_settling_at(T) for T in temps])
    got = [w for _, w in tc.hold_steady_winding_c(cols)]
    assert np.allclose(got, temps, rtol=1e-9)
    # the limit (120 C) lies half-way between the 0.22 and 0.24 m holds
    assert tc.shortest_continuous_leg_m(cols) == pytest.approx(0.23, rel=1e-9)
    cool = _cols([_torque_settling_at(T) for T in (110.0, 100.0, 90.0, 80.0)])
    assert tc.shortest_continuous_leg_m(cool) == 0.20
    hot = _cols([_torque_settling_at(T) for T in (160.0, 150.0, 140.0, 130.0)])
    assert tc.shortest_continuous_leg_m(hot) == math.inf


def test_time_to_limit_of_a_held_torque_and_never_under_the_limit():
    from diablo_drake.hardware.thermal import ThermalNetwork

    net = ThermalNetwork.from_motor(Motor())
    cols = _cols([_torque_settling_at(150.0)] * 4)
    held = tc.duty_estimate("payload-standing-34c", cols, 3.0, 6.0)["time_to_limit_s"]
    power = float(net.copper_loss_w(_torque_settling_at(150.0)))
    assert held == pytest.approx(net.time_to_limit_s(power, AMBIENT), rel=1e-4)
    under = _cols([_torque_settling_at(119.0)] * 4)
    assert tc.duty_estimate("payload-standing-34c", under, 3.0, 6.0)["time_to_limit_s"] \
        is None
