"""The mixer: what the registered controllers' outputs drive, summed, and mapped once to the
six motors with the leg Jacobian (virtual model control).

Each controller declares what its output drives (``ControllerSpec.drives``): for each
output entry a map ``{target: coefficient}`` into the *virtual efforts* (:data:`EFFORTS`,
per side) or straight into the six motor torques (``ACTUATORS`` names). The mixer sums the
contributions ``coefficient * output`` per target, in the order the controllers are
registered, and maps the efforts once. Per side, with the rod torque T (generalised force on
the pendulum angle at fixed pitch), the leg force F (along the virtual leg, + extends) and
the wheel torque W:

    [tau_hip, tau_knee] = J^T [F, T] = [T, T / 2 - L sin(knee / 2) F],   tau_wheel = W

plus whatever the controllers drive into the motors directly (see
:func:`diablo_drake.model.kinematics.leg_jacobian`). The built-in controllers' declarations
are the named :data:`PRESETS` (``ControllerSpec.mixer_input``):

    T_side = -tau_H / 2 -/+ Delta_split / 2        (left -, right +)
    F_side = F_height,side + dF_roll,side
    W_side = tau_w / 2 -/+ dtau_yaw                (left -, right +)

(the 2D model's hip torque acts on the head, so the rod feels -tau_H). Summing the efforts
and mapping once, rather than summing each controller's own motor torques, keeps the
rounding of the one sum (``mix``) whatever controllers are registered.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import math
from collections.abc import Mapping

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.params import Geometry
from diablo_drake.signals import ACTUATORS, ESTIMATE, SIDES, Layout
from diablo_drake.systems import SCALARS, as_array

#: The virtual efforts a controller can drive, per side: rod torque (N m, about +y on the
#: rod at fixed head pitch: + swings the wheel back under a hip ahead), leg force (N, along
#: the virtual leg, + extends), wheel torque (N m, + rolls the robot forward).
EFFORTS = Layout(*(f"{effort}_{side}" for effort in ("rod_torque", "leg_force",
                                                      "wheel_torque") for side in SIDES))
#: Every target a declaration may name: the efforts, then the six motors (ACTUATORS names).
TARGETS = (*EFFORTS.names, *ACTUATORS.names)
_TARGET_INDEX = {name: k for k, name in enumerate(TARGETS)}

#: The built-in controllers' declarations, by the name a ``ControllerSpec.mixer_input``
#: gives: one ``{target: coefficient}`` per output entry, in the output's order.
PRESETS = {
    # [tau_H, tau_w]: each rod feels -tau_H / 2, each wheel drives tau_w / 2
    "balance_torque": ({"rod_torque_left": -0.5, "rod_torque_right": -0.5},
                       {"wheel_torque_left": 0.5, "wheel_torque_right": 0.5}),
    "leg_force": ({"leg_force_left": 1.0}, {"leg_force_right": 1.0}),  # [F_left, F_right]
    "leg_force_delta": ({"leg_force_left": 1.0}, {"leg_force_right": 1.0}),
    # [dtau]: added to the right wheel, taken from the left
    "wheel_torque_delta": ({"wheel_torque_left": -1.0, "wheel_torque_right": 1.0},),
    # [Delta]: the split's rod torque, right + Delta / 2, left - Delta / 2
    "rod_torque_delta": ({"rod_torque_left": -0.5, "rod_torque_right": 0.5},),
}

#: The presets' names and sizes, in ``mix``'s order.
MIXER_INPUTS = tuple((name, len(drives)) for name, drives in PRESETS.items())


@dc.dataclass(frozen=True)
class Route:
    """One mixer input: its port's name and size, and its terms ``(output index, target
    index in TARGETS, coefficient)`` in declaration order."""

    port: str
    size: int
    terms: tuple

    @staticmethod
    def declared(port: str, drives, output_fields) -> Route:
        """The route of a declaration: ``drives`` is a mapping from output field names to
        ``{target: coefficient}``, or a sequence of those maps, one per output entry."""
        fields = tuple(output_fields)
        if isinstance(drives, Mapping):
            unknown = [f for f in drives if f not in fields]
            if unknown:
                raise ValueError(f"{port}: drives names {unknown}, not output fields "
                                 f"{list(fields)}")
            items = [(fields.index(f), targets) for f, targets in drives.items()]
        else:
            drives = tuple(drives)
            if len(drives) != len(fields):
                raise ValueError(f"{port}: drives has {len(drives)} entries for an output "
                                 f"of {len(fields)} ({list(fields)})")
            items = list(enumerate(drives))
        terms = []
        for i, targets in items:
            for target, coefficient in dict(targets).items():
                if target not in _TARGET_INDEX:
                    raise ValueError(f"{port}: drives target {target!r}: allowed "
                                     f"{list(TARGETS)}")
                c = float(coefficient)
                if not math.isfinite(c):
                    raise ValueError(f"{port}: drives {target}={coefficient!r}: must be "
                                     "finite")
                terms.append((i, _TARGET_INDEX[target], c))
        return Route(port, len(fields), tuple(terms))

    def matrix(self) -> np.ndarray:
        """(len(TARGETS), size): what a unit of each output entry drives."""
        out = np.zeros((len(TARGETS), self.size))
        for i, j, c in self.terms:
            out[j, i] += c
        return out


def preset_route(name: str) -> Route:
    """The route of the preset ``name`` (:data:`PRESETS`), on a port of that name."""
    return Route.declared(name, PRESETS[name], range(len(PRESETS[name])))


#: The built-in wiring: the five presets, in ``mix``'s order.
PRESET_ROUTES = tuple(preset_route(name) for name in PRESETS)

# Per side: the estimate's knee index, where its hip, knee and wheel go in ACTUATORS order,
# and its rod torque, leg force and wheel torque in TARGETS; looked up once (1 kHz).
_SIDES = tuple((ESTIMATE[f"knee_{side}"], ACTUATORS[f"{side}_hip"], ACTUATORS[f"{side}_knee"],
                ACTUATORS[f"{side}_wheel"], EFFORTS[f"rod_torque_{side}"],
                EFFORTS[f"leg_force_{side}"], EFFORTS[f"wheel_torque_{side}"])
               for side in SIDES)
_MOTORS = tuple((EFFORTS.size + k, k) for k in range(ACTUATORS.size))


def sum_efforts(outputs, terms) -> list:
    """Each target's sum (None where nothing drives it): ``outputs`` one list per route,
    ``terms`` the routes' terms, in the same order."""
    acc = [None] * len(TARGETS)
    for values, route_terms in zip(outputs, terms, strict=True):
        for i, j, c in route_terms:
            v = values[i] if c == 1.0 else c * values[i]
            a = acc[j]
            acc[j] = v if a is None else a + v
    return acc


