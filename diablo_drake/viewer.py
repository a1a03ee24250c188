"""Watching the robot: a Meshcat with a camera 3/4 behind the robot that follows its base,
live and in recordings.

A Meshcat recording animates object transforms but not the camera's look-at target, so the
camera stays put (3/4 behind and to the left of the origin, looking at hip height) and the
scene is translated under it: ``/drake`` (every geometry and contact force) by minus the
base's horizontal position, and meshcat's grid by the same amount modulo its 1 m cells, so
the floor still scrolls by. What you see is exactly a camera travelling with the base; the
mouse still orbits freely around the robot.
"""

from __future__ import annotations

import logging
import math
from contextlib import contextmanager

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

#: The camera, relative to the robot's base (m, world axes): behind (-x), to the left (+y),
#: above; about 1.0 m from the robot, so that it fills about half of the view's height.
CAMERA_OFFSET_M = np.array([-0.75, 0.6, 0.35])
TARGET_HEIGHT_M = 0.25  # look at the hips' height
GRID_CELL_M = 1.0  # meshcat's default grid: 20 m wide, 20 cells
FOLLOWED_PATHS = ("/drake",)


@contextmanager
def _drake_logging_at(level):
    logger = logging.getLogger("drake")
    old = logger.level
    logger.setLevel(level)
    try:
        yield
    finally:
        logger.setLevel(old)


def make_meshcat(*, headless: bool = False, port: int | None = None):
    """A Meshcat server: ``StartMeshcat`` (prints its URL) or, ``headless``, a local one that
    says nothing (for a replay exported to HTML)."""
    from pydrake.geometry import Meshcat, MeshcatParams

    if headless:
        with _drake_logging_at(logging.WARNING):  # no "listening at http://localhost" line
            return Meshcat(MeshcatParams(host="localhost", port=port or 0))
    from pydrake.geometry import StartMeshcat

    return StartMeshcat() if port is None else Meshcat(MeshcatParams(port=port))


def place_camera(meshcat) -> None:
    """The follow camera's fixed pose (the scene moves under it)."""
    target = np.array([0.0, 0.0, TARGET_HEIGHT_M])
    meshcat.SetCameraPose(target + CAMERA_OFFSET_M, target)
    meshcat.SetProperty("/Axes", "visible", False)  # it would sit on the robot's base


def scene_shift(p_base) -> tuple[RigidTransform, RigidTransform]:
    """(the transform of ``/drake``, of the grid) that keeps the base at the origin."""
    x, y = float(p_base[0]), float(p_base[1])
    grid = RigidTransform([-math.fmod(x, GRID_CELL_M), -math.fmod(y, GRID_CELL_M), 0.0])
    return RigidTransform([-x, -y, 0.0]), grid


def apply_shift(meshcat, p_base, animation=None, time_s: float | None = None) -> None:
    """Translate the scene so the base sits at the origin: now, or at ``time_s`` in
    ``animation`` (a ``MeshcatAnimation``)."""
    drake, grid = scene_shift(p_base)
    if animation is None:
        for path in FOLLOWED_PATHS:
            meshcat.SetTransform(path, drake)
        meshcat.SetTransform("/Grid", grid)
        return
    frame = animation.frame(time_s)
    for path in FOLLOWED_PATHS:
        animation.SetTransform(frame, path, drake)
    animation.SetTransform(frame, "/Grid", grid)


class CameraFollower(LeafSystem):
    """Keeps the Meshcat view on the robot's base (see the module docstring).

    .. pydrake_system::

        name: CameraFollower
        input_ports:
        - body_poses

    ``body_poses``: the plant's (a ``station``'s) ``body_poses``. Publishes at
    ``period_s``; with ``recording`` set (:meth:`start_recording`), the shift also goes
    into ``visualizer``'s recording, so that the recorded run follows the robot too.
    """

    def __init__(self, meshcat, body_index, visualizer=None, period_s: float = 1 / 30):
        super().__init__()
        self._meshcat, self._body, self._visualizer = meshcat, int(body_index), visualizer
        self.recording = False
        self._poses = self.DeclareAbstractInputPort("body_poses", Value([RigidTransform()]))
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)
        place_camera(meshcat)

    def start_recording(self) -> None:
        """Record the shift along with ``visualizer.StartRecording()``."""
        self.recording = self._visualizer is not None

    def _publish(self, context):
        p = self._poses.Eval(context)[self._body].translation()
        apply_shift(self._meshcat, p)
        if self.recording:
            apply_shift(self._meshcat, p, self._visualizer.get_mutable_recording(),
                        context.get_time())


def add_follower(builder, station, meshcat, body_index, visualizer=None):
    """Add a :class:`CameraFollower` reading ``station``'s ``body_poses``."""
    follower = builder.AddNamedSystem(
        "camera_follower", CameraFollower(meshcat, body_index, visualizer))
    builder.Connect(station.GetOutputPort("body_poses"), follower.get_input_port())
    return follower


def add_meshcat(builder, query_object, contact_results, body_poses, meshcat, body_index):
    """Add what draws the robot in ``meshcat`` to ``builder``: a ``MeshcatVisualizer``
    (``query_object`` port), a ``ContactVisualizer`` (contact forces as arrows, from
    ``contact_results``) at 30 Hz, and the :class:`CameraFollower` of ``body_index`` (a
    system with a ``body_poses`` output). Returns ``(visualizer, follower)``."""
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
    from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams

    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, query_object, meshcat, MeshcatVisualizerParams(publish_period=1 / 30))
    ContactVisualizer.AddToBuilder(
        builder, contact_results, query_object, meshcat,
        ContactVisualizerParams(publish_period=1 / 30, newtons_per_meter=600.0))
    return visualizer, add_follower(builder, body_poses, meshcat, body_index, visualizer)
