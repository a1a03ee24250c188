"""Registering controllers: :class:`ControllerSpec` (a law's factory, what its output drives,
where its gains live) and the registry that :func:`register_controller` adds to, read by
:func:`diablo_drake.controller.default_controllers` and the config tree's
``controllers.<name>`` (:class:`~diablo_drake.config.ControllersConfig`)."""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Callable

from diablo_drake.config import ControllersConfig, DiabloConfig
from diablo_drake.control.mixer import PRESETS, Route

#: The built-in controllers' names, in their summing order (diablo_drake.controller).
BUILTIN_CONTROLLERS = ("balance", "height", "roll", "yaw", "split")


@dc.dataclass(frozen=True)
class ControllerSpec:
    """One controller of the stack: its law, what its output drives, where its gains live.

    ``make_law(config) -> law``: the law for a :class:`~diablo_drake.config.DiabloConfig`,
    an object of the :class:`~diablo_drake.control.law.ControlLaw` protocol (what it reads,
    holds and returns, and how it is linearised: ``docs/custom-controller.md``). A law with
    a ``config`` record reads its gains at ``config.controllers.<name>``.

    ``drives``: what the output drives, summed by the mixer with the other controllers':
    for each output field a ``{target: coefficient}`` map, keyed by field name (a dict) or
    one map per entry in the output's order (a sequence). Targets are the virtual efforts
    per side (``rod_torque_left``, ``leg_force_right``, ``wheel_torque_left``, ...:
    :data:`~diablo_drake.control.law.EFFORTS`), mapped to the motors by the leg Jacobian,
    or the six motors themselves (``left_hip``, ..., ``right_wheel``: ``ACTUATORS``).

    ``mixer_input``: instead of ``drives``, the declaration of a built-in controller by
    name, so that a law replacing it drives what it drove: ``balance_torque``
    ([tau_H, tau_w]), ``leg_force`` and ``leg_force_delta`` ([left, right]),
    ``wheel_torque_delta`` ([dtau]) or ``rod_torque_delta`` ([Delta]). With neither, the
    controller drives nothing: it runs, is logged and is linearised.

    ``config``: the dataclass of its gains at ``controllers.<name>``, fields declared with
    ``diablo_drake.fields.spec`` (loaded and range-checked like the built-in gains once the
    controller is registered: :func:`register_controller`). ``system``: the held system
    class (default ``diablo_drake.controller.LawController``)."""

    make_law: Callable
    mixer_input: str | None = None
    system: Callable | None = None
    drives: object = None
    config: type | None = None

    def __post_init__(self):
        if self.mixer_input is not None and self.drives is not None:
            raise ValueError("ControllerSpec: give drives or mixer_input, not both")
        if self.mixer_input is not None and self.mixer_input not in PRESETS:
            raise ValueError(f"ControllerSpec: mixer_input={self.mixer_input!r}: allowed "
                             f"{list(PRESETS)} (or drives=)")
        if self.config is not None and not (isinstance(self.config, type)
                                            and dc.is_dataclass(self.config)):
            raise ValueError(f"ControllerSpec: config={self.config!r}: expected a dataclass")

    def route(self, name: str, law) -> Route | None:
        """The mixer input of ``law`` (this spec's, registered as ``name``), or None if it
        drives nothing."""
        try:
            if self.mixer_input is not None:
                return Route.declared(self.mixer_input, PRESETS[self.mixer_input],
                                      law.output_fields)
            if self.drives is not None:
                return Route.declared(name, self.drives, law.output_fields)
        except ValueError as err:
            raise ValueError(f"controllers[{name!r}]: {err}") from None
        return None


def mixer_routes(specs: dict, laws: dict) -> dict[str, Route]:
    """The mixer's routes of the controllers that drive something, by controller name, in
    the specs' order (the order their efforts are summed in)."""
    routes = {}
    for name, spec in specs.items():
        route = spec.route(name, laws[name])
        if route is None:
            continue
        taken = next((other for other, r in routes.items() if r.port == route.port), None)
        if taken is not None:
            what = "mixer_input" if spec.mixer_input is not None else "name"
            raise ValueError(f"controllers[{name!r}].{what}={route.port!r}: controller "
                             f"{taken!r} already feeds that mixer input")
        routes[name] = route
    return routes


def check_config(name: str, spec: ControllerSpec, config: DiabloConfig) -> None:
    """A controller with a config record finds it at ``config.controllers.<name>``."""
    if spec.config is None:
        return
    if name not in ControllersConfig.registered_types() \
            and name not in {f.name for f in dc.fields(ControllersConfig)}:
        raise ValueError(f"controllers[{name!r}] keeps its gains at controllers.{name} "
                         f"({spec.config.__name__}): register it first "
                         f"(register_controller({name!r}, spec)), then load the config")
    held = getattr(config.controllers, name)
    if not isinstance(held, spec.config):
        raise ValueError(f"controllers.{name} holds a {type(held).__name__}, the controller "
                         f"reads a {spec.config.__name__}")


_REGISTERED: dict[str, ControllerSpec] = {}


def register_controller(name: str, spec: ControllerSpec) -> None:
    """Add a controller to every stack built from now on
    (:func:`diablo_drake.controller.default_controllers`), its
    system ``NAME_controller``; its ``spec.config`` record becomes the config key
    ``controllers.NAME`` (load configs that set it after this call). A built-in controller
    is replaced per build instead: ``specs = default_controllers(); specs["balance"] = ...;
    controllers=specs``."""
    if name in BUILTIN_CONTROLLERS:
        raise ValueError(f"register_controller: {name!r} is a built-in controller; replace "
                         "it through controllers= (default_controllers() with that entry "
                         "changed)")
    if not isinstance(spec, ControllerSpec):
        raise TypeError(f"register_controller({name!r}): expected a ControllerSpec, got "
                        f"{type(spec).__name__}")
    if spec.config is not None:
        ControllersConfig.register(name, spec.config)
    _REGISTERED[name] = spec


def unregister_controller(name: str) -> None:
    """Undo :func:`register_controller` (stacks built afterwards leave it out)."""
    if _REGISTERED.pop(name, None) is not None:
        ControllersConfig.unregister(name)


def registered_controllers() -> dict[str, ControllerSpec]:
    """The controllers :func:`register_controller` added, in registration order."""
    return dict(_REGISTERED)


__all__ = ["BUILTIN_CONTROLLERS", "ControllerSpec", "check_config", "mixer_routes",
           "register_controller", "registered_controllers", "unregister_controller"]
