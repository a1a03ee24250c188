"""A property of the config tree (issue 13), over random trees drawn from its schema
(``schema_rows`` and the ``ALLOWED`` ranges): a tree either loads and simulates 0.2 s without
a Python exception (a fall is fine), or is refused with one ConfigError line, exit code 2.
Bounded: a few dozen examples, well under a minute."""

import contextlib
import io
import math
import re
import tempfile
import warnings
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from diablo_drake.cli import main
from diablo_drake.config import ALLOWED, ScenarioWarning, load_config, schema_rows
from diablo_drake.diagram import LOG_PERIOD_S
from diablo_drake.simulation import DiabloSimulation
from diablo_drake.yaml_io import ConfigError

LEAVES = [(name, type_name, default) for name, type_name, default in schema_rows()
          if default and not type_name[0].isupper() and not type_name.startswith("list of C")
          and not type_name.startswith(("list of Push", "list of Fault"))]
_RANGE = re.compile(r"^([\[(])(-?[\d.e+]+), (-?[\d.e+]+)([\])])")
SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])


def _range(name):
    """(lo, hi) of a field's ALLOWED text, or None."""
    m = _RANGE.match(ALLOWED.get(name, ""))
    if m is None:
        return (0.0, 10.0) if ALLOWED.get(name, "").startswith(">= 0") else None
    lo, hi = float(m.group(2)), float(m.group(3))
    eps = 1e-6 * max(1.0, hi - lo)
    return lo + (eps if m.group(1) == "(" else 0.0), hi - (eps if m.group(4) == ")" else 0.0)


def _choices(name):
    text = ALLOWED.get(name, "")
    words = [w.strip() for w in text.split(",")]
    return words if words and all(re.fullmatch(r"[a-z_]+", w) for w in words) else None


