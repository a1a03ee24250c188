"""The controller diagram's laws outside Drake, one tick at a time, and the station's sensor
path (faults, delay) and motor path (envelope, weak motors): what
:func:`diablo_drake.controller.build_controller` and :func:`diablo_drake.station.
build_station` wire, on floats, calling the same objects their systems call.

* :class:`ControllerStack`: the estimator (:class:`~diablo_drake.estimation.complementary.
  ComplementaryFilter`), the speed shaper (:class:`~diablo_drake.control.speed_shaper.
  SpeedShaper`), the mode manager (:class:`~diablo_drake.control.modes.ModeLaw`), the
  command shaper (:func:`~diablo_drake.control.mode_outputs.mode_command`), the registered
  controllers' laws (:class:`HeldLaw`), the mixer (``control/mixer.py: compiled``), the mode
  torque (:func:`~diablo_drake.control.mode_outputs.joint_space_torque`) and the safety
  supervisor (:class:`~diablo_drake.control.supervisor.SupervisorLaw`).
* :class:`SensorPath`: the sensor faults (:func:`~diablo_drake.hardware.faults.
  faulted_frame`) then the sensor delay (:func:`~diablo_drake.hardware.delay.
  delayed_frame`), as the station stages them.
* :class:`MotorPath`: the motors' envelope at the true joint rates, then the weak-motor
  faults (:func:`~diablo_drake.hardware.faults.weakened_torque`).

Drake's discrete updates at one time are simultaneous: each ``outputs`` call reads the held
values only, and ``update`` moves every held value from those same values.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from diablo_drake.control.mixer import compiled
from diablo_drake.control.mode_outputs import (
    joint_space_torque,
    mode_command,
    passes_stack_torque,
    shaped_command,
)
from diablo_drake.control.modes import MODE, MODE_STATE
from diablo_drake.signals import IMU, JOINTS

# The supervisor's status and the mode manager's state without those systems (what the
# controller's constant sources give): normal, and no mode.
_NO_STATUS = (0.0, 0.0, 0.0)
_MODE = MODE_STATE["mode"]


class HeldLaw:
    """A controller law held at its period, called as
    :func:`diablo_drake.systems.held_controller_system` calls it: at start
    :func:`~diablo_drake.systems.start_law`, at each tick ``law.step(estimate, command,
    memory)``. The output is held (a list of floats, as the system's discrete state reads
    back)."""

    def __init__(self, law):
        self.law = law
        self.output: list = []
        self.memory: list = []

    def start(self, estimate, command) -> None:
        from diablo_drake.systems import start_law

        output, memory = start_law(self.law, estimate, command)
        self.output = _floats(output)
        self.memory = _floats(memory) if self.law.memory_size else []

    def update(self, estimate, command) -> None:
        output, memory = self.law.step(estimate, command, self.memory)
        self.output = _floats(output)
        self.memory = _floats(memory) if self.law.memory_size else []


def _floats(values) -> list:
    return np.asarray(values, dtype=float).tolist()


class _Inputs:
    """What the supervisor's law reads lazily (``SupervisorLaw.update``)."""

    __slots__ = ("_command", "_operator", "_torque")

    def __init__(self, torque, operator, command):
        self._torque, self._operator, self._command = torque, operator, command

    def torque(self):
        return self._torque

    def operator(self):
        return self._operator

    def command(self):
        return self._command


