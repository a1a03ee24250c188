"""A property of the config tree, over random trees drawn from the fields' own declarations
(:mod:`diablo_drake.fields`: ranges, choices, lengths, fields set together) and the tree's
rules (a stabilising balance design, a terrain clear of the robot, a reflex crouch of at
least a tick): every drawn tree loads (none is refused) and simulates 0.2 s without a
Python exception (a fall is fine); a tree with one field made wrong is refused with one
ConfigError line, exit code 2. The modes' numbers, the motor's and the balance weights are
also drawn as groups, with mode requests, so that each is drawn and run. Bounded: a few
dozen examples, well under a minute."""

import contextlib
import io
import math
import re
import tempfile
import typing
import warnings
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from diablo_drake.cli import main
from diablo_drake.config import DiabloConfig, ScenarioWarning, load_config, schema_fields
from diablo_drake.diagram import LOG_PERIOD_S
from diablo_drake.fields import Ref, is_record, spec_of
from diablo_drake.hardware.faults import GENERIC_SENSOR_KINDS
from diablo_drake.hardware.registry import default_sensors
from diablo_drake.model.terrain import MAX_ROUGH_BOXES, ROBOT_HALF_LENGTH_M
from diablo_drake.simulation import DiabloSimulation
from diablo_drake.yaml_io import ConfigError

DEFAULT = DiabloConfig()
SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])
#: Lists of records drawn by hand below (their items' fields depend on each other).
RECORD_LISTS = ("commands", "pushes", "faults")
#: The balance weights: each entry in range is not enough, the design must stabilise
#: (DiabloConfig.check_rules solves it). Drawn log-uniformly within 100x of Bryson's-rule
#: defaults, a box whose 2**10 corners all stabilise at every dt_s and leg length.
WEIGHTS = ("controllers.balance.Q_diag", "controllers.balance.R_diag")


def _leaf(name, f):
    return not name.startswith(RECORD_LISTS) and not _is_record(f)


def _is_record(f) -> bool:
    t = f.type
    args = [a for a in typing.get_args(t) if a is not type(None)]
    if args and typing.get_origin(t) is not list:
        t = args[0]
    if typing.get_origin(t) is list and is_record(typing.get_args(t)[0]):
        return True
    return is_record(t)


LEAVES = [(name, f) for name, f in schema_fields() if _leaf(name, f)]
FIELDS = dict(schema_fields())


def _get(tree: dict, dotted: str):
    """The value at ``dotted`` in the drawn tree, else the default config's."""
    node = tree
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            break
        node = node[part]
    else:
        return node
    value = DEFAULT
    for part in dotted.split("."):
        value = getattr(value, part)
    return value


def _set(tree: dict, dotted: str, value) -> None:
    *parents, leaf = dotted.split(".")
    node = tree
    for part in parents:
        node = node.setdefault(part, {})
    node[leaf] = value


def _bounds(name: str, tree: dict) -> tuple[float, float]:
    """The field's range in this tree (its Ref ends read from the tree), open ends pulled
    in a little and an infinite end replaced by a finite one."""
    declared = spec_of(FIELDS[name])
    parent = name.rsplit(".", 1)[0] if "." in name else ""

    def end(value, missing):
        if value is None:
            return missing
        if isinstance(value, Ref):
            path = f"{parent}.{value.path}" if value.sibling and parent else value.path
            return value.scale * float(_get(tree, path.replace("[]", ""))) + value.offset
        return float(value)

    lo, hi = end(declared.lo, -1e3), end(declared.hi, 1e3)
    lo, hi = max(lo, -1e3), min(hi, lo + 1e3 if math.isfinite(lo) else 1e3)
    eps = 1e-6 * max(1.0, hi - lo)
    return (lo + (eps if declared.lo_open else 0.0), hi - (eps if declared.hi_open else 0.0))


def _refs(name: str) -> bool:
    declared = spec_of(FIELDS[name])
    return declared is not None and (isinstance(declared.lo, Ref) or isinstance(declared.hi, Ref))


