"""The terrain kinds drop, stairs and rough: their blocks against the description's
arithmetic, the same boxes in both engines, the surface Drake's geometry query finds, a
seeded rough ground that repeats, the robot's start on the ground under it, bad input
refused, and short runs of the built-in scenarios."""

import math
import re
import subprocess
import sys

import numpy as np
import pytest

from diablo_drake.config import load_config
from diablo_drake.model import robot
from diablo_drake.model.terrain import (
    ACROSS_WIDTH_M,
    DropTerrain,
    RoughTerrain,
    StairsTerrain,
    TerrainConfig,
    blocks_height,
    terrain_blocks,
    terrain_boxes,
)
from diablo_drake.params import Geometry
from diablo_drake.scenarios import metrics as mx
from diablo_drake.yaml_io import ConfigError

G = Geometry()
Y_TRACK = G.half_track_m


def _stairs(direction, count=3, rise=0.05, run=0.30, start=1.0, landing=2.0):
    return TerrainConfig(kind="stairs", stairs=StairsTerrain(
        direction=direction, count=count, rise_m=rise, run_m=run, start_x_m=start,
        landing_m=landing))


def _analytic_top(terrain, x):
    """The ground's height at x on the robot's path, from the description alone."""
    if terrain.kind == "drop":
        d = terrain.drop
        return d.height_m if d.back_x_m <= x <= d.edge_x_m else 0.0
    s = terrain.stairs
    k = math.floor((x - s.start_x_m) / s.run_m)  # treads past the first edge
    if s.direction == "up":
        if x < s.start_x_m or x > s.start_x_m + (s.count - 1) * s.run_m + s.landing_m:
            return 0.0
        return min(k + 1, s.count) * s.rise_m
    if x < s.start_x_m - s.landing_m:
        return 0.0
    return max(s.count - max(k + 1, 0), 0) * s.rise_m


TERRAINS = {
    "drop": TerrainConfig(kind="drop", drop=DropTerrain(height_m=0.08, edge_x_m=1.5,
                                                        back_x_m=-2.0)),
    "stairs_up": _stairs("up"),
    "stairs_down": _stairs("down"),
}
# points on the path, none on an edge (an edge belongs to either side)
XS = np.array([-1.5, -0.3, 0.0, 0.9, 1.1, 1.2, 1.45, 1.55, 1.75, 1.95, 2.5, 3.5, 3.7, 5.0])


@pytest.mark.parametrize("name", list(TERRAINS))
def test_blocks_give_the_described_heights(name):
    terrain = TERRAINS[name]
    for x in XS:
        expected = _analytic_top(terrain, x)
        for y in (Y_TRACK, -Y_TRACK):
            assert float(mx.terrain_height(terrain, G, x, y)) == pytest.approx(expected,
                                                                             abs=1e-12), x
    # beyond the blocks' width the ground is flat
    assert float(mx.terrain_height(terrain, G, 1.2, 0.75 * ACROSS_WIDTH_M)) == 0.0


def test_boxes_are_the_blocks():
    for terrain in TERRAINS.values():
        blocks = terrain_blocks(terrain)
        boxes = terrain_boxes(terrain)
        assert len(boxes) == len(blocks)
        for b, (name, X, size) in zip(blocks, boxes, strict=True):
            assert name == b.name
            np.testing.assert_allclose(X.translation(), [(b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2,
                                                         b.top / 2], atol=1e-15)
            np.testing.assert_allclose(size, [b.x1 - b.x0, b.y1 - b.y0, b.top], atol=1e-15)
            np.testing.assert_allclose(X.rotation().matrix(), np.eye(3))


def test_stairs_down_are_the_stairs_up_mirrored():
    up, down = terrain_blocks(_stairs("up")), terrain_blocks(_stairs("down"))
    # going down, the tread after edge k is as high as the tread before edge k going up,
    # counted from the top: count - k rises
    assert [b.top for b in down] == pytest.approx([0.15, 0.10, 0.05])
    assert [b.top for b in up] == pytest.approx([0.05, 0.10, 0.15])
    assert [b.x0 for b in down[1:]] == pytest.approx([1.0, 1.3])
    assert down[0].x0 == pytest.approx(-1.0) and down[0].x1 == pytest.approx(1.0)
    assert up[-1].x1 - up[-1].x0 == pytest.approx(2.0)  # the top landing


def _drake_surface(terrain):
    """(signed distance to the terrain) of world points, by Drake's geometry query."""
    builder, plant, scene_graph, handles = robot.build_plant(terrain=terrain)
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(root))
    ids = set(handles.terrain_geometry_ids)

    def distance(p):
        return min(r.distance for r in query.ComputeSignedDistanceToPoint(p) if r.id_G in ids)
    return distance


@pytest.mark.parametrize("name", ["drop", "stairs_down"])
def test_drake_finds_the_surface_where_the_description_puts_it(name):
    terrain = TERRAINS[name]
    distance = _drake_surface(terrain)
    for x in (-0.3, 0.5, 1.15, 1.45, 1.9, 3.0):
        top = _analytic_top(terrain, x)
        for y in (Y_TRACK, -Y_TRACK):
            assert abs(distance([x, y, top])) < 1e-9, (x, y)
            assert distance([x, y, top + 0.01]) > 0.005, (x, y)


