"""Clearing episodes in physics: the executor alone on one rock, and short closed-loop episodes."""

import dataclasses
import json

import numpy as np
import pytest
from pydrake.common.value import AbstractValue, Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageDepth32F

from rockgrasp_drake.core.recording import read_text_log, verify_recording
from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.jobs.collect import settle_and_perceive
from rockgrasp_drake.jobs.episode import CHECK_PERIOD_S, run_episode
from rockgrasp_drake.numerics.grasp import Grasp, GraspBatch
from rockgrasp_drake.robot.choice import NoCandidate, Selection
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.planning.hand_closing import HandClosingPlanner
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene
from rockgrasp_drake.robot.selection import SelectorConfig
from rockgrasp_drake.station.pile import make_pile_objects
from rockgrasp_drake.station.resting import RestingObjects
from rockgrasp_drake.systems.records import ActionRecord
from rockgrasp_drake.systems.rerun_actions import OUTCOME_ENTITY

#: Keys of an episode's JSON that measure the machine, not the episode.
TIMING_KEYS = ("wall_s", "real_time_factor", "total_wall_s", "selection_s", "planning_s")


class ScriptedSelector(LeafSystem):
    """Serves a fixed list of selections, one per request (the last one repeats): the
    GraspSelector's ports, for testing the executor on grasps chosen by hand."""

    def __init__(self, selections: list[Selection]) -> None:
        super().__init__()
        self._selections = selections
        self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F()))
        self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self._request = self.DeclareVectorInputPort("request", BasicVector(1))
        self.DeclareAbstractInputPort("avoid", Value[object](np.zeros((0, 3))))
        self.DeclareAbstractOutputPort("selection", lambda: Value[object](None), self._selection)
        self.DeclareVectorOutputPort(
            "served", 1, lambda context, out: out.SetFromVector(self._request.Eval(context))
        )

    def _selection(self, context, out) -> None:
        request = round(float(self._request.Eval(context)[0]))
        if request >= 1:
            out.set_value(self._selections[min(request, len(self._selections)) - 1])


def _selection(grasp: Grasp, plan) -> Selection:
    quality = 0.0 if plan is None else plan.quality
    return Selection(
        grasp=grasp,
        plan=plan,
        predicted_quality=quality,
        planned_quality=None if plan is None else quality,
        evaluations=0 if plan is None else 1,
        seconds=0.0,
        stop_reason="scripted",
        random_grasps=GraspBatch.from_grasps([grasp]),
        random_predictions=np.array([quality]),
        candidates=GraspBatch.from_grasps([grasp]),
        run=None,
    )


def _one_rock_scenario():
    """A scenario whose pile is one mid-sized rock (5-10 cm across) alone on the table."""
    scenario = load_scenario(default_scenario_path())
    scenario.pile.count = 1
    for seed in range(50):
        radius = make_pile_objects(scenario.pile, seed)[0].bounding_radius()
        if 0.035 < radius < 0.05:
            scenario.seed = seed
            return scenario
    raise AssertionError("no mid-sized rock in 50 seeds")


def _top_down_grasp(scenario) -> Selection:
    """The best of 12 top-down grasps at the rock's highest point, planned on its cloud."""
    perception = settle_and_perceive(scenario)
    points, _ = perception.graspable_points()
    top = points[np.argmax(points[:, 2])]
    planner = HandClosingPlanner(PerceivedScene(perception.points_W))
    best = None
    for theta in np.linspace(0, np.pi, 12, endpoint=False):
        grasp = Grasp((0.0, 0.0, -1.0), float(theta), 0.15, tuple(top))
        plan = planner.plan(grasp)
        if best is None or plan.quality > best[1].quality:
            best = (grasp, plan)
    grasp, plan = best
    return _selection(Grasp(grasp.approach, grasp.rotation, plan.opening, grasp.contact), plan)


@pytest.mark.slow
def test_executor_reports_no_ik_then_grasps_lifts_and_bins_a_rock(tmp_path, monkeypatch):
    """Also: the lifted rock is simulated while the hand may hold it (never locked), not on
    the way home, and rests (locked) in the bin."""
    scenario = _one_rock_scenario()
    unreachable = _selection(Grasp((0.0, 0.0, -1.0), 0.0, 0.1, (2.0, 0.0, 0.85)), None)
    good = _top_down_grasp(scenario)
    rrd = tmp_path / "one_rock.rrd"
    checks = []  # (time, held by the hand, locked after the check)
    update = RestingObjects.update

    def spy(self, root_context, in_hand=None):
        update(self, root_context, in_hand)
        checks.append((root_context.get_time(), bool(in_hand), bool(self.locked[0])))

    monkeypatch.setattr(RestingObjects, "update", spy)
    summary = run_episode(
        scenario,
        None,
        SelectorConfig(budget_s=None, budget_evals=1),
        max_actions=4,
        rrd_path=rrd,
        progress=lambda _: None,
        selector=ScriptedSelector([unreachable, good, NoCandidate("looked empty", empty=True)]),
    )
    first, second = summary["actions_detail"][:2]
    assert first["outcome"] == "failure" and first["reason"] == "no_ik"
    assert first["arm"] is None
    assert second["outcome"] == "success", second
    assert second["referee"] == {
        "action": 2,
        "success": True,
        "lifted": 1,
        "reason": None,
        "delivered": 1,
    }
    assert summary["robot_referee_agreement"] == 1.0
    assert summary["end_reason"] == "cleared" and summary["robot_end_reason"] == "pile_empty"
    assert summary["cleared"] == 1 and summary["remaining_in_pile"] == 0
    assert summary["actions"] == 2
    held = [t for t, in_hand, _ in checks if in_hand]
    assert held and not any(locked for _, in_hand, locked in checks if in_hand)
    # The way home (longer than 0.5 s here) is made with the hand open: nothing is held.
    assert held[-1] < second["t_end"] - 0.5, (held[-1], second["t_end"])
    assert any(locked for t, _, locked in checks if t > held[-1])  # then it rests in the bin
    assert {f.name for f in dataclasses.fields(ActionRecord)} == set(second) - {"referee"}
    verify_recording(rrd)
    outcomes = read_text_log(rrd, OUTCOME_ENTITY)
    assert len(outcomes) == 2 and "no_ik" in outcomes[0] and "success" in outcomes[1]


