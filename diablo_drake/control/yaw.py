"""Yaw controller (paper: "devised utilizing LQR"): a differential wheel torque.

The gain comes from :func:`diablo_drake.control.antisymmetric.design_antisymmetric`: a
discrete LQR on the robot's antisymmetric (yaw-split) model with the split PD in the loop.
Its state holds the split as well as the yaw, because the differential wheel torque that
turns the robot also drives its legs apart. psi_d integrates the yaw-rate command.

**Head counter-yaw** (``head_counter_yaw``, off by default: the heading is held). A split
moves the wheels fore and aft of their hips in opposite directions, so with the heading held
one wheel rolls faster than the robot and the other slower: at 0.5 rad and 1 Hz, +-0.31 m/s,
which at 2 m/s asks 2.31 m/s of one wheel, past the 2.15 m/s no-load speed. Letting the head
yaw by the right amount instead keeps the two wheels' ground speeds equal. The kinematics,
in the heading frame (x forward, y left, psi about +z; each rod at world angle theta from the
downward vertical about +y, positive with the hip ahead of its wheel, length L; the wheels'
contact planes at y = -+w, w the half track, right at -w):

* the wheel centre sits x_i = -L sin(theta_i) ahead of its hip and moves, relative to the
  hips, at x_i' = -L cos(theta_i) theta_i' (and -L' sin(theta_i), zero at a fixed length);
* turning the head at psi' moves a point at y = -w forward at +w psi' (omega x r: the outer,
  right, side of a left turn runs faster); the fore-aft offsets x_i only move the wheels
  sideways under psi' (a tyre slip of psi' x_i, not a rolling speed);
* so the wheels' ground speeds along the heading are
  ``v_r = v + w psi' - L cos(theta_r) theta_r'``, ``v_l = v - w psi' - L cos(theta_l) theta_l'``
  and ``v_r = v_l`` needs ``psi' = L (cos(theta_r) theta_r' - cos(theta_l) theta_l') / (2 w)``,
  an exact derivative: ``psi = L (sin(theta_r) - sin(theta_l)) / (2 w) = (x_l - x_r) / (2 w)``;
* with the split s = theta_r - theta_l about the mean rod angle theta (theta_r,l = theta +- s/2)
  ``psi_c = (L / w) cos(theta) sin(s / 2)``, and at constant theta and L
  ``psi_c' = (L / (2 w)) cos(theta) cos(s / 2) s'``.

The law adds ``psi_c`` of the *commanded* split (and ``psi_c'`` of its commanded rate) to the
heading reference, with L and theta measured (as doubles, like the gain schedule's leg
length: at s = 0 their slopes multiply sin(0)). The split being antisymmetric, the wheels'
mean speed, the robot's speed, is unchanged: at 0.5 rad, w = 0.241 m, L = 0.20 m the head
swings +-0.204 rad. What is left of the split in the wheel motors is the shin's own turn
(the motor turns relative to the shin): +-s'/2, at 1 Hz 1.57 rad/s on top of 21.4 rad/s at
2 m/s, 99.7 % of the no-load 23.0 rad/s instead of 114 % with the heading held.

What the kinematics also says: with the wheels split fore and aft (x_r != x_l) and parallel
axles, no yaw rate rolls both without slip (the instantaneous centre would have to lie on
both axle lines), so the counter-yaw slides each tyre sideways at psi' (x_i - x_mid). The
tyres' friction resists it (about 2 mu N |x_i| of yaw torque, ~9 N m at 0.5 rad, mu 0.8), a
load the antisymmetric model (linearised at s = 0, where the slip is second order) does not
have. In the plant the head yaws a third to a half of psi_c, and the yaw LQR, trading the
yaw error against the split error, leaves the split at 0.40 of 0.5 rad at every frequency
(0.45 with mu 0.3, at 0.5 Hz and 1 m/s): ``analysis/spacewalk_map.py``,
``docs/reproduction/spacewalk_map.png``.
"""

from __future__ import annotations

import dataclasses as dc
import math
from typing import ClassVar

from diablo_drake.control.antisymmetric import AntisymmetricSchedule, measured_leg_length
from diablo_drake.params import Geometry
from diablo_drake.signals import COMMAND, ESTIMATE
from diablo_drake.systems import Coordinate, clamp, held_controller_system, value_of

# Indices looked up once (the law runs at 1 kHz).
_YAW, _YAW_RATE = ESTIMATE["yaw"], ESTIMATE["yaw_rate"]
_SPLIT, _SPLIT_RATE = ESTIMATE["split"], ESTIMATE["split_rate"]
_C_YAW_RATE, _C_SPLIT, _C_SPLIT_RATE = COMMAND["yaw_rate"], COMMAND["split"], COMMAND["split_rate"]
_PENDULUM = ESTIMATE["pendulum"]


def counter_yaw(split_rad: float, split_rate_radps: float, leg_length_m: float,
                pendulum_rad: float, half_track_m: float) -> tuple[float, float]:
    """(psi_c, psi_c'): the head yaw (rad) and yaw rate (rad/s) that keep both wheels' ground
    speeds equal under a split ``split_rad`` turning at ``split_rate_radps`` (module
    docstring: ``psi_c = (L / w) cos(theta) sin(s / 2)``, its rate at constant L, theta)."""
    scale = leg_length_m * math.cos(pendulum_rad) / half_track_m
    half = 0.5 * split_rad
    return scale * math.sin(half), 0.5 * scale * math.cos(half) * split_rate_radps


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
    # Let the head yaw with the commanded split so that both wheels roll at the same speed
    # (module docstring), instead of holding the heading; half_track_m: w, the wheels'
    # contact planes from the centre plane (default: the model's geometry).
    head_counter_yaw: bool = False
    half_track_m: float = dc.field(default_factory=lambda: Geometry().half_track_m)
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
        yaw_c = rate_c = 0.0
        if self.head_counter_yaw:  # the heading psi_d is held, the head yaws about it
            yaw_c, rate_c = counter_yaw(
                value_of(command[_C_SPLIT]), value_of(command[_C_SPLIT_RATE]),
                measured_leg_length(estimate), value_of(estimate[_PENDULUM]),
                self.half_track_m)
        centre = value_of(yaw) - yaw_c
        yaw_d = clamp(memory[0] + self.dt_s * rate_d, centre - lim, centre + lim)
        error = (
            yaw_d + yaw_c - yaw,
            command[_C_SPLIT] - estimate[_SPLIT],
            rate_d + rate_c - estimate[_YAW_RATE],
            command[_C_SPLIT_RATE] - estimate[_SPLIT_RATE],
        )
        gain = self.gain if self.schedule is None else \
            self.schedule.yaw_gains(measured_leg_length(estimate))
        torque = sum(k * e for k, e in zip(gain, error, strict=True))
        if self.gain_scale != 1.0:
            torque = self.gain_scale * torque
        return [torque], [yaw_d]


YawController_ = held_controller_system("YawController", YawLaw.output_name)
YawController = YawController_[None]
