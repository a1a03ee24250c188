"""``DiabloConfig``: one typed tree for everything that shapes a run (``yaml_load_typed``).

A scenario file *is* this tree; the built-in scenarios are files of it
(``diablo_drake/scenarios/builtin/NAME.yaml``); every key is optional and what a file leaves
out takes the defaults below. The complete schema, with units, ranges and defaults, is in
the README ("Scenario files") and :func:`schema_table` prints it.

Bad input raises :class:`~diablo_drake.yaml_io.ConfigError` (a ``ValueError``) with one line
naming the source, the field (dotted path), its value and the allowed range. A commanded
speed beyond the wheels' no-load speed (2.15 m/s), or a yaw rate that needs it, is clamped to
that limit with a :class:`ScenarioWarning` naming the field and the limit; beyond +-10 m/s
(or +-50 rad/s) it is an error. Non-finite numbers are errors.

    cfg = load_config("balance", overrides={"controllers": {"yaw": {"gain_scale": 2.0}}})
"""

# No `from __future__ import annotations`: Drake's YAML loader reads the real types.

import copy
import dataclasses as dc
import functools
import math
import re
import types
import typing
import warnings
from importlib import resources
from pathlib import Path

from diablo_drake.control.balance import LeanPlanning
from diablo_drake.control.commands import COMMAND_FIELDS, CommandProfile
from diablo_drake.control.modes import ModeConfig
from diablo_drake.control.speed_shaper import SpeedShaping
from diablo_drake.control.supervisor import SupervisorConfig
from diablo_drake.estimation.complementary import EstimatorConfig
from diablo_drake.hardware.faults import Fault
from diablo_drake.hardware.motor import ENVELOPES
from diablo_drake.hardware.sensors import SensorNoise
from diablo_drake.model.robot import TERRAIN_FRICTION, TerrainConfig
from diablo_drake.params import BalanceDesign, DiabloParams, Geometry, Motor
from diablo_drake.yaml_io import ConfigError, load_yaml_text, read_yaml_text
from diablo_drake.yaml_io import short as _short

MAX_DURATION_S = 3600.0  # s: also the latest command breakpoint
MIN_BREAKPOINT_SPAN_S = 0.001  # s between command breakpoints: the controller period
TILT_LIMIT_RAD = 1.2  # the "fell" bound on |pitch| and |pendulum| (metrics.FALL_ANGLE_RAD)
# The paper carries 80 kg crawling (head on its rollers, Sec. III-A): the bound leaves room
# above that claim to probe it (standing, the knees hold far less: analysis/envelope_bounds).
MAX_PAYLOAD_KG = 100.0
MAX_SENSOR_DELAY_S = 0.1  # 100 ms: far beyond what balance survives, still a short buffer
NOMINAL_LEG_LENGTH_M = 0.20  # the fixed gains (yaw, split, height's mass) are designed here

POSES = ("standing", "crawl", "trim")
REQUESTABLE_MODES = ("balance", "crawl", "stand_up", "sit_down", "jump")


class ScenarioWarning(UserWarning):
    """A configuration is valid but asks for something the robot cannot do (too fast)."""


def _list(*values):
    return dc.field(default_factory=lambda: list(values))


# --------------------------------------------------------------------------------------------
# The tree
# --------------------------------------------------------------------------------------------
@dc.dataclass
class Initial:
    """Initial pose, at rest. ``pose: standing`` (default): both legs at ``leg_length_m``
    with rod angle ``pendulum_rad`` (rad, about +y, positive: hips ahead of the wheels),
    head pitch ``pitch_rad``, balancing. ``pose: trim``: the same leg length at the balance
    trim (the rod leant until the CoM is over the wheels: no lurch at start; the pendulum
    field is ignored). ``pose: crawl``: head level on its rollers, legs folded (the other
    fields are ignored), in crawl mode."""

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
class Push:
    """A force (N, world axes) on the head's origin from ``t`` for ``duration_s``."""

    t: float = 0.0
    duration_s: float = 0.1
    force_n: list[float] = _list(0.0, 0.0, 0.0)


@dc.dataclass
class NoiseModel:
    """The sensors' noise figures (:class:`~diablo_drake.hardware.sensors.SensorNoise`,
    whose docstring gives their sources); ``scale`` multiplies every white-noise sigma."""

    gyro_sigma_radps: float = SensorNoise.gyro_sigma_radps
    accel_sigma_mps2: float = SensorNoise.accel_sigma_mps2
    gyro_bias_sigma_radps: float = SensorNoise.gyro_bias_sigma_radps
    accel_bias_sigma_mps2: float = SensorNoise.accel_bias_sigma_mps2
    joint_rate_sigma_radps: float = SensorNoise.joint_rate_sigma_radps
    encoder_counts_per_rev: int = SensorNoise.encoder_counts_per_rev
    scale: float = SensorNoise.scale


@dc.dataclass
class Sensors:
    noise: bool = True  # white noise and biases on; off: ideal sensors (still quantised)
    delay_s: float = 0.0  # pure delay (s) on the IMU and encoder signals into the controller
    # Gyro xyz (rad/s), accel xyz (m/s^2); None: drawn from the seed (noise on only).
    imu_bias: list[float] | None = None
    noise_model: NoiseModel = dc.field(default_factory=NoiseModel)

    def sensor_noise(self) -> SensorNoise:
        return SensorNoise(enabled=bool(self.noise), **dc.asdict(self.noise_model))


@dc.dataclass
class RobotConfig:
    """The robot's variations (the controllers keep the nominal design). Its geometry and
    mass properties are the model file's (``models/diablo.urdf``); the motors' figures are
    Table II's."""

    motor: Motor = dc.field(default_factory=Motor)
    head_mass_scale: float = 1.0  # the head body's mass and rotational inertia
    head_com_offset_m: list[float] = _list(0.0, 0.0, 0.0)  # head frame
    wheel_friction: float | None = None  # tyre-ground dynamic mu; None: the model's 0.8
    motor_torque_scale: list[float] = _list(*(1.0,) * 6)  # per motor, ACTUATORS order


