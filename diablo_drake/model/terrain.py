"""The ground: a flat half-space at z = 0 and, by :class:`TerrainConfig`, a slope under one
wheel track, a step across both, a plateau to drive off (``drop``), stairs up or down or a
seeded patchwork of low boxes (``rough``), registered on a plant's world body
(:func:`add_terrain`) from the same blocks the MuJoCo model is built of
(:func:`terrain_boxes`). The drop, the stairs and the rough ground are one description each,
:func:`terrain_blocks` (axis-aligned blocks standing on the ground), from which both the boxes
and the height under a point (:func:`blocks_height`) are read."""

# No `from __future__ import annotations`: the config loader (diablo_drake.loader.load)
# reads TerrainConfig's real types.

import dataclasses as dc
import functools
import math

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, HalfSpace, ProximityProperties
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant

from diablo_drake.fields import check, sibling, spec
from diablo_drake.params import Geometry
from diablo_drake.signals import SIDES
from diablo_drake.yaml_io import short

#: Terrain contact material: concrete. The tyres carry the same friction in the model file,
#: so the pair is mu_static 0.9 / mu_dynamic 0.8. The terrain is much stiffer than the tyre
#: (point contact combines stiffnesses in series), and carries no dissipation of its own.
TERRAIN_FRICTION = (0.9, 0.8)
TERRAIN_STIFFNESS = 1.0e8  # N/m
TERRAIN_DISSIPATION = 0.0  # s/m (Hunt-Crossley); the tyre's dominates
TERRAIN_RELAXATION_TIME = 0.0  # s (SAP); the tyre's 0.02 s is added to it

_GEOMETRY = Geometry()
#: Half the robot's length (Table I): the body's reach ahead of and behind the wheel axles.
ROBOT_HALF_LENGTH_M = _GEOMETRY.length_m / 2

_TERRAIN_KINDS = ("flat", "slope", "step", "drop", "stairs", "rough")
_BLOCK_KINDS = ("drop", "stairs", "rough")  # built of axis-aligned blocks (terrain_blocks)
_DEFAULT_LENGTH = {"flat": 0.0, "slope": 1.5, "step": 0.5}  # m: slope plateau, step depth
SLOPE_WIDTH_M = 0.16  # the slope's ramps and plateau, centred on one wheel track
#: The drop's plateau and the stairs span both tracks, as the step does.
ACROSS_WIDTH_M = 2.0
WHEEL_DIAMETER_M = 2 * _GEOMETRY.wheel_radius_m
#: The side of the ground box under rough ground (add_terrain): wider than the longest run
#: drives (3600 s at the motors' 2.15 m/s no-load speed, 7.7 km) either way.
GROUND_BOX_M = 2.0e4
#: The rough ground's most boxes: its tiling's worst case, (length / footprint_min_m) x
#: (width / footprint_min_m), is refused above this (a build of thousands of boxes is slow).
MAX_ROUGH_BOXES = 5000
_AHEAD = f"the robot's body reaches {ROBOT_HALF_LENGTH_M:g} m ahead of its wheels at x = 0"


@dc.dataclass
class DropTerrain:
    """``kind: drop``: the robot starts on a plateau ``height_m`` high that spans both tracks
    from ``back_x_m`` to its edge at ``edge_x_m``, and drives off the edge onto the ground.
    The robot starts on the plateau (its wheels on its top, at x = 0): the schema states the
    start and the edge as positions, so the plateau always holds the robot's footprint."""

    height_m: float = spec(0.08, lo=0.0, hi=0.3, lo_open=True)
    edge_x_m: float = spec(1.0, lo=ROBOT_HALF_LENGTH_M, hi=100.0, note=_AHEAD)
    back_x_m: float = spec(-2.0, lo=-100.0, hi=-ROBOT_HALF_LENGTH_M,
                           note="the plateau's rear end, behind the robot")