def test_drake_finds_the_rough_ground_and_the_ground_box_around_it():
    terrain = TerrainConfig(kind="rough", rough=RoughTerrain(seed=2, length_m=1.0))
    distance = _drake_surface(terrain)
    for b in terrain_blocks(terrain)[::5]:
        centre = [(b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2]
        assert abs(distance([*centre, b.top])) < 1e-9
    for x, y in ((0.2, 0.0), (-3000.0, 2000.0), (7000.0, -100.0)):  # the ground: z = 0
        assert abs(distance([x, y, 0.0])) < 1e-9 and distance([x, y, 0.01]) > 0.005


def _config(terrain_data: dict):
    return load_config({"terrain": terrain_data}, warn=False)


def test_both_engines_build_the_same_boxes():
    mujoco = pytest.importorskip("mujoco")
    from diablo_drake.mujoco.model import mjcf

    for data in ({"kind": "drop"}, {"kind": "stairs"}, {"kind": "rough",
                                                         "rough": {"seed": 7, "length_m": 2.0}}):
        config = _config(data)
        model = mujoco.MjModel.from_xml_string(mjcf(config))
        _, plant, scene_graph, handles = robot.build_plant(terrain=config.terrain)
        inspector = scene_graph.model_inspector()
        drake = {inspector.GetName(g): g for g in handles.terrain_geometry_ids}
        blocks = terrain_blocks(config.terrain)
        assert blocks
        for b in blocks:
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, b.name)
            assert gid >= 0, b.name
            centre = [(b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2, b.top / 2]
            half = [(b.x1 - b.x0) / 2, (b.y1 - b.y0) / 2, b.top / 2]
            np.testing.assert_allclose(model.geom_pos[gid], centre, atol=1e-12)
            np.testing.assert_allclose(model.geom_size[gid], half, atol=1e-12)
            shape = inspector.GetShape(drake[b.name])
            np.testing.assert_allclose(
                2 * np.array(half), [shape.width(), shape.depth(), shape.height()], atol=1e-12)
            np.testing.assert_allclose(inspector.GetPoseInFrame(drake[b.name]).translation(),
                                       centre, atol=1e-12)


def test_rough_ground_is_seeded_and_tiles_its_patch():
    rough = RoughTerrain(seed=3, height_min_m=0.002, height_max_m=0.01, footprint_min_m=0.1,
                         footprint_max_m=0.3, start_x_m=0.5, length_m=4.0, width_m=1.0)
    a = terrain_blocks(TerrainConfig(kind="rough", rough=rough))
    again = terrain_blocks(TerrainConfig(kind="rough", rough=RoughTerrain(**vars(rough))))
    other = terrain_blocks(TerrainConfig(kind="rough", rough=RoughTerrain(
        **{**vars(rough), "seed": 4})))
    assert a == again and a != other
    # the same draws from the seed, computed here: columns along x, tiles along y
    rng = np.random.default_rng(np.random.SeedSequence(3))
    first_column = rng.uniform(0.1, 0.3)
    first_tile, first_height = rng.uniform(0.1, 0.3), rng.uniform(0.002, 0.01)
    assert (a[0].x1 - a[0].x0, a[0].y1 - a[0].y0, a[0].top) == pytest.approx(
        (first_column, first_tile, first_height))
    area = sum((b.x1 - b.x0) * (b.y1 - b.y0) for b in a)
    assert area == pytest.approx(4.0 * 1.0)  # the tiles cover the patch, no overlap
    for b in a:
        assert 0.002 <= b.top <= 0.01
        for lo, hi, end in ((b.x0, b.x1, 4.5), (b.y0, b.y1, 0.5)):
            assert hi - lo <= 0.3 + 1e-12
            assert hi - lo >= 0.1 - 1e-12 or hi == pytest.approx(end)  # cut at the edge
    # the height under a point is the tile's there
    b = a[len(a) // 2]
    assert float(blocks_height(a, (b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2)) == b.top
    assert float(blocks_height(a, 0.2, 0.0)) == 0.0  # before the patch


@pytest.mark.parametrize("data,ground", [
    ({"kind": "drop", "drop": {"height_m": 0.08}}, 0.08),
    ({"kind": "stairs", "stairs": {"direction": "down", "count": 3, "rise_m": 0.05}}, 0.15),
    ({"kind": "stairs", "stairs": {"direction": "up"}}, 0.0),
    ({"kind": "rough"}, 0.0),
])
def test_the_robot_starts_on_the_ground_under_it(data, ground):
    from diablo_drake.station import initial_positions

    config = _config(data)
    assert config.terrain.start_height_m() == pytest.approx(ground)
    _, plant, _, handles = robot.build_plant(terrain=config.terrain)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, initial_positions(config, plant, handles))
    for side in robot.SIDES:
        p = plant.EvalBodyPoseInWorld(context, handles.leg(side).wheel_link).translation()
        assert p[2] - G.wheel_radius_m == pytest.approx(ground, abs=1e-12)
        assert float(mx.terrain_height(config.terrain, G, p[0], p[1])) == \
            pytest.approx(ground, abs=1e-12)


@pytest.mark.parametrize("data,match", [
    ({"kind": "stairs", "stairs": {"run_m": 0.15}},
     r"terrain.stairs.run_m=0.15: allowed range \[0.187, 10\]"),
    ({"kind": "drop", "drop": {"edge_x_m": 0.1}},
     r"terrain.drop.edge_x_m=0.1: allowed range \[0.1855, 100\]"),
    ({"kind": "drop", "drop": {"back_x_m": 0.0}},
     r"terrain.drop.back_x_m=0.0: allowed range \[-100, -0.1855\]"),
    ({"kind": "stairs", "stairs": {"direction": "down", "landing_m": 0.9}},
     r"terrain.stairs.landing_m=0.9: the top landing \(x from 0.1 to 1 m\) must hold the robot"),
    ({"kind": "stairs", "stairs": {"start_x_m": 0.0}},
     r"terrain.stairs.start_x_m=0.0: allowed range \[0.1855, 100\]"),
    ({"kind": "rough", "rough": {"start_x_m": 0.0}},
     r"terrain.rough.start_x_m=0.0: allowed range \[0.1855, 100\]"),
    ({"kind": "rough", "rough": {"height_min_m": 0.02}},
     r"terrain.rough.height_min_m=0.02: allowed \[0, height_max_m=0.01\]"),
    ({"kind": "rough", "rough": {"footprint_min_m": 0.02, "length_m": 50.0}},
     r"terrain.rough.footprint_min_m=0.02: up to 125000 boxes"),
    ({"kind": "stairs", "stairs": {"count": 0}}, r"terrain.stairs.count=0: allowed \[1, 50\]"),
])
def test_bad_terrain_is_refused_naming_field_value_and_range(data, match):
    with pytest.raises(ConfigError, match=match):
        _config(data)


def test_bad_terrain_on_the_command_line_exits_2(tmp_path):
    path = tmp_path / "short-run.yaml"
    path.write_text("terrain: {kind: stairs, stairs: {run_m: 0.1}}\n")
    done = subprocess.run([sys.executable, "-m", "diablo_drake", "simulate", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert re.search(r"terrain.stairs.run_m=0.1: allowed range \[0.187, 10\]", done.stderr)
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_campaign_gives_each_run_its_own_rough_ground():
    from diablo_drake.analysis import montecarlo

    scenario = load_config("rough-1cm", warn=False)
    for seed in (0, 5):
        d = montecarlo.draw(seed, 1.0)
        varied = scenario.replace(montecarlo.config_overrides(d, scenario))
        assert varied.terrain.kind == "rough" and varied.terrain.rough.seed == seed
        assert varied.terrain.rough.length_m == scenario.terrain.rough.length_m
    flat = load_config("balance", warn=False)
    assert "terrain" not in montecarlo.config_overrides(montecarlo.draw(1, 1.0), flat)


# --------------------------------------------------------------------------------------------
# Runs
# --------------------------------------------------------------------------------------------
def _run(name, duration=None):
    from diablo_drake.scenarios.run import run_scenario

    return run_scenario(load_config(name, warn=False), duration=duration)


def test_drop_run_lands_balanced_past_the_edge():
    """The drop's edge is at 1.5 m, reached at about 2.45 s; 3.5 s is a second after it."""
    result = _run("drop-8cm", 3.5)
    m, x = result.metrics, result.columns()["x_m"]
    assert not m["fell"] and not m["safe_mode_entered"]
    assert x[0] == pytest.approx(0.0, abs=1e-3) and x[-1] > 1.5 + 0.5
    assert m["max_abs_pendulum_rad"] < 0.5


def test_stairs_run_reaches_the_bottom_balanced():
    """The last edge is at 1.6 m, reached at about 4.0 s at 0.5 m/s; 4.8 s is past it."""
    config = load_config("stairs-down", warn=False)
    result = _run("stairs-down", 4.8)
    m, cols = result.metrics, result.columns()
    assert not m["fell"] and not m["safe_mode_entered"]
    last_edge = terrain_blocks(config.terrain)[-1].x1
    assert cols["x_m"][-1] > last_edge + G.wheel_radius_m  # the wheels on the ground
    assert float(mx.terrain_height(config.terrain, G, cols["x_m"][-1], 0.0)) == 0.0
    assert m["max_abs_pendulum_rad"] < 0.5


def test_the_mujoco_loop_runs_the_rough_ground():
    pytest.importorskip("mujoco")
    from diablo_drake.mujoco import simulate

    result = simulate("rough-1cm", duration_s=3.0)
    assert not result.metrics["fell"]
    assert result.truth["x"][-1] > 0.5  # onto the boxes (they start at 0.5 m)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["drop-8cm", "stairs-down", "rough-1cm"])
def test_stairs_and_rough_runs_keep_balance(name):
    result = _run(name)
    m = result.metrics
    assert not m["fell"] and not m["safe_mode_entered"]
    assert m["max_abs_pendulum_rad"] < 0.5