@dc.dataclass
class HeightGains:
    """Leg-length PD (control/height.py), per unit carried mass."""

    kp: float = 300.0  # 1/s^2
    kd: float = 24.0  # 1/s


@dc.dataclass
class RollGains:
    """Roll PD on the legs' force difference (control/roll.py)."""

    kp: float = 800.0  # N/rad
    kd: float = 75.0  # N s/rad


@dc.dataclass
class YawGains:
    """Yaw LQR (control/yaw.py). ``gain`` None: the antisymmetric design, scheduled over the
    leg length; a list of 4 (on yaw, split, yaw rate, split rate errors): that fixed gain.
    ``gain_scale`` multiplies either."""

    gain: list[float] | None = None
    gain_scale: float = 1.0
    max_angle_error_rad: float = 0.3
    # Under a split, let the head yaw by psi_c = (L / w) cos(theta) sin(split / 2), which
    # keeps both wheels' ground speeds equal (control/yaw.py derives it), instead of holding
    # the heading: a law of the yaw controller for any split command (the wave, breakpoints,
    # teleop), so here and not in split_wave. Off: the heading held, as before.
    head_counter_yaw: bool = False


@dc.dataclass
class SplitGains:
    """Split PD (control/split.py). None: the antisymmetric design, scheduled."""

    kp: float | None = None  # N m/rad
    kd: float | None = None  # N m s/rad
    # The split's gravity fed forward with its command (the design's static balance,
    # -16.2 N m/rad at 0.20 m, scheduled with the leg length when kp/kd are the design's).
    gravity_feedforward: bool = True


@dc.dataclass
class ControllersConfig:
    # The balance LQR: Q, R, the controller period dt_s (every held system runs at it),
    # the leg-length range and the gain schedule's fit.
    balance: BalanceDesign = dc.field(default_factory=BalanceDesign)
    height: HeightGains = dc.field(default_factory=HeightGains)
    roll: RollGains = dc.field(default_factory=RollGains)
    yaw: YawGains = dc.field(default_factory=YawGains)
    split: SplitGains = dc.field(default_factory=SplitGains)
    # The speed command's acceleration and jerk limits (control/speed_shaper.py).
    speed_shaping: SpeedShaping = dc.field(default_factory=SpeedShaping)
    # The planned lean (control/balance.py PlannedBalanceLaw): the speed command as the
    # design model's flat output, a reference the LQR can follow; off by default.
    lean_planning: LeanPlanning = dc.field(default_factory=LeanPlanning)


@dc.dataclass
class DiabloConfig:
    """Everything that shapes a DIABLO run: the robot, its sensors, the estimator, every
    controller's gains, the supervisor, the modes, the world and the commands.

    Load it with :func:`load_config`; every field has a default. ``supervisor: null`` or
    ``modes: null`` leaves that system out of the diagram.
    """

    name: str = ""
    duration_s: float = 5.0
    seed: int = 0  # noise and IMU-bias seed, [0, 2**32 - 1]
    initial: Initial = dc.field(default_factory=Initial)
    commands: list[CommandPoint] = dc.field(default_factory=list)
    split_wave: SplitWave = dc.field(default_factory=SplitWave)
    terrain: TerrainConfig = dc.field(default_factory=TerrainConfig)
    payload_kg: float = 0.0
    pushes: list[Push] = dc.field(default_factory=list)
    sensors: Sensors = dc.field(default_factory=Sensors)
    faults: list[Fault] = dc.field(default_factory=list)
    robot: RobotConfig = dc.field(default_factory=RobotConfig)
    estimator: EstimatorConfig = dc.field(default_factory=EstimatorConfig)
    controllers: ControllersConfig = dc.field(default_factory=ControllersConfig)
    supervisor: SupervisorConfig | None = dc.field(default_factory=SupervisorConfig)
    modes: ModeConfig | None = dc.field(default_factory=ModeConfig)
    # Not YAML: where it came from (error messages), and the linearisation variant's flag.
    source: str = dc.field(default="<config>", metadata={"yaml": False})
    linearization: bool = dc.field(default=False, metadata={"yaml": False})

    # -- derived -----------------------------------------------------------------------
    @property
    def dt_s(self) -> float:
        """The controller period (every held system and the plant's step)."""
        return float(self.controllers.balance.dt_s)

    @property
    def params(self) -> DiabloParams:
        return DiabloParams(motor=self.robot.motor, balance=self.controllers.balance)

    @property
    def noise(self) -> SensorNoise:
        noise = self.sensors.sensor_noise()
        return dc.replace(noise, enabled=False) if self.linearization else noise

    def command_profile(self) -> CommandProfile:
        return command_profile(self)

    def for_linearization(self) -> "DiabloConfig":
        """The linearisation variant: unsampled plant ports, noise, pushes, faults, delay,
        supervisor and modes off (balance by definition), constant standing commands."""
        lin = copy.deepcopy(self)
        lin.linearization = True
        lin.sensors.noise = False
        lin.sensors.delay_s = 0.0
        lin.pushes, lin.faults = [], []
        lin.supervisor = lin.modes = None
        leg = self.initial.leg_length_m if self.initial.pose != "crawl" else NOMINAL_LEG_LENGTH_M
        lin.commands = [CommandPoint(t=0.0, speed_mps=0.0, yaw_rate_radps=0.0,
                                     leg_length_m=leg, pitch_rad=0.0, roll_rad=0.0,
                                     split_rad=0.0)]
        lin.split_wave = SplitWave()
        return lin

    def replace(self, overrides: dict) -> "DiabloConfig":
        """A copy with a nested dict of overrides merged in, validated like a file."""
        return load_config(self, overrides)

    def __repr__(self) -> str:
        changed = _diff(to_dict(DiabloConfig()), to_dict(self))
        body = ", ".join(f"{k}={v!r}" for k, v in changed.items() if k != "name")
        return f"DiabloConfig({self.name!r}{', ' if body else ''}{body})"


