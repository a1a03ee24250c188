"""Injected faults on the sensor and motor paths, for an interval [t, t + duration_s).

Sensor faults (:class:`SensorFaults`, between the sensor models and the controller):

* ``imu_dropout``: the IMU's channels read zero (a failed bus read returns an empty frame);
* ``imu_stuck``: they repeat the last frame read before the fault;
* ``imu_nan``: they read NaN (a corrupted frame);
* ``encoder_stuck``: a motor's encoder repeats its last angle, its driver rate reads zero
  (the driver differentiates a count that no longer moves).

IMU targets: ``all`` (default), ``gyro`` or ``accel``; encoder and motor targets: a motor
of ``ACTUATORS`` (``left_knee``) or ``all``.

Motor fault (:class:`MotorFaults`, between the motor envelope and the plant):

* ``motor_weak``: the motor's torque is limited to ``fraction`` of its stall torque (a
  driver in current limit, a hot winding).
"""

# No `from __future__ import annotations`: the config loader (diablo_drake.fields.load)
# reads this module's config dataclasses' real types.

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.fields import check, spec
from diablo_drake.params import MAX_DURATION_S
from diablo_drake.signals import ACCEL, ACTUATORS, GYRO, IMU, JOINTS
from diablo_drake.systems import SCALARS, StateGroup, as_array, clamp

SENSOR_KINDS = ("imu_dropout", "imu_stuck", "imu_nan", "encoder_stuck")
MOTOR_KINDS = ("motor_weak",)
KINDS = SENSOR_KINDS + MOTOR_KINDS
IMU_TARGETS = {"all": tuple(range(IMU.size)), "gyro": GYRO, "accel": ACCEL}
MOTOR_TARGETS = ("all", *ACTUATORS.names)


@dc.dataclass
class Fault:
    """One fault; see the module docstring for the kinds and targets."""

    kind: str = spec("", choices=KINDS)
    t: float = spec(0.0, lo=0.0, hi=math.inf, hi_open=True, unit="s")
    duration_s: float = spec(0.1, lo=0.0, hi=MAX_DURATION_S, lo_open=True)
    target: str = spec("all", allowed="imu kinds: all, gyro, accel; others: all or a motor "
                                      "(left_knee, ...)")
    # motor_weak only: the torque limit / stall torque
    fraction: float | None = spec(None, lo=0.0, hi=1.0, allowed="motor_weak only: [0, 1]")

    def __post_init__(self):
        # The YAML loader builds an empty Fault and fills it in; it is validated after.
        if self.kind:
            self.validate()

    def validate(self) -> None:
        """Raise :class:`~diablo_drake.yaml_io.ConfigError` (a ``ValueError``) naming the
        field, its value and what is allowed."""
        check(self)

    def check_rules(self, prefix: str) -> str | None:
        targets = IMU_TARGETS if self.kind.startswith("imu") else MOTOR_TARGETS
        if self.target not in targets:
            return (f"{prefix}target={self.target!r}: for {self.kind} expected one of "
                    f"{', '.join(targets)}")
        if self.kind == "motor_weak" and self.fraction is None:
            return f"{prefix}fraction=None: motor_weak needs a fraction in [0, 1]"
        if self.kind != "motor_weak" and self.fraction is not None:
            return f"{prefix}fraction={self.fraction!r}: only motor_weak takes a fraction"
        return None

    def active(self, t: float) -> bool:
        return self.t <= t < self.t + self.duration_s

    def motors(self) -> tuple[int, ...]:
        if self.target == "all":
            return tuple(range(ACTUATORS.size))
        return (ACTUATORS[self.target],)


_FRAME = IMU.size + JOINTS.size


