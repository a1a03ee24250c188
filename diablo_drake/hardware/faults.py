"""Injected faults on the sensor and motor paths, for an interval [t, t + duration_s).

Sensor faults (:class:`SensorFaults`, between the sensor models and the controller), on any
sensor of the station (``sensor:`` a registered sensor's name,
:mod:`diablo_drake.hardware.registry`):

* ``dropout``: the channels read zero (a failed bus read returns an empty frame);
* ``stuck``: they repeat the last frame read before the fault; a rate channel the sensor
  declares as the derivative of a stuck channel reads zero (a driver differentiates a count
  that no longer moves);
* ``nan``: they read NaN (a corrupted frame).

Targets: ``all`` (default), a channel group the sensor declares or one of its channel names.
The IMU's and the encoders' kinds name their sensor: ``imu_dropout``, ``imu_stuck``,
``imu_nan`` (targets ``all``, ``gyro`` or ``accel``) and ``encoder_stuck`` (a motor of
``ACTUATORS``, ``left_knee``, or ``all``: its angle repeats, its rate reads zero).

Motor fault (:class:`MotorFaults`, between the motor envelope and the plant):

* ``motor_weak``: the motor's torque is limited to ``fraction`` of its stall torque (a
  driver in current limit, a hot winding).
"""

# No `from __future__ import annotations`: the config loader (diablo_drake.loader.load)
# reads this module's config dataclasses' real types.

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.errors import InputError
from diablo_drake.fields import check, spec
from diablo_drake.params import MAX_DURATION_S
from diablo_drake.signals import ACCEL, ACTUATORS, GYRO, IMU, JOINTS
from diablo_drake.systems import SCALARS, StateGroup, as_array, clamp

# Kinds on any registered sensor (its name in ``Fault.sensor``), and the kinds that name
# theirs: kind -> (sensor, generic kind).
GENERIC_SENSOR_KINDS = ("dropout", "stuck", "nan")
NAMED_SENSOR_KINDS = {"imu_dropout": ("imu", "dropout"), "imu_stuck": ("imu", "stuck"),
                      "imu_nan": ("imu", "nan"), "encoder_stuck": ("encoders", "stuck")}
SENSOR_KINDS = (*NAMED_SENSOR_KINDS, *GENERIC_SENSOR_KINDS)
MOTOR_KINDS = ("motor_weak",)
KINDS = SENSOR_KINDS + MOTOR_KINDS
IMU_TARGETS = {"all": tuple(range(IMU.size)), "gyro": GYRO, "accel": ACCEL}
MOTOR_TARGETS = ("all", *ACTUATORS.names)


class FaultError(InputError):
    """A fault names a sensor, or a target of it, that the station does not have."""


@dc.dataclass(frozen=True)
class SensorChannels:
    """A sensor's frame as the fault injector and the delay line see it: the registered
    sensor's name, its output port, its channel names (its layout), named channel groups a
    fault can target (``all`` and each channel's name are implicit) and ``rates``: a rate
    channel -> the channel it is the derivative of (it reads zero while that one is stuck).
    """

    sensor: str
    port: str
    names: tuple[str, ...]
    targets: dict = dc.field(default_factory=dict)
    rates: dict = dc.field(default_factory=dict)

    def channels(self, target: str, where: str = "target") -> tuple[int, ...]:
        """The indices (in this frame) of a fault target; :class:`FaultError` naming the
        allowed targets for an unknown one."""
        if target == "all":
            return tuple(range(len(self.names)))
        if target in self.targets:
            return tuple(self.names.index(n) for n in self.targets[target])
        if target in self.names:
            return (self.names.index(target),)
        raise FaultError(f"{where}={target!r}: sensor {self.sensor!r} has targets "
                         f"{['all', *self.targets, *self.names]}")


# The IMU's and the encoders' frames (the station's registered ``imu`` and ``encoders``).
IMU_CHANNELS = SensorChannels("imu", "imu", tuple(IMU.names), {
    target: tuple(IMU.names[i] for i in idx) for target, idx in IMU_TARGETS.items()
    if target != "all"})
ENCODER_CHANNELS = SensorChannels(
    "encoders", "joints", tuple(JOINTS.names),
    {name: (f"{name}_angle", f"{name}_rate") for name in ACTUATORS.names},
    {f"{name}_rate": f"{name}_angle" for name in ACTUATORS.names})
