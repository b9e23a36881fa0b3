"""Piles settle in the full station, deterministically per seed."""

import numpy as np
import pytest

from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.jobs.scene import build_scene_diagram, initialize_scene
from rockgrasp_drake.station.pile import drop_poses, make_pile_objects, settle


def _settled_poses(seed: int) -> tuple[object, list[np.ndarray]]:
    scenario = load_scenario(default_scenario_path())
    scenario.seed = seed
    diagram, station, _ = build_scene_diagram(scenario)
    simulator = initialize_scene(diagram, station, scenario)
    result = settle(
        simulator, station.plant, station.object_bodies, station.object_radii(), scenario.pile
    )
    plant_context = station.plant.GetMyContextFromRoot(simulator.get_context())
    poses = [b.EvalPoseInWorld(plant_context).GetAsMatrix4() for b in station.object_bodies]
    return result, poses


def test_drop_poses_do_not_overlap() -> None:
    scenario = load_scenario(default_scenario_path())
    objects = make_pile_objects(scenario.pile, seed=5)
    poses = drop_poses(objects, scenario.pile, seed=5)
    for i in range(len(objects)):
        for j in range(i):
            gap = np.linalg.norm(poses[i].translation() - poses[j].translation())
            assert gap >= objects[i].bounding_radius() + objects[j].bounding_radius()
    lowest = min(
        p.translation()[2] - o.bounding_radius() for p, o in zip(poses, objects, strict=True)
    )
    assert lowest > scenario.pile.center[2]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pile_settles_in_the_tray(seed: int) -> None:
    result, poses = _settled_poses(seed)
    assert result.settled, result
    assert result.max_speed_mps < 0.005
    scenario = load_scenario(default_scenario_path())
    center = np.asarray(scenario.pile.center)
    for X in poses:
        p = X[:3, 3]
        assert p[2] > center[2], "an object fell below the table top"
        assert np.all(np.abs(p[:2] - center[:2]) < scenario.pile.area_half_extent), "left the tray"


@pytest.mark.slow
def test_same_seed_same_pile() -> None:
    _, first = _settled_poses(3)
    _, second = _settled_poses(3)
    np.testing.assert_array_equal(np.array(first), np.array(second))
