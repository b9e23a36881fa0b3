"""The clearing episode's speed ceiling: the station with every object at rest and locked.

Settles the default 11-rock pile, locks every rock and filters their contacts with each other
and the fixed world, as the episode does with resting objects (``execution/resting.py``), then
advances 4 s with both arms held at home on their inverse-dynamics drivers and both hands on
their TorqueSwitches, on the scenario's SAP step. Nothing renders. An episode can only be slower:
awake rocks add contact, and selection adds perception and planning.

Beside it, in the same run, the reference layout of sessions 1-4: the same station with a VTK
render engine in the physics ``SceneGraph`` (added to the context), which updates its poses at
every step although nothing renders. The camera now renders its own copy of the scene
(``station/render_scene.py``). Run: ``.venv/bin/python benchmarks/robot_only.py [repeats]``.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np
from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams

from rockgrasp_drake.execution.resting import RestingObjects, fixed_world_bodies
from rockgrasp_drake.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.scene import build_scene_diagram, initialize_scene
from rockgrasp_drake.station.pile import settle

SIMULATED_S = 4.0


def real_time_factor(scenario, renderer_in_physics: bool) -> float:
    """Real-time factor of 4 s of the robot alone, the settled objects locked and filtered."""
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
    resting = RestingObjects(
        station.plant,
        station.scene_graph,
        station.object_bodies,
        station.object_radii(),
        fixed_world_bodies(station.plant),
    )
    resting.update(context)
    if not np.all(resting.locked):
        raise RuntimeError("an object is still moving after the settle")
    t0, start = time.perf_counter(), context.get_time()
    simulator.AdvanceTo(start + SIMULATED_S)
    return SIMULATED_S / (time.perf_counter() - t0)


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    scenario = load_scenario(default_scenario_path())
    runs: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(repeats):  # alternated, so a busy spell of the machine hits both
        for renderer_in_physics in (False, True):
            runs[renderer_in_physics].append(real_time_factor(scenario, renderer_in_physics))
    own, reference = (statistics.median(runs[k]) for k in (False, True))
    print(
        f"robot alone, {scenario.pile.count} objects locked, medians of {repeats}: "
        f"real-time factor {own:.2f} with the camera's own scene, {reference:.2f} with the "
        f"render engine in the physics SceneGraph ({own / reference:.2f}x)"
    )


if __name__ == "__main__":
    main()
