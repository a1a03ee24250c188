"""Speed commands the balance can follow: acceleration and jerk limited from the design model.

A commanded speed change asks the rods to lean by the balance design's lean per unit of
acceleration (``BalanceSchedule.accel_feedforward``: 0.18 rad per m/s^2 at 0.20 m, 0.26 at
0.10 m), on top of the trim. Stopping at once from 1.5 m/s peaked the rods at -0.70 rad
(88 % of the supervisor's 0.8 rad trip). The shaper turns the commanded speed into one whose
acceleration keeps the lean within ``lean_budget_rad`` (trim included) and whose jerk keeps
the lean's rate within ``lean_rate_radps``, both at the commanded leg length, and feeds the
acceleration forward (``speed_accel``) as the YAML profiles do. Commands already within
both limits (the built-in scenarios' ramps) pass with the same speed and acceleration up to
the limiter's second-order lag.

Second-order limiter: ``a_des = clamp(k_v (v_cmd - v), +-a_max)``,
``jerk = clamp(k_a (a_des - a), +-j_max)``; ``k_v`` and ``k_a`` [est] make it critically
damped (double pole at 10 rad/s), fast against the balance's slow modes (0.5..4 rad/s) so a
gentle ramp is followed closely.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from diablo_drake.signals import COMMAND

_SPEED, _ACCEL, _LEG = COMMAND["speed"], COMMAND["speed_accel"], COMMAND["leg_length"]


@dc.dataclass
class SpeedShaping:
    """The speed command's limits, from the balance design's lean per acceleration."""

    enabled: bool = True
    # 70 % of the paper's 0.5 rad pendulum bound [est], trim included: the rest is the
    # transient's room.
    lean_budget_rad: float = 0.35
    # How fast the lean may change [est]: about the pendulum loop's bandwidth (the design's
    # slow sagittal modes sit at 2..4 rad/s) times a tenth of a radian.
    lean_rate_radps: float = 1.0
    bandwidth_radps: float = 10.0  # the limiter's own double pole


class SpeedShaper(LeafSystem):
    """``command`` in, the same command with a speed the balance can follow out.

    .. pydrake_system::

        name: SpeedShaper
        input_ports:
        - command
        output_ports:
        - command

    State: the shaped speed and its acceleration, updated at ``dt_s``.
    """

    def __init__(self, config: SpeedShaping, schedule, dt_s: float):
        super().__init__()
        self.config, self.schedule, self.dt_s = config, schedule, float(dt_s)
        self._in = self.DeclareVectorInputPort("command", COMMAND.size)
        self._state = self.DeclareDiscreteState(BasicVector(np.zeros(2)))
        self.DeclarePeriodicDiscreteUpdateEvent(self.dt_s, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclareVectorOutputPort("command", COMMAND.size, self._calc)
        from diablo_drake.systems import StateGroup

        self.state_groups = {self._state: StateGroup("speed", ("speed", "accel"))}

    def limits(self, leg_length_m: float) -> tuple[float, float]:
        """(max |acceleration| m/s^2, max |jerk| m/s^3) at this leg length."""
        cfg = self.config
        lean_per_accel = abs(float(self.schedule.accel_feedforward(leg_length_m)[0]))
        trim = abs(float(self.schedule.trim(leg_length_m, 0.0)[0]))
        a_max = max(cfg.lean_budget_rad - trim, 0.05) / lean_per_accel
        return a_max, cfg.lean_rate_radps / lean_per_accel

    def _initialize(self, context, discrete_state):
        from pydrake.systems.framework import EventStatus

        c = self._in.Eval(context)
        discrete_state.set_value(self._state, [c[_SPEED], 0.0])
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        c = self._in.Eval(context)
        v, a = context.get_discrete_state(self._state).CopyToVector()
        w = self.config.bandwidth_radps
        a_max, j_max = self.limits(float(c[_LEG]))
        # critically damped: v'' = w^2 (v_cmd - v) - 2 w v' = 2w (w/2 (v_cmd - v) - a)
        a_des = min(a_max, max(-a_max, 0.5 * w * (c[_SPEED] - v)))
        jerk = min(j_max, max(-j_max, 2.0 * w * (a_des - a)))
        a_new = a + self.dt_s * jerk
        discrete_state.set_value(self._state, [v + self.dt_s * a_new, a_new])

    def _calc(self, context, output):
        c = self._in.Eval(context).copy()
        if self.config.enabled:
            v, a = context.get_discrete_state(self._state).CopyToVector()
            c[_SPEED], c[_ACCEL] = v, a
        output.SetFromVector(c)
