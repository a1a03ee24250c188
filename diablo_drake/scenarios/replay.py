"""The ``--html`` replay: the logged plant state, replayed through a headless Meshcat into a
standalone HTML file (no server needed to view it; a few MB).

A separate small diagram (plant + scene graph + MeshcatVisualizer, the same terrain) is
posed at each logged sample and published inside a recording. Meshcat is imported lazily.
"""

from __future__ import annotations

from pathlib import Path

REPLAY_RATE_HZ = 50.0  # frames kept from the 200 Hz log


def write_html(result, path: str | Path, rate_hz: float = REPLAY_RATE_HZ) -> None:
    """Write the replay of a :class:`~diablo_drake.scenarios.run.SimulationResult`."""
    from pydrake.geometry import (
        Meshcat,
        MeshcatParams,
        MeshcatVisualizer,
        MeshcatVisualizerParams,
    )

    from diablo_drake.model import robot

    terrain = result.scenario.terrain
    builder, plant, scene_graph, handles = robot.build_plant(terrain=terrain)
    meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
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
    visualizer.StartRecording(set_transforms_while_recording=False)
    next_t = -1.0
    for k, t in enumerate(times):
        if t + 1e-9 < next_t and k != len(times) - 1:
            continue
        next_t = t + 1.0 / rate_hz
        context.SetTime(float(t))
        plant.SetPositions(plant_context, state[:nq, k])
        diagram.ForcedPublish(context)
    visualizer.StopRecording()
    visualizer.PublishRecording()
    Path(path).write_text(meshcat.StaticHtml())
