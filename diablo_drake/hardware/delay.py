"""A pure delay on the sensor signals into the controller (transport lag, bus latency), on
every sensor of the station.

The delay line samples its inputs at the controller period and replays them ``delay_s``
later: a whole number of periods exactly, and a fraction of a period by linear
interpolation between the two neighbouring samples (so a bisection over the delay sees a
continuous knob, not 1 ms steps).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.hardware.faults import DEFAULT_CHANNELS, frame_slices
from diablo_drake.systems import SCALARS, StateGroup, as_array, value_of

# A delay within this of a whole number of periods is taken as whole (round-off in d / dt).
_WHOLE_TOL = 1e-9


def delay_taps(delay_s: float, dt_s: float) -> tuple[int, float, int]:
    """(whole periods n, fraction a in [0, 1), buffer length) of a delay.

    The output at tick k is ``(1 - a) u[k - n] + a u[k - n - 1]``; the buffer holds
    ``u[k - 1] ... u[k - size]``.
    """
    if not (math.isfinite(delay_s) and delay_s >= 0.0):
        raise ValueError(f"sensor_delay_s={delay_s!r}: must be finite and >= 0")
    ratio = delay_s / dt_s
    n = math.floor(ratio + _WHOLE_TOL)
    a = ratio - n
    if a < _WHOLE_TOL:
        a = 0.0
    return n, a, n + (1 if a > 0.0 else 0)


def delayed_frame(frame, n: int, a: float):
    """The delay line's output, ``(1 - a) u[k - n] + a u[k - n - 1]`` (:func:`delay_taps`),
    with ``frame(j)`` giving ``u[k - j]`` (an array; j = 0: the input now)."""
    out = frame(n)
    if a > 0.0:
        out = (1.0 - a) * out + a * frame(n + 1)
    return out


def shifted_buffer(now, buffer, frame_size: int):
    """The buffer after a tick: ``now`` first, the oldest frame dropped."""
    return np.concatenate([now, buffer[:-frame_size]])


@TemplateSystem.define("SensorDelay_", T_list=SCALARS)
def SensorDelay_(T):
    class Impl(LeafSystem_[T]):
        """The sensors' signals, ``delay_s`` late.

        .. pydrake_system::

            name: SensorDelay
            input_ports:
            - imu
            - joints
            output_ports:
            - imu
            - joints

        One input and one output per sensor of ``channels``
        (:class:`~diablo_drake.hardware.faults.SensorChannels`; default the IMU and the
        encoders: ``IMU`` and ``JOINTS`` layouts), named by its port. Discrete state: the
        buffer of past frames (the sensors' channels in order, most recent first), updated
        at ``dt_s``, and a ``filled`` flag set by the initialization event that fills the
        buffer with the first reading. Until then the
        outputs pass the input on; after it a delay under one period blends in the current
        input, and from one period on the outputs read the buffer only (the ports still
        declare feedthrough: Drake's declared structure cannot say "once filled").
        """

        def _construct(self, delay_s: float, dt_s: float, channels=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.delay_s, self.dt_s = float(delay_s), float(dt_s)
            self.channels = DEFAULT_CHANNELS if channels is None else tuple(channels)
            self.n, self.a, self.size = delay_taps(self.delay_s, self.dt_s)
            self._ports = [self.DeclareVectorInputPort(ch.port, len(ch.names))
                           for ch in self.channels]
            frame = tuple(n for ch in self.channels for n in ch.names)
            self.frame_size = size = len(frame)
            self.buffer_state = self.DeclareDiscreteState(max(self.size, 1) * size)
            # 1 once the buffer holds readings: before that (at initialisation) the outputs
            # pass the input on, so that the estimator's boot calibration, simultaneous with
            # the buffer's filling, reads the robot at rest rather than zeros.
            self.filled_state = self.DeclareDiscreteState(1)
            # u[k - j], j = 1 .. (most recent first)
            self.state_groups = {
                self.buffer_state: StateGroup("buffer", tuple(
                    f"{name}[k-{j}]" for j in range(1, max(self.size, 1) + 1) for name in frame)),
                self.filled_state: StateGroup("filled", ("filled",))}
            self.DeclarePeriodicDiscreteUpdateEvent(self.dt_s, 0.0, self._update)
            self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
            # No feedthrough once the buffer is filled and the whole delay is at least one
            # period; Drake's declared structure cannot say "once filled", so the ports
            # depend on the input too (there is no loop through them: the estimator holds).
            deps = {self.all_sources_ticket()}
            for ch, part in zip(self.channels, frame_slices(self.channels), strict=True):
                self.DeclareVectorOutputPort(
                    ch.port, len(ch.names),
                    lambda context, output, part=part: output.SetFromVector(
                        as_array(self._delayed(context)[part])),
                    prerequisites_of_calc=deps)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.delay_s, other.dt_s, other.channels,
                            converter=converter)

        def _input(self, context):
            return np.concatenate([port.Eval(context) for port in self._ports])

        def _frame(self, context, j):
            """u[k - j] (j = 0: the input now)."""
            if j == 0:
                return self._input(context)
            buf = context.get_discrete_state(self.buffer_state).CopyToVector()
            return buf[(j - 1) * self.frame_size: j * self.frame_size]

        def _delayed(self, context):
            if value_of(context.get_discrete_state(self.filled_state).GetAtIndex(0)) < 0.5:
                return self._input(context)
            return delayed_frame(lambda j: self._frame(context, j), self.n, self.a)

        def _update(self, context, discrete_state):
            if self.size == 0:
                return
            buf = context.get_discrete_state(self.buffer_state).CopyToVector()
            discrete_state.set_value(self.buffer_state, as_array(
                shifted_buffer(self._input(context), buf, self.frame_size)))

        def _initialize(self, context, state):
            from pydrake.systems.framework import EventStatus

            values = state.get_mutable_discrete_state()
            values.set_value(self.buffer_state, np.tile(self._input(context), max(self.size, 1)))
            values.set_value(self.filled_state, np.ones(1))
            return EventStatus.Succeeded()

        def prime(self, context, *frames):
            """Fill the buffer with one reading per sensor (the robot at rest before t = 0)."""
            frame = np.concatenate([np.asarray(f, float) for f in frames])
            context.SetDiscreteState(self.buffer_state, np.tile(frame, max(self.size, 1)))
            context.SetDiscreteState(self.filled_state, np.ones(1))

    return Impl


SensorDelay = SensorDelay_[None]