# Compatibility: the first wave's name for the tree (scenario files are this tree).
Scenario = DiabloConfig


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
    raise ConfigError(f"scenario={_short(text)}: not a file and not a built-in "
                      f"(built-ins: {', '.join(list_scenarios()) or 'none'})")


def _read_yaml(path: Path):
    """The data of a YAML file, within yaml_io's limits (size, depth, alias expansion)."""
    text = read_yaml_text(path)
    if not text.strip():
        raise ConfigError(f"{path}: the file is empty; expected a mapping of "
                          "DiabloConfig's fields")
    return load_yaml_text(text, str(path))


def to_dict(config: DiabloConfig) -> dict:
    """The YAML-visible fields as plain data (what a file holding this config says)."""
    def walk(obj):
        if dc.is_dataclass(obj):
            return {f.name: walk(getattr(obj, f.name)) for f in dc.fields(obj)
                    if f.metadata.get("yaml", True)}
        if isinstance(obj, list | tuple):
            return [walk(v) for v in obj]
        return obj
    return walk(config)


def _diff(base: dict, new: dict) -> dict:
    out = {}
    for k, v in new.items():
        b = base.get(k) if isinstance(base, dict) else None
        if isinstance(v, dict) and isinstance(b, dict):
            sub = _diff(b, v)
            if sub:
                out[k] = sub
        elif v != b:
            out[k] = v
    return out


def merge(base, overrides):
    """``overrides`` merged over ``base`` (nested dicts merge; anything else replaces)."""
    if not isinstance(overrides, dict) or not isinstance(base, dict):
        return copy.deepcopy(overrides)
    out = dict(base)
    for k, v in overrides.items():
        out[k] = merge(base[k], v) if k in base and isinstance(base[k], dict) else \
            copy.deepcopy(v)
    return out


def load_config(source="balance", overrides: dict | None = None, *, warn: bool = True
                ) -> DiabloConfig:
    """Load and validate a :class:`DiabloConfig`.

    ``source``: a built-in scenario name, a YAML path, a dict of the tree's fields or a
    ``DiabloConfig``. ``overrides``: a nested dict merged over it, validated the same way
    (e.g. ``{"controllers": {"yaw": {"gain_scale": 2.0}}, "sensors": {"noise": False}}``).
    Raises :class:`ConfigError` naming the field; issues :class:`ScenarioWarning` for
    commands beyond the wheels' speed (``warn=False``: don't).
    """
    name = ""
    if isinstance(source, DiabloConfig):
        data, where, name = to_dict(source), source.source, source.name
    elif isinstance(source, dict):
        data, where = copy.deepcopy(source), "<dict>"
    elif isinstance(source, str | Path):
        path = resolve(source)
        data, where, name = _read_yaml(path), str(path), path.stem
    else:
        raise ConfigError(f"load_config: source={_short(source)}: expected a built-in name, "
                          "a path, a dict or a DiabloConfig")
    if data is None:
        data = {}
    if overrides:
        if not isinstance(overrides, dict):
            raise ConfigError(f"overrides={_short(overrides)}: expected a nested dict")
        _walk(f"{where} (overrides)", DiabloConfig, overrides, "")
        data = merge(data if isinstance(data, dict) else {}, overrides)
    _walk(where, DiabloConfig, data, "")
    config = _load_typed(data, where)
    config.source = where
    if not config.name:
        config.name = name or "config"
    for message in validate(config):
        if warn:
            warnings.warn(message, ScenarioWarning, stacklevel=2)
    return config


def _load_typed(data: dict, where: str) -> DiabloConfig:
    """The typed tree of data that :func:`_walk` has checked, with the semantics of Drake's
    ``yaml_load_typed`` (a mapping merges over the record's defaults, a list replaces, an
    integer for a float becomes a float), built directly: dumping the data to YAML for Drake
    to parse again cost 80 % of the load (4 s of 5 for 20 000 breakpoints)."""
    return _build(DiabloConfig, data, DiabloConfig())


def _build(schema, data, default):
    origin = typing.get_origin(schema)
    if origin in (typing.Union, types.UnionType):
        if data is None:
            return None
        (schema,) = [a for a in typing.get_args(schema) if a is not type(None)]
        return _build(schema, data, default)
    if dc.is_dataclass(schema):
        out = copy.deepcopy(default) if default is not None else schema()
        hints = _hints(schema)
        for key, value in data.items():
            setattr(out, key, _build(hints[key], value, getattr(out, key)))
        return out
    if origin is list:
        (item,) = typing.get_args(schema)
        return [_build(item, value, None) for value in data]
    if schema is float:
        return float(data)
    return data


@functools.cache
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


@functools.cache
def _yaml_fields(cls):
    return {f.name: f for f in dc.fields(cls) if f.metadata.get("yaml", True)}


def _walk(path, schema, data, where):
    """Unknown keys and wrong types, named by their dotted path (Drake's loader names the
    key but not where it is, and accepts 1 for true)."""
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
                              f"{sorted(_yaml_fields(schema))}, got {_short(data)}")
        fields = _yaml_fields(schema)
        hints = _hints(schema)
        for key, value in data.items():
            name = f"{where}.{key}" if where else str(key)
            if key not in fields:
                raise ConfigError(f"{path}: unknown key {_short(name)} (allowed at {label}: "
                                  f"{', '.join(fields)})")
            _walk(path, hints[key], value, name)
    elif origin is list:
        if not isinstance(data, list):
            raise ConfigError(f"{path}: {label}={_short(data)}: expected a list")
        for k, item in enumerate(data):
            _walk(path, args[0], item, f"{where}[{k}]")
    elif schema is bool:
        if not isinstance(data, bool):
            raise ConfigError(f"{path}: {label}={_short(data)}: expected true or false")
    elif schema is int:
        if isinstance(data, bool) or not isinstance(data, int):
            raise ConfigError(f"{path}: {label}={_short(data)}: expected an integer")
    elif schema is float:
        if isinstance(data, bool) or not isinstance(data, int | float):
            raise ConfigError(f"{path}: {label}={_short(data)}: expected a number")
        if isinstance(data, int) and not -1e300 < data < 1e300:
            raise ConfigError(f"{path}: {label}={_short(data)}: must be finite")
    elif schema is str and not isinstance(data, str):
        raise ConfigError(f"{path}: {label}={_short(data)}: expected a string")


