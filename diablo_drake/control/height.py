"""Height controller (paper eq. for tau_knee): leg-length PD + feed-forward + gravity.

    F_side = m_eff (L''_d + kp (L_d - L_mean) + kd (L'_d - L'_mean) + g cos(theta_side)),
    m_eff = m / 2, L_mean = (L_left + L_right) / 2

m the mass the legs carry (head, battery, rollers and the leg links, whose heavy hip-motor
links sit on the hip axis). The PD acts on the mean leg length, the robot's height: the
difference of the legs is the roll controller's. A PD per leg would pull the legs to equal
lengths against the roll controller, and on the paper's single-leg slope the two springs
settled at a 0.08 rad roll (``simulate slope-single-leg`` on the tree before adc87be);
with the modes split, the roll PD alone sets the legs' difference and the head stays level.
The paper writes tau_knee = J^T (Delta F + m_H g); the mixer applies J^T (the leg
Jacobian). The paper's Delta F omits the mass on L''_d; we scale the whole PD by the leg's
share.
"""

from __future__ import annotations

import dataclasses as dc
from typing import ClassVar

import numpy as np

from diablo_drake.params import GRAVITY
from diablo_drake.signals import COMMAND, ESTIMATE, SIDES
from diablo_drake.systems import SidePair, held_controller_system

# Indices looked up once (the law runs at 1 kHz).
_LEG = tuple(ESTIMATE[f"leg_length_{side}"] for side in SIDES)
_LEG_RATE = tuple(ESTIMATE[f"leg_rate_{side}"] for side in SIDES)
_PENDULUM = tuple(ESTIMATE[f"pendulum_{side}"] for side in SIDES)
_C_LEG, _C_LEG_RATE, _C_LEG_ACCEL = (COMMAND["leg_length"], COMMAND["leg_rate"],
                                     COMMAND["leg_accel"])


@dc.dataclass(frozen=True)
class HeightLaw:
    """Per-leg force along the virtual leg, ``leg_force`` = [F_left, F_right] (N, + extends).

    Gains [est]: each leg carries ~8.5 kg; kp = 300 /s^2 and kd = 24 /s give a 17 rad/s,
    0.7-damped leg (2550 N/m, 200 N s/m).
    """

    carried_mass: float
    g: float = GRAVITY
    kp: float = 300.0  # 1/s^2 (times m_eff: N/m)
    kd: float = 24.0  # 1/s
    dt_s: float = 0.001
    output_name: str = "leg_force"
    output_size: int = 2
    memory_size: int = 0
    output_fields: ClassVar[tuple[str, ...]] = ("F_left", "F_right")
    memory_fields: ClassVar[tuple[str, ...]] = ()
    coordinates: ClassVar[dict] = {("F_left", "F_right"): SidePair("height force")}

    def step(self, estimate, command, memory):
        m_eff = 0.5 * self.carried_mass
        c = command
        L = 0.5 * sum(estimate[i] for i in _LEG)
        L_rate = 0.5 * sum(estimate[i] for i in _LEG_RATE)
        accel = (c[_C_LEG_ACCEL] + self.kp * (c[_C_LEG] - L)
                 + self.kd * (c[_C_LEG_RATE] - L_rate))
        forces = [m_eff * accel + m_eff * self.g * np.cos(estimate[i]) for i in _PENDULUM]
        return forces, memory


HeightController_ = held_controller_system("HeightController", HeightLaw.output_name)
HeightController = HeightController_[None]