@pytest.fixture(scope="module")
def three_rocks():
    scenario = load_scenario(default_scenario_path())
    scenario.pile.count = 3
    return scenario


def _episode(scenario, examples, rrd=None, max_actions=4):
    return run_episode(
        scenario,
        GraspDetector.from_file(examples),
        SelectorConfig(selector="ges", budget_s=None, budget_evals=8),
        max_actions=max_actions,
        rrd_path=rrd,
        progress=lambda _: None,
    )


def test_short_episode_clears_a_rock_and_its_json_matches_its_recording(
    three_rocks, small_examples, tmp_path
):
    rrd = tmp_path / "episode.rrd"
    summary = _episode(three_rocks, small_examples, rrd)
    json.dumps(summary)  # the CLI's --json output
    assert summary["objects"] == 3
    assert summary["cleared"] >= 1
    assert summary["actions"] == len(summary["actions_detail"]) >= 1
    assert summary["successes"] + summary["failures"] == summary["actions"]
    assert summary["failures"] == sum(
        summary["failure_reasons"].get(r, 0)
        for r in ("no_ik", "collision", "empty_grasp", "slipped")
    )
    assert summary["sim_s"] > 0 and summary["real_time_factor"] > 0
    verify_recording(rrd)
    outcomes = read_text_log(rrd, OUTCOME_ENTITY)
    assert len(outcomes) == summary["actions"]
    for text, record in zip(outcomes, summary["actions_detail"], strict=True):
        assert record["outcome"] in text


def test_same_seed_gives_the_same_episode(three_rocks, small_examples):
    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k not in TIMING_KEYS}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    first = strip(_episode(three_rocks, small_examples, max_actions=2))
    second = strip(_episode(three_rocks, small_examples, max_actions=2))
    assert first == second
    assert first["actions"] == 2


@pytest.mark.slow
def test_a_fault_in_the_physics_fails_the_action_and_ends_the_episode_cleanly(
    monkeypatch, tmp_path
):
    import rockgrasp_drake.jobs.episode as episode_module

    real_advance = episode_module.advance

    def faulty(simulator, t):  # the injected fault: the solver fails 4 s into the episode
        if t > 6.0:
            raise RuntimeError("injected: the SAP solver failed to converge")
        real_advance(simulator, t)

    monkeypatch.setattr(episode_module, "advance", faulty)
    scenario = _one_rock_scenario()
    rrd = tmp_path / "fault.rrd"
    summary = run_episode(
        scenario,
        None,
        SelectorConfig(budget_s=None, budget_evals=1),
        max_actions=3,
        rrd_path=rrd,
        progress=lambda _: None,
        selector=ScriptedSelector([_top_down_grasp(scenario)]),
    )
    assert summary["end_reason"] == "physics_fault"
    assert summary["actions"] == 1
    (record,) = summary["actions_detail"]
    assert record["outcome"] == "failure" and record["reason"] == "physics_fault"
    assert "injected" in record["detail"]
    verify_recording(rrd)
    assert len(read_text_log(rrd, OUTCOME_ENTITY)) == 1


@pytest.mark.slow
def test_the_episode_ends_at_the_step_its_executor_is_done():
    """A Simulator monitor ends the episode at the step at which the executor's ``status`` says
    it is done (here the first selection offers nothing), not at the end of the runner's next
    check period."""
    scenario = _one_rock_scenario()
    summary = run_episode(
        scenario,
        None,
        SelectorConfig(budget_s=None, budget_evals=1),
        max_actions=3,
        progress=lambda _: None,
        selector=ScriptedSelector([NoCandidate("scripted: nothing to grasp")]),
    )
    assert summary["actions"] == 0
    assert summary["robot_end_reason"] == "no_candidate" == summary["end_reason"]
    assert summary["end_detail"] == "scripted: nothing to grasp"
    assert 0 < summary["sim_s"] < CHECK_PERIOD_S / 2


def test_status_answers_for_the_time_it_is_asked():
    """The status depends on the executor's state alone; which segment runs at a time, and the
    next boundary after it, are answered for the time asked (known segments)."""
    from rockgrasp_drake.systems.records import ExecutorStatus

    status = ExecutorStatus(
        done=False,
        action_number=1,
        grasp_point_W=(0.7, 0.0, 0.8),
        segments=(("transit", 2.0), ("approach", 3.0), ("close", 4.0), ("home", 9.0)),
        action=None,
        records=(),
        end_reason=None,
        end_detail=None,
    )
    assert [status.segment_at(t) for t in (1.0, 2.0, 3.5, 5.0, 20.0)] == [
        "transit",
        "approach",
        "close",
        "home",
        "home",
    ]
    assert [status.next_boundary(t) for t in (0.0, 2.0, 3.9, 9.0)] == [2.0, 3.0, 4.0, None]
    idle = dataclasses.replace(status, segments=(), action_number=None)
    assert idle.segment_at(1.0) is None and idle.next_boundary(1.0) is None