@dc.dataclass
class StairsTerrain:
    """``kind: stairs``: ``count`` steps, each ``rise_m`` high and ``run_m`` deep, across
    both tracks, their first edge at ``start_x_m``.

    * ``up``: the robot starts on the ground; the steps rise from ``start_x_m`` and the last
      one is a landing ``landing_m`` deep.
    * ``down``: the robot starts on the top landing (``count x rise_m`` high, from
      ``start_x_m - landing_m`` to ``start_x_m``, holding the robot at x = 0) and goes down
      ``count`` edges to the ground: ``count - 1`` treads of ``run_m`` between them.
    """

    direction: str = spec("down", choices=("up", "down"))
    count: int = spec(3, lo=1, hi=50, integer=True)
    rise_m: float = spec(0.05, lo=0.0, hi=0.3, lo_open=True)
    run_m: float = spec(0.30, lo=WHEEL_DIAMETER_M, hi=10.0,
                        note="at least the wheel's diameter: a tread holds the wheel")
    start_x_m: float = spec(1.0, lo=ROBOT_HALF_LENGTH_M, hi=100.0, note=_AHEAD)
    # up to 200 m: going down from start_x_m = 100 m the landing must reach behind x = 0
    landing_m: float = spec(2.0, lo=0.0, hi=200.0, lo_open=True)

    def check_rules(self, prefix: str) -> str | None:
        """Going down, the top landing holds the robot at the start."""
        back = self.start_x_m - self.landing_m
        if self.direction == "down" and back > -ROBOT_HALF_LENGTH_M:
            return (f"{prefix}landing_m={short(self.landing_m)}: the top landing (x from "
                    f"{back:g} to {self.start_x_m:g} m) must hold the robot at the start (its "
                    f"body within +-{ROBOT_HALF_LENGTH_M:g} m of x = 0): at least "
                    f"{self.start_x_m + ROBOT_HALF_LENGTH_M:g} m")
        return None


@dc.dataclass
class RoughTerrain:
    """``kind: rough``: from ``start_x_m`` on, ``length_m`` by ``width_m`` (centred on the
    robot's path, y = 0) of ground tiled with boxes, seeded by ``seed``: columns along x
    and, within each, tiles along y, each side drawn uniformly in
    [``footprint_min_m``, ``footprint_max_m``] (the last of a row cut at the patch's edge),
    each tile's height uniformly in [``height_min_m``, ``height_max_m``]. Drake has no height
    field: boxes are what both engines take. A seed gives the same boxes on every machine
    (numpy's ``SeedSequence`` and ``default_rng``)."""

    seed: int = spec(0, lo=0, hi=2**32 - 1, integer=True)
    height_min_m: float = spec(0.0, lo=0.0, hi=sibling("height_max_m"))
    height_max_m: float = spec(0.01, lo=0.0, hi=0.1, lo_open=True)
    footprint_min_m: float = spec(0.10, lo=0.02, hi=sibling("footprint_max_m"))
    footprint_max_m: float = spec(0.30, lo=0.02, hi=5.0)
    start_x_m: float = spec(0.5, lo=ROBOT_HALF_LENGTH_M, hi=100.0, note=_AHEAD)
    length_m: float = spec(12.0, lo=0.0, hi=100.0, lo_open=True)
    width_m: float = spec(1.0, lo=0.0, hi=4.0, lo_open=True)

    def check_rules(self, prefix: str) -> str | None:
        """At most ``MAX_ROUGH_BOXES`` boxes in the tiling's worst case."""
        worst = math.ceil(self.length_m / self.footprint_min_m) * \
            math.ceil(self.width_m / self.footprint_min_m)
        if worst > MAX_ROUGH_BOXES:
            return (f"{prefix}footprint_min_m={short(self.footprint_min_m)}: up to {worst} "
                    f"boxes on {self.length_m:g} x {self.width_m:g} m; allowed at most "
                    f"{MAX_ROUGH_BOXES} (a longer footprint or a smaller patch)")
        return None