@TemplateSystem.define("SensorFaults_", T_list=SCALARS)
def SensorFaults_(T):
    class Impl(LeafSystem_[T]):
        """The IMU and encoder frames with the active sensor faults applied.

        .. pydrake_system::

            name: SensorFaults
            input_ports:
            - imu
            - joints
            output_ports:
            - imu
            - joints

        ``IMU`` and ``JOINTS`` layouts in and out. Discrete state: the last frame passed on,
        updated at ``dt_s`` (what a stuck channel repeats).
        """

        def _construct(self, faults, dt_s: float, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.faults = tuple(f for f in faults if f.kind in SENSOR_KINDS)
            self.dt_s = float(dt_s)
            self.imu_port = self.DeclareVectorInputPort("imu", IMU.size)
            self.joints_port = self.DeclareVectorInputPort("joints", JOINTS.size)
            self.last_state = self.DeclareDiscreteState(_FRAME)
            self.state_groups = {self.last_state: StateGroup("last", (*IMU.names, *JOINTS.names))}
            self.DeclarePeriodicDiscreteUpdateEvent(self.dt_s, 0.0, self._update)
            # The last frame before t = 0 is the first reading (what a stuck channel holds).
            self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
            self.DeclareVectorOutputPort("imu", IMU.size, self._calc_imu)
            self.DeclareVectorOutputPort("joints", JOINTS.size, self._calc_joints)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.faults, other.dt_s, converter=converter)

        def frame(self, context):
            """The faulted frame (IMU then JOINTS) at the context's time."""
            u = list(np.concatenate([self.imu_port.Eval(context),
                                     self.joints_port.Eval(context)]))
            last = context.get_discrete_state(self.last_state).CopyToVector()
            t = context.get_time()
            for fault in self.faults:
                if not fault.active(t):
                    continue
                if fault.kind == "encoder_stuck":
                    for m in fault.motors():
                        name = ACTUATORS.names[m]
                        i = IMU.size + JOINTS[f"{name}_angle"]
                        u[i] = last[i]
                        u[IMU.size + JOINTS[f"{name}_rate"]] = T(0.0)
                    continue
                for i in IMU_TARGETS[fault.target]:
                    u[i] = {"imu_dropout": T(0.0), "imu_nan": T(math.nan),
                            "imu_stuck": last[i]}[fault.kind]
            return u

        def _calc_imu(self, context, output):
            output.SetFromVector(as_array(self.frame(context)[:IMU.size]))

        def _calc_joints(self, context, output):
            output.SetFromVector(as_array(self.frame(context)[IMU.size:]))

        def _update(self, context, discrete_state):
            discrete_state.set_value(self.last_state, as_array(self.frame(context)))

        def _initialize(self, context, state):
            from pydrake.systems.framework import EventStatus

            frame = np.concatenate([self.imu_port.Eval(context), self.joints_port.Eval(context)])
            state.get_mutable_discrete_state().set_value(self.last_state, frame)
            return EventStatus.Succeeded()

        def prime(self, context, imu, joints):
            """The last frame before t = 0: the resting readings."""
            context.SetDiscreteState(self.last_state, np.concatenate(
                [np.asarray(imu, float), np.asarray(joints, float)]))

    return Impl


@TemplateSystem.define("MotorFaults_", T_list=SCALARS)
def MotorFaults_(T):
    class Impl(LeafSystem_[T]):
        """Motor torques with the active ``motor_weak`` limits applied, memoryless.

        .. pydrake_system::

            name: MotorFaults
            input_ports:
            - torque
            output_ports:
            - torque

        ``ACTUATORS`` layout (N m) in and out.
        """

        def _construct(self, faults, stall_torque_nm: float, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.faults = tuple(f for f in faults if f.kind in MOTOR_KINDS)
            self.stall_torque_nm = float(stall_torque_nm)
            self.torque_port = self.DeclareVectorInputPort("torque", ACTUATORS.size)
            self.DeclareVectorOutputPort("torque", ACTUATORS.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.faults, other.stall_torque_nm, converter=converter)

        def _calc(self, context, output):
            tau = list(self.torque_port.Eval(context))
            t = context.get_time()
            for fault in self.faults:
                if fault.active(t):
                    limit = fault.fraction * self.stall_torque_nm
                    for m in fault.motors():
                        tau[m] = clamp(tau[m], -limit, limit)
            output.SetFromVector(as_array(tau))

    return Impl


SensorFaults = SensorFaults_[None]
MotorFaults = MotorFaults_[None]
