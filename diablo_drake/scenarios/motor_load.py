"""What a run costs the motors: the windings' temperatures and the electrical energy, from
the logged applied torques and joint rates after the run (nothing is added to the diagram).

**Temperatures**: :func:`diablo_drake.hardware.thermal.winding_temperatures` on the torque
log, from the world's ambient (``world.ambient_c``) at t = 0.

**Energy.** Per motor, the power its driver takes from the bus is the shaft's plus the copper
loss, ``p = tau w + R (tau / Kt)^2`` (a DC machine's terminal power with ``Kt = Ke``; iron,
friction and driver losses left out, hardware/thermal.py). ``p`` is negative when the motor
brakes harder than its copper burns. The six drivers share one bus, so a braking motor feeds
the others first: the battery gives ``max(sum p, 0)`` and takes back
``robot.motor.braking_return_efficiency`` (default 0, none) of ``max(-sum p, 0)``.

* ``electrical_energy_j``: the battery's net energy over the run; ``copper_loss_j`` and
  ``shaft_work_j`` (the motors' positive shaft work) of it;
* ``energy_per_m_j``: per metre the wheels' midpoint travelled (its path length, the
  integral of |speed|); None under 0.5 m;
* ``mean_bus_current_a``: the battery's mean current at the bus voltage, all six motors;
  ``max_motor_mean_bus_current_a``: the largest of the six motors' own means (each its
  ``max(p, 0) / V``), against Table II's rated bus current (``rated_bus_current_a``, 12 A).
"""

from __future__ import annotations

import numpy as np

from diablo_drake.hardware.thermal import (
    ThermalNetwork,
    time_to_thermal_limit,
    winding_temperatures,
)
from diablo_drake.signals import ACTUATORS

MIN_DISTANCE_M = 0.5  # shorter paths give no energy per metre (standing, a tilt recovered)


def _integral(times, values) -> float:
    """Each sample held over its interval (the thermal network's zero-order hold)."""
    if len(times) < 2:
        return 0.0
    return float(np.sum(np.asarray(values)[..., :-1] * np.diff(times), axis=-1).sum())


def bus_power_w(torque, rates, motor) -> np.ndarray:
    """Per motor and sample, ``tau w + R (tau / Kt)^2`` (W, the module docstring)."""
    network = ThermalNetwork.from_motor(motor)
    torque = np.nan_to_num(np.asarray(torque, float))
    return torque * np.asarray(rates, float) + network.copper_loss_w(torque)


def battery_power_w(torque, rates, motor) -> np.ndarray:
    """The battery's power per sample (W): the bus's sum, braking returned at
    ``motor.braking_return_efficiency``."""
    total = bus_power_w(torque, rates, motor).sum(axis=0)
    return np.maximum(total, 0.0) + motor.braking_return_efficiency * np.minimum(total, 0.0)


def motor_load_columns(times, torque, rates, motor, ambient_c: float) -> dict:
    """The ``--log`` CSV's columns of this module: ``winding_c_<actuator>`` (C),
    ``battery_power_w`` and ``electrical_energy_j`` (cumulative, J)."""
    temps = winding_temperatures(times, torque, motor, ambient_c)
    cols = {f"winding_c_{name}": temps[k] for k, name in enumerate(ACTUATORS.names)}
    power = battery_power_w(torque, rates, motor)
    cols["battery_power_w"] = power
    cols["electrical_energy_j"] = np.concatenate(
        [[0.0], np.cumsum(power[:-1] * np.diff(times))]) if len(times) else power
    return cols


def derate_metrics(status) -> dict:
    """``derate_min_scale`` (the least envelope scale the drivers reported) and
    ``derated_time_s`` (when derating first began), from the supervisor's ``status`` log;
    None unless thermal derating is on (the status has ``supervisor.DERATE_STATUS``)."""
    out = {"derate_min_scale": None, "derated_time_s": None}
    if status is None or status.shape[0] <= 3 or not status.shape[1]:
        return out
    scale = status[3]
    out["derate_min_scale"] = float(np.min(scale))
    if np.any(scale < 1.0):
        out["derated_time_s"] = float(status[4, int(np.argmax(scale < 1.0))])
    return out


