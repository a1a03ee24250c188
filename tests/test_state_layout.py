"""State layouts are declared by the systems that hold them (systems.StateGroup): the
closed-loop analysis names every state from those declarations, with no table of its own.
"""

import dataclasses as dc
from typing import ClassVar

import numpy as np
import pytest

from diablo_drake.analysis import closed_loop as cl
from diablo_drake.analysis import linearization
from diablo_drake.control.height import HeightController, HeightLaw
from diablo_drake.control.split import SplitAngleController, SplitLaw
from diablo_drake.control.yaw import YawController, YawLaw
from diablo_drake.signals import ESTIMATE
from diablo_drake.systems import Coordinate, SidePair, StateGroup, declared_state_groups

LEG = 0.20
LEAK_PER_S = 2.0


@dc.dataclass(frozen=True)
class LeakyPitchLaw:
    """A dummy controller with memory: a leaky integral of the estimated pitch, output as
    it is. It drives nothing (no mixer input)."""

    dt_s: float = 0.001
    leak_per_s: float = LEAK_PER_S
    output_name: str = "pitch_leak"
    output_size: int = 1
    memory_size: int = 1
    output_fields: ClassVar[tuple[str, ...]] = ("level",)
    memory_fields: ClassVar[tuple[str, ...]] = ("pitch_integral",)
    # "level" is left out on purpose: an undeclared entry is its own coordinate.
    coordinates: ClassVar[dict] = {"pitch_integral": Coordinate("leaky pitch integral", 1)}

    def step(self, estimate, command, memory):
        m = (1.0 - self.leak_per_s * self.dt_s) * memory[0] \
            + self.dt_s * estimate[ESTIMATE["pitch"]]
        return [m], [m]


def test_memoryless_laws_hold_no_memory_group():
    for system in (HeightController(HeightLaw(carried_mass=13.5)),
                   SplitAngleController(SplitLaw())):
        assert system.num_discrete_state_groups() == 1
        assert [g.label for g in declared_state_groups(system).values()] == ["out"]
        context = system.CreateDefaultContext()
        for k in range(system.num_input_ports()):
            system.get_input_port(k).FixValue(context, np.zeros(system.get_input_port(k).size()))
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    yaw = YawController(YawLaw(gain=(1.0, 0.0, 0.1, 0.0)))
    groups = declared_state_groups(yaw)
    assert groups[int(yaw.output_state)].fields == ("dtau",)
    assert groups[int(yaw.memory_state)].fields == ("yaw_d",)


def test_declarations_are_checked():
    with pytest.raises(ValueError, match="not a field"):
        StateGroup("out", ("a",), {"b": Coordinate("b")})
    with pytest.raises(ValueError, match="keyed by two of its fields"):
        StateGroup("out", ("a_left", "a_right"), {"a": SidePair("a")})
    with pytest.raises(ValueError, match="memory_fields"):
        YawController(dc.replace(LeakyPitchLaw(), memory_size=2))


def test_an_undeclared_held_system_is_named():
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, ZeroOrderHold

    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.zeros(2)))
    hold = builder.AddNamedSystem("mystery_hold", ZeroOrderHold(0.001, 2))
    builder.Connect(source.get_output_port(), hold.get_input_port())
    with pytest.raises(cl.ClosedLoopError, match="mystery_hold.*declares no state_groups"):
        linearization.state_layout(builder.Build())


def test_an_added_controller_is_labelled_from_its_declaration():
    """A dummy controller registered next to the five (diablo_drake.controller's
    ``controllers=``) is linearised with the rest: every state has a name, the dummy's from
    its law's fields, and its integrator mode is labelled by its declared group."""
    from diablo_drake.controller import ControllerSpec, default_controllers

    specs = dict(default_controllers(),
                 pitch_leak=ControllerSpec(lambda config: LeakyPitchLaw(), None))
    analysis = cl.linearize_config(cl.standing_config(None, LEG), controllers=specs)
    op, lin, modal = analysis.operating_point, analysis.linearization, analysis.modal
    assert all(lin.state_names)
    assert len(set(lin.state_names)) == len(lin.state_names)
    assert {"pitch_leak.out", "pitch_leak.mem", "balance.out", "balance.mem", "yaw.mem",
            "estimator.filter", "estimator.estimate", "plant"} <= set(lin.slices)
    assert lin.state_names[lin.slices["pitch_leak.mem"]] == ["pitch_leak.mem.pitch_integral"]
    assert lin.state_names[lin.slices["pitch_leak.out"]] == ["pitch_leak.out.level"]
    # memoryless laws hold no memory group any more
    assert not {"height.mem", "roll.mem", "split.mem"} & set(lin.slices)
    coords = cl.physical_coordinates(op.built, lin)
    i = lin.index("pitch_leak.mem.pitch_integral")
    assert coords.groups[i] == "leaky pitch integral" and coords.parity[i] == 1
    assert coords.groups[lin.index("pitch_leak.out.level")] == "pitch_leak.out"
    # the dummy adds no neutral mode (16: see test_closed_loop) and one slow, stable mode
    assert len(modal.neutral) == 16
    assert modal.spectral_radius < 1.0 - cl.STABILITY_MARGIN
    leak = 1.0 - LEAK_PER_S * 1e-3
    nearest = min(modal.modes, key=lambda m: abs(m.eigenvalue - leak))
    assert abs(nearest.eigenvalue - leak) < 1e-9
    assert "leaky pitch integral" in nearest.label
