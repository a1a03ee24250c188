"""``DiabloConfig``: one typed tree for everything that shapes a run.

A scenario file *is* this tree; the built-in scenarios are files of it
(``diablo_drake/scenarios/builtin/NAME.yaml``); every key is optional and what a file leaves
out takes the defaults. Each field declares its range next to its default
(:mod:`diablo_drake.fields`); the checks, their messages and the schema table
(``docs/config.md``, :func:`schema_markdown`) are generated from those declarations.

* :mod:`.records`: the tree's records (initial pose, commands, sensors, robot, gains);
* :mod:`.tree`: :class:`DiabloConfig`, finding, loading and validating it;
* :mod:`.commands`: the breakpoints as a command profile, and the wheels' limits;
* :mod:`.schema`: the schema for people.

Bad input raises :class:`~diablo_drake.yaml_io.ConfigError` (a ``ValueError``) with one line
naming the source, the field (dotted path), its value and the allowed range. A commanded
speed beyond the wheels' no-load speed (2.15 m/s), or a yaw rate that needs it, is clamped to
that limit with a :class:`ScenarioWarning` naming the field and the limit; beyond +-10 m/s
(or +-50 rad/s) it is an error. Non-finite numbers are errors.

    cfg = load_config("balance", overrides={"controllers": {"yaw": {"gain_scale": 2.0}}})
"""

from diablo_drake.config.commands import (
    _limits,
    command_defaults,
    command_limit_warnings,
    command_profile,
)
from diablo_drake.config.records import (
    LEG_MAX,
    LEG_MIN,
    MAX_PAYLOAD_KG,
    MAX_SENSOR_DELAY_S,
    MIN_BREAKPOINT_SPAN_S,
    NOMINAL_LEG_LENGTH_M,
    POSES,
    REQUESTABLE_MODES,
    TILT_LIMIT_RAD,
    CommandPoint,
    ControllersConfig,
    HeightGains,
    Initial,
    NoiseModel,
    Push,
    RobotConfig,
    RollGains,
    ScenarioWarning,
    Sensors,
    SplitGains,
    SplitWave,
    World,
    YawGains,
)
from diablo_drake.config.schema import allowed, schema_fields, schema_markdown, schema_rows
from diablo_drake.config.tree import (
    DiabloConfig,
    Scenario,
    _read_yaml,
    builtin_dir,
    check_duration,
    describe_scenarios,
    list_scenarios,
    load_config,
    merge,
    parse_set,
    resolve,
    to_dict,
    validate,
)
from diablo_drake.params import MAX_DURATION_S

__all__ = [
    "LEG_MAX", "LEG_MIN", "MAX_DURATION_S", "MAX_PAYLOAD_KG", "MAX_SENSOR_DELAY_S",
    "MIN_BREAKPOINT_SPAN_S", "NOMINAL_LEG_LENGTH_M", "POSES", "REQUESTABLE_MODES",
    "TILT_LIMIT_RAD", "CommandPoint", "ControllersConfig", "DiabloConfig", "HeightGains",
    "Initial", "NoiseModel", "Push", "RobotConfig", "RollGains", "Scenario", "ScenarioWarning",
    "Sensors", "SplitGains", "SplitWave", "World", "YawGains", "_limits", "_read_yaml", "allowed",
    "builtin_dir", "check_duration", "command_defaults", "command_limit_warnings",
    "command_profile", "describe_scenarios", "list_scenarios", "load_config", "merge",
    "parse_set", "resolve", "schema_fields", "schema_markdown", "schema_rows", "to_dict",
    "validate",
]
