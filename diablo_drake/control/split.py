"""Split-angle controller (paper Sec. V-B): PD on theta_r - theta_l, opposite on the hips.

    Delta = kp (split_d - split) + kd (split'_d - split'),
    rod torque: right += Delta / 2, left -= Delta / 2

(the mixer turns rod torques into hip and knee torques with the leg Jacobian).
"""

from __future__ import annotations

import dataclasses as dc
from typing import ClassVar

from diablo_drake.control.antisymmetric import AntisymmetricSchedule, measured_leg_length
from diablo_drake.signals import COMMAND, ESTIMATE
from diablo_drake.systems import Coordinate, held_controller_system

# Indices looked up once (the law runs at 1 kHz).
_SPLIT, _SPLIT_RATE = ESTIMATE["split"], ESTIMATE["split_rate"]
_C_SPLIT, _C_SPLIT_RATE = COMMAND["split"], COMMAND["split_rate"]


@dc.dataclass(frozen=True)
class SplitLaw:
    """``rod_torque_delta`` = [Delta] (N m).

    The antisymmetric mode is open-loop unstable (each leg a wheeled inverted pendulum under
    half the head, +-16 rad/s at 0.20 m). The diagram takes the gains from
    :func:`diablo_drake.control.antisymmetric.design_antisymmetric` (pole placement, 25 rad/s,
    damping 0.7: kp 54 N m/rad, kd 2.1 N m s/rad at 0.20 m); these defaults are those.
    """

    kp: float = 53.8
    kd: float = 2.1
    schedule: AntisymmetricSchedule | None = None  # if set: kp, kd at the measured leg length
    dt_s: float = 0.001
    output_name: str = "rod_torque_delta"
    output_size: int = 1
    memory_size: int = 0
    output_fields: ClassVar[tuple[str, ...]] = ("delta",)
    memory_fields: ClassVar[tuple[str, ...]] = ()
    coordinates: ClassVar[dict] = {"delta": Coordinate("split torque", -1)}

    def step(self, estimate, command, memory):
        kp, kd = (self.kp, self.kd) if self.schedule is None else \
            self.schedule.split_gains(measured_leg_length(estimate))
        delta = (kp * (command[_C_SPLIT] - estimate[_SPLIT])
                 + kd * (command[_C_SPLIT_RATE] - estimate[_SPLIT_RATE]))
        return [delta], memory


SplitAngleController_ = held_controller_system("SplitAngleController")
SplitAngleController = SplitAngleController_[None]