def motor_load_metrics(times, torque, rates, speed, motor, ambient_c: float,
                       status=None) -> dict:
    """The ``--json`` keys of this module (its docstring): ``max_winding_c`` (per actuator),
    ``time_to_thermal_limit_s`` (None: the run ends below the limit), ``ambient_c``, the
    energy metrics (None without ``rates``) and :func:`derate_metrics` of ``status``.
    ``speed``: the wheels' midpoint's forward speed per sample."""
    times = np.asarray(times, float)
    torque = np.nan_to_num(np.asarray(torque, float))
    temps = winding_temperatures(times, torque, motor, ambient_c)
    network = ThermalNetwork.from_motor(motor)
    out = {
        "ambient_c": float(ambient_c),
        "max_winding_c": {name: float(np.max(temps[k]))
                          for k, name in enumerate(ACTUATORS.names)},
        "max_winding_c_any": float(np.max(temps)),
        "thermal_limit_c": float(network.limit_c),
        "time_to_thermal_limit_s": time_to_thermal_limit(times, temps, network.limit_c),
        "rated_bus_current_a": float(motor.rated_current_a),
        **derate_metrics(status),
    }
    keys = ("electrical_energy_j", "copper_loss_j", "shaft_work_j", "distance_m",
            "energy_per_m_j", "mean_bus_current_a", "max_motor_mean_bus_current_a")
    duration = float(times[-1] - times[0]) if len(times) > 1 else 0.0
    if rates is None or not duration:
        return dict(out, **dict.fromkeys(keys))
    rates = np.nan_to_num(np.asarray(rates, float))
    volts = motor.bus_voltage_v
    energy = _integral(times, battery_power_w(torque, rates, motor))
    distance = _integral(times, np.abs(speed))
    per_motor = [_integral(times, np.maximum(p, 0.0)) / volts / duration
                 for p in bus_power_w(torque, rates, motor)]
    values = (energy, _integral(times, network.copper_loss_w(torque).sum(axis=0)),
              _integral(times, np.maximum(torque * rates, 0.0).sum(axis=0)), distance,
              energy / distance if distance >= MIN_DISTANCE_M else None,
              energy / volts / duration, max(per_motor))
    return dict(out, **dict(zip(keys, values, strict=True)))


def duty_cycle_estimate(times, torque, motor, ambient_c: float, duration_s: float,
                        t0: float = 0.0, t1: float | None = None) -> dict:
    """The network alone on the log's losses between ``t0`` and ``t1`` (default: its end),
    repeated for ``duration_s`` from the ambient: per motor the peak winding temperature,
    and the hottest motor's ``peak_winding_c``, ``time_to_limit_s`` (None: never) and the
    limit (:meth:`~diablo_drake.hardware.thermal.ThermalNetwork.repeat`)."""
    times = np.asarray(times, float)
    t1 = times[-1] if t1 is None else t1
    window = (times >= t0) & (times < t1)
    dt = float(np.median(np.diff(times)))
    network = ThermalNetwork.from_motor(motor)
    power = network.copper_loss_w(np.nan_to_num(np.asarray(torque, float)[:, window]))
    rows = {name: network.repeat(power[k], dt, duration_s, ambient_c)
            for k, name in enumerate(ACTUATORS.names)}
    hottest = max(rows, key=lambda n: rows[n]["peak_winding_c"])
    crossings = [r["time_to_limit_s"] for r in rows.values() if r["time_to_limit_s"] is not None]
    return {"peak_winding_c": rows[hottest]["peak_winding_c"], "hottest": hottest,
            "time_to_limit_s": min(crossings) if crossings else None,
            "limit_c": network.limit_c, "cycle_s": float(window.sum() * dt),
            "per_motor": {n: r["peak_winding_c"] for n, r in rows.items()}}
