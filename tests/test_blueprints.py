"""Each job's recording opens on the views its question needs: the blueprints are read back from
the .rrd files the jobs write (issue 21), not from the code that makes them."""

from __future__ import annotations

import numpy as np
import pytest

from rockgrasp_drake.core.recording import (
    blueprint_time_panel,
    blueprint_views,
    close_recording,
    open_recording,
)
from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.jobs.episode import build_episode
from rockgrasp_drake.jobs.scene import build_scene_diagram
from rockgrasp_drake.robot.selection import SelectorConfig


@pytest.fixture
def scenario():
    scenario = load_scenario(default_scenario_path())
    scenario.pile.count = 2
    return scenario


def _views(path) -> dict[str, dict]:
    views = blueprint_views(path)
    by_name = {view["name"]: view for view in views}
    assert len(by_name) == len(views), "view names are unique"
    return by_name


def _looks_at_pile(view: dict, scenario, within: float) -> None:
    """The view's eye is set, looks at the pile and is no farther than ``within`` from it."""
    assert view["eye"] is not None, view["name"]
    centre = np.asarray(scenario.pile.center)
    assert np.linalg.norm(np.asarray(view["eye"]["look_target"]) - centre) < 0.2
    assert np.linalg.norm(np.asarray(view["eye"]["position"]) - centre) < within


def test_scene_recording_opens_on_pile_depth_and_cloud(tmp_path, scenario) -> None:
    path = tmp_path / "scene.rrd"
    rec = open_recording(path)
    build_scene_diagram(scenario, rec)
    close_recording(rec, path)
    views = _views(path)
    assert set(views) == {"pile (camera's side)", "depth image", "point cloud"}
    pile = views["pile (camera's side)"]
    assert pile["kind"] == "3D"
    assert {"- world/cloud", "- world/camera/tof/depth"} <= set(pile["contents"])
    _looks_at_pile(pile, scenario, within=1.5)
    # From the camera's side: the eye is between the pile and the camera, above the pile.
    p_WC = scenario.camera.X_PB.GetDeterministicValue().translation()
    to_camera = p_WC - np.asarray(scenario.pile.center)
    to_eye = np.asarray(pile["eye"]["position"]) - np.asarray(scenario.pile.center)
    assert np.dot(to_camera, to_eye) / np.linalg.norm(to_camera) / np.linalg.norm(to_eye) > 0.99
    assert views["depth image"]["kind"] == "2D"
    assert views["depth image"]["origin"] == "world/camera/tof"
    assert views["point cloud"]["kind"] == "3D"
    assert views["point cloud"]["contents"] == ["world/cloud"]
    assert blueprint_time_panel(path) == {"timeline": "sim_time", "play_state": "following"}


def test_clear_recording_opens_on_the_decision(tmp_path, scenario) -> None:
    path = tmp_path / "clear.rrd"
    rec = open_recording(path)
    build_episode(scenario, None, SelectorConfig(budget_s=None, budget_evals=8), rec=rec)
    close_recording(rec, path)
    views = _views(path)
    assert {name: view["kind"] for name, view in views.items()} == {
        "scene": "3D",
        "depth image (decision)": "2D",
        "k-NN map and candidates": "3D",
        "chosen grasp: GP mean ± σ": "TimeSeries",
        "chosen grasp: P_max": "TimeSeries",
        "entropy H(P_max)": "TimeSeries",
        "success rate": "TimeSeries",
        "actions": "TextLog",
    }
    # The tray and both arms: an eye about 1.2 m from the pile, not the whole floor's framing.
    _looks_at_pile(views["scene"], scenario, within=1.5)
    _looks_at_pile(views["k-NN map and candidates"], scenario, within=1.0)
    assert views["depth image (decision)"]["origin"] == "selection/depth"
    assert "world/selection/**" in views["k-NN map and candidates"]["contents"]
    assert views["chosen grasp: GP mean ± σ"]["contents"] == [
        "selection/decision/gp_mean",
        "selection/decision/gp_mean_plus_sigma",
        "selection/decision/gp_mean_minus_sigma",
    ]
    assert views["chosen grasp: P_max"]["contents"] == ["selection/decision/p_max"]
    assert views["entropy H(P_max)"]["contents"] == ["selection/decision/entropy"]
    assert views["success rate"]["contents"] == ["episode/success_rate"]
    assert views["actions"]["origin"] == "log"
    assert blueprint_time_panel(path) == {"timeline": "sim_time", "play_state": "following"}
