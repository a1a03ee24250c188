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

The limiter: the commanded acceleration (``speed_accel``) plus a pull on the speed error
``e`` (``w e`` near zero, at most ``sqrt(2 j_max |e|)``: from there the jerk limit still
stops the correction without overshoot), clamped to ``a_max``, reached at most at ``j_max``.
A command within the limits is followed as it is; a step becomes the fastest profile the
limits allow.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from diablo_drake.fields import spec
from diablo_drake.signals import COMMAND

_SPEED, _ACCEL, _LEG = COMMAND["speed"], COMMAND["speed_accel"], COMMAND["leg_length"]


@dc.dataclass
class SpeedShaping:
    """The speed command's limits, from the balance design's lean per acceleration."""

    enabled: bool = True
    # 60 % of the paper's 0.5 rad pendulum bound [est], trim included: the rest is the
    # transient's room (a stop at once from 2 m/s then peaks at 0.40 rad,
    # scripts/measure_results.py).
    lean_budget_rad: float = spec(0.3, lo=0.0, hi=1.2, lo_open=True)
    # How fast the lean may change [est]: 2 rad/s, about the pendulum loop's bandwidth (the
    # design's slow sagittal modes sit at 2..4 rad/s) times a radian. 1 rad/s held a stop
    # from 2 m/s at 0.44 rad but lagged the scenarios' own speed ramps enough to move the
    # operator-timed obstacle jump's window (1.00..1.05 s -> 1.00..1.02 s).
    lean_rate_radps: float = spec(2.0, lo=0.0, hi=100.0, lo_open=True)
    # the pull on a small speed error [est]: fast
    bandwidth_radps: float = spec(20.0, lo=0.0, hi=500.0, lo_open=True)


class SpeedShaper(LeafSystem):
    """``command`` in, the same command with a speed the balance can follow out.

    .. pydrake_system::

        name: SpeedShaper
        input_ports:
        - command
        output_ports:
        - command

    State: the shaped speed and its acceleration, updated at ``dt_s``. The law is also
    callable on its own (what a loop outside Drake runs, :mod:`diablo_drake.mujoco`):
    :meth:`start`, :meth:`step` and :meth:`shaped` on a command list and a ``[speed,
    accel]`` state.
    """

    def __init__(self, config: SpeedShaping, schedule, dt_s: float):
        super().__init__()
        self.config, self.schedule, self.dt_s = config, schedule, float(dt_s)
        self._limits_at = (None, None)  # (leg length, its limits): the last one computed
        self._in = self.DeclareVectorInputPort("command", COMMAND.size)
        self._state = self.DeclareDiscreteState(BasicVector(np.zeros(2)))
        self.DeclarePeriodicDiscreteUpdateEvent(self.dt_s, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclareVectorOutputPort("command", COMMAND.size, self._calc)
        from diablo_drake.systems import StateGroup

        self.state_groups = {self._state: StateGroup("speed", ("speed", "accel"))}

    def limits(self, leg_length_m: float) -> tuple[float, float, float]:
        """(least and largest acceleration m/s^2, largest |jerk| m/s^3) at this leg length:
        the rods' lean ``trim + k a`` within +-``lean_budget_rad`` (the trim leans back, so
        braking, which leans further back, is the tighter side), its rate within
        ``lean_rate_radps``."""
        if leg_length_m == self._limits_at[0]:  # the leg command rarely changes: no
            return self._limits_at[1]           # polynomial fits in the 1 kHz tick
        cfg = self.config
        k = abs(float(self.schedule.accel_feedforward(leg_length_m)[0]))
        trim = float(self.schedule.trim(leg_length_m, 0.0)[0])
        budget = cfg.lean_budget_rad
        a_min = min(-0.05, (-budget - trim) / k)
        a_max = max(0.05, (budget - trim) / k)
        self._limits_at = (leg_length_m, (a_min, a_max, cfg.lean_rate_radps / k))
        return self._limits_at[1]

    @staticmethod
    def start(command) -> list:
        """The state at start: on the command's speed, still."""
        return [float(command[_SPEED]), 0.0]

    def step(self, c, state) -> list:
        """The next ``[speed, accel]`` from the command ``c`` (a list of floats); ``state``
        itself at the fixed point (on the command and still: the update is the identity)."""
        v, a = state
        if v == c[_SPEED] and a == 0.0 and c[_ACCEL] == 0.0:
            return state
        if not (math.isfinite(c[_SPEED]) and math.isfinite(c[_ACCEL])):
            return state  # a non-finite speed never drives: held (the supervisor trips)
        a_min, a_max, j_max = self.limits(c[_LEG])
        # The command's own acceleration, plus a pull on the speed error: linear (gain w)
        # near zero, and for large errors the acceleration from which the jerk limit can
        # still bring it to zero without overshoot (sqrt(2 j |e|): a time-optimal approach).
        e = c[_SPEED] - v
        pull = math.copysign(min(self.config.bandwidth_radps * abs(e),
                                 math.sqrt(2.0 * j_max * abs(e))), e)
        a_des = min(a_max, max(a_min, c[_ACCEL] + pull))
        jerk = min(j_max, max(-j_max, (a_des - a) / self.dt_s))
        a_new = a + self.dt_s * jerk
        return [v + self.dt_s * a_new, a_new]

    @staticmethod
    def shaped(c, state) -> list:
        """The command ``c`` with the shaped speed and acceleration written in."""
        c = list(c)
        c[_SPEED], c[_ACCEL] = state
        return c

    def _initialize(self, context, discrete_state):
        from pydrake.systems.framework import EventStatus

        discrete_state.set_value(self._state, self.start(self._in.Eval(context)))
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        # Python floats, not numpy scalars: the same IEEE arithmetic, cheaper at 1 kHz
        state = context.get_discrete_state(self._state).CopyToVector().tolist()
        new = self.step(self._in.Eval(context).tolist(), state)
        if new is not state:  # (discrete_state already holds the state at the fixed point)
            discrete_state.set_value(self._state, new)

    def _calc(self, context, output):
        # in the diagram only when enabled (controller.py): the shaped speed, always
        output.SetFromVector(self._in.Eval(context))
        v, a = context.get_discrete_state(self._state).CopyToVector().tolist()
        output.SetAtIndex(_SPEED, v)
        output.SetAtIndex(_ACCEL, a)
