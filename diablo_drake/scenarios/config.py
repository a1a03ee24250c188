"""Scenario files are :class:`~diablo_drake.config.DiabloConfig` files: this module gives
them scenario names (``load_scenario``, ``Scenario``, ...), all from
:mod:`diablo_drake.config`."""

import copy

from diablo_drake.config import (  # noqa: F401  (re-exported)
    MAX_DURATION_S,
    MAX_PAYLOAD_KG,
    MAX_SENSOR_DELAY_S,
    POSES,
    REQUESTABLE_MODES,
    TILT_LIMIT_RAD,
    CommandPoint,
    DiabloConfig,
    Initial,
    Push,
    Scenario,
    ScenarioWarning,
    Sensors,
    SplitWave,
    builtin_dir,
    check_duration,
    command_defaults,
    command_profile,
    describe_scenarios,
    list_scenarios,
    load_config,
    resolve,
    validate,
)


def load_scenario(name_or_path, *, warn: bool = True) -> DiabloConfig:
    """:func:`~diablo_drake.config.load_config` of a built-in name or a YAML path."""
    return load_config(name_or_path, warn=warn)


def to_diagram_config(scenario: DiabloConfig, duration: float | None = None) -> DiabloConfig:
    """The config a run of ``duration`` s (default ``scenario.duration_s``) builds: pushes
    and faults that start after it are dropped (they would never act)."""
    validate(scenario)
    end = (scenario.duration_s if duration is None
           else check_duration(duration, "to_diagram_config", "duration"))
    config = copy.deepcopy(scenario)
    config.duration_s = end
    config.pushes = [p for p in config.pushes if p.t < end]
    config.faults = [f for f in config.faults if f.t < end]
    return config
