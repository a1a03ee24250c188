"""A pure delay on the sensor signals into the controller (transport lag, bus latency).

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

from diablo_drake.signals import IMU, JOINTS
from diablo_drake.systems import SCALARS, StateGroup, as_array, value_of

_FRAME = IMU.size + JOINTS.size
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


@TemplateSystem.define("SensorDelay_", T_list=SCALARS)
def SensorDelay_(T):
    class Impl(LeafSystem_[T]):
        """The IMU and encoder signals, ``delay_s`` late.

        .. pydrake_system::

            name: SensorDelay
            input_ports:
            - imu
            - joints
            output_ports:
            - imu
            - joints

        ``IMU`` and ``JOINTS`` layouts in and out. Discrete state: the buffer of past
        frames (most recent first), updated at ``dt_s``, and a ``filled`` flag set by the
        initialization event that fills the buffer with the first reading. Until then the
        outputs pass the input on; after it a delay under one period blends in the current
        input, and from one period on the outputs read the buffer only (the ports still
        declare feedthrough: Drake's declared structure cannot say "once filled").
        """

        def _construct(self, delay_s: float, dt_s: float, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.delay_s, self.dt_s = float(delay_s), float(dt_s)
            self.n, self.a, self.size = delay_taps(self.delay_s, self.dt_s)
            self.imu_port = self.DeclareVectorInputPort("imu", IMU.size)
            self.joints_port = self.DeclareVectorInputPort("joints", JOINTS.size)
            self.buffer_state = self.DeclareDiscreteState(max(self.size, 1) * _FRAME)
            # 1 once the buffer holds readings: before that (at initialisation) the outputs
            # pass the input on, so that the estimator's boot calibration, simultaneous with
            # the buffer's filling, reads the robot at rest rather than zeros.
            self.filled_state = self.DeclareDiscreteState(1)
            frame = (*IMU.names, *JOINTS.names)  # u[k - j], j = 1 .. (most recent first)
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
            self.DeclareVectorOutputPort("imu", IMU.size, self._calc_imu,
                                         prerequisites_of_calc=deps)
            self.DeclareVectorOutputPort("joints", JOINTS.size, self._calc_joints,
                                         prerequisites_of_calc=deps)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.delay_s, other.dt_s, converter=converter)

        def _input(self, context):
            return np.concatenate([self.imu_port.Eval(context), self.joints_port.Eval(context)])

        def _frame(self, context, j):
            """u[k - j] (j = 0: the input now)."""
            if j == 0:
                return self._input(context)
            buf = context.get_discrete_state(self.buffer_state).CopyToVector()
            return buf[(j - 1) * _FRAME: j * _FRAME]

        def _delayed(self, context):
            if value_of(context.get_discrete_state(self.filled_state).GetAtIndex(0)) < 0.5:
                return self._input(context)
            out = self._frame(context, self.n)
            if self.a > 0.0:
                out = (1.0 - self.a) * out + self.a * self._frame(context, self.n + 1)
            return out

        def _calc_imu(self, context, output):
            output.SetFromVector(as_array(self._delayed(context)[:IMU.size]))

        def _calc_joints(self, context, output):
            output.SetFromVector(as_array(self._delayed(context)[IMU.size:]))

        def _update(self, context, discrete_state):
            if self.size == 0:
                return
            buf = context.get_discrete_state(self.buffer_state).CopyToVector()
            shifted = np.concatenate([self._input(context), buf[:-_FRAME]])
            discrete_state.set_value(self.buffer_state, as_array(shifted))

        def _initialize(self, context, state):
            from pydrake.systems.framework import EventStatus

            values = state.get_mutable_discrete_state()
            values.set_value(self.buffer_state, np.tile(self._input(context), max(self.size, 1)))
            values.set_value(self.filled_state, np.ones(1))
            return EventStatus.Succeeded()

        def prime(self, context, imu, joints):
            """Fill the buffer with one reading (the robot at rest before t = 0)."""
            frame = np.concatenate([np.asarray(imu, float), np.asarray(joints, float)])
            context.SetDiscreteState(self.buffer_state, np.tile(frame, max(self.size, 1)))
            context.SetDiscreteState(self.filled_state, np.ones(1))

    return Impl


SensorDelay = SensorDelay_[None]