def parse_set(assignments) -> dict:
    """``["controllers.yaw.gain_scale=2", "sensors.noise=false"]`` as a nested dict (values
    read as YAML scalars or flow collections)."""
    out: dict = {}
    for text in assignments or ():
        key, sep, value = text.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {_short(text)}: expected KEY=VALUE with a dotted KEY, e.g. "
                              "controllers.yaw.gain_scale=2")
        try:
            parsed = load_yaml_text(value, f"--set {_short(text)}")
        except ConfigError as err:
            raise ConfigError(f"--set {_short(text)}: the value is not valid YAML "
                              f"({str(err).partition(': ')[2]})") from None
        node = out
        parts = key.strip().split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"--set {_short(text)}: {part} is set twice")
        node[parts[-1]] = parsed
    return out


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------
def _limits(config: DiabloConfig | None = None):
    b = (config.controllers.balance if config is not None else BalanceDesign())
    motor = config.robot.motor if config is not None else Motor()
    g = Geometry()
    v_max = motor.no_load_speed_radps * g.wheel_radius_m
    return b.leg_length_min_m, b.leg_length_max_m, v_max, g.half_track_m


def _fmt(lo, hi, lo_open=False, hi_open=False):
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def _check(src, name, value, lo, hi, lo_open=False, hi_open=False):
    """``lo <= value <= hi`` (open ends as asked), finite; else ConfigError."""
    src = f"{src}: " if src else ""
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{src}{name}={_short(value)}: must be a number") from None
    ok = (math.isfinite(v) and (v > lo if lo_open else v >= lo)
          and (v < hi if hi_open else v <= hi))
    if not ok:
        raise ConfigError(f"{src}{name}={_short(value)}: allowed range "
                          f"{_fmt(lo, hi, lo_open, hi_open)}")
    return v


def _check_by(src, name, value, lo, hi, lo_text=None, hi_text=None, lo_open=False,
              hi_open=False):
    """As :func:`_check`, the message naming the field an end comes from (``lo_text``,
    ``hi_text``: e.g. "stall_torque_nm"): "allowed (0, stall_torque_nm=5]"."""
    try:
        return _check(src, name, value, lo, hi, lo_open, hi_open)
    except ConfigError:
        src = f"{src}: " if src else ""
        lo_s = f"{lo_text}={lo:g}" if lo_text else f"{lo:g}"
        hi_s = f"{hi_text}={hi:g}" if hi_text else f"{hi:g}"
        raise ConfigError(f"{src}{name}={_short(value)}: allowed {'(' if lo_open else '['}"
                          f"{lo_s}, {hi_s}{')' if hi_open else ']'}") from None


def check_duration(value, src="", name="--duration") -> float:
    return _check(src, name, value, 0.0, MAX_DURATION_S, lo_open=True)


def _check_vector(src, name, values, n, lo, hi):
    if values is None or len(values) != n:
        raise ConfigError(f"{src}: {name}={_short(values)}: expected {n} numbers")
    for i, v in enumerate(values):
        _check(src, f"{name}[{i}]", v, lo, hi)


def _validate_controllers(src, config: DiabloConfig) -> None:
    b = config.controllers.balance
    _check(src, "controllers.balance.dt_s", b.dt_s, 0.0, 0.01, lo_open=True)
    _check_vector(src, "controllers.balance.Q_diag", b.Q_diag, 8, 0.0, 1e9)
    _check_vector(src, "controllers.balance.R_diag", b.R_diag, 2, 1e-12, 1e9)
    if not 0.04 <= b.leg_length_min_m < b.leg_length_max_m <= 0.2681:
        raise ConfigError(f"{src}: controllers.balance.leg_length_min_m/max_m="
                          f"{_short(b.leg_length_min_m)}/{_short(b.leg_length_max_m)}: allowed "
                          "0.04 <= min < max <= 0.2681 (the knee's straight-most limit)")
    if not (isinstance(b.schedule_fit_degree, int) and 1 <= b.schedule_fit_degree <= 10):
        raise ConfigError(f"{src}: controllers.balance.schedule_fit_degree="
                          f"{_short(b.schedule_fit_degree)}: allowed [1, 10]")
    if not (isinstance(b.schedule_points, int)
            and b.schedule_fit_degree + 1 <= b.schedule_points <= 1000):
        raise ConfigError(f"{src}: controllers.balance.schedule_points={_short(b.schedule_points)}:"
                          f" allowed [{b.schedule_fit_degree + 1}, 1000] (more than the fit "
                          "degree)")
    c = config.controllers
    for name, gains in (("height", c.height), ("roll", c.roll)):
        _check(src, f"controllers.{name}.kp", gains.kp, 0.0, 1e6)
        _check(src, f"controllers.{name}.kd", gains.kd, 0.0, 1e5)
    if c.yaw.gain is not None:
        _check_vector(src, "controllers.yaw.gain", c.yaw.gain, 4, -1e4, 1e4)
    _check(src, "controllers.yaw.gain_scale", c.yaw.gain_scale, 0.0, 100.0)
    _check(src, "controllers.yaw.max_angle_error_rad", c.yaw.max_angle_error_rad, 0.0, math.pi,
           lo_open=True)
    for name in ("kp", "kd"):
        value = getattr(c.split, name)
        if value is not None:
            _check(src, f"controllers.split.{name}", value, 0.0, 1e4)
    if (c.split.kp is None) != (c.split.kd is None):
        raise ConfigError(f"{src}: controllers.split: set both kp and kd, or neither (the "
                          "designed schedule)")


