"""The config tree :class:`DiabloConfig`, and how it is found, loaded and written out.

Loading is :func:`diablo_drake.loader.load` (typed records straight from the YAML data, with
``yaml_load_typed``'s semantics) and checking is :func:`diablo_drake.fields.check` (the ranges
each record declares), both in :func:`load_config`.
"""

# No `from __future__ import annotations`: the loader reads the real types.

import copy
import dataclasses as dc
import functools
import math
import re
import warnings
from importlib import resources
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlantConfig

from diablo_drake.config.commands import _limits, command_limit_warnings, command_profile
from diablo_drake.config.records import (
    MAX_PAYLOAD_KG,
    MIN_BREAKPOINT_SPAN_S,
    NOMINAL_LEG_LENGTH_M,
    CommandPoint,
    ControllersConfig,
    Initial,
    Push,
    RobotConfig,
    ScenarioWarning,
    Sensors,
    SplitWave,
    World,
    plant_config,
)
from diablo_drake.control.commands import CommandProfile
from diablo_drake.control.modes import ModeConfig
from diablo_drake.control.supervisor import SupervisorConfig
from diablo_drake.estimation.complementary import EstimatorConfig
from diablo_drake.fields import check, is_record, record_items, spec, spec_of
from diablo_drake.hardware.faults import Fault
from diablo_drake.hardware.sensors import SensorNoise
from diablo_drake.loader import check_types, did_you_mean, load
from diablo_drake.model.terrain import TerrainConfig
from diablo_drake.params import MAX_DURATION_S, BalanceDesign, DiabloParams
from diablo_drake.yaml_io import (
    ConfigError,
    clip,
    file_kind,
    load_yaml_text,
    read_yaml_data,
    short,
)
from diablo_drake.yaml_io import short as _short


