"""The public law protocol: docs/custom-controller.md's controller runs as written, its tables
name every estimate and command field, the example uses the documented names only, and the
design helpers agree with the plant."""

import ast
import pydoc
import re
from pathlib import Path

import numpy as np
import pytest

import diablo_drake as dd

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "custom-controller.md"


def test_the_documented_controller_runs(capsys):
    code = re.search(r"```python\n(.*?)```", DOC.read_text(), re.S).group(1)
    from diablo_drake.controller import unregister_controller

    try:
        exec(compile(code, "docs/custom-controller.md", "exec"), {})
        assert "pitch_trim" in dd.default_controllers()
        sim = dd.DiabloSimulation(dd.load_config("balance"))
        assert sim.built.systems["pitch_trim"].law.kp == 2.0  # the record's default
    finally:
        unregister_controller("pitch_trim")
    out = capsys.readouterr().out
    assert "did not fall" in out, out


def _table(heading: str) -> list[tuple[str, ...]]:
    """The first column's names (a cell may name several) and units of the table under
    ``heading``."""
    lines = DOC.read_text().split(heading, 1)[1].splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("|"))
    end = next((k for k in range(start, len(lines)) if not lines[k].startswith("|")),
               len(lines))
    rows = []
    for line in lines[start:end]:
        if line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            for name in re.findall(r"`(\w+)`", cells[0]):
                rows.append((name, cells[1]))
    return rows


@pytest.mark.parametrize("heading, layout", [("### `ESTIMATE`", dd.ESTIMATE),
                                             ("### `COMMAND`", dd.COMMAND)])
def test_every_field_is_documented_with_its_unit(heading, layout):
    rows = _table(heading)
    assert [name for name, _ in rows] == layout.names
    for name, unit in rows:  # every field has a unit; every rate is one per second
        assert unit, name
        if "_rate" in name:
            assert unit.endswith("/s"), (name, unit)


def test_every_drive_target_is_documented():
    from diablo_drake.control.mixer import TARGETS

    assert [name for name, _ in _table("| target | unit | positive |")] == list(TARGETS)


def test_help_points_at_the_public_protocol():
    text = pydoc.render_doc(dd.ControllerSpec, renderer=pydoc.plaintext)
    for internal in ("held_controller_system", "diablo_drake.systems", "diablo_drake.params"):
        assert internal not in text
    assert "ControlLaw" in text and "custom-controller.md" in text and "drives" in text


def test_the_example_imports_documented_names_only():
    tree = ast.parse((ROOT / "examples" / "custom_controller.py").read_text())
    ours = [node for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
            and node.module.startswith("diablo_drake")]
    assert {node.module for node in ours} == {"diablo_drake", "diablo_drake.control"}
    names = {a.name for node in ours for a in node.names}
    documented = DOC.read_text()
    missing = [name for name in names if not re.search(rf"`[^`]*\b{name}\b", documented)]
    assert not missing


def test_a_subclass_gets_its_sizes_from_its_fields():
    class Law(dd.ControlLaw):
        dt_s = 0.001
        output_fields = ("a", "b")
        memory_fields = ("m",)

    law = Law()
    assert (law.output_size, law.memory_size) == (2, 1)
    with pytest.raises(NotImplementedError, match=r"Law\.step"):
        law.step([], [], [0.0])
    from diablo_drake.controller import LawController

    LawController(law)  # the held system takes it (its sizes and fields agree)


def test_the_trim_puts_the_centre_of_mass_over_the_wheels():
    """balance_design's trim, set on the 3D plant (rods at theta, head level): the whole
    robot's centre of mass is over the wheels' axle (to 1 mm: the 2D model lumps the
    links), by the plant's own functions; the schedules agree with the exact design."""
    from diablo_drake.model import lumped, robot

    config = dd.load_config("balance")
    gains = dd.balance_design(config, 0.20)
    assert gains.K.shape == (2, 8) and np.all(np.abs(gains.eigenvalues) < 1.0)
    _, plant, _, handles, root = lumped._plant()
    context = plant.GetMyMutableContextFromRoot(root)
    robot.standing_state(plant, context, handles, leg_length_m=0.20,
                         pendulum_rad=gains.theta_trim_rad)
    com = plant.CalcCenterOfMassPositionInWorld(context)
    wheels = [plant.EvalBodyPoseInWorld(context, handles.leg(s).wheel_link).translation()
              for s in robot.SIDES]
    assert abs(com[0] - 0.5 * (wheels[0][0] + wheels[1][0])) < 1e-3
    # the schedules agree with the exact design at the same leg length (fit error)
    theta, tau_H = dd.balance_trim(config, 0.20)
    assert theta == pytest.approx(gains.theta_trim_rad, abs=1e-4)
    assert tau_H == pytest.approx(gains.tau_H_trim_nm, rel=1e-3)
    K = dd.balance_gains(config, 0.20)
    assert np.abs(K - gains.K).max() < 1e-3 * np.abs(gains.K).max()
    assert dd.robot_geometry().wheel_radius_m == pytest.approx(0.0935)


def test_balance_design_refuses_a_leg_outside_the_range():
    with pytest.raises(dd.InputError, match="leg_length_m=0.5"):
        dd.balance_design(dd.load_config("balance"), 0.5)
