"""Scenario files: what a simulation run does, as a typed YAML schema.

A scenario is a built-in name (``diablo_drake/scenarios/builtin/NAME.yaml``, see
:func:`list_scenarios`) or a path to a YAML file of this form; every key is optional and an
unknown key is an error that names it::

    name: example                  # default: the file's stem
    duration_s: 5.0                # (0, 3600]
    seed: 0                        # noise and IMU-bias seed, [0, 2**32 - 1]
    initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
    commands:                      # piecewise-linear in t; an omitted field keeps its value
      - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
         roll_rad: 0.0, split_rad: 0.0}
      - {t: 1.0, speed_mps: 1.0}
    split_wave: {amplitude_rad: 0.0, frequency_hz: 1.0, start_s: 0.0}
    terrain: {kind: flat}          # slope: {kind: slope, angle_deg: 30, side: left,
                                   #         start_x_m: 1.0}  step: {kind: step,
                                   #         height_m: 0.08, start_x_m: 1.0}
    payload_kg: 0.0                # a box on the head, [0, 30]
    pushes: [{t: 2.0, duration_s: 0.1, force_n: [40.0, 0.0, 0.0]}]   # world axes, on the head
    sensors: {noise: true, delay_s: 0.0}   # delay_s: pure delay on IMU and encoders, [0, 0.1]
    faults:                        # kinds: imu_dropout, imu_stuck, imu_nan (target all,
                                   # gyro, accel); encoder_stuck, motor_weak (target a motor,
                                   # e.g. left_knee, or all; motor_weak needs fraction [0, 1])
      - {t: 1.0, duration_s: 0.5, kind: motor_weak, target: left_wheel, fraction: 0.5}

Defaults: ``commands`` omitted is one breakpoint at t = 0 that holds the initial pose
(speed, yaw rate, roll and split 0; leg length and pitch those of ``initial``); a field the
first breakpoint leaves out takes that same default. ``terrain`` keys other than ``kind``
take :class:`diablo_drake.model.robot.TerrainConfig`'s defaults. No pushes; noise on.

Bad input raises :class:`~diablo_drake.yaml_io.ConfigError` (a ``ValueError``) with one
line naming the file, the field, its value and the allowed range. A commanded speed beyond
the wheels' no-load speed (2.15 m/s), or a yaw rate that needs it, is clamped to that limit
with a warning (:class:`ScenarioWarning`) naming the field and the limit; beyond +-10 m/s
(or +-50 rad/s) it is an error. Non-finite numbers are errors.
"""

# No `from __future__ import annotations`: Drake's YAML loader reads the real types.

import dataclasses as dc
import math
import re
import types
import typing
import warnings
from importlib import resources
from pathlib import Path

from diablo_drake.control.commands import COMMAND_FIELDS, CommandProfile
from diablo_drake.yaml_io import ConfigError, load_typed_yaml

MAX_DURATION_S = 3600.0
TILT_LIMIT_RAD = 1.2  # the "fell" bound on |pitch| and |pendulum| (metrics.FALL_ANGLE_RAD)
MAX_PAYLOAD_KG = 30.0
MAX_SENSOR_DELAY_S = 0.1  # 100 ms: far beyond what balance survives, still a short buffer


POSES = ("standing", "crawl")
REQUESTABLE_MODES = ("balance", "crawl", "stand_up", "sit_down", "jump")


class ScenarioWarning(UserWarning):
    """A scenario is valid but asks for something the robot cannot do (e.g. too fast)."""


@dc.dataclass
class Initial:
    """Initial pose, at rest. ``pose: standing`` (default): both legs at ``leg_length_m``
    with rod angle ``pendulum_rad`` (rad, about +y, positive: hips ahead of the wheels),
    head pitch ``pitch_rad``, balancing. ``pose: crawl``: head level on its rollers, legs
    folded (the other fields are ignored), in crawl mode."""

    pendulum_rad: float = 0.0
    pitch_rad: float = 0.0
    leg_length_m: float = 0.20
    pose: str = "standing"


