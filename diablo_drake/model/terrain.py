"""The ground: a flat half-space at z = 0 and, by :class:`TerrainConfig`, a slope under one
wheel track or a step across both, registered on a plant's world body (:func:`add_terrain`)
from the same blocks the MuJoCo model is built of (:func:`terrain_boxes`)."""

# No `from __future__ import annotations`: the config loader (diablo_drake.loader.load)
# reads TerrainConfig's real types.

import dataclasses as dc
import math

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, HalfSpace, ProximityProperties
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant

from diablo_drake.fields import check, spec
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

_TERRAIN_KINDS = ("flat", "slope", "step")
_DEFAULT_LENGTH = {"flat": 0.0, "slope": 1.5, "step": 0.5}  # m: slope plateau, step depth
SLOPE_WIDTH_M = 0.16  # the slope's ramps and plateau, centred on one wheel track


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

    ``length_m=None`` takes 1.5 m for the plateau and 0.5 m for the step.
    """

    kind: str = spec("flat", choices=_TERRAIN_KINDS)
    angle_deg: float = spec(30.0, lo=0.0, hi=60.0, lo_open=True)
    height_m: float = spec(0.08, lo=0.0, hi=0.3, lo_open=True)
    side: str = spec("left", choices=SIDES)
    start_x_m: float = spec(1.0, lo=-100.0, hi=100.0)
    length_m: float | None = spec(None, lo=0.0, hi=100.0, lo_open=True,
                                  note="null: 1.5 (slope plateau), 0.5 (step)")

    def __post_init__(self):
        self.validate()

    def check_rules(self, prefix: str) -> str | None:
        """A step or a slope starts clear of the robot: it starts with its wheel axles at
        x = 0 and its body within half its length (Table I, 0.371 m) of them, and a block
        under it would start the run inside the robot (it falls at t = 0)."""
        if self.kind == "flat":
            return None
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
    ids = [plant.RegisterCollisionGeometry(world, RigidTransform(), HalfSpace(), "ground",
                                           _terrain_properties())]
    plant.RegisterVisualGeometry(world, RigidTransform([0, 0, -0.01]), Box(40, 40, 0.02),
                                 "ground_visual", color)

    for name, X, size in terrain_boxes(terrain, geometry):
        box = Box(*size)
        ids.append(plant.RegisterCollisionGeometry(world, X, box, name, _terrain_properties()))
        plant.RegisterVisualGeometry(world, X, box, name + "_visual",
                                     np.array([0.75, 0.6, 0.4, 1.0]))
    return ids


