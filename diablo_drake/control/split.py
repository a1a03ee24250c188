"""Split-angle controller (paper Sec. V-B): PD on theta_r - theta_l, opposite on the hips.

    Delta = kp (split_d - split) + kd (split'_d - split') + kg split_d,
    rod torque: right += Delta / 2, left -= Delta / 2

(the mixer turns rod torques into hip and knee torques with the leg Jacobian). ``kg split_d``
feeds the split's gravity forward: the antisymmetric mode is a gravity-unstable pendulum,
and without it the PD's static gain is 1.43 at 0.20 m (a 0.5 rad split command settled
near 0.7 rad, and the wheels ended up holding it). ``kg`` is the static balance of the
antisymmetric model, -16.2 N m/rad at 0.20 m (``design_antisymmetric``'s ``split_kg``).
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
    kg: float = -16.19  # N m per rad of commanded split; 0: no feed-forward
    # if set: kp, kd (and kg, unless kg is 0) at the measured leg length
    schedule: AntisymmetricSchedule | None = None
    dt_s: float = 0.001
    output_name: str = "rod_torque_delta"
    output_size: int = 1
    memory_size: int = 0
    output_fields: ClassVar[tuple[str, ...]] = ("delta",)
    memory_fields: ClassVar[tuple[str, ...]] = ()
    coordinates: ClassVar[dict] = {"delta": Coordinate("split torque", -1)}

    def step(self, estimate, command, memory):
        if self.schedule is None:
            kp, kd, kg = self.kp, self.kd, self.kg
        else:
            leg = measured_leg_length(estimate)
            kp, kd = self.schedule.split_gains(leg)
            kg = self.schedule.split_gravity(leg) if self.kg else 0.0
        split_d = command[_C_SPLIT]
        delta = (kp * (split_d - estimate[_SPLIT])
                 + kd * (command[_C_SPLIT_RATE] - estimate[_SPLIT_RATE]))
        if kg:
            delta = delta + kg * split_d
        return [delta], memory


SplitAngleController_ = held_controller_system("SplitAngleController", SplitLaw.output_name)
SplitAngleController = SplitAngleController_[None]