@dc.dataclass
class CommandPoint:
    """One breakpoint of the command profile; ``None`` keeps the previous value."""

    t: float = 0.0
    speed_mps: float | None = None
    yaw_rate_radps: float | None = None
    leg_length_m: float | None = None
    pitch_rad: float | None = None
    roll_rad: float | None = None
    split_rad: float | None = None
    # A mode request from t on (control/modes.py): stand_up (from crawl), sit_down and
    # jump (from balance); the robot changes mode when the request changes.
    mode: str | None = None


@dc.dataclass
class SplitWave:
    """A sinusoid added to the split command from ``start_s`` on."""

    amplitude_rad: float = 0.0
    frequency_hz: float = 1.0
    start_s: float = 0.0


@dc.dataclass
class TerrainSpec:
    """The YAML face of :class:`diablo_drake.model.robot.TerrainConfig` (same fields)."""

    kind: str = "flat"
    angle_deg: float = 30.0
    height_m: float = 0.08
    side: str = "left"
    start_x_m: float = 1.0
    length_m: float | None = None

    def to_terrain_config(self):
        from diablo_drake.model import robot

        return robot.TerrainConfig(**dc.asdict(self))


@dc.dataclass
class PushSpec:
    """A force (N, world axes) on the head's origin from ``t`` for ``duration_s``."""

    t: float = 0.0
    duration_s: float = 0.1
    force_n: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])


@dc.dataclass
class Sensors:
    noise: bool = True
    delay_s: float = 0.0  # pure delay (s) on the IMU and encoder signals into the controller


@dc.dataclass
class FaultSpec:
    """The YAML face of :class:`diablo_drake.hardware.faults.Fault` (same fields)."""

    t: float = 0.0
    duration_s: float = 0.1
    kind: str = ""
    target: str = "all"
    fraction: float | None = None

    def to_fault(self):
        from diablo_drake.hardware.faults import Fault

        return Fault(kind=self.kind, t=float(self.t), duration_s=float(self.duration_s),
                     target=self.target,
                     fraction=None if self.fraction is None else float(self.fraction))


@dc.dataclass
class Scenario:
    name: str = ""
    duration_s: float = 5.0
    seed: int = 0
    initial: Initial = dc.field(default_factory=Initial)
    commands: list[CommandPoint] = dc.field(default_factory=list)
    split_wave: SplitWave = dc.field(default_factory=SplitWave)
    terrain: TerrainSpec = dc.field(default_factory=TerrainSpec)
    payload_kg: float = 0.0
    pushes: list[PushSpec] = dc.field(default_factory=list)
    sensors: Sensors = dc.field(default_factory=Sensors)
    faults: list[FaultSpec] = dc.field(default_factory=list)
    source: str = dc.field(default="<scenario>", metadata={"yaml": False})


# --------------------------------------------------------------------------------------------
# Finding and loading
# --------------------------------------------------------------------------------------------
def builtin_dir() -> Path:
    return Path(str(resources.files("diablo_drake.scenarios"))) / "builtin"


def list_scenarios() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(p.stem for p in builtin_dir().glob("*.yaml"))


def describe_scenarios() -> list[tuple[str, str]]:
    """(name, the first sentence of the file's header comment) of each built-in."""
    out = []
    for name in list_scenarios():
        header = []
        for line in (builtin_dir() / f"{name}.yaml").read_text().splitlines():
            if not line.startswith("#"):
                break
            header.append(line.lstrip("# ").strip())
        text = " ".join(header)
        # the first sentence: a full stop before a capital, not the one of "Fig." or "Sec."
        first = re.split(r"(?<!Fig)(?<!Sec)\.\s+(?=[A-Z])", text)[0].rstrip(".")
        out.append((name, first + "." if first else ""))
    return out


def resolve(name_or_path: str | Path) -> Path:
    """The YAML file of a built-in name or a path."""
    text = str(name_or_path)
    path = Path(text)
    if path.is_file():
        return path
    if path.suffix in (".yaml", ".yml") or "/" in text or "\\" in text:
        raise ConfigError(f"{text}: no such scenario file")
    builtin = builtin_dir() / f"{text}.yaml"
    if builtin.is_file():
        return builtin
    raise ConfigError(f"scenario={text!r}: not a file and not a built-in "
                      f"(built-ins: {', '.join(list_scenarios()) or 'none'})")


