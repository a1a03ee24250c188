"""Roll controller (paper eq. for Delta tau_roll): PD on the head's roll, left/right opposite.

    Delta = kp (roll_d - roll) + kd (0 - roll_rate),  F_left += Delta,  F_right -= Delta

Roll is about +x (forward), so a positive roll lifts the left side: the left leg shortens,
the right one extends.
"""

from __future__ import annotations

import dataclasses as dc
from typing import ClassVar

from diablo_drake.signals import COMMAND, ESTIMATE
from diablo_drake.systems import SidePair, held_controller_system

# Indices looked up once (the law runs at 1 kHz).
_ROLL, _ROLL_RATE, _C_ROLL = ESTIMATE["roll"], ESTIMATE["roll_rate"], COMMAND["roll"]


@dc.dataclass(frozen=True)
class RollLaw:
    """Leg-force corrections ``leg_force_delta`` = [dF_left, dF_right] (N).

    Gains [est]: roll inertia about the wheels' contact line ~1.7 kg m^2 and a 0.48 m
    track give, for a 15 rad/s, 0.7-damped roll, 800 N/rad and 75 N s/rad per leg.
    """

    kp: float = 800.0  # N/rad
    kd: float = 75.0  # N s/rad
    dt_s: float = 0.001
    output_name: str = "leg_force_delta"
    output_size: int = 2
    memory_size: int = 0
    output_fields: ClassVar[tuple[str, ...]] = ("dF_left", "dF_right")
    memory_fields: ClassVar[tuple[str, ...]] = ()
    coordinates: ClassVar[dict] = {("dF_left", "dF_right"): SidePair("roll force")}

    def step(self, estimate, command, memory):
        delta = (self.kp * (command[_C_ROLL] - estimate[_ROLL])
                 - self.kd * estimate[_ROLL_RATE])
        return [delta, -delta], memory


RollController_ = held_controller_system("RollController", RollLaw.output_name)
RollController = RollController_[None]