class ControllerStack:
    """The controller of ``config`` (a :class:`~diablo_drake.config.DiabloConfig`) on
    floats: ``start`` (the initialization events), then per tick ``outputs`` (the
    ``torque_command`` from the held values) and ``update`` (the discrete updates).

    ``controllers``: the registered controllers (default
    :func:`diablo_drake.controller.default_controllers`)."""

    def __init__(self, config, controllers=None):
        from diablo_drake.control.spec import check_config, mixer_routes
        from diablo_drake.control.supervisor import SupervisorLaw
        from diablo_drake.controller import (
            default_controllers,
            mode_manager_args,
            supervisor_config,
        )
        from diablo_drake.estimation.complementary import ComplementaryFilter
        from diablo_drake.params import Geometry

        self.config = config
        self.dt = dt = config.dt_s
        self.geometry = geometry = Geometry()
        specs = default_controllers() if controllers is None else dict(controllers)
        for name, spec in specs.items():
            check_config(name, spec, config)
        laws = {name: spec.make_law(config) for name, spec in specs.items()}
        self.laws = {name: HeldLaw(law) for name, law in laws.items()}
        # what each law drives, as the Drake diagram's mixer sums it (its routes)
        routes = mixer_routes(specs, laws)
        self._driving = tuple(self.laws[name] for name in routes)
        self._terms = tuple(route.terms for route in routes.values())
        self._mix = compiled(self._terms)
        self.filter = ComplementaryFilter(dc.replace(config.estimator, dt_s=dt), geometry)
        shaping = config.controllers.speed_shaping
        self.shaper = None
        if shaping.enabled:
            from diablo_drake.control.balance import BalanceSchedule
            from diablo_drake.control.speed_shaper import SpeedShaper

            self.shaper = SpeedShaper(shaping, BalanceSchedule.from_params(config.params), dt)
        self.modes = None
        if config.modes is not None:
            from diablo_drake.control.modes import ModeLaw

            self.modes = ModeLaw(*mode_manager_args(config, geometry))
            self.mode_state = self.modes.initial_state().tolist()
        else:
            self.mode_state = [0.0] * MODE_STATE.size
        supervising = supervisor_config(config)
        self.supervisor = None if supervising is None else SupervisorLaw(supervising,
                                                                         geometry)
        self.status = list(_NO_STATUS)
        if self.supervisor is not None:
            self.status = self.supervisor.initial_status().tolist()
            self.watchdog = self.supervisor.initial_watchdog()
            self._check_every = int(round(supervising.check_period / dt))
        self.stall_torque = float(config.robot.motor.stall_torque_nm)
        self.estimate = self.filter_state = self.shaper_state = None
        self.command = None  # the command the laws read this tick (COMMAND)
        self.mode_torque = None  # the torque before the supervisor's switch

    # -- the command ---------------------------------------------------------------------------
    def _speed_shaped(self, raw):
        return raw if self.shaper is None else self.shaper.shaped(raw, self.shaper_state)

    def _mode_routed(self, speed_shaped, t: float) -> list:
        """The command the laws read: the command switch's (balance: the mode and hold
        fields written in; another mode: the command shaper's)."""
        if self.modes is None:
            return [float(v) for v in speed_shaped]
        if self.mode_state[_MODE] == float(MODE["balance"]):
            shaped, _ = shaped_command(speed_shaped, self.mode_state, self.modes.config)
        else:
            shaped = mode_command(speed_shaped, self.mode_state, self.modes.config, t)
        return [float(v) for v in shaped]

    # -- the ticks -----------------------------------------------------------------------------
    def start(self, imu, joints, raw) -> None:
        """The initialization events at t = 0 on the first readings and command."""
        self.estimate, self.filter_state = self.filter.start(imu, joints)
        if self.shaper is not None:
            self.shaper_state = self.shaper.start(raw)
        command = self._mode_routed(self._speed_shaped(raw), 0.0)
        for law in self.laws.values():
            law.start(self.estimate, command)

    def outputs(self, t: float, joints, raw) -> list:
        """The controller's ``torque_command`` at ``t`` from the held values, the readings
        ``joints`` and the scenario's command ``raw``; sets ``command`` and
        ``mode_torque``."""
        self._speed = self._speed_shaped(raw)
        self.command = command = self._mode_routed(self._speed, t)
        stack = self._mix([law.output for law in self._driving], self.estimate,
                          self.geometry.thigh_length_m)
        torque = stack
        if self.modes is not None and not passes_stack_torque(self.mode_state):
            g = self.geometry
            torque = [float(v) for v in joint_space_torque(
                self.mode_state, self.estimate, joints, command, self.modes.config, stack,
                g.thigh_length_m, g.wheel_radius_m, t, g.half_track_m, self.stall_torque)]
        self.mode_torque = torque
        if self.supervisor is not None and self.status[0] == 1.0:
            return [float(v) for v in self.supervisor.safe_torque(joints)]
        return list(torque)

    def update(self, k: int, t: float, imu, joints, raw, measured) -> None:
        """The discrete updates of tick ``k`` (after :meth:`outputs`): ``measured`` the
        torques the plant applied over the step just taken (zeros before the first)."""
        status = self.status
        if self.supervisor is not None and k % self._check_every == 0:
            watchdog, new = self.supervisor.update(
                t, status, self.watchdog.tolist(), list(self.estimate), list(imu),
                list(joints), _Inputs(self.mode_torque, raw, self.command))
            self.watchdog = np.array(watchdog)
            if new is not None:
                self.status = [float(v) for v in new]
        if self.modes is not None:
            self.mode_state = self.modes.step(t, self.mode_state, self.estimate, self._speed,
                                              measured, status, imu)
        estimate, self.filter_state = self.filter.step(
            imu, joints, self.filter_state, self.estimate, False)
        for law in self.laws.values():
            law.update(self.estimate, self.command)
        if self.shaper is not None:  # on the command read at this tick
            self.shaper_state = self.shaper.step(raw, self.shaper_state)
        self.estimate = estimate


