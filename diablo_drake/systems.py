"""Helpers shared by the package's TemplateSystems."""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

# Our Python systems run in double and AutoDiffXd (linearisation). Leaving out the symbolic
# scalar keeps Drake's feedthrough analysis from tracing value-dependent branches (clamps,
# envelopes), which it cannot do; it then falls back to the declared structure.
SCALARS = [float, AutoDiffXd]


def value_of(x) -> float:
    """The float value of a float, AutoDiffXd or (constant) Expression."""
    try:  # a float or numpy scalar, the common case (hasattr costs an exception for them)
        return float(x)
    except TypeError:  # AutoDiffXd has no __float__
        return float(x.value())


def clamp(x, lo: float, hi: float):
    """min(max(x, lo), hi) that keeps AutoDiff derivatives inside the range."""
    v = value_of(x)
    if v < lo:
        return 0.0 * x + lo
    if v > hi:
        return 0.0 * x + hi
    return x


def wrap_angle(angle):
    """``angle`` in [-pi, pi); the derivative (AutoDiff) passes through unchanged, and so
    does a value that is not finite (a faulted reading stays NaN)."""
    v = value_of(angle)
    if not math.isfinite(v):
        return angle
    return angle - 2.0 * math.pi * math.floor(v / (2.0 * math.pi) + 0.5)


def smoothstep(u):
    """3 u^2 - 2 u^3 of u clamped to [0, 1], with its first and second derivatives."""
    u = min(max(u, 0.0), 1.0)
    return 3 * u**2 - 2 * u**3, 6 * u - 6 * u**2, 6 - 12 * u


def skip_witness_lookup(system) -> None:
    """Spare the Simulator's per-tick witness-function query its failed Python lookup.

    After every unrestricted update (the plant's sampled step, the noise sources) the
    Simulator asks every system for its witness functions. For a Python LeafSystem the
    pybind11 trampoline then looks up ``DoGetWitnessFunctions`` on the object; LeafSystem has
    no binding of that name, the lookup fails with an AttributeError, and pybind11 caches only
    lookups that find a C++ function: the failure repeats, 2-4 µs per system per tick. Any
    C++ function under that name tells pybind11 "not overridden" (cached per type), and
    Drake's default (no witness functions) runs.

    ``system``: a LeafSystem or a Diagram (every leaf inside, recursively). A class that
    defines ``DoGetWitnessFunctions`` itself keeps it.
    """
    from pydrake.systems.framework import Diagram_, LeafSystem_, SystemBase

    cpp_function = SystemBase.__dict__["get_name"]  # never called: only its C++-ness counts
    stack = [system]
    while stack:
        s = stack.pop()
        if isinstance(s, Diagram_[float] | Diagram_[AutoDiffXd]):
            stack.extend(s.GetSystems())
            continue
        cls = type(s)
        if not isinstance(s, LeafSystem_[float] | LeafSystem_[AutoDiffXd]) \
                or cls.__module__.startswith("pydrake") \
                or hasattr(cls, "DoGetWitnessFunctions"):
            continue  # a C++ system (no trampoline), or done already / its own
        cls.DoGetWitnessFunctions = cpp_function


def add_port_switch(builder, name: str, size: int, inputs, selector):
    """A C++ ``PortSwitch`` named ``name`` (vectors of ``size``), its input ports declared in
    the order of ``inputs`` (``(port name, source output port or None)``: port k + 1, as the
    selector's ``InputPortIndex`` values count; port 0 is the selector), each source
    connected, and ``selector`` connected to its selector port. Returns the switch."""
    from pydrake.systems.primitives import PortSwitch

    switch = builder.AddNamedSystem(name, PortSwitch(size))
    for k, (port, source) in enumerate(inputs, start=1):
        switch_input = switch.DeclareInputPort(port)
        assert int(switch_input.get_index()) == k
        if source is not None:
            builder.Connect(source, switch_input)
    builder.Connect(selector, switch.get_port_selector_input_port())
    return switch


def as_array(values) -> np.ndarray:
    """An array of the values' own scalar type (object for AutoDiffXd)."""
    if isinstance(values, np.ndarray):  # a copy as it is: no round trip through a list
        return np.array(values)
    return np.array(list(values))


# --------------------------------------------------------------------------------------------
# State layouts, declared by the systems that hold them
# --------------------------------------------------------------------------------------------
@dc.dataclass(frozen=True)
class Coordinate:
    """What one held entry is, for the closed-loop analysis (``analysis/linearization.py``).

    ``group``: the name a mode dominated by this entry is labelled with. ``parity``: under
    the robot's left/right mirror, +1 (unchanged), -1 (changes sign) or 0 (neither).
    ``reference_of``: an ``ESTIMATE`` signal this entry is the reference of, when the system
    reads the two only as their difference (a common shift of both is then invisible: a
    neutral mode of the closed loop).
    """

    group: str
    parity: int = 0
    reference_of: str | None = None