def to_motors(acc, estimate, link_length: float) -> list:
    """Six motor torques (``ACTUATORS`` order) of the targets' sums."""
    out = [0.0] * ACTUATORS.size
    sin = None
    for i_knee, i_hip, i_knee_out, i_wheel, i_T, i_F, i_W in _SIDES:
        T, F, W = acc[i_T], acc[i_F], acc[i_W]
        T = 0.0 if T is None else T
        knee = estimate[i_knee]
        if sin is None:  # same rounding; math's is faster on a float
            sin = math.sin if isinstance(knee, float) else np.sin
        out[i_hip] = T
        out[i_knee_out] = 0.5 * T - link_length * sin(0.5 * knee) * (0.0 if F is None else F)
        out[i_wheel] = 0.0 if W is None else W
    for j, k in _MOTORS:
        if acc[j] is not None:
            out[k] = out[k] + acc[j]
    return out


@functools.lru_cache(maxsize=64)
def compiled(terms: tuple):
    """``f(outputs, estimate, link_length) -> six motor torques`` (a list, ``ACTUATORS``
    order) for the routes' ``terms`` (a tuple of each route's terms): :func:`sum_efforts`
    then :func:`to_motors`, written out as straight-line Python for these terms (the mixer
    runs every tick: a loop over the terms costs it twice as much). The same sums in the
    same order as the loop, so the same rounding: the terms' coefficients are written by
    their exact ``repr``."""
    sums = {}
    for r, route_terms in enumerate(terms):
        for i, j, c in route_terms:
            v = f"o{r}[{i}]" if c == 1.0 else f"({c!r}) * o{r}[{i}]"
            sums[j] = v if j not in sums else f"({sums[j]}) + {v}"
    out = [""] * ACTUATORS.size
    for i_knee, i_hip, i_knee_out, i_wheel, i_T, i_F, i_W in _SIDES:
        T, F = f"({sums.get(i_T, '0.0')})", f"({sums.get(i_F, '0.0')})"
        out[i_hip] = T
        out[i_knee_out] = f"0.5 * {T} - link_length * sin(0.5 * e[{i_knee}]) * {F}"
        out[i_wheel] = f"({sums.get(i_W, '0.0')})"
    for j, k in _MOTORS:
        if j in sums:
            out[k] = f"({out[k]}) + ({sums[j]})"
    source = (f"def _mix(outputs, e, link_length):\n"
              f"    ({''.join(f'o{r}, ' for r in range(len(terms)))}) = outputs\n"
              f"    sin = _math_sin if isinstance(e[0], float) else _np_sin\n"
              f"    return [{', '.join(out)}]\n")
    namespace = {"_math_sin": math.sin, "_np_sin": np.sin}
    exec(compile(source, "<mixer routes>", "exec"), namespace)  # the text is ours, above
    return namespace["_mix"]