def validate(config: DiabloConfig) -> list[str]:
    """Raise :class:`ConfigError` for the first invalid field; return the warnings."""
    src = config.source
    leg_min, leg_max, v_max, half_track = _limits(config)
    tilt = TILT_LIMIT_RAD
    out = []
    check_duration(config.duration_s, src, "duration_s")
    if isinstance(config.seed, bool) or not isinstance(config.seed, int) \
            or not 0 <= config.seed < 2**32:
        raise ConfigError(f"{src}: seed={_short(config.seed)}: allowed range [0, {2**32 - 1}]")
    ini = config.initial
    _check(src, "initial.pendulum_rad", ini.pendulum_rad, -tilt, tilt, True, True)
    _check(src, "initial.pitch_rad", ini.pitch_rad, -tilt, tilt, True, True)
    _check(src, "initial.leg_length_m", ini.leg_length_m, leg_min, leg_max)
    if ini.pose not in POSES:
        raise ConfigError(f"{src}: initial.pose={_short(ini.pose)}: allowed {list(POSES)}")
    for k, point in enumerate(config.commands):
        if point.mode is not None and point.mode not in REQUESTABLE_MODES:
            raise ConfigError(f"{src}: commands[{k}].mode={_short(point.mode)}: allowed "
                              f"{list(REQUESTABLE_MODES)}")

    ranges = {"speed_mps": (-10.0, 10.0), "yaw_rate_radps": (-50.0, 50.0),
              "leg_length_m": (leg_min, leg_max), "pitch_rad": (-tilt, tilt),
              "roll_rad": (-tilt, tilt), "split_rad": (-tilt, tilt)}
    prev_t = None
    for k, point in enumerate(config.commands):
        where = f"commands[{k}]"
        # bounded (t = 1e300 overflowed span**2 in the profile) and spaced (a span of
        # 1e-200 s divided by zero): MAX_DURATION_S, MIN_BREAKPOINT_SPAN_S
        t = _check(src, f"{where}.t", point.t, 0.0, MAX_DURATION_S)
        if k == 0 and t != 0.0:
            raise ConfigError(f"{src}: commands[0].t={_short(point.t)}: the first breakpoint must "
                              "be at t = 0")
        if prev_t is not None and not t > prev_t:
            raise ConfigError(f"{src}: {where}.t={_short(point.t)}: breakpoints must be sorted by "
                              f"t, strictly increasing (previous t={prev_t:g})")
        if prev_t is not None and t - prev_t < MIN_BREAKPOINT_SPAN_S * (1 - 1e-9):
            raise ConfigError(f"{src}: {where}.t={_short(point.t)}: breakpoints must be at "
                              f"least {MIN_BREAKPOINT_SPAN_S * 1e3:g} ms apart (the controller "
                              f"period; previous t={prev_t:g})")
        prev_t = t
        for name, (lo, hi) in ranges.items():
            value = getattr(point, name)
            if value is not None:
                _check(src, f"{where}.{name}", value, lo, hi)
        out += command_limit_warnings(point.speed_mps, point.yaw_rate_radps,
                                      f"{src}: {where}.", v_max, half_track)

    wave = config.split_wave
    _check(src, "split_wave.amplitude_rad", wave.amplitude_rad, 0.0, tilt)
    _check(src, "split_wave.frequency_hz", wave.frequency_hz, 0.0, 50.0, lo_open=True)
    _check(src, "split_wave.start_s", wave.start_s, 0.0, math.inf, hi_open=True)
    try:
        config.terrain.validate()
    except ValueError as err:
        raise ConfigError(f"{src}: {str(err).replace('TerrainConfig.', 'terrain.')}") from None
    _check(src, "payload_kg", config.payload_kg, 0.0, MAX_PAYLOAD_KG)
    s = config.sensors
    _check(src, "sensors.delay_s", s.delay_s, 0.0, MAX_SENSOR_DELAY_S)
    if s.imu_bias is not None:
        _check_vector(src, "sensors.imu_bias", s.imu_bias, 6, -10.0, 10.0)
    for f in dc.fields(NoiseModel):
        value = getattr(s.noise_model, f.name)
        if f.name == "encoder_counts_per_rev":
            if not (isinstance(value, int) and 16 <= value <= 2**24):
                raise ConfigError(f"{src}: sensors.noise_model.{f.name}={_short(value)}: allowed "
                                  f"[16, {2**24}]")
        else:
            _check(src, f"sensors.noise_model.{f.name}", value, 0.0, 100.0)
    for k, push in enumerate(config.pushes):
        where = f"pushes[{k}]"
        _check(src, f"{where}.t", push.t, 0.0, math.inf, hi_open=True)
        _check(src, f"{where}.duration_s", push.duration_s, 0.0, MAX_DURATION_S, lo_open=True)
        if len(push.force_n) != 3:
            raise ConfigError(f"{src}: {where}.force_n={_short(push.force_n)}: expected 3 numbers "
                              "(N, world x y z)")
        for i, f in enumerate(push.force_n):
            _check(src, f"{where}.force_n[{i}]", f, -1e4, 1e4)
    for k, fault in enumerate(config.faults):
        where = f"faults[{k}]"
        _check(src, f"{where}.t", fault.t, 0.0, math.inf, hi_open=True)
        _check(src, f"{where}.duration_s", fault.duration_s, 0.0, MAX_DURATION_S, lo_open=True)
        try:
            fault.validate()
        except ValueError as err:
            raise ConfigError(f"{src}: {where}.{err}") from None
    r = config.robot
    _check(src, "robot.head_mass_scale", r.head_mass_scale, 0.1, 3.0)
    _check_vector(src, "robot.head_com_offset_m", r.head_com_offset_m, 3, -0.1, 0.1)
    if r.wheel_friction is not None:
        hi = 2.0 * TERRAIN_FRICTION[1]
        _check(src, "robot.wheel_friction", r.wheel_friction, 0.0, hi, lo_open=True,
               hi_open=True)
    _check_vector(src, "robot.motor_torque_scale", r.motor_torque_scale, 6, 0.0, 2.0)
    m = r.motor
    for name in ("stall_torque_nm", "rated_torque_nm", "no_load_speed_rpm",
                 "rated_speed_rpm", "stall_current_a", "rated_current_a", "current_limit_a",
                 "rated_voltage_v"):
        _check(src, f"robot.motor.{name}", getattr(m, name), 0.0, 1e4, lo_open=True)
    _check(src, "robot.motor.mass_kg", m.mass_kg, 0.0, 1e4, lo_open=True)
    if isinstance(m.encoder_counts_per_rev, bool) or not (
            isinstance(m.encoder_counts_per_rev, int) and 1 <= m.encoder_counts_per_rev <= 2**24):
        raise ConfigError(f"{src}: robot.motor.encoder_counts_per_rev="
                          f"{_short(m.encoder_counts_per_rev)}: allowed [1, {2**24}]")
    # The curve needs the rated point under the stall torque and before the no-load speed.
    _check_by(src, "robot.motor.rated_torque_nm", m.rated_torque_nm, 0.0, m.stall_torque_nm,
              hi_text="stall_torque_nm", lo_open=True)
    _check_by(src, "robot.motor.rated_speed_rpm", m.rated_speed_rpm, 0.0, m.no_load_speed_rpm,
              hi_text="no_load_speed_rpm", lo_open=True, hi_open=True)
    # The continuous current is at most the stall current; the driver's limit may be above
    # the stall current (a driver may allow some overcurrent), up to twice it.
    _check_by(src, "robot.motor.rated_current_a", m.rated_current_a, 0.0, m.stall_current_a,
              hi_text="stall_current_a", lo_open=True)
    _check_by(src, "robot.motor.current_limit_a", m.current_limit_a, 0.0,
              2.0 * m.stall_current_a, hi_text="2 x stall_current_a", lo_open=True)
    _check(src, "robot.motor.max_efficiency", m.max_efficiency, 0.0, 1.0, lo_open=True)
    # A sagging battery down to a quarter of the rating, a fresh one to 1.25 x.
    _check(src, "robot.motor.bus_voltage_v", m.bus_voltage_v, 0.25 * m.rated_voltage_v,
           1.25 * m.rated_voltage_v)
    if m.envelope not in ENVELOPES:
        raise ConfigError(f"{src}: robot.motor.envelope={_short(m.envelope)}: allowed "
                          f"{list(ENVELOPES)}")
    e = config.estimator
    _check(src, "estimator.attitude_time_constant_s", e.attitude_time_constant_s, 0.0, 1e12,
           lo_open=True)
    _check(src, "estimator.accel_filter_time_constant_s", e.accel_filter_time_constant_s,
           0.0, 10.0, lo_open=True)
    _check(src, "estimator.accel_trust_band", e.accel_trust_band, 0.0, 10.0)
    _check(src, "estimator.tyre_deflection_m", e.tyre_deflection_m, 0.0, 0.05)
    _check(src, "estimator.gyro_bias_time_constant_s", e.gyro_bias_time_constant_s, 0.0, 1e6)
    lp = config.controllers.lean_planning
    _check(src, "controllers.lean_planning.bandwidth_radps", lp.bandwidth_radps, 0.0, 500.0,
           lo_open=True)
    _check_by(src, "controllers.lean_planning.wheel_torque_reserve_nm",
              lp.wheel_torque_reserve_nm, 0.0, m.stall_torque_nm,
              hi_text="robot.motor.stall_torque_nm", hi_open=True)
    sh = config.controllers.speed_shaping
    _check(src, "controllers.speed_shaping.lean_budget_rad", sh.lean_budget_rad, 0.0, 1.2,
           lo_open=True)
    _check(src, "controllers.speed_shaping.lean_rate_radps", sh.lean_rate_radps, 0.0, 100.0,
           lo_open=True)
    _check(src, "controllers.speed_shaping.bandwidth_radps", sh.bandwidth_radps, 0.0, 500.0,
           lo_open=True)
    _check(src, "estimator.still_speed_mps", e.still_speed_mps, 0.0, 10.0, lo_open=True)
    _check(src, "estimator.still_rate_radps", e.still_rate_radps, 0.0, 10.0, lo_open=True)
    _validate_controllers(src, config)
    if config.supervisor is not None:
        sv = config.supervisor
        for name in ("max_pendulum_rad", "max_pitch_error_rad", "max_roll_error_rad",
                     "stale_s", "safe_torque_nm"):
            _check(src, f"supervisor.{name}", getattr(sv, name), 0.0, 100.0, lo_open=True)
        for name in ("min_clearance_m", "wheel_damping_nms", "joint_damping_nms"):
            _check(src, f"supervisor.{name}", getattr(sv, name), 0.0, 100.0)
        # no faster than the controller; a period above stale_s sees a stale frame at the
        # first check after it (stale_ticks is then 1)
        _check(src, "supervisor.check_period_s", sv.check_period_s, float(config.dt_s), 0.1)
    _check_finite(src, config, "")
    if config.modes is not None:
        from diablo_drake.control.modes import MODE

        if config.modes.initial_mode not in MODE:
            raise ConfigError(f"{src}: modes.initial_mode={_short(config.modes.initial_mode)}: "
                              f"allowed {sorted(MODE)}")
        _validate_modes(src, config)
    return out


