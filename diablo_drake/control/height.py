"""Height controller (paper eq. for tau_knee): leg-length PD + feed-forward + gravity.

    F_side = m_eff (L''_d + kp (L_d - L) + kd (L'_d - L')) + m_head g cos(theta) / 2

per leg. The paper writes tau_knee = J^T (Delta F + m_H g); the mixer applies J^T (the
leg Jacobian), here each leg carries half the head's weight along its rod. The paper's
Delta F omits the mass on L''_d; we scale the whole PD by the leg's share of the head.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from diablo_drake.signals import COMMAND, ESTIMATE, SIDES
from diablo_drake.systems import held_controller_system


@dc.dataclass(frozen=True)
class HeightLaw:
    """Per-leg force along the virtual leg, ``leg_force`` = [F_left, F_right] (N, + extends).

    Gains [est]: each leg carries ~6.8 kg of head; kp = 300 /s^2 and kd = 24 /s give a
    17 rad/s, 0.7-damped leg (2000 N/m, 165 N s/m).
    """

    m_head: float
    g: float = 9.81
    kp: float = 300.0  # 1/s^2 (times m_eff: N/m)
    kd: float = 24.0  # 1/s
    dt_s: float = 0.001
    output_name: str = "leg_force"
    output_size: int = 2
    memory_size: int = 0

    def step(self, estimate, command, memory):
        m_eff = 0.5 * self.m_head
        c = command
        forces = []
        for side in SIDES:
            L = estimate[ESTIMATE[f"leg_length_{side}"]]
            L_rate = estimate[ESTIMATE[f"leg_rate_{side}"]]
            theta = estimate[ESTIMATE[f"pendulum_{side}"]]
            accel = (c[COMMAND["leg_accel"]] + self.kp * (c[COMMAND["leg_length"]] - L)
                     + self.kd * (c[COMMAND["leg_rate"]] - L_rate))
            forces.append(m_eff * accel + m_eff * self.g * np.cos(theta))
        return forces, memory


HeightController_ = held_controller_system("HeightController")
HeightController = HeightController_[None]
