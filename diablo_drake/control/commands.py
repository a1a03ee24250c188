"""The scenario's reference signals as a system.

Breakpoints are piecewise-linear in time (a field left out of a breakpoint keeps its
previous value). The fields whose derivatives a controller feeds forward are blended
between breakpoints with a smoothstep instead (same values at the breakpoints, continuous
rate, zero rate at each breakpoint): the leg length (the height controller uses its rate
and acceleration), the speed (the balance controller leans into its acceleration, and
arriving at a top speed with zero acceleration is what keeps the wheels from overshooting
it) and the pitch (tracked with a stiff gain).
A sinusoidal split wave is added on top of the split command; its amplitude grows in over
the first period with the same smoothstep (a wave switched on at full amplitude starts with
its full rate, a step the split PD's rate term turns into a torque spike: measured 17 N m on
a wheel in ``spacewalk-1ms`` before this).
"""

from __future__ import annotations

import bisect
import dataclasses as dc
import functools
import math

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.signals import COMMAND
from diablo_drake.systems import SCALARS, smoothstep, value_of

COMMAND_FIELDS = ("speed_mps", "yaw_rate_radps", "leg_length_m", "pitch_rad", "roll_rad",
                  "split_rad")
_SMOOTH = {"leg_length_m", "pitch_rad", "speed_mps"}


@dc.dataclass(frozen=True)
class CommandProfile:
    """Breakpoint times and, per field, its value at each breakpoint."""

    times: tuple[float, ...]
    values: dict  # field -> tuple of values, one per time
    split_amplitude_rad: float = 0.0
    split_frequency_hz: float = 1.0
    split_start_s: float = 0.0
    # (t, MODES code) mode requests, piecewise constant from t on; none: -1 throughout
    mode_requests: tuple = ()

    def evaluate(self, t: float):
        """Command vector (``COMMAND`` layout) at time t, floats."""
        times = self.times
        # bisect_right is searchsorted(side="right") without converting the tuple to an
        # array at every call (once per tick)
        k = bisect.bisect_right(times, t) - 1
        out = {}
        for name in COMMAND_FIELDS:
            v = self.values[name]
            if k < 0:
                out[name], rate, accel = v[0], 0.0, 0.0
            elif k >= len(times) - 1:
                out[name], rate, accel = v[-1], 0.0, 0.0
            else:
                span = times[k + 1] - times[k]
                s = (t - times[k]) / span
                dv = v[k + 1] - v[k]
                if name in _SMOOTH:
                    u, du, ddu = smoothstep(s)
                    out[name] = v[k] + dv * u
                    rate = dv * du / span
                    accel = dv * ddu / span**2
                else:
                    out[name], rate, accel = v[k] + dv * s, dv / span, 0.0
            if name == "leg_length_m":
                leg_rate, leg_accel = rate, accel
            if name == "speed_mps":
                speed_accel = rate
        split, split_rate = out["split_rad"], 0.0
        if self.split_amplitude_rad and t >= self.split_start_s:
            w = 2 * math.pi * self.split_frequency_hz
            tau = t - self.split_start_s
            period = 1.0 / self.split_frequency_hz
            envelope, envelope_rate, _ = smoothstep(tau / period)  # over the first period
            envelope_rate /= period
            a = self.split_amplitude_rad
            split += a * envelope * math.sin(w * tau)
            split_rate = a * (envelope_rate * math.sin(w * tau)
                              + envelope * w * math.cos(w * tau))
        return np.array([
            out["speed_mps"], out["yaw_rate_radps"], out["leg_length_m"], leg_rate, leg_accel,
            out["pitch_rad"], out["roll_rad"], split, split_rate, speed_accel,
            self.mode_request(t), -1.0, 0.0,
        ])

    def mode_request(self, t: float) -> float:
        """The code of the last request made by ``t`` (-1: none): a bisection over the
        requests' times (a scenario may hold thousands; the controller asks every tick)."""
        times = self._request_times
        if times is None:  # not in time order: the last one made by t, in the list's order
            return next((float(m) for t_k, m in reversed(self.mode_requests) if t >= t_k),
                        -1.0)
        k = bisect.bisect_right(times, t) - 1
        return float(self.mode_requests[k][1]) if k >= 0 else -1.0

    @functools.cached_property
    def _request_times(self) -> tuple | None:
        times = tuple(t_k for t_k, _ in self.mode_requests)
        return times if all(a < b for a, b in zip(times[:-1], times[1:], strict=True)) else None


@TemplateSystem.define("CommandSource_", T_list=SCALARS)
def CommandSource_(T):
    class Impl(LeafSystem_[T]):
        """The reference signals of a scenario, a function of time.

        .. pydrake_system::

            name: CommandSource
            output_ports:
            - command

        ``command``: ``COMMAND`` layout (m/s, rad/s, m, m/s, m/s^2, rad, rad, rad, rad/s,
        m/s^2).
        """

        def _construct(self, profile: CommandProfile, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.profile = profile
            self.DeclareVectorOutputPort("command", COMMAND.size, self._calc,
                                         prerequisites_of_calc={self.time_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.profile, converter=converter)

        def _calc(self, context, output):
            output.SetFromVector(self.profile.evaluate(value_of(context.get_time())))

    return Impl


CommandSource = CommandSource_[None]