@dc.dataclass
class DiabloConfig:
    """Everything that shapes a DIABLO run: the robot, its sensors, the estimator, every
    controller's gains, the supervisor, the modes, the world and the commands.

    Load it with :func:`load_config`; every field has a default. ``supervisor: null`` or
    ``modes: null`` leaves that system out of the diagram.
    """

    name: str = ""
    duration_s: float = spec(5.0, lo=0.0, hi=MAX_DURATION_S, lo_open=True)
    seed: int = spec(0, lo=0, hi=2**32 - 1, integer=True, doc="noise and IMU-bias seed")
    initial: Initial = dc.field(default_factory=Initial)
    commands: list[CommandPoint] = dc.field(default_factory=list)
    split_wave: SplitWave = dc.field(default_factory=SplitWave)
    terrain: TerrainConfig = dc.field(default_factory=TerrainConfig)
    world: World = dc.field(default_factory=World)
    payload_kg: float = spec(0.0, lo=0.0, hi=MAX_PAYLOAD_KG)
    pushes: list[Push] = dc.field(default_factory=list)
    sensors: Sensors = dc.field(default_factory=Sensors)
    faults: list[Fault] = dc.field(default_factory=list)
    robot: RobotConfig = dc.field(default_factory=RobotConfig)
    # Drake's own plant config (its contact solver's settings); the build sets the step.
    plant: MultibodyPlantConfig = dc.field(default_factory=plant_config)
    estimator: EstimatorConfig = dc.field(default_factory=EstimatorConfig)
    controllers: ControllersConfig = dc.field(default_factory=ControllersConfig)
    supervisor: SupervisorConfig | None = spec(default_factory=SupervisorConfig,
                                               allowed="null: no supervisor")
    modes: ModeConfig | None = spec(default_factory=ModeConfig,
                                    allowed="null: no mode manager (balance only)")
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

    def check_rules(self, prefix: str) -> str | None:
        """The rules across the tree's records: the command breakpoints (the first at t = 0,
        then sorted and spaced), the step reflex's crouch at least one controller tick, and
        a balance design whose LQR stabilises (:func:`design_problem`), a name that
        prints as it reads (no control characters: they would reach the terminal), the gyro
        bias's time constant off or at least a tick, and the initial mode fitting the
        initial pose."""
        if any(ord(c) < 32 or 127 <= ord(c) < 160 for c in self.name):
            return f"{prefix}name={short(self.name)}: control characters are not allowed"
        prev_t = None
        for k, point in enumerate(self.commands):
            t = float(point.t)
            where = f"{prefix}commands[{k}].t={short(point.t)}"
            if k == 0 and t != 0.0:
                return f"{where}: the first breakpoint must be at t = 0"
            if prev_t is not None and not t > prev_t:
                return (f"{where}: breakpoints must be sorted by t, strictly increasing "
                        f"(previous t={prev_t:g})")
            if prev_t is not None and t - prev_t < MIN_BREAKPOINT_SPAN_S * (1 - 1e-9):
                return (f"{where}: breakpoints must be at least "
                        f"{MIN_BREAKPOINT_SPAN_S * 1e3:g} ms apart (the controller period; "
                        f"previous t={prev_t:g})")
            prev_t = t
        # a ramp's leg acceleration divides by its duration squared (control/modes.py)
        if self.modes is not None and self.modes.step_reflex.crouch_s < self.dt_s:
            return (f"{prefix}modes.step_reflex.crouch_s={short(self.modes.step_reflex.crouch_s)}"
                    f": shorter than one controller tick (controllers.balance.dt_s="
                    f"{self.dt_s:g})")
        tau = self.estimator.gyro_bias_time_constant_s
        if 0.0 < tau < self.dt_s:  # an Euler step of dt / tau > 1 (control's period)
            return (f"{prefix}estimator.gyro_bias_time_constant_s={short(tau)}: 0 (off) or "
                    f"at least one controller period (controllers.balance.dt_s="
                    f"{self.dt_s:g})")
        if (problem := self._initial_mode_problem(prefix)):
            return problem
        return design_problem(self.controllers.balance, f"{prefix}controllers.balance")

    def _initial_mode_problem(self, prefix: str) -> str | None:
        """The mode at t = 0 must fit the initial pose: standing (or trim) starts balancing
        or sitting down; ``pose: crawl`` starts crawling (``modes.initial_mode`` crawl, or
        left at its default). Other pairs start a mode from a pose it does not begin in
        (standing in crawl slams the legs folded; a jump at t = 0 comes before the
        estimator has settled; stand-up, recovery and safe begin seated)."""
        if self.modes is None:
            return None
        mode, pose = self.modes.initial_mode, self.initial.pose
        allowed = ("balance", "crawl") if pose == "crawl" else ("balance", "sit_down")
        if mode in allowed:
            return None
        return (f"{prefix}modes.initial_mode={mode!r}: with initial.pose={pose!r} allowed "
                f"{list(allowed)}" + (" (balance: the pose decides)" if pose == "crawl"
                                      else ""))

    def __repr__(self) -> str:
        changed = _diff(to_dict(DiabloConfig()), to_dict(self))
        body = ", ".join(f"{k}={v!r}" for k, v in changed.items() if k != "name")
        return f"DiabloConfig({self.name!r}{', ' if body else ''}{body})"


#: The tree's name in the scenario API (scenario files are this tree).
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
    if path.exists():  # a folder, a FIFO (reading it would wait for a writer), a device
        raise ConfigError(f"{text}: is {file_kind(path.stat().st_mode)}, not a regular file")
    if path.suffix in (".yaml", ".yml") or "/" in text or "\\" in text:
        raise ConfigError(f"{text}: no such scenario file")
    builtin = builtin_dir() / f"{text}.yaml"
    if builtin.is_file():
        return builtin
    names = list_scenarios()
    raise ConfigError(f"scenario={_short(text)}: not a file and not a built-in "
                      f"(built-ins: {', '.join(names) or 'none'}){did_you_mean(text, names)}")


def _read_yaml(path: Path):
    """The data of a scenario file, within yaml_io's limits (size, depth, alias expansion)."""
    return read_yaml_data(path, "DiabloConfig")


