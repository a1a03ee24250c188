"""Split-angle controller (paper Sec. V-B): PD on theta_r - theta_l, opposite on the hips.

    Delta = kp (split_d - split) + kd (split'_d - split'),
    rod torque: right += Delta / 2, left -= Delta / 2

(the mixer turns rod torques into hip and knee torques with the leg Jacobian).
"""

from __future__ import annotations

import dataclasses as dc

from diablo_drake.signals import COMMAND, ESTIMATE
from diablo_drake.systems import held_controller_system


@dc.dataclass(frozen=True)
class SplitLaw:
    """``rod_torque_delta`` = [Delta] (N m).

    Gains [est]: each leg with its wheel rolling has ~0.19 kg m^2 about the hip at 0.20 m;
    a 12 rad/s, 0.7-damped split mode needs ~30 N m/rad and ~3.5 N m s/rad.
    """

    kp: float = 30.0
    kd: float = 3.5
    dt_s: float = 0.001
    output_name: str = "rod_torque_delta"
    output_size: int = 1
    memory_size: int = 0

    def step(self, estimate, command, memory):
        delta = (self.kp * (command[COMMAND["split"]] - estimate[ESTIMATE["split"]])
                 + self.kd * (command[COMMAND["split_rate"]] - estimate[ESTIMATE["split_rate"]]))
        return [delta], memory


SplitAngleController_ = held_controller_system("SplitAngleController")
SplitAngleController = SplitAngleController_[None]
