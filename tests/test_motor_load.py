"""The energy metrics (scenarios/motor_load.py) against an independent integration: scipy's
adaptive quadrature of the continuous signals the log samples, with the DC machine's
terminal power written out here from its constants."""

import dataclasses as dc
import math

import numpy as np
import pytest
from scipy.integrate import quad

from diablo_drake.params import Motor
from diablo_drake.scenarios.motor_load import motor_load_columns, motor_load_metrics

KT = 17.0 / 15.5
KE = 24.0 / (220 * 2 * math.pi / 60)
R = KT * KE / (9.6 / ((220 - 115) * 2 * math.pi / 60))  # the envelope's winding
T_END = 4.0


def _tau(k, t):
    return (3.0 + k) * math.sin(2.0 * t + k)


def _rate(k, t):
    return (2.0 - 0.3 * k) * math.cos(1.3 * t) + 0.5


def _speed(t):
    return 0.8 * math.sin(t)


def _battery(t, eta):
    p = sum(_tau(k, t) * _rate(k, t) + R * (_tau(k, t) / KT) ** 2 for k in range(6))
    return max(p, 0.0) + eta * min(p, 0.0)


def _log(dt=1e-4):
    times = np.arange(0.0, T_END + dt / 2, dt)
    torque = np.array([[_tau(k, t) for t in times] for k in range(6)])
    rates = np.array([[_rate(k, t) for t in times] for k in range(6)])
    return times, torque, rates, np.array([_speed(t) for t in times])


@pytest.mark.parametrize("eta", [0.0, 0.6])
def test_energy_against_quadrature(eta):
    motor = dc.replace(Motor(), braking_return_efficiency=eta)
    times, torque, rates, speed = _log()
    m = motor_load_metrics(times, torque, rates, speed, motor, 25.0)
    energy = quad(lambda t: _battery(t, eta), 0.0, T_END, limit=400)[0]
    copper = quad(lambda t: sum(R * (_tau(k, t) / KT) ** 2 for k in range(6)), 0.0, T_END,
                  limit=400)[0]
    distance = quad(lambda t: abs(_speed(t)), 0.0, T_END, points=[math.pi])[0]
    assert m["electrical_energy_j"] == pytest.approx(energy, rel=1e-3)
    assert m["copper_loss_j"] == pytest.approx(copper, rel=1e-3)
    assert m["distance_m"] == pytest.approx(distance, rel=1e-3)
    assert m["energy_per_m_j"] == pytest.approx(energy / distance, rel=2e-3)
    assert m["mean_bus_current_a"] == pytest.approx(energy / 24.0 / T_END, rel=1e-3)
    motor0 = quad(lambda t: max(_tau(0, t) * _rate(0, t) + R * (_tau(0, t) / KT) ** 2, 0.0),
                  0.0, T_END, limit=400)[0]
    others = [quad(lambda t, k=k: max(_tau(k, t) * _rate(k, t) + R * (_tau(k, t) / KT) ** 2,
                                      0.0), 0.0, T_END, limit=400)[0] for k in range(1, 6)]
    assert m["max_motor_mean_bus_current_a"] == \
        pytest.approx(max([motor0, *others]) / 24.0 / T_END, rel=1e-3)
    cols = motor_load_columns(times, torque, rates, motor, 25.0)
    assert cols["electrical_energy_j"][-1] == pytest.approx(energy, rel=1e-3)


def test_standing_still_has_no_energy_per_metre_and_no_rates_no_energy():
    times = np.arange(0.0, 1.0, 0.005)
    torque = np.full((6, len(times)), 5.0)
    m = motor_load_metrics(times, torque, np.zeros_like(torque), np.zeros(len(times)),
                           Motor(), 25.0)
    assert m["energy_per_m_j"] is None
    # all copper: 6 motors x R (5 / Kt)^2 over the log's span, held sample to sample
    assert m["electrical_energy_j"] == pytest.approx(6 * R * (5.0 / KT) ** 2 * times[-1])
    none = motor_load_metrics(times, torque, None, np.zeros(len(times)), Motor(), 25.0)
    assert none["electrical_energy_j"] is None and none["max_winding_c_any"] > 25.0
