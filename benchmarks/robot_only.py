"""The clearing episode's speed ceiling: the station with every object locked.

Settles a one-rock pile of the default scenario, locks the rock (``RigidBody.Lock``: it leaves
the dynamics) and advances 4 s with both arms held at home on their inverse-dynamics drivers and
both hands on their TorqueSwitches, on the scenario's SAP step. Nothing renders (no camera output
is evaluated). An episode can only be slower: awake rocks add contact, and selection adds
perception and planning. Run: ``.venv/bin/python benchmarks/robot_only.py``.
"""

from __future__ import annotations

import dataclasses
import time

from rockgrasp_drake.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.scene import build_scene_diagram, initialize_scene

SIMULATED_S = 4.0


def main() -> None:
    scenario = load_scenario(default_scenario_path())
    scenario = dataclasses.replace(scenario, pile=dataclasses.replace(scenario.pile, count=1))
    diagram, station, _ = build_scene_diagram(scenario)
    simulator = initialize_scene(diagram, station, scenario)
    context = simulator.get_mutable_context()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    simulator.AdvanceTo(0.5)
    for body in station.object_bodies:
        body.Lock(plant_context)
    t0, start = time.perf_counter(), context.get_time()
    simulator.AdvanceTo(start + SIMULATED_S)
    wall = time.perf_counter() - t0
    print(
        f"robot alone (objects locked): {1e3 * wall / SIMULATED_S:.0f} ms wall per simulated "
        f"second, real-time factor {SIMULATED_S / wall:.2f}"
    )


if __name__ == "__main__":
    main()
