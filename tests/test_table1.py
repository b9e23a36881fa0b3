"""The Table 1 experiment end to end at a small size, and its rate-of-overlap measure."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from rockgrasp_drake.core.recording import blueprint_views, entity_paths, verify_recording
from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.experiments.table1 import rate_of_overlap, run_table1
from rockgrasp_drake.jobs.collect import collect
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.perception.perceive import Workspace


def test_rate_of_overlap_known_answers() -> None:
    true = np.arange(100.0)
    assert rate_of_overlap(true, true) == 1.0
    assert rate_of_overlap(-true, true) == 0.0
    shuffled = true.copy()
    shuffled[[99, 0]] = shuffled[[0, 99]]  # the best and the worst swap places
    assert rate_of_overlap(shuffled, true, fraction=0.05) == pytest.approx(4 / 5)


@pytest.mark.slow
def test_table1_small(tmp_path: Path, monkeypatch) -> None:
    scenario = load_scenario(default_scenario_path())
    scenario.pile.count = 5
    examples = tmp_path / "examples.npz"
    collect(scenario, examples, piles=2, grasps=60, seed=1)
    detector = GraspDetector.from_file(examples, k=3)
    result = run_table1(scenario, detector, tmp_path / "t1", piles=1, grasps=40, seed=2)
    with open(tmp_path / "t1" / "table1.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["pile"] for r in rows] == ["a", "mean"]
    assert 0.0 <= float(rows[0]["rate_of_overlap"]) <= 1.0
    assert float(rows[0]["rmse"]) >= 0 and float(rows[0]["planner_s"]) > 0
    md = (tmp_path / "t1" / "table1.md").read_text()
    assert "The paper's Table 1" in md and "| a |" in md
    assert (tmp_path / "t1" / "table1_pile_a.png").stat().st_size > 10_000
    verify_recording(Path(result["rrd"]))
    assert {"table1/pile_a/knn", "table1/pile_a/planner"} <= entity_paths(Path(result["rrd"]))
    # The recording opens on the two quality maps side by side.
    views = {v["name"]: v for v in blueprint_views(Path(result["rrd"]))}
    assert views["pile a: k-NN predicted quality"]["contents"] == [
        "table1/pile_a/cloud",
        "table1/pile_a/knn",
    ]
    assert views["pile a: planner's quality"]["contents"] == [
        "table1/pile_a/cloud",
        "table1/pile_a/planner",
    ]
    # The map's grasp centres are the pile and the support surface inside the tray's walls;
    # the on-pile share and its own rate of overlap are reported.
    stored = json.loads((tmp_path / "t1" / "items" / "pile_0.json").read_text())["result"]
    contacts = np.array(stored["contacts"]["__array__"])
    workspace = Workspace.around_pile(scenario.pile.center, scenario.pile.area_half_extent)
    assert len(contacts) == 40
    assert np.all(contacts[:, :2] >= np.array(workspace.grasp_lower[:2]) - 1e-12)
    assert np.all(contacts[:, :2] <= np.array(workspace.grasp_upper[:2]) + 1e-12)
    on_pile = workspace.graspable(contacts)
    assert 0 < on_pile.sum() < len(contacts)  # both the pile and its support surface
    assert float(rows[0]["pile_share"]) == pytest.approx(on_pile.mean())
    assert 0.0 <= float(rows[0]["rate_of_overlap_pile"]) <= 1.0

    # Rerun: the finished pile is read back, not computed again, and gives the same table.
    import rockgrasp_drake.experiments.table1 as table1

    def must_not_run(*args):
        raise AssertionError("a finished pile was computed again")

    monkeypatch.setattr(table1, "table1_pile", must_not_run)
    again = run_table1(scenario, detector, tmp_path / "t1", piles=1, grasps=40, seed=2)
    assert again["rows"] == result["rows"]


@pytest.mark.slow
def test_knn_params_small(tmp_path: Path, small_examples) -> None:
    from rockgrasp_drake.experiments.knn_params import run_knn_params

    result = run_knn_params(small_examples, tmp_path, cells=(0.01, 0.02), ks=(1, 3))
    assert len(result["rows"]) == 4
    assert all(0.0 <= r["rate_of_overlap"] <= 1.0 and r["rmse"] >= 0 for r in result["rows"])
    assert {r["features"] for r in result["rows"]} == {36 * 8, 18 * 4}
    assert (tmp_path / "knn_params.png").exists() and (tmp_path / "knn_params.md").exists()