def mix_routes(outputs, routes, estimate, link_length: float) -> np.ndarray:
    """Six motor torques in ``ACTUATORS`` order from the routes' ``outputs`` (lists)."""
    return as_array(compiled(tuple(r.terms for r in routes))(outputs, estimate, link_length))


def mix(balance, leg_force, leg_force_delta, wheel_delta, rod_delta, estimate,
        link_length: float):
    """Six motor torques in ``ACTUATORS`` order of the five presets' outputs."""
    return mix_routes((balance, leg_force, leg_force_delta, wheel_delta, rod_delta),
                      PRESET_ROUTES, estimate, link_length)


def motor_map(route: Route, estimate, link_length: float) -> np.ndarray:
    """(6, route.size): the motor torques of a unit of each output entry of ``route`` at
    ``estimate`` (the map is linear in the outputs at a fixed knee)."""
    columns = []
    for i in range(route.size):
        unit = [0.0] * route.size
        unit[i] = 1.0
        columns.append(mix_routes([unit], [route], list(estimate), link_length))
    return np.column_stack(columns)


@TemplateSystem.define("Mixer_", T_list=SCALARS)
def Mixer_(T):
    class Impl(LeafSystem_[T]):
        """Combines the controllers' held outputs into motor torques (memoryless).

        .. pydrake_system::

            name: Mixer
            input_ports:
            - balance_torque
            - leg_force
            - leg_force_delta
            - wheel_torque_delta
            - rod_torque_delta
            - estimate
            output_ports:
            - torque_command

        One input per route (``routes``, default the five presets, whose ports are shown;
        a controller declared with ``drives`` has a port of its own name), then
        ``estimate``. ``torque_command`` in ``ACTUATORS`` order (N m).
        """

        def _construct(self, geometry: Geometry = None, routes=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.geometry = geometry or Geometry()
            self.routes = PRESET_ROUTES if routes is None else tuple(routes)
            self._mix = compiled(tuple(r.terms for r in self.routes))
            self.law_ports = [self.DeclareVectorInputPort(r.port, r.size)
                              for r in self.routes]
            self.estimate_port = self.DeclareVectorInputPort("estimate", ESTIMATE.size)
            self.DeclareVectorOutputPort("torque_command", ACTUATORS.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.geometry, other.routes, converter=converter)

        def _calc(self, context, output):
            # Lists of Python floats (or AutoDiffXd): cheaper scalar work than numpy scalars.
            output.SetFromVector(as_array(self._mix(
                [port.Eval(context).tolist() for port in self.law_ports],
                self.estimate_port.Eval(context).tolist(), self.geometry.thigh_length_m)))

    return Impl


Mixer = Mixer_[None]