DEFAULT_CHANNELS = (IMU_CHANNELS, ENCODER_CHANNELS)


@dc.dataclass
class Fault:
    """One fault; see the module docstring for the kinds and targets."""

    kind: str = spec("", choices=KINDS)
    t: float = spec(0.0, lo=0.0, hi=math.inf, hi_open=True, unit="s")
    duration_s: float = spec(0.1, lo=0.0, hi=MAX_DURATION_S, lo_open=True)
    target: str = spec("all", allowed="imu kinds: all, gyro, accel; encoder_stuck, "
                                      "motor_weak: all or a motor (left_knee, ...); dropout, "
                                      "stuck, nan: all, a group or a channel of the sensor")
    # motor_weak only: the torque limit / stall torque
    fraction: float | None = spec(None, lo=0.0, hi=1.0, allowed="motor_weak only: [0, 1]")
    # dropout, stuck and nan only: the registered sensor (its name, checked when the
    # station is built: the registry is the station's, not the config's)
    sensor: str | None = spec(None, allowed="dropout, stuck, nan: a registered sensor "
                                            "(imu, encoders, ...)")

    def __post_init__(self):
        # The YAML loader builds an empty Fault and fills it in; it is validated after.
        if self.kind:
            self.validate()

    def validate(self) -> None:
        """Raise :class:`~diablo_drake.yaml_io.ConfigError` (a ``ValueError``) naming the
        field, its value and what is allowed."""
        check(self)

    def check_rules(self, prefix: str) -> str | None:
        if self.kind in GENERIC_SENSOR_KINDS:
            if self.fraction is not None:
                return f"{prefix}fraction={self.fraction!r}: only motor_weak takes a fraction"
            if not self.sensor:  # the target is checked against the sensor at the build
                return (f"{prefix}sensor={self.sensor!r}: {self.kind} needs a sensor (a "
                        "registered sensor's name: imu, encoders, ...)")
            return None
        if self.sensor is not None:
            return (f"{prefix}sensor={self.sensor!r}: only dropout, stuck and nan take a "
                    f"sensor ({self.kind} names its own)")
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

    def on_sensor(self) -> tuple[str, str]:
        """(registered sensor, generic kind) of a sensor fault."""
        return NAMED_SENSOR_KINDS.get(self.kind) or (self.sensor, self.kind)

    def motors(self) -> tuple[int, ...]:
        if self.target == "all":
            return tuple(range(ACTUATORS.size))
        return (ACTUATORS[self.target],)


def frame_slices(channels) -> tuple[slice, ...]:
    """Where each sensor's channels sit in the concatenated frame (``channels`` order)."""
    out, start = [], 0
    for ch in channels:
        out.append(slice(start, start + len(ch.names)))
        start += len(ch.names)
    return tuple(out)


def _plan(faults, channels) -> tuple:
    """Each sensor fault as (fault, generic kind, frame indices it sets, frame indices that
    read zero while it holds); :class:`FaultError` for an unknown sensor or target."""
    by_sensor = {ch.sensor: (ch, s.start) for ch, s in zip(channels, frame_slices(channels),
                                                             strict=True)}
    plan = []
    for k, fault in enumerate(faults):
        if fault.kind not in SENSOR_KINDS:
            continue
        sensor, kind = fault.on_sensor()
        if sensor not in by_sensor:
            raise FaultError(f"faults[{k}].sensor={sensor!r}: the station's sensors are "
                             f"{list(by_sensor)}")
        ch, start = by_sensor[sensor]
        local = ch.channels(fault.target, f"faults[{k}].target")
        zeroed = ()
        if kind == "stuck":
            stuck = {ch.names[i] for i in local}
            zeroed = tuple(start + ch.names.index(rate) for rate, of in ch.rates.items()
                           if of in stuck)
        plan.append((fault, kind, tuple(start + i for i in local), zeroed))
    return tuple(plan)


def sensor_plan(faults, channels=None) -> tuple:
    """The sensor faults of ``faults`` on the frames of ``channels`` (default the IMU's and
    the encoders'), as :func:`faulted_frame` reads them; :class:`FaultError` for an unknown
    sensor or target."""
    return _plan(faults, DEFAULT_CHANNELS if channels is None else tuple(channels))


