"""The control-law protocol: what a controller of the stack is, and what writing one needs.

A law is a plain object; the stack wraps it once as a held Drake system that runs in double
and in AutoDiffXd (the closed-loop linearisation). ``docs/custom-controller.md`` gives every
estimate and command field with its unit and sign, the memory and ``hold`` rules, the gains
from the config and the linearisation; ``examples/custom_controller.py`` is a law written
with these names only.

* :class:`ControlLaw`: the base class (the attributes and ``step`` a law defines);
* :data:`ESTIMATE`, :data:`COMMAND`: the layouts of what ``step`` reads (``ESTIMATE["pitch"]``
  is the index of the pitch), :data:`ACTUATORS` the motors' order, :data:`EFFORTS` the
  mixer's virtual efforts (what ``ControllerSpec.drives`` may name, with the motors);
* :func:`clamp`, :func:`value_of`, :func:`as_array`: arithmetic that keeps AutoDiffXd
  derivatives (a branch on a value, a clamp, a vector of the inputs' scalar type);
* :class:`Coordinate`, :class:`SidePair`: what held entries are, for the analysis' labels;
* design helpers: :func:`balance_design` (an LQR of the 2D balance model at a leg length,
  with its trim), :func:`balance_gains` and :func:`balance_trim` (the built-in law's
  schedules at a leg length, cheap enough for every tick), :func:`robot_geometry`.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from diablo_drake.control.mixer import EFFORTS
from diablo_drake.params import Geometry
from diablo_drake.signals import ACTUATORS, COMMAND, ESTIMATE
from diablo_drake.systems import Coordinate, SidePair, as_array, clamp, value_of

#: The order of the balance state a gain's columns multiply: X_d - X of
#: [pitch, pendulum, x, pitch rate, pendulum rate, speed] and the two integrals' negatives
#: (int(pitch - pitch_d), int(x - x_d)), as the built-in law forms it.
BALANCE_STATE = ("pitch", "pendulum", "x", "pitch_rate", "pendulum_rate", "speed",
                 "int_pitch", "int_x")


class ControlLaw:
    """Base class of a controller's law (subclass it, or any object with these names).

    A subclass defines:

    * ``dt_s``: the period (s), the controller period ``config.dt_s`` for the stack's
      laws; the system updates at it and holds its output in between;
    * ``output_name``: the held system's output port; ``output_fields``: the output
      entries' names (their count is the output's size);
    * ``memory_fields``: the names of what the law keeps from one tick to the next
      (default none: a memoryless law);
    * ``step(estimate, command, memory) -> (output, memory)``: one tick. ``estimate``
      (:data:`ESTIMATE` layout), ``command`` (:data:`COMMAND`) and ``memory`` are lists of
      floats, or of AutoDiffXd when the loop is linearised; return the output and the new
      memory as lists (or arrays) of the same scalar type.

    Optionally ``coordinates`` (``{field: Coordinate(...)}``, ``{(left, right):
    SidePair(...)}``: how the analysis labels the held entries) and
    ``initial_memory(memory) -> memory`` (the memory to start from, after the first step
    from zeros). ``output_size`` and ``memory_size`` follow from the fields.
    """

    output_name = "output"
    output_fields: tuple = ()
    memory_fields: tuple = ()
    coordinates: dict = {}  # read only: a declaration of the class

    @property
    def output_size(self) -> int:
        return len(self.output_fields)

    @property
    def memory_size(self) -> int:
        return len(self.memory_fields)

    def step(self, estimate, command, memory):
        raise NotImplementedError(f"{type(self).__name__}.step(estimate, command, memory)")


@dc.dataclass(frozen=True)
class BalanceGains:
    """One LQR design of the 2D balance model at a leg length (the built-in law's design
    with its weights, or with the Q and R given).

    ``K`` (2, 8): [tau_H, tau_w] (N m) per entry of X_d - X in :data:`BALANCE_STATE`
    order; the law is ``u = [tau_H_trim_nm, 0] + K (X_d - X)``. ``theta_trim_rad``: the
    rod lean that puts the centre of mass over the wheels; ``tau_H_trim_nm``: the hip
    torque that holds the head level there. ``eigenvalues``: the design model's closed loop
    (discrete, at ``dt_s``)."""

    leg_length_m: float
    dt_s: float
    K: np.ndarray
    theta_trim_rad: float
    tau_H_trim_nm: float
    Q: np.ndarray
    R: np.ndarray
    eigenvalues: np.ndarray


def balance_design(config, leg_length_m: float | None = None, *, Q=None, R=None
                   ) -> BalanceGains:
    """The LQR balance design for ``config`` (its weights ``controllers.balance.Q_diag`` /
    ``R_diag`` unless ``Q``, ``R`` (8x8, 2x2) are given, its period) at ``leg_length_m``
    (default the initial leg length). Raises an ``InputError`` for a leg length outside
    the balance range or weights the design refuses."""
    from diablo_drake.control import design

    L = float(config.initial.leg_length_m if leg_length_m is None else leg_length_m)
    result = design.design_balance(L, config.params, Q=Q, R=R)
    return BalanceGains(L, result.dt_s, result.K, float(result.trim.q[1]),
                        float(result.trim.u[0]), result.Q, result.R,
                        result.closed_loop_eigenvalues)


def _schedule(config):
    from diablo_drake.control.balance import BalanceSchedule

    return BalanceSchedule.from_params(config.params)


def balance_gains(config, leg_length_m):
    """The built-in balance law's gain K (2, 8; :data:`BALANCE_STATE` columns) at a leg
    length: its schedule, a polynomial fit of designs over the leg range (leg lengths
    outside it are clamped to it). Designed once per process; cheap per call."""
    return _schedule(config).gain(leg_length_m)


def balance_trim(config, leg_length_m, pitch_rad=0.0):
    """``(theta_trim, tau_H_trim)`` (rad, N m) of the built-in schedule at a leg length and
    head pitch: the rod lean that puts the centre of mass over the wheels and the hip
    torque that holds the head. AutoDiff-safe and cheap (a polynomial in the leg length)."""
    return _schedule(config).trim(leg_length_m, pitch_rad)


def robot_geometry():
    """The robot's dimensions as the controller knows them (``wheel_radius_m``,
    ``thigh_length_m``, ``half_track_m``, ...; Table I and the maker's description)."""
    return Geometry()


__all__ = ["ACTUATORS", "BALANCE_STATE", "COMMAND", "EFFORTS", "ESTIMATE", "BalanceGains",
           "ControlLaw", "Coordinate", "SidePair", "as_array", "balance_design",
           "balance_gains", "balance_trim", "clamp", "robot_geometry", "value_of"]
