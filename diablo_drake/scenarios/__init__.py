"""Scenarios: YAML-described simulation runs of the whole diagram, their metrics, logs,
figures and Meshcat replays (``diablo-drake simulate``)."""

from diablo_drake.scenarios.config import (
    Scenario,
    ScenarioWarning,
    list_scenarios,
    load_scenario,
    to_diagram_config,
)

__all__ = ["Scenario", "ScenarioWarning", "list_scenarios", "load_scenario",
           "to_diagram_config"]
