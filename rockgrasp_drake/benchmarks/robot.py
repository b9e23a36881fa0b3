"""``rockgrasp bench robot``: the episode's speed ceiling, the real-time factor of the robot
alone with the settled pile locked, beside a render engine in the physics ``SceneGraph``."""

import dataclasses
import time

import numpy as np
from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams

from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.jobs.scene import build_scene_diagram, initialize_scene
from rockgrasp_drake.station.pile import settle
from rockgrasp_drake.station.resting import RestingObjects


def _robot_alone_rtf(scenario: Scenario, renderer_in_physics: bool, simulated_s: float) -> float:
    diagram, station, _ = build_scene_diagram(scenario)
    simulator = initialize_scene(diagram, station, scenario)
    context = simulator.get_mutable_context()
    if renderer_in_physics:
        station.scene_graph.AddRenderer(
            station.scene_graph.GetMyMutableContextFromRoot(context),
            "physics_vtk",
            MakeRenderEngineVtk(RenderEngineVtkParams()),
        )
    settle(simulator, station.plant, station.object_bodies, station.object_radii(), scenario.pile)
    resting = RestingObjects.of_station(station)
    resting.update(context)
    if not np.all(resting.locked):
        raise RuntimeError("bench robot: an object still moves after the settle")
    t0, start = time.perf_counter(), context.get_time()
    simulator.AdvanceTo(start + simulated_s)
    return simulated_s / (time.perf_counter() - t0)


def bench_robot(
    scenario: Scenario, *, seed: int = 0, repeats: int = 3, simulated_s: float = 4.0
) -> dict:
    """The episode's speed ceiling: real-time factor of the robot alone, the settled pile locked
    and filtered as the episode locks resting objects, both arms holding on their drivers and
    both hands on their TorqueSwitches. Nothing renders.

    The reference, alternated with it in the same run, adds a VTK engine to the physics
    ``SceneGraph`` (in the context), whose poses are then updated at every step; the camera
    renders its own copy of the scene (``station/render_scene.py``), so the physics needs none.
    Both simulate the same physics."""
    scenario = dataclasses.replace(scenario, seed=seed)
    runs: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(repeats):  # alternated, so a busy spell of the machine hits both
        for renderer_in_physics in (False, True):
            runs[renderer_in_physics].append(
                _robot_alone_rtf(scenario, renderer_in_physics, simulated_s)
            )
    own, reference = (float(np.median(runs[k])) for k in (False, True))
    return {
        "benchmark": "robot",
        "objects_locked": scenario.pile.count,
        "simulated_s": simulated_s,
        "repeats": repeats,
        "real_time_factor": round(own, 3),
        "reference": "a render engine in the physics SceneGraph (sessions 1-4)",
        "reference_real_time_factor": round(reference, 3),
        "speedup": round(own / reference, 2),
    }