def _realise(name: str, u, tree: dict):
    """The value at fraction(s) ``u`` of the field's declared range in ``tree``."""
    f = FIELDS[name]
    declared = spec_of(f)
    default = getattr(DEFAULT_BY_NAME[name][0], f.name) if name in DEFAULT_BY_NAME else None
    if declared is None or (declared.lo is None and declared.hi is None):
        if isinstance(default, bool) or default is None or isinstance(default, str):
            return default
        if isinstance(default, list):
            return [d * (0.5 + 1.5 * x) for d, x in zip(default, u, strict=False)]
        return type(default)(default * (0.5 + 1.5 * u[0])) if default else u[0]
    if name in WEIGHTS:
        return [d * 10.0 ** (4.0 * x - 2.0) for d, x in zip(default, u, strict=False)]
    lo, hi = _bounds(name, tree)
    if declared.integer:
        lo_i, hi_i = math.ceil(lo), math.floor(hi)
        base = max(int(default or 0), 1)
        lo_i, hi_i = max(lo_i, base // 2), max(min(hi_i, base * 2), max(lo_i, base // 2))
        return int(lo_i + round(u[0] * (hi_i - lo_i)))
    if declared.size is not None:
        return [lo + x * (hi - lo) for x in u[:declared.size]]
    return lo + u[0] * (hi - lo)


def _owners():
    """dotted name -> (the default record holding the field, the field)."""
    out = {}
    for name, f in schema_fields():
        parent = name.rsplit(".", 1)[0] if "." in name else ""
        if "[]" in name:
            continue
        record = DEFAULT
        for part in [p for p in parent.split(".") if p]:
            record = getattr(record, part) if record is not None else None
        if record is not None:
            out[name] = (record, f)
    return out


DEFAULT_BY_NAME = _owners()


def _dependants() -> dict[str, list[str]]:
    """dotted name -> the leaves whose range ends read it (a Ref)."""
    out: dict[str, list[str]] = {}
    for name, f in LEAVES:
        declared = spec_of(f)
        parent = name.rsplit(".", 1)[0] if "." in name else ""
        for end in (declared.lo, declared.hi) if declared is not None else ():
            if isinstance(end, Ref):
                path = f"{parent}.{end.path}" if end.sibling and parent else end.path
                out.setdefault(path, []).append(name)
    return out


DEPENDANTS = _dependants()
UNIT = st.lists(st.floats(0.0, 1.0), min_size=8, max_size=8)


def _strategy(name: str):
    """What to draw for a leaf: a choice, a bool, null (optional) or fractions of its range."""
    f = FIELDS[name]
    declared = spec_of(f)
    optional = type(None) in typing.get_args(f.type)
    if declared is not None and declared.choices is not None:
        return st.sampled_from(list(declared.choices))
    if f.type is bool:
        return st.booleans()
    if f.type is str:
        return st.just("drawn")
    drawn = UNIT.map(lambda u: ("u", u))
    return st.one_of(st.just(None), drawn) if optional else drawn


def _obey_rules(tree: dict) -> None:
    """The tree's rules across records, which no single field's range says: a step or a
    slope clear of the robot at the start (TerrainConfig.check_rules), the reflex's crouch
    and the gyro bias's time constant at least one controller tick, the initial mode
    fitting the pose (DiabloConfig.check_rules)."""
    terrain = tree.get("terrain", {})
    if _get(tree, "terrain.kind") != "flat":
        start = float(_get(tree, "terrain.start_x_m"))
        if start < ROBOT_HALF_LENGTH_M:  # moved ahead of the robot (a block behind it is
            terrain["start_x_m"] = min(100.0, ROBOT_HALF_LENGTH_M + abs(start))  # rare)
            tree["terrain"] = terrain
    # a stairs section's top landing holds the robot going down; a rough patch's tiling
    # stays within its box count (StairsTerrain, RoughTerrain.check_rules)
    if _get(tree, "terrain.stairs.direction") == "down":
        need = float(_get(tree, "terrain.stairs.start_x_m")) + ROBOT_HALF_LENGTH_M + 1e-3
        if float(_get(tree, "terrain.stairs.landing_m")) < need:
            _set(tree, "terrain.stairs.landing_m", need)
    length, width = (float(_get(tree, f"terrain.rough.{k}")) for k in ("length_m", "width_m"))
    smallest = float(_get(tree, "terrain.rough.footprint_min_m"))
    if math.ceil(length / smallest) * math.ceil(width / smallest) > MAX_ROUGH_BOXES:
        _set(tree, "terrain.rough.length_m", 1.0)
        _set(tree, "terrain.rough.width_m", 1.0)
        _set(tree, "terrain.rough.footprint_min_m",
             min(0.1, float(_get(tree, "terrain.rough.footprint_max_m"))))
    dt = float(_get(tree, "controllers.balance.dt_s"))
    if float(_get(tree, "modes.step_reflex.crouch_s")) < dt:
        _set(tree, "modes.step_reflex.crouch_s", dt)
    if 0.0 < float(_get(tree, "estimator.gyro_bias_time_constant_s")) < dt:  # off or >= dt
        _set(tree, "estimator.gyro_bias_time_constant_s", dt)
    # the initial mode fits the pose (DiabloConfig.check_rules): else the pose's own mode
    crawl = _get(tree, "initial.pose") == "crawl"
    fitting = ("balance", "crawl") if crawl else ("balance", "sit_down")
    if tree.get("modes", {}) is not None and _get(tree, "modes.initial_mode") not in fitting:
        _set(tree, "modes.initial_mode", "crawl" if crawl else "balance")


@st.composite
def trees(draw, among=None):
    """A random valid tree: a few leaf fields (of ``among``, a list of dotted names: else
    of all), some breakpoints, pushes and faults."""
    tree = {"duration_s": 0.2}
    names = among or [n for n, _ in LEAVES if n != "duration_s"]
    chosen = draw(st.lists(st.sampled_from(names), min_size=1 if among else 0,
                           max_size=6, unique=True))
    for name in chosen:  # what reads a drawn field's value is drawn in its new range
        chosen += [d for d in DEPENDANTS.get(name, ()) if d not in chosen]
    for name in list(chosen):  # a field set together with another: draw both
        partner = spec_of(FIELDS[name]) and spec_of(FIELDS[name]).together
        if partner:
            other = name.rsplit(".", 1)[0] + "." + partner
            if other not in chosen:
                chosen.append(other)
    drawn = {name: draw(_strategy(name)) for name in chosen}
    partnered = {}
    for name in chosen:  # partners are both null or both set
        partner = spec_of(FIELDS[name]) and spec_of(FIELDS[name]).together
        if partner:
            other = name.rsplit(".", 1)[0] + "." + partner
            key = tuple(sorted((name, other)))
            partnered.setdefault(key, drawn[name] is None)
            if partnered[key]:
                drawn[name] = None
            elif drawn[name] is None:
                drawn[name] = ("u", [0.5] * 8)
    # fields with ranges read off other fields last, after what they read
    order = sorted(chosen, key=lambda n: (_refs(n), n))
    for _ in range(2):
        for name in order:
            value = drawn[name]
            if isinstance(value, tuple):
                value = _realise(name, value[1], tree)
            _set(tree, name, value)
    commands = []
    # on the controller's 1 ms grid, and at least 1 ms apart (the breakpoints' rule)
    times = sorted({round(t, 3) for t in draw(st.lists(st.floats(0.001, 0.3), max_size=3))})
    fields = ("speed_mps", "yaw_rate_radps", "leg_length_m", "pitch_rad", "roll_rad",
              "split_rad", "mode")
    for t in [0.0, *times]:
        point = {"t": t}
        for field in draw(st.lists(st.sampled_from(fields), max_size=2, unique=True)):
            name = f"commands[].{field}"
            value = draw(_strategy(name))
            point[field] = _realise(name, value[1], tree) if isinstance(value, tuple) else value
        commands.append(point)
    if len(commands) > 1 or draw(st.booleans()):
        tree["commands"] = commands
    if draw(st.booleans()):
        tree["pushes"] = [{"t": draw(st.floats(0.0, 0.2)), "duration_s": 0.05,
                           "force_n": draw(st.lists(st.floats(-150, 150), min_size=3,
                                                    max_size=3))}]
    if draw(st.booleans()):
        kind = draw(st.sampled_from(list(spec_of(FIELDS["faults[].kind"]).choices)))
        fault = {"kind": kind, "t": draw(st.floats(0.0, 0.2)), "duration_s": 0.05}
        if kind == "motor_weak":
            fault["fraction"] = draw(st.floats(0.0, 1.0))
        if kind in GENERIC_SENSOR_KINDS:  # on any registered sensor: the default ones here
            fault["sensor"] = draw(st.sampled_from(list(default_sensors())))
        tree["faults"] = [fault]
    _obey_rules(tree)
    return tree


BAD_VALUES = st.sampled_from(["x", [1.0, "y"], {"k": 1}, float("nan"), float("inf"),
                              True, 10**400])
NUMBERS = [(n, f) for n, f in LEAVES if f.type in (float, float | None)]


@st.composite
def invalid_trees(draw):
    """A valid tree with one field made wrong: a wrong type, not finite, out of its
    declared range, or an unknown key."""
    tree = draw(trees())
    how = draw(st.sampled_from(["type", "range", "unknown"]))
    name, f = draw(st.sampled_from(NUMBERS if how == "range" else LEAVES))
    declared = spec_of(f)
    if how == "unknown":
        _set(tree, name.rsplit(".", 1)[0] + ".no_such_key" if "." in name else "no_such_key",
             1.0)
    elif how == "range" and declared is not None and declared.hi is not None \
            and not isinstance(declared.hi, Ref):
        _set(tree, name, draw(st.sampled_from([float(declared.hi) + 1.0
                                               + abs(float(declared.hi)), 1e300])))
    else:
        bad = draw(BAD_VALUES)
        if f.type in (str, str | None) and isinstance(bad, str):
            bad = 3.5
        if f.type is bool and bad is True:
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
def test_a_drawn_tree_loads_and_runs(tree):
    _loads_and_runs(tree)


#: Groups drawn apart (a few of their fields at a time), so that each is drawn and run: the
#: modes' numbers (with a mode requested, so that their timings act), the motor's and the
#: balance design's weights and period.
GROUPS = {
    "modes": [n for n, _ in LEAVES if n.startswith("modes.")],
    "motor": [n for n, _ in LEAVES if n.startswith("robot.motor.")],
    "balance": [*WEIGHTS, "controllers.balance.dt_s"],
}


@st.composite
def group_trees(draw, group: str):
    tree = draw(trees(GROUPS[group]))
    if group == "modes":
        request = draw(st.sampled_from(["jump", "sit_down", "crawl"]))
        tree["commands"] = [{"t": 0.0}, {"t": 0.01, "mode": request}]
    return tree


@pytest.mark.parametrize("group", list(GROUPS))
@settings(max_examples=4, **SETTINGS)
@given(data=st.data())
def test_a_tree_drawn_in_a_group_loads_and_runs(group, data):
    _loads_and_runs(data.draw(group_trees(group)))


def test_the_groups_draw_every_number_from_its_range():
    """Each number of the modes and the motor declares both ends of its range (drawn from
    it); the weights are drawn as WEIGHTS says."""
    for group in ("modes", "motor"):
        numbers = [n for n in GROUPS[group] if FIELDS[n].type in (float, int)]
        assert len(numbers) >= (30 if group == "modes" else 10), numbers
        for name in numbers:
            declared = spec_of(FIELDS[name])
            assert declared is not None and declared.lo is not None \
                and declared.hi is not None, name
    assert all(name in FIELDS for name in GROUPS["balance"])


def _loads_and_runs(tree):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScenarioWarning)
        config = load_config(tree)  # a tree drawn from the declarations is never refused
    # 0.2 s, or about 200 controller ticks if fewer, in whole log samples (the loggers'
    # 5 ms, what simulated_s reads) and at least two: 0.2 s at the shortest period, 0.1 ms,
    # is 2000 ticks, too long for the suite
    ticks = math.floor(200 * config.dt_s / LOG_PERIOD_S + 1e-9)
    duration = max(2, min(round(0.2 / LOG_PERIOD_S), ticks)) * LOG_PERIOD_S
    result = DiabloSimulation(config).run(duration)  # no Python exception; a fall is fine
    m = result.metrics
    if m["fell"]:
        assert m["fell_reason"], m  # a fall names its cause
    else:
        assert m["simulated_s"] == pytest.approx(duration, abs=1e-9), m  # the whole run