def _validate_modes(src, config: DiabloConfig) -> None:
    """The contact estimate's accelerometer bounds and the step reflex's numbers."""
    md = config.modes
    free = _check(src, "modes.freefall_fraction", md.freefall_fraction, 0.0, 1.0,
                  lo_open=True, hi_open=True)
    _check_by(src, "modes.lifted_fraction", md.lifted_fraction, free, 10.0,
              lo_text="freefall_fraction", lo_open=True)
    r = md.step_reflex
    # speed_loss divides by the commanded speed once it is at least min_speed_mps
    _check(src, "modes.step_reflex.min_speed_mps", r.min_speed_mps, 0.0, 10.0, lo_open=True)
    _check(src, "modes.step_reflex.speed_loss_fraction", r.speed_loss_fraction, 0.0, 1.0,
           lo_open=True, hi_open=True)
    _check(src, "modes.step_reflex.min_pitch_rate_radps", r.min_pitch_rate_radps, 0.0, 100.0)
    _check(src, "modes.step_reflex.onset_s", r.onset_s, 0.0, 1.0)
    _check(src, "modes.step_reflex.confirm_s", r.confirm_s, 0.0, 1.0)
    b = config.controllers.balance
    _check_by(src, "modes.step_reflex.crouch_leg_m", r.crouch_leg_m, b.leg_length_min_m,
              b.leg_length_max_m, lo_text="controllers.balance.leg_length_min_m",
              hi_text="leg_length_max_m")
    _check(src, "modes.step_reflex.crouch_s", r.crouch_s, 0.0, 10.0, lo_open=True)