@dc.dataclass
class TerrainConfig:
    """The ground the robot runs on; always a flat half-space at z = 0, plus:

    * ``slope``: the paper's single-leg test, under one side's wheel track only
      (``side``): a ramp of ``angle_deg`` rising from ``start_x_m`` to a plateau
      ``height_m`` high and ``length_m`` long, then a ramp back down. The ramps and the
      plateau are 0.16 m wide, centred on that wheel's track, clear of the other wheel,
      the rollers and the head.
    * ``step``: an obstacle ``height_m`` high (Table-I claim: 8 cm) and ``length_m`` deep
      across both tracks (2 m wide), from ``start_x_m``.

    * ``drop``, ``stairs``, ``rough``: their own sections (:class:`DropTerrain`,
      :class:`StairsTerrain`, :class:`RoughTerrain`); the fields above are the slope's and
      the step's.

    ``length_m=None`` takes 1.5 m for the plateau and 0.5 m for the step.
    """

    kind: str = spec("flat", choices=_TERRAIN_KINDS)
    angle_deg: float = spec(30.0, lo=0.0, hi=60.0, lo_open=True)
    height_m: float = spec(0.08, lo=0.0, hi=0.3, lo_open=True)
    side: str = spec("left", choices=SIDES)
    start_x_m: float = spec(1.0, lo=-100.0, hi=100.0)
    length_m: float | None = spec(None, lo=0.0, hi=100.0, lo_open=True,
                                  note="null: 1.5 (slope plateau), 0.5 (step)")
    drop: DropTerrain = dc.field(default_factory=DropTerrain)
    stairs: StairsTerrain = dc.field(default_factory=StairsTerrain)
    rough: RoughTerrain = dc.field(default_factory=RoughTerrain)

    def __post_init__(self):
        self.validate()

    def check_rules(self, prefix: str) -> str | None:
        """A step or a slope starts clear of the robot: it starts with its wheel axles at
        x = 0 and its body within half its length (Table I, 0.371 m) of them, and a block
        under it would start the run inside the robot (it falls at t = 0)."""
        if self.kind in ("flat", *_BLOCK_KINDS):
            return None  # the sections' own ranges keep the robot's start clear
        x0 = float(self.start_x_m)
        x1 = x0 + self.length if self.kind == "step" else \
            self.slope_layout(_GEOMETRY)[3] + self.slope_layout(_GEOMETRY)[1]
        half = ROBOT_HALF_LENGTH_M
        if x0 >= half or x1 <= -half:
            return None
        return (f"{prefix}start_x_m={short(self.start_x_m)}: the {self.kind} (x from {x0:g} to "
                f"{x1:g} m) lies under the robot at the start (wheels at x = 0, body within "
                f"+-{half:g} m): start it at {half:g} m or beyond, or end it behind "
                f"-{half:g} m")

    def validate(self) -> None:
        """Raise :class:`~diablo_drake.yaml_io.ConfigError` (a ``ValueError``) naming the
        field, its value and the allowed range."""
        check(self, prefix="TerrainConfig.")

    def start_height_m(self) -> float:
        """The height of the ground under the robot's start (its wheels at x = 0): the drop's
        plateau, the top landing of stairs down, else 0."""
        if self.kind == "drop":
            return float(self.drop.height_m)
        if self.kind == "stairs" and self.stairs.direction == "down":
            return self.stairs.count * float(self.stairs.rise_m)
        return 0.0

    @property
    def length(self) -> float:
        return _DEFAULT_LENGTH[self.kind] if self.length_m is None else float(self.length_m)

    def slope_layout(self, geometry: Geometry) -> tuple[float, float, float, float]:
        """A slope's (y of the wheel track it lies under, ramp run in x, x where the
        plateau starts, x where it ends)."""
        sign = 1.0 if self.side == "left" else -1.0
        y = sign * geometry.half_track_m
        run = self.height_m / math.tan(math.radians(self.angle_deg))
        x1 = self.start_x_m + run
        return y, run, x1, x1 + self.length


FLAT_TERRAIN = TerrainConfig()


@dc.dataclass(frozen=True)
class Block:
    """An axis-aligned block standing on the ground: x from ``x0`` to ``x1``, y from ``y0``
    to ``y1``, its top at ``top`` (m)."""

    name: str
    x0: float
    x1: float
    y0: float
    y1: float
    top: float


def terrain_blocks(terrain: TerrainConfig) -> tuple[Block, ...]:
    """The blocks of a ``drop``, ``stairs`` or ``rough`` terrain (empty for the other kinds):
    the one description both engines' boxes and the height under a point are read from."""
    if terrain.kind not in _BLOCK_KINDS:
        return ()
    section = getattr(terrain, terrain.kind)
    return _blocks(terrain.kind, dc.astuple(section))


@functools.lru_cache(maxsize=32)
def _blocks(kind: str, values: tuple) -> tuple[Block, ...]:
    half = ACROSS_WIDTH_M / 2
    if kind == "drop":
        d = DropTerrain(*values)
        return (Block("plateau", d.back_x_m, d.edge_x_m, -half, half, d.height_m),)
    if kind == "stairs":
        s = StairsTerrain(*values)
        x0, n, run, rise = s.start_x_m, s.count, s.run_m, s.rise_m
        if s.direction == "up":  # tread k (1..n) at k rises, the last the landing
            return tuple(Block(f"stair_{k}", x0 + (k - 1) * run,
                               x0 + (k - 1) * run + (s.landing_m if k == n else run),
                               -half, half, k * rise) for k in range(1, n + 1))
        top = [Block("stair_landing", x0 - s.landing_m, x0, -half, half, n * rise)]
        return tuple(top + [Block(f"stair_{k}", x0 + (k - 1) * run, x0 + k * run, -half, half,
                                  (n - k) * rise) for k in range(1, n)])
    r = RoughTerrain(*values)
    rng = np.random.default_rng(np.random.SeedSequence(int(r.seed)))
    lo, hi = r.footprint_min_m, r.footprint_max_m
    blocks, x, end = [], r.start_x_m, r.start_x_m + r.length_m
    while x < end:
        x1 = min(x + float(rng.uniform(lo, hi)), end)
        y, y_end = -r.width_m / 2, r.width_m / 2
        while y < y_end:
            y1 = min(y + float(rng.uniform(lo, hi)), y_end)
            top = float(rng.uniform(r.height_min_m, r.height_max_m))
            if top > 0.0:  # a tile of no height is the ground
                blocks.append(Block(f"rough_{len(blocks):04d}", x, x1, y, y1, top))
            y = y1
        x = x1
    return tuple(blocks)


