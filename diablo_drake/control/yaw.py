"""Yaw controller (paper: "devised utilizing LQR"): a differential wheel torque.

The gain comes from :func:`diablo_drake.control.antisymmetric.design_antisymmetric`: a
discrete LQR on the robot's antisymmetric (yaw-split) model with the split PD in the loop.
Its state holds the split as well as the yaw, because the differential wheel torque that
turns the robot also drives its legs apart. psi_d integrates the yaw-rate command.
"""

from __future__ import annotations

import dataclasses as dc
from typing import ClassVar

from diablo_drake.control.antisymmetric import AntisymmetricSchedule, measured_leg_length
from diablo_drake.signals import COMMAND, ESTIMATE
from diablo_drake.systems import Coordinate, clamp, held_controller_system, value_of

# Indices looked up once (the law runs at 1 kHz).
_YAW, _YAW_RATE = ESTIMATE["yaw"], ESTIMATE["yaw_rate"]
_SPLIT, _SPLIT_RATE = ESTIMATE["split"], ESTIMATE["split_rate"]
_C_YAW_RATE, _C_SPLIT, _C_SPLIT_RATE = COMMAND["yaw_rate"], COMMAND["split"], COMMAND["split_rate"]


@dc.dataclass(frozen=True)
class YawLaw:
    """``wheel_torque_delta`` = [dtau] (N m): added to the right wheel, taken from the left.

    ``gain``: on [psi_d - psi, s_d - s, psi'_d - psi', s'_d - s'] (s the split angle), or,
    with ``schedule``, that gain interpolated at the measured leg length.
    """

    gain: tuple[float, float, float, float]
    schedule: AntisymmetricSchedule | None = None
    dt_s: float = 0.001
    max_angle_error_rad: float = 0.3  # the yaw reference waits for a robot that lags
    gain_scale: float = 1.0  # multiplies the gain (or the schedule's): tuning studies
    output_name: str = "wheel_torque_delta"
    output_size: int = 1
    memory_size: int = 1  # psi_d
    output_fields: ClassVar[tuple[str, ...]] = ("dtau",)
    memory_fields: ClassVar[tuple[str, ...]] = ("yaw_d",)
    coordinates: ClassVar[dict] = {
        "dtau": Coordinate("yaw torque", -1),
        # read only as yaw_d - yaw (the clamp too)
        "yaw_d": Coordinate("yaw reference", -1, reference_of="yaw"),
    }

    def step(self, estimate, command, memory):
        yaw = estimate[_YAW]
        rate_d = command[_C_YAW_RATE]
        lim = self.max_angle_error_rad
        yaw_d = clamp(memory[0] + self.dt_s * rate_d, value_of(yaw) - lim, value_of(yaw) + lim)
        error = (
            yaw_d - yaw,
            command[_C_SPLIT] - estimate[_SPLIT],
            rate_d - estimate[_YAW_RATE],
            command[_C_SPLIT_RATE] - estimate[_SPLIT_RATE],
        )
        gain = self.gain if self.schedule is None else \
            self.schedule.yaw_gains(measured_leg_length(estimate))
        torque = sum(k * e for k, e in zip(gain, error, strict=True))
        if self.gain_scale != 1.0:
            torque = self.gain_scale * torque
        return [torque], [yaw_d]


YawController_ = held_controller_system("YawController")
YawController = YawController_[None]
