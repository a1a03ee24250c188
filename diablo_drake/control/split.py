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

    The antisymmetric (split) mode is open-loop unstable: each leg is a wheeled inverted
    pendulum under half the head, and nothing else holds the two rods together (the balance
    controller sees only their mean). Gains [est]: measured on the 3D diagram at 0.20 m,
    30 / 3.5 leaves a growing split oscillation, 100 / 10 a 0.08 rad wobble, 300 / 30 holds
    the split below 1e-3 rad; the closed-loop linearisation shows the mode's poles.
    """

    kp: float = 300.0
    kd: float = 30.0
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