def _check_finite(src, obj, where) -> None:
    """No NaN or infinity anywhere in the tree (a silent NaN is worse than an error)."""
    if dc.is_dataclass(obj):
        for f in dc.fields(obj):
            if f.metadata.get("yaml", True):
                name = f"{where}.{f.name}" if where else f.name
                _check_finite(src, getattr(obj, f.name), name)
    elif isinstance(obj, list | tuple):
        for k, v in enumerate(obj):
            _check_finite(src, v, f"{where}[{k}]")
    elif isinstance(obj, float) and not math.isfinite(obj):
        raise ConfigError(f"{src}: {where}={_short(obj)}: must be finite")


def command_limit_warnings(speed, yaw_rate, where: str, v_max: float, half_track: float):
    """The warnings for a speed or yaw rate beyond what the wheels can do (clamped)."""
    out = []
    if speed is not None and abs(speed) > v_max:
        out.append(f"{where}speed_mps={_short(speed)} is beyond the wheels' no-load speed "
                   f"{v_max:.2f} m/s: clamped to +-{v_max:.2f} m/s")
    if yaw_rate is not None and abs(yaw_rate) * half_track > v_max:
        out.append(f"{where}yaw_rate_radps={_short(yaw_rate)} needs a wheel speed beyond the "
                   f"no-load {v_max:.2f} m/s: clamped to +-{v_max / half_track:.2f} rad/s")
    return out


# --------------------------------------------------------------------------------------------
# Commands
# --------------------------------------------------------------------------------------------
def command_defaults(config: DiabloConfig) -> dict:
    """Values a field takes until a breakpoint sets it: the initial pose held."""
    leg = config.initial.leg_length_m
    return {"speed_mps": 0.0, "yaw_rate_radps": 0.0, "leg_length_m": float(leg),
            "pitch_rad": float(config.initial.pitch_rad), "roll_rad": 0.0, "split_rad": 0.0}


def command_profile(config: DiabloConfig) -> CommandProfile:
    """Breakpoints with the omitted fields carried forward, clamped to what the wheels do."""
    from diablo_drake.control.modes import MODE

    points = config.commands or [CommandPoint(t=0.0)]
    current = command_defaults(config)
    _, _, v_max, half_track = _limits(config)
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
    wave = config.split_wave
    requests = tuple((float(p.t), MODE[p.mode]) for p in points if p.mode is not None)
    return CommandProfile(
        times=tuple(times), values={k: tuple(v) for k, v in values.items()},
        split_amplitude_rad=float(wave.amplitude_rad),
        split_frequency_hz=float(wave.frequency_hz), split_start_s=float(wave.start_s),
        mode_requests=requests)


# --------------------------------------------------------------------------------------------
# The schema, for people
# --------------------------------------------------------------------------------------------
def schema_rows(cls=DiabloConfig, prefix: str = "") -> list[tuple[str, str, str]]:
    """(dotted field, type, default) of every YAML field (a section: default "")."""
    rows = []
    hints = typing.get_type_hints(cls)
    default = cls()
    for f in dc.fields(cls):
        if not f.metadata.get("yaml", True):
            continue
        t = hints[f.name]
        value = getattr(default, f.name)
        inner = [a for a in typing.get_args(t) if a is not type(None)]
        target = inner[0] if inner and typing.get_origin(t) in (typing.Union,
                                                                  types.UnionType) else t
        name = f"{prefix}{f.name}"
        if dc.is_dataclass(target) and typing.get_origin(t) is not list:
            rows.append((name, target.__name__ + (" or null" if target is not t else ""), ""))
            rows += schema_rows(target, name + ".")
        elif typing.get_origin(t) is list and dc.is_dataclass(typing.get_args(t)[0]):
            item = typing.get_args(t)[0]
            rows.append((name, f"list of {item.__name__}", "[]"))
            rows += schema_rows(item, name + "[].")
        else:
            rows.append((name, _type_name(t), repr(value)))
    return rows


def _type_name(t) -> str:
    if typing.get_origin(t) in (typing.Union, types.UnionType):
        return " or ".join("null" if a is type(None) else _type_name(a)
                           for a in typing.get_args(t))
    if typing.get_origin(t) is list:
        return f"list of {_type_name(typing.get_args(t)[0])}"
    return getattr(t, "__name__", str(t))


_UNITS = (("_mps2", "m/s^2"), ("_radps", "rad/s"), ("_mps", "m/s"), ("_rad", "rad"),
          ("_deg", "deg"), ("_nms", "N m s/rad"), ("_nm", "N m"), ("_kg", "kg"), ("_hz", "Hz"),
          ("_rpm", "rpm"), ("_s", "s"), ("_m", "m"), ("_n", "N"), ("_v", "V"),
          ("_a", "A"))