class SensorPath:
    """The station's sensor faults then its sensor delay, on the IMU's and the encoders'
    frames (``IMU`` then ``JOINTS``, the faults' and the delay's frame order)."""

    def __init__(self, config):
        from diablo_drake.hardware.delay import delay_taps
        from diablo_drake.hardware.faults import SENSOR_KINDS, sensor_plan

        faults = tuple(config.faults)
        self.plan = sensor_plan(faults) if any(f.kind in SENSOR_KINDS for f in faults) \
            else None
        self.delay = None
        if config.sensors.delay_s > 0.0:
            self.delay = delay_taps(float(config.sensors.delay_s), config.dt_s)
        self.size = IMU.size + JOINTS.size

    def _faulted(self, t, frame, last) -> list:
        from diablo_drake.hardware.faults import faulted_frame

        return faulted_frame(self.plan, t, list(frame), last)

    def start(self, imu, joints) -> tuple[list, list]:
        """The initialization events on the first readings: what the estimator calibrates
        on (the delay passes its input until it is filled)."""
        u = [*imu, *joints]
        frame = u
        if self.plan is not None:  # the events read the default state (zeros)
            frame = self._faulted(0.0, u, [0.0] * self.size)
            self.last = np.array(u, dtype=float)
        if self.delay is not None:
            self.buffer = np.tile(np.array(frame, dtype=float), max(self.delay[2], 1))
        return self._split(frame)

    def read(self, t, imu, joints) -> tuple[list, list]:
        """The frames the controller reads at ``t``; the held values move on."""
        from diablo_drake.hardware.delay import delayed_frame, shifted_buffer

        frame = [*imu, *joints]
        if self.plan is not None:
            frame = self._faulted(t, frame, self.last)
            self.last = np.array(frame, dtype=float)
        if self.delay is not None:
            n, a, size = self.delay
            now = np.array(frame, dtype=float)
            buffer, m = self.buffer, self.size
            frame = delayed_frame(lambda j: now if j == 0 else buffer[(j - 1) * m: j * m],
                                  n, a).tolist()
            if size:
                self.buffer = shifted_buffer(now, buffer, m)
        return self._split(frame)

    @staticmethod
    def _split(frame) -> tuple[list, list]:
        return [float(v) for v in frame[:IMU.size]], [float(v) for v in frame[IMU.size:]]


class MotorPath:
    """The motors' torque-speed envelope (per motor, at the true joint rates), then the
    weak-motor faults: the torque the plant applies."""

    def __init__(self, config):
        from diablo_drake.hardware.faults import MOTOR_KINDS
        from diablo_drake.hardware.motor import TorqueEnvelope

        nominal = TorqueEnvelope.from_motor(config.robot.motor)
        self.envelopes = [nominal.scaled(float(s)) for s in config.robot.motor_torque_scale]
        self.faults = tuple(f for f in config.faults if f.kind in MOTOR_KINDS)
        self.stall_torque = float(config.robot.motor.stall_torque_nm)

    def applied(self, t: float, command, rates) -> list:
        from diablo_drake.hardware.faults import weakened_torque
        from diablo_drake.hardware.motor import available_torque

        tau = [float(available_torque(c, float(r), env))
               for c, r, env in zip(command, rates, self.envelopes, strict=True)]
        if self.faults:
            tau = [float(v) for v in weakened_torque(self.faults, self.stall_torque, t, tau)]
        return tau


__all__ = ["ControllerStack", "HeldLaw", "MotorPath", "SensorPath"]