@dc.dataclass(frozen=True)
class SidePair:
    """A left and a right entry (keyed ``(left_field, right_field)``) as two coordinates:
    their mean (mirror-symmetric, in ``group``) and their difference right - left
    (antisymmetric, in ``difference_group``, by default ``group``)."""

    group: str
    difference_group: str | None = None


@dc.dataclass(frozen=True)
class StateGroup:
    """One discrete-state group of a held system, by name.

    A system that holds discrete state publishes ``state_groups``, a dict from the group's
    index (what ``DeclareDiscreteState`` returned) to a ``StateGroup`` (or a plain
    ``(label, fields)`` tuple). ``label`` names the group in the diagram's state layout
    (``<system>.<label>.<field>``), ``fields`` its entries in order. ``coordinates``
    (optional) says what entries are, keyed by a field's name (a :class:`Coordinate`) or by
    a ``(left_field, right_field)`` tuple (a :class:`SidePair`); an entry left out is a
    coordinate of its own, in the group ``<system>.<label>``, with no mirror parity.
    """

    label: str
    fields: tuple[str, ...]
    coordinates: dict = dc.field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "fields", tuple(self.fields))
        object.__setattr__(self, "coordinates", dict(self.coordinates))
        if len(set(self.fields)) != len(self.fields):
            raise ValueError(f"state group {self.label!r}: duplicate fields in {self.fields}")
        for key, c in self.coordinates.items():
            if not isinstance(c, Coordinate | SidePair):
                raise ValueError(f"state group {self.label!r}: coordinate {key!r} must be a "
                                 f"Coordinate or a SidePair, not {type(c).__name__}")
            if isinstance(c, SidePair) and not (
                    isinstance(key, tuple) and len(key) == 2 and set(key) <= set(self.fields)):
                raise ValueError(f"state group {self.label!r}: a SidePair is keyed by two of "
                                 f"its fields (left, right), not {key!r}")
            if isinstance(c, Coordinate) and key not in self.fields:
                raise ValueError(f"state group {self.label!r}: coordinate {key!r} is not a "
                                 "field")
        keyed = [f for key in self.coordinates for f in (key if isinstance(key, tuple)
                                                          else (key,))]
        if len(set(keyed)) != len(keyed):
            raise ValueError(f"state group {self.label!r}: a field has two coordinates")

    @property
    def size(self) -> int:
        return len(self.fields)

    def restricted(self, coordinates: dict) -> StateGroup:
        """This group with the entries of ``coordinates`` that are about its fields."""
        mine = {k: c for k, c in coordinates.items()
                if (set(k) if isinstance(k, tuple) else {k}) <= set(self.fields)}
        return dc.replace(self, coordinates=mine)


def declared_state_groups(system) -> dict[int, StateGroup] | None:
    """A system's ``state_groups`` by group index (int), or None if it declares none."""
    groups = getattr(system, "state_groups", None)
    if groups is None:
        return None
    return {int(index): g if isinstance(g, StateGroup) else StateGroup(*g)
            for index, g in groups.items()}


def law_state_groups(law, output_state, memory_state) -> dict:
    """``state_groups`` of a held controller: ``out`` (the law's ``output_fields``) and,
    if the law has memory, ``mem`` (its ``memory_fields``), with the law's
    ``coordinates`` (optional, see :class:`StateGroup`)."""
    coordinates = dict(getattr(law, "coordinates", {}) or {})
    groups = {output_state: StateGroup("out", law.output_fields).restricted(coordinates)}
    if memory_state is not None:
        groups[memory_state] = StateGroup("mem", law.memory_fields).restricted(coordinates)
    used = {k for g in groups.values() for k in g.coordinates}
    if set(coordinates) - used:
        raise ValueError(f"{type(law).__name__}.coordinates: {sorted(set(coordinates) - used)} "
                         "name no field of its output or memory")
    return groups


def _law_fields(law) -> tuple[tuple[str, ...], tuple[str, ...]]:
    out, mem = tuple(law.output_fields), tuple(law.memory_fields)
    if len(out) != law.output_size or len(mem) != law.memory_size:
        raise ValueError(f"{type(law).__name__}: output_fields {out} and memory_fields {mem} "
                         f"must have output_size={law.output_size} and "
                         f"memory_size={law.memory_size} entries")
    return out, mem