def load_scenario(name_or_path: str | Path, *, warn: bool = True) -> Scenario:
    """Load and validate a scenario (built-in name or YAML path).

    Raises :class:`ConfigError` naming the field; issues :class:`ScenarioWarning` for
    commands beyond the wheels' speed (``warn=False``: don't).
    """
    path = resolve(name_or_path)
    _check_keys(path)
    try:
        scenario = load_typed_yaml(Scenario, path, Scenario())
    except ConfigError as err:
        raise ConfigError(_one_line(str(err))) from None
    scenario.source = str(path)
    if not scenario.name:
        scenario.name = path.stem
    for message in validate(scenario):
        if warn:
            warnings.warn(message, ScenarioWarning, stacklevel=2)
    return scenario


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _check_keys(path: Path) -> None:
    """Unknown keys and wrong shapes, named by their dotted path (Drake's loader names the
    key but not where it is)."""
    import yaml

    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the file ({err.strerror})") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(_one_line(f"{path}: invalid YAML{line}: "
                                    f"{getattr(err, 'problem', err)}")) from None
    if data is None:
        return
    _walk(path, Scenario, data, "")


def _yaml_fields(cls):
    return {f.name: f for f in dc.fields(cls) if f.metadata.get("yaml", True)}


def _walk(path, schema, data, where):
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if origin in (typing.Union, types.UnionType):
        if data is None and type(None) in args:
            return
        (schema,) = [a for a in args if a is not type(None)]
        _walk(path, schema, data, where)
        return
    label = where or "<top level>"
    if dc.is_dataclass(schema):
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: {label}: expected a mapping with keys "
                              f"{sorted(_yaml_fields(schema))}, got {data!r}")
        fields = _yaml_fields(schema)
        for key, value in data.items():
            name = f"{where}.{key}" if where else str(key)
            if key not in fields:
                raise ConfigError(f"{path}: unknown key {name!r} (allowed at {label}: "
                                  f"{', '.join(fields)})")
            hints = typing.get_type_hints(schema)
            _walk(path, hints[key], value, name)
    elif origin is list:
        if not isinstance(data, list):
            raise ConfigError(f"{path}: {label}={data!r}: expected a list")
        for k, item in enumerate(data):
            _walk(path, args[0], item, f"{where}[{k}]")
    elif schema is bool:
        if not isinstance(data, bool):
            raise ConfigError(f"{path}: {label}={data!r}: expected true or false")
    elif schema is int:
        if isinstance(data, bool) or not isinstance(data, int):
            raise ConfigError(f"{path}: {label}={data!r}: expected an integer")
    elif schema is float:
        if isinstance(data, bool) or not isinstance(data, int | float):
            raise ConfigError(f"{path}: {label}={data!r}: expected a number")
    elif schema is str and not isinstance(data, str):
        raise ConfigError(f"{path}: {label}={data!r}: expected a string")


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------
def _limits():
    from diablo_drake.params import DiabloParams

    p = DiabloParams()
    g = p.geometry
    v_max = p.motor.no_load_speed_radps * g.wheel_radius_m
    half_track = g.hip_offset_y_m + g.wheel_offset_y_m
    return p.balance.leg_length_min_m, p.balance.leg_length_max_m, v_max, half_track


def _fmt(lo, hi, lo_open=False, hi_open=False):
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def _check(src, name, value, lo, hi, lo_open=False, hi_open=False):
    """``lo <= value <= hi`` (open ends as asked), finite; else ConfigError."""
    src = f"{src}: " if src else ""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{src}{name}={value!r}: must be a number") from None
    ok = (math.isfinite(v) and (v > lo if lo_open else v >= lo)
          and (v < hi if hi_open else v <= hi))
    if not ok:
        raise ConfigError(f"{src}{name}={value!r}: allowed range "
                          f"{_fmt(lo, hi, lo_open, hi_open)}")
    return v


