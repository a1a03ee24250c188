"""diablo-drake: the DIABLO wheeled bipedal robot and its control stack as Drake diagrams.

    from diablo_drake import load_config, DiabloSimulation

    sim = DiabloSimulation(load_config("balance"))
    result = sim.run(2.0)                 # .metrics, .fell, .columns()
    analysis = sim.linearize()            # named states, neutral modes, spectral radius
    sim.render("out/diagrams")

The pieces: :class:`DiabloConfig` (one typed config tree; scenario files are YAML of it),
:func:`MakeDiabloStation` (the robot's side), :func:`MakeDiabloController` (the controller's
side), :func:`build_diablo_diagram` (both, wired, with the scenario's command source or an
exported ``command`` input), :func:`command_vector` and :class:`DiabloSimulation`. Your own
controller: :class:`ControlLaw` (reading :data:`ESTIMATE`, :data:`COMMAND`; the design
helpers :func:`balance_design`, :func:`balance_gains`, :func:`balance_trim`,
:func:`robot_geometry`), registered with :class:`ControllerSpec` (``controllers=``) or
:func:`register_controller` (``docs/custom-controller.md``).
Names are imported on first use (``import diablo_drake`` stays fast for the CLI).
"""

__version__ = "0.1.0"

_EXPORTS = {
    "DiabloConfig": "diablo_drake.config",
    "load_config": "diablo_drake.config",
    "ScenarioWarning": "diablo_drake.config",
    "list_scenarios": "diablo_drake.config",
    "MakeDiabloStation": "diablo_drake.station",
    "base_state": "diablo_drake.station",
    "MakeDiabloController": "diablo_drake.controller",
    "ControllerSpec": "diablo_drake.controller",
    "default_controllers": "diablo_drake.controller",
    "register_controller": "diablo_drake.controller",
    "ControlLaw": "diablo_drake.control.law",
    "ESTIMATE": "diablo_drake.control.law",
    "COMMAND": "diablo_drake.control.law",
    "ACTUATORS": "diablo_drake.control.law",
    "balance_design": "diablo_drake.control.law",
    "balance_gains": "diablo_drake.control.law",
    "balance_trim": "diablo_drake.control.law",
    "robot_geometry": "diablo_drake.control.law",
    "SensorSpec": "diablo_drake.hardware.registry",
    "default_sensors": "diablo_drake.hardware.registry",
    "build_diablo_diagram": "diablo_drake.diagram",
    "DiabloDiagram": "diablo_drake.diagram",
    "command_vector": "diablo_drake.diagram",
    "DiabloSimulation": "diablo_drake.simulation",
    "SimulationResult": "diablo_drake.simulation",
    "ConfigError": "diablo_drake.yaml_io",
    "InputError": "diablo_drake.errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'diablo_drake' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