def faulted_frame(plan, t, u: list, last, zero=0.0, nan=math.nan) -> list:
    """The frame ``u`` (the sensors' channels in order, a list, changed in place and
    returned) with the faults of ``plan`` (:func:`sensor_plan`) active at ``t`` applied:
    ``last`` is the frame passed on at the tick before (what a stuck channel repeats)."""
    for fault, kind, indices, zeroed in plan:
        if not fault.active(t):
            continue
        for i in indices:
            u[i] = {"dropout": zero, "nan": nan, "stuck": last[i]}[kind]
        for i in zeroed:
            u[i] = zero
    return u


def weakened_torque(faults, stall_torque_nm: float, t, tau: list) -> list:
    """The motor torques ``tau`` (``ACTUATORS``, a list, changed in place and returned)
    with the ``motor_weak`` faults of ``faults`` active at ``t`` applied."""
    for fault in faults:
        if fault.kind in MOTOR_KINDS and fault.active(t):
            limit = fault.fraction * stall_torque_nm
            for m in fault.motors():
                tau[m] = clamp(tau[m], -limit, limit)
    return tau


@TemplateSystem.define("SensorFaults_", T_list=SCALARS)
def SensorFaults_(T):
    class Impl(LeafSystem_[T]):
        """The sensors' frames with the active sensor faults applied.

        .. pydrake_system::

            name: SensorFaults
            input_ports:
            - imu
            - joints
            output_ports:
            - imu
            - joints

        One input and one output per sensor of ``channels`` (default the IMU and the
        encoders: ``IMU`` and ``JOINTS`` layouts), named by its port. Discrete state: the
        last frame passed on (the sensors' channels in order), updated at ``dt_s`` (what a
        stuck channel repeats).
        """

        def _construct(self, faults, dt_s: float, channels=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.channels = DEFAULT_CHANNELS if channels is None else tuple(channels)
            self.faults = tuple(f for f in faults if f.kind in SENSOR_KINDS)
            self._plan = _plan(faults, self.channels)
            self.dt_s = float(dt_s)
            self._slices = frame_slices(self.channels)
            self._ports = [self.DeclareVectorInputPort(ch.port, len(ch.names))
                           for ch in self.channels]
            names = tuple(n for ch in self.channels for n in ch.names)
            self.last_state = self.DeclareDiscreteState(len(names))
            self.state_groups = {self.last_state: StateGroup("last", names)}
            self.DeclarePeriodicDiscreteUpdateEvent(self.dt_s, 0.0, self._update)
            # The last frame before t = 0 is the first reading (what a stuck channel holds).
            self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
            for ch, part in zip(self.channels, self._slices, strict=True):
                self.DeclareVectorOutputPort(
                    ch.port, len(ch.names),
                    lambda context, output, part=part: output.SetFromVector(
                        as_array(self.frame(context)[part])))

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.faults, other.dt_s, other.channels,
                            converter=converter)

        def _input(self, context):
            return np.concatenate([port.Eval(context) for port in self._ports])

        def frame(self, context):
            """The faulted frame (the sensors' channels in order) at the context's time."""
            return faulted_frame(self._plan, context.get_time(), list(self._input(context)),
                                 context.get_discrete_state(self.last_state).CopyToVector(),
                                 T(0.0), T(math.nan))

        def _update(self, context, discrete_state):
            discrete_state.set_value(self.last_state, as_array(self.frame(context)))

        def _initialize(self, context, state):
            from pydrake.systems.framework import EventStatus

            state.get_mutable_discrete_state().set_value(self.last_state, self._input(context))
            return EventStatus.Succeeded()

        def prime(self, context, *frames):
            """The last frame before t = 0: the resting readings, one per sensor."""
            context.SetDiscreteState(self.last_state, np.concatenate(
                [np.asarray(f, float) for f in frames]))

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
            output.SetFromVector(as_array(weakened_torque(
                self.faults, self.stall_torque_nm, context.get_time(),
                list(self.torque_port.Eval(context)))))

    return Impl


SensorFaults = SensorFaults_[None]
MotorFaults = MotorFaults_[None]
