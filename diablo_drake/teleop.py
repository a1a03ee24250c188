"""Driving the robot live: an operator's setpoints, through the same limits as YAML
commands, into the diagram's exported ``command`` port.

    teleop = Teleop(load_config("balance"), meshcat=StartMeshcat())
    teleop.press("w")                    # what the W button / key does: faster
    teleop.run(10.0)                     # real time, polling Meshcat's buttons and sliders
    teleop.sim                           # the DiabloSimulation it drives

:class:`TeleopSource` is a held system: at the controller period it moves the command it
outputs toward the operator's targets at bounded rates (so a key press is a ramp the
controllers can follow, with the rate fed forward like a YAML command's) and holds it. The
targets are clamped like YAML commands (over-speed clamped to the wheels' no-load speed,
with a warning). It reads the operator's targets from a Python object, as Drake's own
``MeshcatSliders`` reads Meshcat: an interactive source, not a reproducible one.
"""

from __future__ import annotations

import dataclasses as dc
import math
import time
import warnings

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from diablo_drake.config import REQUESTABLE_MODES, ScenarioWarning, command_limit_warnings
from diablo_drake.control.modes import MODE
from diablo_drake.signals import COMMAND, ESTIMATE

#: Key bindings: key -> (what it does, Meshcat keycode).
KEYS = {
    "w": ("faster", "KeyW"), "s": ("slower", "KeyS"),
    "a": ("turn left", "KeyA"), "d": ("turn right", "KeyD"),
    "q": ("legs up (longer)", "KeyQ"), "e": ("legs down (shorter)", "KeyE"),
    " ": ("jump", "Space"), "r": ("stand up", "KeyR"), "f": ("sit down", "KeyF"),
    "x": ("stop", "KeyX"),
}
SPEED_STEP_MPS = 0.25
YAW_STEP_RADPS = 0.5
LEG_STEP_M = 0.02
REQUEST_PULSE_S = 0.05  # a mode request is an edge: asked for this long, then none
NOMINAL_STANDING_M = 0.20  # the leg length asked for when starting from crawl


@dc.dataclass
class RateLimits:
    """How fast the command follows the operator [est: well inside what the scenarios ask:
    straight-2ms ramps 1 m/s^2, height-change 0.14 m/s]."""

    speed_accel_mps2: float = 1.0
    yaw_accel_radps2: float = 3.0
    leg_rate_mps: float = 0.1
    angle_rate_radps: float = 0.5  # head pitch, roll, split


@dc.dataclass
class TeleopTargets:
    """What the operator asks for (clamped to the command limits when set)."""

    speed_mps: float = 0.0
    yaw_rate_radps: float = 0.0
    leg_length_m: float = 0.20
    pitch_rad: float = 0.0
    roll_rad: float = 0.0
    split_rad: float = 0.0
    mode: str | None = None  # the pending request
    mode_until_s: float = -1.0


_STATE = ("speed", "yaw_rate", "leg_length", "pitch", "roll", "split", "speed_accel",
          "leg_rate")
_S = {name: k for k, name in enumerate(_STATE)}
_SPEED, _YAW_RATE, _LEG, _PITCH, _ROLL, _SPLIT, _SPEED_ACCEL, _LEG_RATE = range(len(_STATE))
_COMMAND_FROM_STATE = tuple((COMMAND[name], _S[name]) for name in (
    "speed", "yaw_rate", "leg_length", "pitch", "roll", "split", "leg_rate", "speed_accel"))
_C_REQUEST, _C_MODE = COMMAND["mode_request"], COMMAND["mode"]


class TeleopSource(LeafSystem):
    """The ``command`` (``COMMAND`` layout) following :class:`TeleopTargets` at bounded rates.

    .. pydrake_system::

        name: TeleopSource
        output_ports:
        - command
    """

    def __init__(self, targets: TeleopTargets, dt_s: float, limits: RateLimits | None = None):
        super().__init__()
        self.targets, self.dt_s = targets, float(dt_s)
        self.limits = limits or RateLimits()
        initial = np.zeros(len(_STATE))
        initial[_S["leg_length"]] = targets.leg_length_m
        self._state = self.DeclareDiscreteState(BasicVector(initial))
        self.DeclarePeriodicDiscreteUpdateEvent(self.dt_s, 0.0, self._update)
        self.DeclareVectorOutputPort("command", COMMAND.size, self._calc,
                                     prerequisites_of_calc={self.time_ticket(),
                                                            self.all_state_ticket()})

    def _update(self, context, discrete_state):
        # On a list of Python floats: the same operations as on the array, a third the cost
        # (it runs every tick of a live session).
        s = context.get_discrete_state(self._state).CopyToVector().tolist()
        tg, lim, dt = self.targets, self.limits, self.dt_s

        def toward(value, target, rate):
            step = max(-rate * dt, min(rate * dt, target - value))
            return value + step, step / dt

        s[_SPEED], s[_SPEED_ACCEL] = toward(s[_SPEED], tg.speed_mps, lim.speed_accel_mps2)
        s[_YAW_RATE] = toward(s[_YAW_RATE], tg.yaw_rate_radps, lim.yaw_accel_radps2)[0]
        s[_LEG], s[_LEG_RATE] = toward(s[_LEG], tg.leg_length_m, lim.leg_rate_mps)
        for k, target in ((_PITCH, tg.pitch_rad), (_ROLL, tg.roll_rad), (_SPLIT, tg.split_rad)):
            s[k] = toward(s[k], target, lim.angle_rate_radps)[0]
        discrete_state.set_value(self._state, np.array(s))

    def _calc(self, context, output):
        s = context.get_discrete_state(self._state).CopyToVector().tolist()
        c = [0.0] * COMMAND.size
        for i_command, i_state in _COMMAND_FROM_STATE:
            c[i_command] = s[i_state]
        tg = self.targets
        asked = tg.mode is not None and context.get_time() < tg.mode_until_s
        c[_C_REQUEST] = float(MODE[tg.mode]) if asked else -1.0
        c[_C_MODE] = -1.0
        output.SetFromVector(c)