def blocks_height(blocks, x, y) -> np.ndarray:
    """The highest top of ``blocks`` over world points (x, y) (arrays or floats; 0 where no
    block stands: the ground)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    shape = np.broadcast(x, y).shape
    if not blocks:
        return np.zeros(shape)
    x0, x1, y0, y1, top = (np.array([getattr(b, k) for b in blocks])
                           for k in ("x0", "x1", "y0", "y1", "top"))
    xs, ys = x.reshape(*x.shape, 1), y.reshape(*y.shape, 1)
    inside = (xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)
    return np.max(np.where(inside, top, 0.0), axis=-1, initial=0.0).reshape(shape)


def _terrain_properties() -> ProximityProperties:
    props = ProximityProperties()
    AddContactMaterial(
        dissipation=TERRAIN_DISSIPATION,
        point_stiffness=TERRAIN_STIFFNESS,
        friction=CoulombFriction(*TERRAIN_FRICTION),
        properties=props,
    )
    props.AddProperty("material", "relaxation_time", TERRAIN_RELAXATION_TIME)
    return props


def terrain_boxes(terrain: TerrainConfig, geometry: Geometry = _GEOMETRY) -> list:
    """The terrain's blocks above the ground plane: ``(name, X_WB, (x, y, z) size)`` per box
    (both engines build the same terrain from this: :func:`add_terrain`, and
    :mod:`diablo_drake.mujoco`'s MJCF)."""
    if terrain.kind in _BLOCK_KINDS:
        return [(b.name, RigidTransform([(b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2, b.top / 2]),
                 (b.x1 - b.x0, b.y1 - b.y0, b.top)) for b in terrain_blocks(terrain)]
    h, x0, length = terrain.height_m, terrain.start_x_m, terrain.length
    if terrain.kind == "step":
        return [("step", RigidTransform([x0 + length / 2, 0.0, h / 2]), (length, 2.0, h))]
    if terrain.kind != "slope":
        return []
    a = math.radians(terrain.angle_deg)
    y, run, x1, x2 = terrain.slope_layout(geometry)
    thick = h  # >= h cos(a): buried underneath
    slant = h / math.sin(a)
    boxes = []
    for name, xs, tilt in (("ramp_up", x0, a), ("ramp_down", x2, -a)):
        n = np.array([-math.sin(tilt), 0.0, math.cos(tilt)])  # top-face normal
        centre = np.array([xs + run / 2, y, h / 2]) - 0.5 * thick * n
        boxes.append((name, RigidTransform(RotationMatrix.MakeYRotation(-tilt), centre),
                      (slant, SLOPE_WIDTH_M, thick)))
    boxes.append(("plateau", RigidTransform([(x1 + x2) / 2, y, h / 2]),
                  (length, SLOPE_WIDTH_M, h)))
    return boxes


def add_terrain(plant: MultibodyPlant, terrain: TerrainConfig = FLAT_TERRAIN,
                geometry: Geometry = _GEOMETRY) -> list:
    """Register the terrain on the world body (collision + visual); returns geometry ids."""
    terrain.validate()
    world = plant.world_body()
    color = np.array([0.55, 0.55, 0.52, 1.0])
    # Drake 1.51 crashes (a segmentation fault in RegisterCollisionGeometry) registering
    # about 90 boxes on the world beside a HalfSpace: under the rough ground's boxes the
    # ground is a box whose top face is z = 0 (the same contact for a wheel on it).
    ground = (HalfSpace(), RigidTransform()) if terrain.kind != "rough" else \
        (Box(GROUND_BOX_M, GROUND_BOX_M, 1.0), RigidTransform([0.0, 0.0, -0.5]))
    ids = [plant.RegisterCollisionGeometry(world, ground[1], ground[0], "ground",
                                           _terrain_properties())]
    plant.RegisterVisualGeometry(world, RigidTransform([0, 0, -0.01]), Box(40, 40, 0.02),
                                 "ground_visual", color)

    for name, X, size in terrain_boxes(terrain, geometry):
        box = Box(*size)
        ids.append(plant.RegisterCollisionGeometry(world, X, box, name, _terrain_properties()))
        plant.RegisterVisualGeometry(world, X, box, name + "_visual",
                                     np.array([0.75, 0.6, 0.4, 1.0]))
    return ids