def start_law(law, estimate, command):
    """A law's first ``(output, memory)``: its step from zero memory on the first estimate
    and command, then ``law.initial_memory`` (if it has one) on that memory. What a held
    controller system does at initialisation, and what a loop outside Drake calls
    (:mod:`diablo_drake.mujoco`); afterwards each tick is ``law.step(estimate, command,
    memory)``."""
    output, memory = law.step(estimate, command, [0.0] * law.memory_size)
    if law.memory_size:
        begin = getattr(law, "initial_memory", None)
        memory = begin(memory) if begin is not None else memory
    return output, memory


def _held_controller_doc(name: str, output_name: str | None) -> str:
    """The docstring of :func:`held_controller_system`'s class: its ports, the output's by
    name when the class is made for one law."""
    lines = [f"{name}: see the law's docstring."
             + ("" if output_name else " Its output port is named by the law's "
                "``output_name``."),
             "", ".. pydrake_system::", "", f"    name: {name}",
             "    input_ports:", "    - estimate", "    - command"]
    if output_name:
        lines += ["    output_ports:", f"    - {output_name}"]
    return "\n".join(lines) + "\n"


def held_controller_system(name: str, output_name: str | None = None):
    """A TemplateSystem class for a controller law, held at the law's period.

    ``output_name``: the output port's name that the class's docstring shows (that of the
    law the class is made for); None for a class of any law. The port itself is named by
    the law it is given (``law.output_name``).

    The law is a plain object with ``dt_s``, ``output_name``, ``output_size``,
    ``memory_size``, ``output_fields`` and ``memory_fields`` (the entries' names, tuples of
    those sizes), optionally ``coordinates`` (see :class:`StateGroup`), and
    ``step(estimate, command, memory) -> (output, memory)``; the system
    reads ``estimate`` (``ESTIMATE`` layout) and ``command`` (``COMMAND`` layout), updates
    at ``dt_s`` and holds its output in discrete state (no direct feedthrough). It starts
    itself (an initialization event) from the first estimate and command; a law may define
    ``initial_memory(memory) -> memory`` to choose its starting memory. It publishes
    ``state_groups`` (:func:`law_state_groups`): ``out`` and, for a law with memory, ``mem``
    (a memoryless law holds no memory group).
    """
    from pydrake.systems.framework import LeafSystem_
    from pydrake.systems.scalar_conversion import TemplateSystem

    from diablo_drake.signals import COMMAND, ESTIMATE

    @TemplateSystem.define(name + "_", T_list=SCALARS)
    def template(T):
        class Impl(LeafSystem_[T]):
            def _construct(self, law, converter=None):
                LeafSystem_[T].__init__(self, converter)
                self.law = law
                self.estimate_port = self.DeclareVectorInputPort("estimate", ESTIMATE.size)
                self.command_port = self.DeclareVectorInputPort("command", COMMAND.size)
                _law_fields(law)
                self.output_state = self.DeclareDiscreteState(law.output_size)
                self.memory_state = (self.DeclareDiscreteState(law.memory_size)
                                     if law.memory_size else None)
                self.state_groups = law_state_groups(law, self.output_state, self.memory_state)
                self.DeclarePeriodicDiscreteUpdateEvent(law.dt_s, 0.0, self._update)
                # At start the held output is the law's output for the first estimate (the
                # estimator initialises itself before, in an unrestricted update), so the
                # first period is not torque-free.
                self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
                self.DeclareStateOutputPort(law.output_name, self.output_state)

            def _construct_copy(self, other, converter=None):
                Impl._construct(self, other.law, converter=converter)

            def _initialize(self, context, discrete_state):
                from pydrake.systems.framework import EventStatus

                output, memory = start_law(self.law, self.estimate_port.Eval(context).tolist(),
                                           self.command_port.Eval(context).tolist())
                discrete_state.set_value(self.output_state, as_array(output))
                if self.memory_state is not None:
                    discrete_state.set_value(self.memory_state, as_array(memory))
                return EventStatus.Succeeded()

            def _update(self, context, discrete_state):
                # The law reads entries one by one: lists of Python floats (AutoDiffXd for
                # that T) make those reads and the scalar arithmetic cheaper than numpy
                # scalars do, with the same rounding.
                memory = [] if self.memory_state is None else \
                    context.get_discrete_state(self.memory_state).CopyToVector().tolist()
                output, memory = self.law.step(
                    self.estimate_port.Eval(context).tolist(),
                    self.command_port.Eval(context).tolist(), memory)
                discrete_state.set_value(self.output_state, as_array(output))
                if self.memory_state is not None:
                    discrete_state.set_value(self.memory_state, as_array(memory))

        Impl.__doc__ = _held_controller_doc(name, output_name)
        return Impl

    return template