class Teleop:
    """Drive the robot of ``config`` live: a :class:`TeleopSource` wired into the
    controller's ``command`` input of a :class:`~diablo_drake.simulation.DiabloSimulation`
    (``.sim``); :meth:`press` is the handler the Meshcat buttons call, :meth:`set` what the
    sliders call, :meth:`run` runs at real time polling Meshcat."""

    SLIDERS = {  # field: (label, low, high, step)
        "speed_mps": ("speed (m/s)", -2.0, 2.0, 0.05),
        "yaw_rate_radps": ("yaw rate (rad/s)", -3.0, 3.0, 0.1),
        "leg_length_m": ("leg length (m)", 0.06, 0.2681, 0.005),
        "pitch_rad": ("head pitch (rad)", -0.5, 0.5, 0.02),
        "roll_rad": ("roll (rad)", -0.2, 0.2, 0.01),
        "split_rad": ("split (rad)", -0.3, 0.3, 0.01),
    }

    def __init__(self, config="balance", *, meshcat=None, limits: RateLimits | None = None):
        from diablo_drake.config import DiabloConfig, _limits, load_config
        from diablo_drake.simulation import DiabloSimulation

        if not isinstance(config, DiabloConfig):
            config = load_config(config)
        self.leg_min, self.leg_max, self.v_max, self.half_track = _limits(config)
        leg = NOMINAL_STANDING_M if config.initial.pose == "crawl" else \
            float(config.initial.leg_length_m)
        self.targets = TeleopTargets(leg_length_m=leg)
        self.source = TeleopSource(self.targets, config.dt_s, limits)
        self.sim = DiabloSimulation(config, meshcat=meshcat, command_source=self.source)
        self.meshcat = meshcat
        self._clicks: dict = {}
        self._status_button = None
        self._status_shown = -1.0
        self.realtime_factor = float("nan")

    # -- the operator ---------------------------------------------------------------------
    def press(self, key: str) -> None:
        """What a key (or its button) does; see :data:`KEYS`."""
        key = key.lower()
        tg = self.targets
        if key == "w":
            self.set(speed_mps=tg.speed_mps + SPEED_STEP_MPS)
        elif key == "s":
            self.set(speed_mps=tg.speed_mps - SPEED_STEP_MPS)
        elif key == "a":
            self.set(yaw_rate_radps=tg.yaw_rate_radps + YAW_STEP_RADPS)
        elif key == "d":
            self.set(yaw_rate_radps=tg.yaw_rate_radps - YAW_STEP_RADPS)
        elif key == "q":
            self.set(leg_length_m=tg.leg_length_m + LEG_STEP_M)
        elif key == "e":
            self.set(leg_length_m=tg.leg_length_m - LEG_STEP_M)
        elif key == "x":
            self.set(speed_mps=0.0, yaw_rate_radps=0.0)
        elif key in (" ", "space"):
            self.request("jump")
        elif key == "r":
            self.request("stand_up")
        elif key == "f":
            self.request("sit_down")
        else:
            raise ValueError(f"press: key={key!r}: allowed {sorted(KEYS)}")

    def set(self, **fields) -> None:
        """Set targets by name (those of :class:`TeleopTargets`), clamped like YAML
        commands: a speed or yaw rate beyond the wheels is clamped with a warning."""
        tg = self.targets
        for name, value in fields.items():
            if name not in self.SLIDERS:
                raise ValueError(f"set: unknown field {name!r}; allowed {sorted(self.SLIDERS)}")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"set: {name}={value!r}: must be finite")
            if name == "speed_mps":
                for message in command_limit_warnings(value, None, "teleop ", self.v_max,
                                                      self.half_track):
                    warnings.warn(message, ScenarioWarning, stacklevel=2)
                value = max(-self.v_max, min(self.v_max, value))
            elif name == "yaw_rate_radps":
                limit = self.v_max / self.half_track
                for message in command_limit_warnings(None, value, "teleop ", self.v_max,
                                                      self.half_track):
                    warnings.warn(message, ScenarioWarning, stacklevel=2)
                value = max(-limit, min(limit, value))
            elif name == "leg_length_m":
                value = max(self.leg_min, min(self.leg_max, value))
            else:
                lo, hi = self.SLIDERS[name][1:3]
                value = max(lo, min(hi, value))
            setattr(tg, name, value)
            if self.meshcat is not None and self.SLIDERS[name][0] in self._sliders():
                self.meshcat.SetSliderValue(self.SLIDERS[name][0], value)

    def request(self, mode: str) -> None:
        """Ask for a mode (``jump``, ``stand_up``, ``sit_down``, ...) now."""
        if mode not in REQUESTABLE_MODES:
            raise ValueError(f"request: mode={mode!r}: allowed {list(REQUESTABLE_MODES)}")
        self.targets.mode = mode
        self.targets.mode_until_s = self.sim.context.get_time() + REQUEST_PULSE_S

    # -- the loop --------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance the simulation by ``dt_s`` (the source updates every controller period
        inside the diagram: no command is dropped)."""
        self.sim.simulator.AdvanceTo(self.sim.context.get_time() + dt_s)

    def status_line(self) -> str:
        from diablo_drake.control.modes import MODES

        d = self.sim.diagram
        mode = d.GetOutputPort("mode").Eval(self.sim.context)[0]
        status = d.GetOutputPort("status").Eval(self.sim.context)[0]
        speed = d.GetOutputPort("estimate").Eval(self.sim.context)[ESTIMATE["speed"]]
        name = MODES[int(mode)] if 0 <= int(mode) < len(MODES) else "balance"
        return (f"{name} | {speed:+.2f} m/s (asked {self.targets.speed_mps:+.2f}) | safe mode "
                f"{'ON' if status > 0.5 else 'off'} | " + (
                    f"{self.realtime_factor:.2f}x real time"
                    if math.isfinite(self.realtime_factor) else "real time n/a"))

    def _sliders(self):
        return set(self.meshcat.GetSliderNames()) if self.meshcat is not None else set()

    def add_controls(self) -> None:
        """Meshcat buttons (with their keys) and sliders for the operator."""
        m = self.meshcat
        for key, (label, code) in KEYS.items():
            name = f"{label} [{'space' if key == ' ' else key.upper()}]"
            m.AddButton(name, code)
            self._clicks[name] = (key, 0)
        for field, (label, lo, hi, step) in self.SLIDERS.items():
            m.AddSlider(label, lo, hi, step, getattr(self.targets, field))

    def poll(self) -> None:
        """Buttons pressed and sliders moved since the last poll, through the handlers."""
        m = self.meshcat
        for name, (key, seen) in list(self._clicks.items()):
            clicks = m.GetButtonClicks(name)
            for _ in range(clicks - seen):
                self.press(key)
            self._clicks[name] = (key, clicks)
        for field, (label, *_rest) in self.SLIDERS.items():
            value = m.GetSliderValue(label)
            if abs(value - getattr(self.targets, field)) > 1e-9:
                self.set(**{field: value})

    def show_status(self) -> None:
        """The status line, as the label of an inert button (Meshcat has no text widget)."""
        m = self.meshcat
        if self._status_button is not None:
            m.DeleteButton(self._status_button)
        self._status_button = self.status_line()
        m.AddButton(self._status_button)

    def run(self, duration_s: float | None = None, *, realtime_rate: float = 1.0,
            poll_period_s: float = 0.05, on_tick=None) -> None:
        """Run at ``realtime_rate`` until ``duration_s`` (None: until Ctrl-C), polling the
        Meshcat controls every ``poll_period_s``. If the simulation cannot keep up, the
        clock runs slower (the status shows the real-time factor); no command is dropped."""
        if self.meshcat is not None and not self._clicks:
            self.add_controls()
        start_wall, start_sim = time.perf_counter(), self.sim.context.get_time()
        end = None if duration_s is None else start_sim + float(duration_s)
        try:
            while end is None or self.sim.context.get_time() < end - 1e-9:
                dt = poll_period_s if end is None else min(poll_period_s,
                                                           end - self.sim.context.get_time())
                self.step(dt)
                if realtime_rate > 0:  # hold the pace against the wall clock since start
                    due = start_wall + (self.sim.context.get_time() - start_sim) / realtime_rate
                    spare = due - time.perf_counter()
                    if spare > 0:
                        time.sleep(spare)
                wall = time.perf_counter() - start_wall
                self.realtime_factor = (self.sim.context.get_time() - start_sim) / wall
                if self.meshcat is not None:
                    self.poll()
                    if time.perf_counter() - self._status_shown > 0.5:  # twice a second
                        self.show_status()
                        self.meshcat.SetRealtimeRate(self.realtime_factor)
                        self._status_shown = time.perf_counter()
                if on_tick is not None:
                    on_tick(self)
        except KeyboardInterrupt:
            pass
