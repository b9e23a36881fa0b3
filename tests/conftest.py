"""Shared, expensive fixtures: a small real example set and one settled, perceived frame."""

import os
from pathlib import Path

import pytest
from hypothesis import settings

from rockgrasp_drake.description.scenario import (
    default_scenario_path,
    load_scenario,
    scenario_yaml,
)

# CI runs the property tests on a fixed sequence of examples (a red CI names a real failure, not
# a lucky draw); elsewhere each run draws new ones.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

#: Fixtures that settle a pile, build an example set or simulate a scene: a test that uses one
#: is ``slow`` (``pytest -m "not slow"``, the fast lane, leaves it out), whatever it asserts.
SLOW_FIXTURES = frozenset({"small_examples", "settled_frame", "simulated", "mixed"})


def pytest_collection_modifyitems(config, items) -> None:
    """Mark every test that uses one of :data:`SLOW_FIXTURES` ``slow``."""
    for item in items:
        if SLOW_FIXTURES.intersection(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)


def rock_pile_file(folder: Path, count: int) -> Path:
    """A scenario file of the default rock pile with ``count`` rocks, made through the
    scenarios' own override layer (not by editing the YAML's text), for commands that take
    ``--scenario FILE``."""
    path = Path(folder) / f"rock_pile_{count}.yaml"
    scenario = load_scenario(default_scenario_path(), text=f"{{pile: {{count: {count}}}}}")
    path.write_text(scenario_yaml(scenario))
    return path


@pytest.fixture(scope="session")
def small_scenario():
    """The rock-pile station with 5 rocks (settles in a few seconds)."""
    scenario = load_scenario(default_scenario_path())
    scenario.pile.count = 5
    return scenario


@pytest.fixture(scope="session")
def small_examples(tmp_path_factory, small_scenario) -> Path:
    """A real example set: 2 settled piles × 40 random grasps labelled by the planner."""
    from rockgrasp_drake.jobs.collect import collect

    path = tmp_path_factory.mktemp("examples") / "examples.npz"
    collect(small_scenario, path, piles=2, grasps=40, seed=11)
    return path


@pytest.fixture(scope="session")
def settled_frame(small_scenario):
    """(depth image, X_WC, camera_info) of one settled 5-rock pile, seen by the noisy ToF."""
    from rockgrasp_drake.jobs.scene import build_scene_diagram, initialize_scene
    from rockgrasp_drake.station.pile import settle

    diagram, station, _ = build_scene_diagram(small_scenario)
    simulator = initialize_scene(diagram, station, small_scenario)
    settle(
        simulator,
        station.plant,
        station.object_bodies,
        station.object_radii(),
        small_scenario.pile,
    )
    context = station.diagram.GetMyContextFromRoot(simulator.get_context())
    depth = station.diagram.GetOutputPort("tof.depth_image").Eval(context)
    X_WC = station.diagram.GetOutputPort("tof.X_WC").Eval(context)
    return depth, X_WC, station.camera_info
