"""Helpers shared by the package's TemplateSystems."""

from __future__ import annotations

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


def smoothstep(u):
    """3 u^2 - 2 u^3 of u clamped to [0, 1], with its first and second derivatives."""
    u = min(max(u, 0.0), 1.0)
    return 3 * u**2 - 2 * u**3, 6 * u - 6 * u**2, 6 - 12 * u


def as_array(values) -> np.ndarray:
    """An array of the values' own scalar type (object for AutoDiffXd)."""
    if isinstance(values, np.ndarray):  # a copy as it is: no round trip through a list
        return np.array(values)
    return np.array(list(values))


def held_controller_system(name: str):
    """A TemplateSystem class for a controller law, held at the law's period.

    The law is a plain object with ``dt_s``, ``output_name``, ``output_size``,
    ``memory_size`` and ``step(estimate, command, memory) -> (output, memory)``; the system
    reads ``estimate`` (``ESTIMATE`` layout) and ``command`` (``COMMAND`` layout), updates
    at ``dt_s`` and holds its output in discrete state (no direct feedthrough).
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
                self.output_state = self.DeclareDiscreteState(law.output_size)
                self.memory_state = self.DeclareDiscreteState(max(law.memory_size, 1))
                self.DeclarePeriodicDiscreteUpdateEvent(law.dt_s, 0.0, self._update)
                self.DeclareStateOutputPort(law.output_name, self.output_state)

            def _construct_copy(self, other, converter=None):
                Impl._construct(self, other.law, converter=converter)

            def _update(self, context, discrete_state):
                # The law reads entries one by one: lists of Python floats (AutoDiffXd for
                # that T) make those reads and the scalar arithmetic cheaper than numpy
                # scalars do, with the same rounding.
                memory = context.get_discrete_state(self.memory_state).CopyToVector().tolist()
                output, memory = self.law.step(
                    self.estimate_port.Eval(context).tolist(),
                    self.command_port.Eval(context).tolist(), memory[: self.law.memory_size])
                discrete_state.set_value(self.output_state, as_array(output))
                if self.law.memory_size:
                    discrete_state.set_value(self.memory_state, as_array(memory))

        Impl.__doc__ = f"""{name}: see the law's docstring.

        .. pydrake_system::

            name: {name}
            input_ports:
            - estimate
            - command
            output_ports:
            - <law.output_name>
        """
        return Impl

    return template
