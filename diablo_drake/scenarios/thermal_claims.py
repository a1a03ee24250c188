"""The paper's claims about time at torque, as rows of `diablo-drake reproduce`: each runs
the motors' thermal network (hardware/thermal.py) alone on the copper losses of a stretch
of a simulated run, repeated, rather than simulating hours.

Every row depends on the network's parameters (``robot.motor.thermal``): most on the rating
ambient (the rated torque settles at the limit there, so the room left at 34 C is
``limit - 34`` against ``limit - rating``), then on the limit, and the times also on the two
time constants. The resistance does not enter (the calibration fixes R x R_th).
``docs/img/thermal_sensitivity.png`` shows how each row moves with them
(``scripts/thermal_sensitivity.py``).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from diablo_drake.params import BalanceDesign
from diablo_drake.scenarios.claims import Claim
from diablo_drake.signals import ACTUATORS

#: How long the long-duty estimates run: the paper's "3 hours at 34 C".
DUTY_HOURS = 3.0
#: The standing rows' bound [ours: the paper states no time]: 10 minutes, a demonstration's
#: length, is what "carries 4 kg standing" asks at the least.
HOLD_BOUND_S = 600.0
#: The 4 kg scenario's holds: (leg length m, window start s, window end s); each window is
#: the hold's last 3 s (the ramp into it and its settling excluded).
PAYLOAD_HOLDS = ((0.20, 3.0, 6.0), (0.22, 7.0, 10.0), (0.24, 11.0, 14.0), (0.26, 15.0, 18.0))
_DEPENDS = "; depends on the rating ambient, the limit"
_LEGS = BalanceDesign()  # the leg lengths the balance covers


@functools.cache
def _scenario(name: str):
    from diablo_drake.scenarios.config import load_scenario

    return load_scenario(name, warn=False)


def _torque(cols) -> np.ndarray:
    return np.array([cols[f"tau_{n}"] for n in ACTUATORS.names])


def duty_estimate(scenario: str, cols, t0: float, t1: float | None = None,
                  hours: float = DUTY_HOURS, motor=None) -> dict:
    """The network alone on ``scenario``'s logged losses between ``t0`` and ``t1``, repeated
    for ``hours`` at its ambient (:func:`~diablo_drake.scenarios.motor_load.duty_cycle_estimate`),
    with the scenario's motor or ``motor``."""
    from diablo_drake.scenarios.motor_load import duty_cycle_estimate

    config = _scenario(scenario)
    return duty_cycle_estimate(cols["t"], _torque(cols), motor or config.robot.motor,
                               config.world.ambient_c, hours * 3600.0, t0, t1)


def _time_to_limit(scenario: str, t0: float, t1: float | None = None):
    def measure(cols, metrics):
        t = duty_estimate(scenario, cols, t0, t1)["time_to_limit_s"]
        return math.inf if t is None else t
    return measure


def hold_steady_winding_c(cols, scenario: str = "payload-standing-34c",
                          motor=None) -> list[tuple]:
    """(leg length, the hottest winding's steady state) of each of :data:`PAYLOAD_HOLDS`: its
    mean copper loss held, ``ambient + R_th P`` (the scenario's motor or ``motor``)."""
    from diablo_drake.hardware.thermal import ThermalNetwork

    config = _scenario(scenario)
    network = ThermalNetwork.from_motor(motor or config.robot.motor)
    torque = _torque(cols)
    out = []
    for leg, t0, t1 in PAYLOAD_HOLDS:
        w = (cols["t"] >= t0) & (cols["t"] < t1)
        power = np.mean(network.copper_loss_w(torque[:, w]), axis=1)
        out.append((leg, config.world.ambient_c + network.total_resistance_k_per_w
                    * float(np.max(power))))
    return out


def shortest_continuous_leg_m(cols, metrics=None, motor=None) -> float:
    """The shortest leg length at which the 4 kg hold settles at or under the limit,
    interpolated linearly between the holds (infinity: none does; the first hold's length
    if all do)."""
    motor = motor or _scenario("payload-standing-34c").robot.motor
    limit = motor.thermal.limit_c
    holds = hold_steady_winding_c(cols, motor=motor)
    if holds[0][1] <= limit:
        return holds[0][0]
    for (l0, w0), (l1, w1) in zip(holds[:-1], holds[1:], strict=True):
        if w1 <= limit:
            return l0 + (l1 - l0) * (w0 - limit) / (w0 - w1)
    return math.inf


def _peak_winding(scenario: str, t0: float):
    def measure(cols, metrics):
        return duty_estimate(scenario, cols, t0)["peak_winding_c"]
    return measure


@functools.cache
def _limit_c() -> float:
    return float(_scenario("duty-cycle").robot.motor.thermal.limit_c)


@functools.cache
def _ambient_c() -> float:
    return float(_scenario("duty-cycle").world.ambient_c)


THERMAL = "Sec. III-A + Table II (heat)"

THERMAL_CLAIMS: tuple[Claim, ...] = (
    Claim("payload_34c_time_to_limit", THERMAL, "payload-standing-34c",
          "carries 4 kg standing, at 34 C ambient",
          "time until a winding reaches its limit, standing at 0.20 m: the 3-6 s losses "
          f"repeated (inf: never within 3 h){_DEPENDS}, the time constants", "s",
          HOLD_BOUND_S, math.inf, _time_to_limit("payload-standing-34c", 3.0, 6.0),
          "ours: 10 min"),
    Claim("payload_34c_leg_length", THERMAL, "payload-standing-34c",
          "... and the leg length at which it holds continuously",
          "shortest leg length whose hold settles at the limit (steady state of the 0.20, "
          f"0.22, 0.24, 0.26 m holds' losses, interpolated){_DEPENDS}", "m",
          _LEGS.leg_length_min_m, _LEGS.leg_length_max_m,
          shortest_continuous_leg_m, "ours: within the legs' range"),
    Claim("duty_3h_34c", THERMAL, "duty-cycle",
          "operates continuously for 3 h at 34 C ambient",
          "peak winding temperature, the duty cycle's losses (1 s to the end: standing, "
          f"driving, turning) repeated for 3 h{_DEPENDS}", "C", _ambient_c, _limit_c,
          _peak_winding("duty-cycle", 1.0), "paper; the limit ours: 120 C"),
    Claim("stand_010m_time_to_limit", THERMAL, "stand-0.10m",
          "stands crouched at 0.10 m (no payload, 25 C ambient)",
          "time until a winding reaches its limit: the 1-6 s losses repeated (inf: never "
          f"within 3 h){_DEPENDS}, the time constants", "s", HOLD_BOUND_S, math.inf,
          _time_to_limit("stand-0.10m", 1.0), "ours: 10 min"),
)