def check_duration(value, src="", name="--duration") -> float:
    return _check(src, name, value, 0.0, MAX_DURATION_S, lo_open=True)


def validate(scenario: Scenario) -> list[str]:
    """Raise :class:`ConfigError` for the first invalid field; return the warnings."""
    src = scenario.source
    leg_min, leg_max, v_max, half_track = _limits()
    tilt = TILT_LIMIT_RAD
    out = []
    check_duration(scenario.duration_s, src, "duration_s")
    if isinstance(scenario.seed, bool) or not isinstance(scenario.seed, int) \
            or not 0 <= scenario.seed < 2**32:
        raise ConfigError(f"{src}: seed={scenario.seed!r}: allowed range [0, {2**32 - 1}]")
    ini = scenario.initial
    _check(src, "initial.pendulum_rad", ini.pendulum_rad, -tilt, tilt, True, True)
    _check(src, "initial.pitch_rad", ini.pitch_rad, -tilt, tilt, True, True)
    _check(src, "initial.leg_length_m", ini.leg_length_m, leg_min, leg_max)
    if ini.pose not in POSES:
        raise ConfigError(f"{src}: initial.pose={ini.pose!r}: allowed {list(POSES)}")
    for k, point in enumerate(scenario.commands):
        if point.mode is not None and point.mode not in REQUESTABLE_MODES:
            raise ConfigError(f"{src}: commands[{k}].mode={point.mode!r}: allowed "
                              f"{list(REQUESTABLE_MODES)}")

    ranges = {"speed_mps": (-10.0, 10.0), "yaw_rate_radps": (-50.0, 50.0),
              "leg_length_m": (leg_min, leg_max), "pitch_rad": (-tilt, tilt),
              "roll_rad": (-tilt, tilt), "split_rad": (-tilt, tilt)}
    prev_t = None
    for k, point in enumerate(scenario.commands):
        where = f"commands[{k}]"
        t = _check(src, f"{where}.t", point.t, 0.0, math.inf, hi_open=True)
        if k == 0 and t != 0.0:
            raise ConfigError(f"{src}: commands[0].t={point.t!r}: the first breakpoint must "
                              "be at t = 0")
        if prev_t is not None and not t > prev_t:
            raise ConfigError(f"{src}: {where}.t={point.t!r}: breakpoints must be sorted by "
                              f"t, strictly increasing (previous t={prev_t:g})")
        prev_t = t
        for name, (lo, hi) in ranges.items():
            value = getattr(point, name)
            if value is not None:
                _check(src, f"{where}.{name}", value, lo, hi)
        if point.speed_mps is not None and abs(point.speed_mps) > v_max:
            out.append(f"{src}: {where}.speed_mps={point.speed_mps!r} is beyond the wheels' "
                       f"no-load speed {v_max:.2f} m/s: clamped to +-{v_max:.2f} m/s")
        if point.yaw_rate_radps is not None and abs(point.yaw_rate_radps) * half_track > v_max:
            out.append(f"{src}: {where}.yaw_rate_radps={point.yaw_rate_radps!r} needs a wheel "
                       f"speed beyond the no-load {v_max:.2f} m/s: clamped to "
                       f"+-{v_max / half_track:.2f} rad/s")

    wave = scenario.split_wave
    _check(src, "split_wave.amplitude_rad", wave.amplitude_rad, 0.0, tilt)
    _check(src, "split_wave.frequency_hz", wave.frequency_hz, 0.0, 50.0, lo_open=True)
    _check(src, "split_wave.start_s", wave.start_s, 0.0, math.inf, hi_open=True)
    try:
        scenario.terrain.to_terrain_config()
    except ValueError as err:
        raise ConfigError(f"{src}: {str(err).replace('TerrainConfig.', 'terrain.')}") from None
    _check(src, "payload_kg", scenario.payload_kg, 0.0, MAX_PAYLOAD_KG)
    _check(src, "sensors.delay_s", scenario.sensors.delay_s, 0.0, MAX_SENSOR_DELAY_S)
    for k, push in enumerate(scenario.pushes):
        where = f"pushes[{k}]"
        _check(src, f"{where}.t", push.t, 0.0, math.inf, hi_open=True)
        _check(src, f"{where}.duration_s", push.duration_s, 0.0, MAX_DURATION_S, lo_open=True)
        if len(push.force_n) != 3:
            raise ConfigError(f"{src}: {where}.force_n={push.force_n!r}: expected 3 numbers "
                              "(N, world x y z)")
        for i, f in enumerate(push.force_n):
            _check(src, f"{where}.force_n[{i}]", f, -1e4, 1e4)
    for k, spec in enumerate(scenario.faults):
        where = f"faults[{k}]"
        _check(src, f"{where}.t", spec.t, 0.0, math.inf, hi_open=True)
        _check(src, f"{where}.duration_s", spec.duration_s, 0.0, MAX_DURATION_S, lo_open=True)
        try:
            spec.to_fault()
        except ValueError as err:
            raise ConfigError(f"{src}: {where}.{err}") from None
    return out