#: The allowed values of each field, as validate() checks them (dotted path -> text).
ALLOWED = {
    "duration_s": "(0, 3600]", "seed": "[0, 2^32 - 1]",
    "initial.pendulum_rad": "(-1.2, 1.2)", "initial.pitch_rad": "(-1.2, 1.2)",
    "initial.leg_length_m": "[leg_length_min_m, leg_length_max_m] = [0.06, 0.2681]",
    "initial.pose": "standing, trim, crawl",
    "commands[].t": "[0, 3600]; the first 0, then increasing by >= 0.001 (1 ms)",
    "commands[].speed_mps": "[-10, 10]; beyond +-2.15 clamped with a warning",
    "commands[].yaw_rate_radps": "[-50, 50]; beyond +-8.9 clamped with a warning",
    "commands[].leg_length_m": "[0.06, 0.2681]", "commands[].pitch_rad": "[-1.2, 1.2]",
    "commands[].roll_rad": "[-1.2, 1.2]", "commands[].split_rad": "[-1.2, 1.2]",
    "commands[].mode": "balance, crawl, stand_up, sit_down, jump",
    "split_wave.amplitude_rad": "[0, 1.2]", "split_wave.frequency_hz": "(0, 50]",
    "split_wave.start_s": ">= 0", "terrain.kind": "flat, slope, step",
    "terrain.angle_deg": "(0, 60]", "terrain.height_m": "(0, 0.3]",
    "terrain.side": "left, right", "terrain.start_x_m": "[-100, 100]",
    "terrain.length_m": "(0, 100]; null: 1.5 (slope plateau), 0.5 (step)",
    "payload_kg": "[0, 100]", "pushes[].t": ">= 0", "pushes[].duration_s": "(0, 3600]",
    "pushes[].force_n": "3 numbers in [-1e4, 1e4], world x y z, on the head",
    "sensors.delay_s": "[0, 0.1]", "sensors.imu_bias": "6 numbers in [-10, 10] or null",
    "faults[].kind": "imu_dropout, imu_stuck, imu_nan, encoder_stuck, motor_weak",
    "faults[].target": "imu kinds: all, gyro, accel; others: all or a motor (left_knee, ...)",
    "faults[].fraction": "motor_weak only: [0, 1]",
    "robot.head_mass_scale": "[0.1, 3]", "robot.head_com_offset_m": "3 numbers in [-0.1, 0.1]",
    "robot.wheel_friction": "(0, 1.6) or null (the model's 0.8)",
    "robot.motor_torque_scale": "6 numbers in [0, 2], ACTUATORS order",
    "robot.motor.stall_torque_nm": "(0, 1e4]",
    "robot.motor.rated_torque_nm": "(0, stall_torque_nm]",
    "robot.motor.no_load_speed_rpm": "(0, 1e4]",
    "robot.motor.rated_speed_rpm": "(0, no_load_speed_rpm)",
    "robot.motor.encoder_counts_per_rev": "[1, 2^24]",
    "robot.motor.mass_kg": "(0, 1e4]",
    "robot.motor.rated_voltage_v": "(0, 1e4]",
    "robot.motor.stall_current_a": "(0, 1e4]",
    "robot.motor.rated_current_a": "(0, stall_current_a]",
    "robot.motor.current_limit_a": "(0, 2 x stall_current_a] (a driver may allow overcurrent)",
    "robot.motor.max_efficiency": "(0, 1]",
    "robot.motor.bus_voltage_v": "[0.25, 1.25] x rated_voltage_v",
    "robot.motor.envelope": "table2 (Table II's rated point on the curve), linear",
    "controllers.balance.dt_s": "(0, 0.01]", "controllers.balance.Q_diag": "8 numbers >= 0",
    "controllers.balance.R_diag": "2 numbers > 0",
    "controllers.balance.schedule_fit_degree": "[1, 10]",
    "controllers.balance.schedule_points": "(fit degree, 1000]",
    "controllers.yaw.gain": "4 numbers or null (the designed schedule)",
    "controllers.yaw.gain_scale": "[0, 100]",
    "controllers.split.kp": ">= 0 or null (the designed schedule); set kd with it",
    "controllers.lean_planning.bandwidth_radps": "(0, 500]",
    "controllers.lean_planning.wheel_torque_reserve_nm":
        "[0, robot.motor.stall_torque_nm) (per wheel)",
    "modes.initial_mode": "balance, crawl, stand_up, sit_down, jump, recovery, safe",
    "modes.freefall_fraction": "(0, 1) (of g)",
    "modes.lifted_fraction": "(freefall_fraction, 10] (of g)",
    "modes.step_reflex.min_speed_mps": "(0, 10]",
    "modes.step_reflex.speed_loss_fraction": "(0, 1)",
    "modes.step_reflex.min_pitch_rate_radps": "[0, 100]",
    "modes.step_reflex.onset_s": "[0, 1]", "modes.step_reflex.confirm_s": "[0, 1]",
    "modes.step_reflex.crouch_leg_m": "[leg_length_min_m, leg_length_max_m] = [0.06, 0.2681]",
    "modes.step_reflex.crouch_s": "(0, 10]",
    **{f"supervisor.{name}": "(0, 100]" for name in (
        "max_pendulum_rad", "max_pitch_error_rad", "max_roll_error_rad", "stale_s",
        "safe_torque_nm")},
    **{f"supervisor.{name}": "[0, 100]" for name in (
        "min_clearance_m", "wheel_damping_nms", "joint_damping_nms")},
    "supervisor.check_period_s":
        "[controllers.balance.dt_s, 0.1], rounded to whole controller periods",
    "modes": "null: no mode manager (balance only)", "supervisor": "null: no supervisor",
}


def schema_markdown() -> str:
    """The complete schema as a Markdown table (the README's "Scenario files")."""
    lines = ["| field | type | default | unit | allowed |", "|---|---|---|---|---|"]
    for name, type_name, default in schema_rows():
        leaf = name.rsplit(".", 1)[-1]
        unit = next((u for suffix, u in _UNITS if leaf.endswith(suffix)), "")
        allowed = ALLOWED.get(name, "finite" if type_name.startswith("float") else "")
        if not default:  # a section
            lines.append(f"| **`{name}`** | {type_name} | | | |")
            continue
        lines.append(f"| `{name}` | {type_name} | `{default}` | {unit} | {allowed} |")
    return "\n".join(lines)
