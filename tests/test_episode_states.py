"""The states an episode's decisions faced: kept beside its summary, and a trial started from one
does what the episode did there (the known answer is the episode itself)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.scenario import scenario_from_yaml
from rockgrasp_drake.experiments.episodes import decision_states
from rockgrasp_drake.jobs.trials import TrialBench
from rockgrasp_drake.numerics.grasp import Grasp
from rockgrasp_drake.robot.planning.hand_closing import HandClosingPlanner
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene
from rockgrasp_drake.robot.planning.plans import PlannerConfig


@pytest.fixture(scope="module")
def fig6_folder(tmp_path_factory, small_examples) -> Path:
    """A real Figure 6 folder: Greedy ES at both budgets on one pile of 2 rocks."""
    out = tmp_path_factory.mktemp("fig6")
    args = ["experiment", "fig6", "--out", str(out), "--examples", str(small_examples)]
    args += ["--piles", "1", "--max-actions", "2", "--selector", "ges", "--workers", "2"]
    args += ["--scenario-text", "{pile: {count: 2}}", "--no-record"]
    done = subprocess.run(
        [sys.executable, "-m", "rockgrasp_drake.cli", *args],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return out


def _episodes(folder: Path) -> list[Path]:
    return sorted((folder / "episodes").glob("*.json"))


def test_each_action_of_an_episode_keeps_the_state_it_began_in(fig6_folder: Path) -> None:
    """One state per action, numbered as the summary's actions, every object's pose a rigid
    transform; the first is the settled pile, the objects in the pile area."""
    episodes = _episodes(fig6_folder)
    assert len(episodes) == 2
    for path in episodes:
        summary = json.loads(path.read_text())
        actions, X_WB = decision_states(path)
        assert list(actions) == [a["action"] for a in summary["actions_detail"]]
        assert X_WB.shape == (len(actions), summary["objects"], 4, 4)
        R = X_WB[..., :3, :3]
        np.testing.assert_allclose(
            R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-9
        )
        scenario = scenario_from_yaml(summary["cell"]["scenario"])
        p_first = X_WB[0, :, :2, 3]
        half = scenario.pile.area_half_extent
        assert np.all(np.abs(p_first - np.asarray(scenario.pile.center)[:2]) <= half + 0.05)


def test_a_trial_from_an_episodes_state_does_what_the_episode_did(fig6_folder: Path) -> None:
    """The episode's own grasp, planned on what the trial bench started from the state its
    action began in sees, and executed there, has the episode's outcome, action by action (an
    action the arm could not execute is not executed in the trial either)."""
    path = _episodes(fig6_folder)[0]
    summary = json.loads(path.read_text())
    scenario = scenario_from_yaml(summary["cell"]["scenario"])
    _, X_WB = decision_states(path)
    planner_config = PlannerConfig.up_to(summary["cell"]["config"]["max_opening"])
    for action, X in zip(summary["actions_detail"], X_WB, strict=True):
        g = action["grasp"]
        grasp = Grasp(
            approach=tuple(g["approach"]),
            rotation=g["rotation"],
            opening=g["opening"],
            contact=tuple(g["contact"]),
        )
        bench = TrialBench(scenario, start_poses=X)
        planner = HandClosingPlanner(PerceivedScene(bench.perception.points_W), planner_config)
        tried = bench.try_grasp(grasp, planner.plan(grasp))
        if action["referee"] is None:  # not executed: the arm had no way to the grasp
            assert tried.outcome == action["reason"], action
        else:
            assert tried.success == action["referee"]["success"], action


def test_decision_trials_start_from_a_seeded_sample_of_the_episodes_states(
    fig6_folder: Path, small_examples: Path
) -> None:
    """--states-from: the sample is the same for the same seed and a larger one keeps the
    smaller; each state's pile size is the objects not yet delivered before its action; asking
    more states than the episodes kept is said, not padded."""
    from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
    from rockgrasp_drake.experiments.decisions import Questions, episode_states, run_decisions
    from rockgrasp_drake.robot.detector import GraspDetector

    total = sum(len(decision_states(p)[0]) for p in _episodes(fig6_folder))
    two, digest = episode_states(fig6_folder, 2, seed=3)
    every, same_digest = episode_states(fig6_folder, total, seed=3)
    assert digest == same_digest  # a run that grows keeps its stored states
    assert [s["source"] for s in two] == [s["source"] for s in every[:2]]
    assert len({s["source"] for s in every}) == total
    with pytest.raises(InputError, match="found"):
        episode_states(fig6_folder, total + 1, seed=3)
    firsts = [s for s in every if s["source"].endswith("#1")]
    assert firsts and all(s["objects"] == 2 for s in firsts)

    result = run_decisions(
        load_scenario(default_scenario_path()),
        GraspDetector.from_file(small_examples),
        fig6_folder / "decisions",
        questions=Questions(methods=("ges",), budgets=(2,), budgets_s=(), curve_costs=()),
        states=2,
        seed=3,
        states_from=fig6_folder,
        episodes=fig6_folder,
    )
    items = sorted((fig6_folder / "decisions" / "items").glob("*.json"))
    stored = [json.loads(p.read_text())["result"] for p in items]
    assert sorted(s["source"] for s in stored) == sorted(s["source"] for s in two)
    by_source = {s["source"]: s["objects"] for s in every}
    assert all(s["objects"] == by_source[s["source"]] for s in stored)
    assert result["cost"]["decisions"] == 2
    grown = run_decisions(
        load_scenario(default_scenario_path()),
        GraspDetector.from_file(small_examples),
        fig6_folder / "decisions",
        questions=Questions(methods=("ges",), budgets=(2,), budgets_s=(), curve_costs=()),
        states=3,
        seed=3,
        states_from=fig6_folder,
    )
    assert grown["cost"]["states"] == 3  # the first two read back, one more decided