# --------------------------------------------------------------------------------------------
# To the diagram
# --------------------------------------------------------------------------------------------
def command_defaults(scenario: Scenario) -> dict:
    """Values a field takes until a breakpoint sets it: the initial pose held."""
    return {"speed_mps": 0.0, "yaw_rate_radps": 0.0,
            "leg_length_m": float(scenario.initial.leg_length_m),
            "pitch_rad": float(scenario.initial.pitch_rad), "roll_rad": 0.0, "split_rad": 0.0}


def command_profile(scenario: Scenario) -> CommandProfile:
    """Breakpoints with the omitted fields carried forward."""
    points = scenario.commands or [CommandPoint(t=0.0)]
    current = command_defaults(scenario)
    _, _, v_max, half_track = _limits()
    # What the wheels can do (validate() warned): the no-load speed, and the yaw rate that
    # takes one wheel to it.
    limits = {"speed_mps": v_max, "yaw_rate_radps": v_max / half_track}
    times, values = [], {name: [] for name in COMMAND_FIELDS}
    for point in points:
        times.append(float(point.t))
        for name in COMMAND_FIELDS:
            value = getattr(point, name)
            if value is not None:
                current[name] = float(value)
                if name in limits:
                    current[name] = max(-limits[name], min(limits[name], current[name]))
            values[name].append(current[name])
    wave = scenario.split_wave
    from diablo_drake.control.modes import MODE

    requests = tuple((float(p.t), MODE[p.mode]) for p in points if p.mode is not None)
    return CommandProfile(
        times=tuple(times), values={k: tuple(v) for k, v in values.items()},
        split_amplitude_rad=float(wave.amplitude_rad),
        split_frequency_hz=float(wave.frequency_hz), split_start_s=float(wave.start_s),
        mode_requests=requests)


def to_diagram_config(scenario: Scenario, duration: float | None = None):
    """The :class:`~diablo_drake.diagram.DiagramConfig` of a scenario.

    ``duration`` (default ``scenario.duration_s``) is validated; pushes that start after
    it are dropped (they would never act).
    """
    from diablo_drake.control.modes import ModeConfig
    from diablo_drake.diagram import DiagramConfig, Push
    from diablo_drake.hardware.sensors import SensorNoise

    validate(scenario)
    end = scenario.duration_s if duration is None else check_duration(duration)
    pushes = tuple(Push(float(p.t), float(p.duration_s), tuple(float(f) for f in p.force_n))
                   for p in scenario.pushes if p.t < end)
    return DiagramConfig(
        commands=command_profile(scenario),
        noise=SensorNoise(enabled=bool(scenario.sensors.noise)),
        terrain=scenario.terrain.to_terrain_config(),
        payload_kg=float(scenario.payload_kg),
        pushes=pushes,
        seed=int(scenario.seed),
        sensor_delay_s=float(scenario.sensors.delay_s),
        faults=tuple(spec.to_fault() for spec in scenario.faults if spec.t < end),
        modes=ModeConfig(initial_mode="crawl" if scenario.initial.pose == "crawl"
                         else "balance"),
    )
