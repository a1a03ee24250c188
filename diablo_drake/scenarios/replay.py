"""The ``--html`` replay: the logged plant state, replayed through a headless Meshcat into a
standalone HTML file (no server needed to view it; a few MB).

A separate small diagram (plant + scene graph + MeshcatVisualizer, the same terrain) is
posed at each logged sample and published inside a recording, with the camera 3/4 behind
the robot following its base (:mod:`diablo_drake.viewer`); it starts playing by itself,
looping. The headless Meshcat says nothing on the console. Meshcat is imported lazily.
"""

from __future__ import annotations

from pathlib import Path

REPLAY_RATE_HZ = 50.0  # frames kept from the 200 Hz log


def write_html(result, path: str | Path, rate_hz: float = REPLAY_RATE_HZ) -> None:
    """Write the replay of a :class:`~diablo_drake.scenarios.run.SimulationResult`."""
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

    from diablo_drake.model import robot
    from diablo_drake.viewer import apply_shift, make_meshcat, place_camera

    terrain = result.scenario.terrain
    builder, plant, scene_graph, handles = robot.build_plant(terrain=terrain)
    meshcat = make_meshcat(headless=True)
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1.0 / rate_hz))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    times, state = result.logs["state"].times, result.logs["state"].data
    nq = plant.num_positions()
    if state.shape[0] < nq:
        raise ValueError(f"replay: the state log has {state.shape[0]} rows, the plant {nq} "
                         "positions")
    place_camera(meshcat)
    visualizer.StartRecording(set_transforms_while_recording=False)
    animation = visualizer.get_mutable_recording()
    next_t = -1.0
    for k, t in enumerate(times):
        if t + 1e-9 < next_t and k != len(times) - 1:
            continue
        next_t = t + 1.0 / rate_hz
        context.SetTime(float(t))
        plant.SetPositions(plant_context, state[:nq, k])
        diagram.ForcedPublish(context)
        p_base = plant.EvalBodyPoseInWorld(plant_context, handles.head).translation()
        apply_shift(meshcat, p_base, animation, float(t))
        if k == 0:
            apply_shift(meshcat, p_base)  # the first frame's view, before playing
    visualizer.StopRecording()
    animation.set_autoplay(True)
    animation.set_loop_mode(animation.LoopMode.kLoopRepeat)
    visualizer.PublishRecording()
    Path(path).write_text(meshcat.StaticHtml())