def _value(name, type_name, default):
    """A value of the field: in its ALLOWED range, or near its default."""
    base = eval(default)  # the schema's repr of the default: numbers, lists, None, strings
    scalar = type_name.split(" or ")[0]
    if scalar == "bool":
        return st.booleans()
    if scalar == "str":
        choices = _choices(name)
        return st.sampled_from(choices) if choices else st.just(base or "x")
    if scalar == "int":
        return st.integers(max(0, int(base) // 2), max(1, int(base) * 2))
    if scalar.startswith("list of"):
        if base is None:
            return st.none()
        return st.lists(st.floats(0.5, 1.5), min_size=len(base), max_size=len(base)).map(
            lambda xs, base=base: [b * x for b, x in zip(base, xs, strict=True)])
    rng = _range(name)
    if rng is not None:
        return st.floats(*rng)
    if base is None:
        return st.none()
    return st.floats(0.5, 2.0).map(lambda x, base=base: base * x)


def _set(tree, dotted, value):
    *parents, leaf = dotted.split(".")
    node = tree
    for part in parents:
        node = node.setdefault(part, {})
    node[leaf] = value


@st.composite
def trees(draw):
    """A random tree: a few leaf fields, some breakpoints, pushes and faults."""
    tree = {"duration_s": 0.2}
    for name, type_name, default in draw(st.lists(st.sampled_from(LEAVES), max_size=6,
                                                  unique=True)):
        if "[]" not in name and name != "duration_s":
            _set(tree, name, draw(_value(name, type_name, default)))
    times = sorted(draw(st.lists(st.floats(0.001, 0.3), max_size=3, unique=True)))
    fields = ("speed_mps", "yaw_rate_radps", "leg_length_m", "pitch_rad", "roll_rad",
              "split_rad", "mode")
    commands = []
    for t in [0.0, *times]:
        point = {"t": round(t, 3)}
        for field in draw(st.lists(st.sampled_from(fields), max_size=2, unique=True)):
            name = f"commands[].{field}"
            point[field] = draw(st.sampled_from(_choices(name)) if field == "mode"
                                else st.floats(*_range(name)))
        commands.append(point)
    if len(commands) > 1 or draw(st.booleans()):
        tree["commands"] = commands
    if draw(st.booleans()):
        tree["pushes"] = [{"t": draw(st.floats(0.0, 0.2)), "duration_s": 0.05,
                           "force_n": draw(st.lists(st.floats(-150, 150), min_size=3,
                                                    max_size=3))}]
    if draw(st.booleans()):
        kind = draw(st.sampled_from(_choices("faults[].kind")))
        fault = {"kind": kind, "t": draw(st.floats(0.0, 0.2)), "duration_s": 0.05}
        if kind == "motor_weak":
            fault["fraction"] = draw(st.floats(0.0, 1.0))
        tree["faults"] = [fault]
    return tree


BAD_VALUES = st.sampled_from(["x", [1.0, "y"], {"k": 1}, float("nan"), float("inf"),
                              True, 10**400])


@st.composite
def invalid_trees(draw):
    """A tree with one field made wrong: a wrong type, not finite, out of range, or an
    unknown key."""
    tree = draw(trees())
    name, type_name, default = draw(st.sampled_from(LEAVES))
    name = name.replace("[]", "")
    if "commands" in name or "pushes" in name or "faults" in name:
        name = "payload_kg"
    how = draw(st.sampled_from(["type", "range", "unknown"]))
    rng = _range(name)
    if how == "unknown":
        _set(tree, name.rsplit(".", 1)[0] + ".no_such_key" if "." in name else "no_such_key",
             1.0)
    elif how == "range" and rng is not None and type_name.startswith("float"):
        lo, hi = rng
        _set(tree, name, draw(st.sampled_from([hi + 1.0 + abs(hi), 1e300]
                                              + ([lo - 1.0 - abs(lo)] if lo > -1e9 else []))))
    else:
        bad = draw(BAD_VALUES)
        if type_name.startswith("str") and isinstance(bad, str):
            bad = 3.5
        if type_name.startswith("bool") and bad is True:
            bad = "x"
        _set(tree, name, bad)
    return tree


def _exit_code_and_stderr(tree):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tree.yaml"
        path.write_text(yaml.safe_dump(tree))
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(["simulate", str(path), "--duration", "0.01", "--quiet"])
    return code, [line for line in err.getvalue().splitlines() if "warning:" not in line]


@settings(max_examples=30, **SETTINGS)
@given(trees())
def test_a_tree_loads_and_runs_or_is_one_line(tree):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ScenarioWarning)
            config = load_config(tree)
    except ConfigError as err:
        assert "\n" not in str(err) and len(str(err)) < 600, str(err)
        return
    # 0.2 s, or 200 controller ticks if fewer but at least two log samples (the loggers'
    # 5 ms, what simulated_s reads): a drawn period of 1e-6 s is valid input, and 0.2 s of
    # it (200 000 ticks) took over two minutes of the suite
    duration = max(2 * LOG_PERIOD_S, min(0.2, 200 * config.dt_s))
    result = DiabloSimulation(config).run(duration)  # no Python exception; a fall is fine
    m = result.metrics
    if m["fell"]:
        assert m["fell_reason"], m  # a fall names its cause
    else:
        assert m["simulated_s"] == pytest.approx(duration, abs=1e-9), m  # the whole run


@settings(max_examples=30, **SETTINGS)
@given(invalid_trees())
def test_an_invalid_tree_is_one_line_exit_2(tree):
    code, lines = _exit_code_and_stderr(tree)
    assert code == 2 and len(lines) == 1, (tree, lines)
    assert lines[0].startswith("diablo-drake simulate: error:") and len(lines[0]) < 600


def test_the_generators_cover_the_schema():
    assert len(LEAVES) > 80
    assert _range("initial.leg_length_m") is None  # its range is text naming the design
    assert _range("payload_kg") == (0.0, 100.0)
    assert math.isclose(_range("split_wave.frequency_hz")[1], 50.0)