@settings(max_examples=200, **SETTINGS)
@given(trees())
def test_drawn_trees_are_valid(tree):
    """Many more trees than are simulated: each loads."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScenarioWarning)
        load_config(tree)


@settings(max_examples=30, **SETTINGS)
@given(invalid_trees())
def test_an_invalid_tree_is_one_line_exit_2(tree):
    code, lines = _exit_code_and_stderr(tree)
    assert code == 2 and len(lines) == 1, (tree, lines)
    assert lines[0].startswith("diablo-drake simulate: error:") and len(lines[0]) < 600


def test_a_refused_field_is_refused_by_the_property_drawing():
    """The drawing is not vacuous: a value just past a declared end is refused."""
    with pytest.raises(ConfigError, match=r"payload_kg=100.5: allowed range \[0, 100\]"):
        load_config({"payload_kg": 100.5})
    # the drawing's ends are the loader's: each end loads, a step past it is refused
    for name in ("payload_kg", "supervisor.min_clearance_m"):  # closed ends, no dependants
        for end, past in zip(_bounds(name, {}), (-1e-3, 1e-3), strict=True):
            tree = {}
            _set(tree, name, end)
            load_config(tree, warn=False)
            _set(tree, name, end + past)
            with pytest.raises(ConfigError, match=re.escape(name)):
                load_config(tree, warn=False)


def test_the_generators_cover_the_schema():
    assert len(LEAVES) > 80
    assert _refs("initial.leg_length_m")  # its range is the balance design's
    assert math.isclose(_bounds("split_wave.frequency_hz", {})[1], 50.0)
