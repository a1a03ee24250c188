"""The scenarios' commands as a C++ table (control/commands.py: make_command_source)."""

import math

import numpy as np
import pytest

from diablo_drake.config import list_scenarios, load_config
from diablo_drake.control.commands import CommandSource, command_table, make_command_source


def _outputs(source, times):
    context = source.CreateDefaultContext()
    port = source.GetOutputPort("command")
    out = []
    for t in times:
        context.SetTime(t)
        out.append(port.Eval(context).copy())
    return np.array(out)


@pytest.mark.parametrize("name", list_scenarios())
def test_the_table_is_the_python_source_at_every_tick(name):
    """At every tick of the scenario and 2 s past it, the C++ source outputs what the Python
    source computes there, bit for bit once the sign of zero is set aside (x + 0.0: a
    falling field's rate at its breakpoint is -0.0 in Python, +0.0 from the table)."""
    config = load_config(name, warn=False)
    profile, dt = config.command_profile(), config.dt_s
    source = make_command_source(profile, dt)
    times = [k * dt for k in range(int(round((config.duration_s + 2.0) / dt)) + 1)]
    expected = _outputs(CommandSource(profile), times)
    assert (_outputs(source, times) + 0.0).tobytes() == (expected + 0.0).tobytes()
    if command_table(profile, dt) is None:  # only a split wave keeps the Python source
        assert isinstance(source, CommandSource) and profile.split_amplitude_rad
    else:
        assert not isinstance(source, CommandSource)


def test_the_table_keeps_only_the_changes_and_leaves_a_wave_to_python():
    from diablo_drake.control.commands import CommandProfile

    fields = ("speed_mps", "yaw_rate_radps", "leg_length_m", "pitch_rad", "roll_rad",
              "split_rad")
    values = {f: (0.0, 0.0) for f in fields} | {"leg_length_m": (0.2, 0.2),
                                                "speed_mps": (0.0, 1.0)}
    ramp = CommandProfile(times=(0.0, 0.5), values=values)
    breaks, samples = command_table(ramp, 0.001)
    # the ramp's 500 ticks change, tick 500 is the settled command, then one hold segment
    assert len(breaks) == samples.shape[1] == 502
    assert math.isclose(breaks[500], 0.5) and breaks[-1] > breaks[-2]
    np.testing.assert_array_equal(samples[:, -1], ramp.evaluate(10.0))
    wave = CommandProfile(times=(0.0,), values={f: (v[0],) for f, v in values.items()},
                          split_amplitude_rad=0.1)
    assert command_table(wave, 0.001) is None