def design_problem(balance: BalanceDesign, where: str = "controllers.balance") -> str | None:
    """None if the balance design's ``Q_diag``, ``R_diag`` and ``dt_s`` give a stabilising
    LQR at the nominal leg length (0.20 m, or the nearest end of its leg-length range), by
    solving its DARE (:func:`diablo_drake.control.design.design_balance`); else the message
    naming them. Each entry in range is not enough: a weight of 0 on an integrator, or
    weights 1e-9 against 1e9, leave the DARE without a stabilising solution. One DARE
    (a few ms), cached for the same numbers."""
    return _design_problem(float(balance.dt_s), tuple(map(float, balance.Q_diag)),
                           tuple(map(float, balance.R_diag)), float(balance.leg_length_min_m),
                           float(balance.leg_length_max_m), where)


@functools.lru_cache(maxsize=256)
def _design_problem(dt, Q, R, leg_min, leg_max, where) -> str | None:
    from diablo_drake.control.design import DesignError, design_balance

    leg = min(max(NOMINAL_LEG_LENGTH_M, leg_min), leg_max)
    balance = BalanceDesign(dt_s=dt, Q_diag=list(Q), R_diag=list(R), leg_length_min_m=leg_min,
                            leg_length_max_m=leg_max)
    try:
        result = design_balance(leg, DiabloParams(balance=balance))
        finite = bool(np.all(np.isfinite(result.K)))
        radius = float(np.abs(result.closed_loop_eigenvalues).max()) if finite else math.inf
    except DesignError as err:  # Drake's own words say where in its source it failed
        why = str(err).split(": Failure at")[0]
    except np.linalg.LinAlgError as err:
        why = f"singular: {err}"
    else:
        if radius < 1.0:
            return None
        why = (f"closed-loop spectral radius {radius:.6g}" if finite
               else "the gain is not finite")

    def numbers(values):
        return "[" + ", ".join(f"{v:.3g}" for v in values) + "]"

    return clip(f"{where}: Q_diag={numbers(Q)} with R_diag={numbers(R)} at dt_s={dt:g} gives "
                f"no stabilising LQR at leg length {leg:g} m ({why}); weight every state and "
                "keep Q against R near the defaults", 300)


def to_dict(config: DiabloConfig) -> dict:
    """The YAML-visible fields as plain data (what a file holding this config says),
    registered records included (:class:`~diablo_drake.fields.OpenRecord`)."""
    def walk(obj):
        if is_record(obj):
            return {name: walk(value) for name, value in record_items(obj)}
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
    # a file that is not a mapping is refused as such, overrides or not (merging them over
    # it would silently run the defaults)
    if not isinstance(data, dict):
        check_types(where, DiabloConfig, data)
    if overrides:
        if not isinstance(overrides, dict):
            raise ConfigError(f"overrides={_short(overrides)}: expected a nested dict")
        check_types(f"{where} (overrides)", DiabloConfig, overrides)
        data = merge(data, overrides)
    config = load(DiabloConfig, data, source=where)
    config.source = where
    if not config.name:
        config.name = name or "config"
    for message in validate(config):
        if warn:
            warnings.warn(message, ScenarioWarning, stacklevel=2)
    return config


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




def validate(config: DiabloConfig) -> list[str]:
    """Raise :class:`ConfigError` for the first field of ``config`` that its declaration
    refuses (:func:`diablo_drake.fields.check`); return the warnings of commands beyond what
    the wheels can do (they are clamped)."""
    check(config, config.source)
    _, _, v_max, half_track = _limits(config)
    out = []
    for k, point in enumerate(config.commands):
        out += command_limit_warnings(point.speed_mps, point.yaw_rate_radps,
                                      f"{config.source}: commands[{k}].", v_max, half_track)
    return out


_DURATION = spec_of(next(f for f in dc.fields(DiabloConfig) if f.name == "duration_s"))


def check_duration(value, src: str = "", name: str = "--duration") -> float:
    """A run's length in seconds, as ``duration_s`` allows it; else :class:`ConfigError`
    naming ``name``."""
    _DURATION.check(src, name, value)
    return float(value)
