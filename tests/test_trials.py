"""Grasp trials in real physics, and the robot's own judgement of a grasp from its hand's joints.

The trial of a grasp from a saved settled state must be what the same grasp does inside a full
episode from that state; the robot (executor) and the referee must agree on a held rock and an
empty close; a slip (held after ``lift``, open after ``hold``) is judged from the joints alone.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.models import HAND_PROXIMAL_LIMITS
from rockgrasp_drake.jobs.episode import bins_of, hand_proximal_indices, run_episode
from rockgrasp_drake.jobs.trials import TrialBench
from rockgrasp_drake.numerics.grasp import Grasp
from rockgrasp_drake.robot.choice import NoCandidate
from rockgrasp_drake.robot.execution.arm_motion import ArmMotionPlanner
from rockgrasp_drake.robot.selection import SelectorConfig
from rockgrasp_drake.systems.grasp_executor import HELD_GAP, GraspExecutor, senses_object
from tests.test_episode import ScriptedSelector, _one_rock_scenario, _top_down_grasp


@pytest.fixture(scope="module")
def one_rock():
    scenario = _one_rock_scenario()
    bench = TrialBench(scenario)
    good = _top_down_grasp(scenario)
    return scenario, bench, good


@pytest.mark.slow
def test_a_trial_is_what_the_same_grasp_does_in_a_full_episode(one_rock):
    scenario, bench, good = one_rock
    trial = bench.try_grasp(good.grasp, good.plan)
    assert (trial.outcome, trial.robot_outcome, trial.lifted) == ("success", "success", 1)
    again = bench.try_grasp(good.grasp, good.plan)  # the pile restored: the same physics
    np.testing.assert_array_equal(again.hand_q, trial.hand_q)
    summary = run_episode(
        scenario,
        None,
        SelectorConfig(budget_s=None, budget_evals=1),
        max_actions=2,
        progress=lambda _: None,
        selector=ScriptedSelector([good, NoCandidate("looked empty", empty=True)]),
    )
    first = summary["actions_detail"][0]
    assert first["outcome"] == trial.robot_outcome
    assert first["referee"]["success"] and first["referee"]["lifted"] == trial.lifted
    assert summary["end_reason"] == "cleared"


@pytest.mark.slow
def test_a_trial_from_the_pregrasp_pose_lifts_as_from_home_in_less_simulated_time(one_rock):
    """Started at the pre-grasp pose (the arm placed at the end of its transit, the hand
    preshaped), the lone rock's grasp is lifted as from home; the transit it skipped is its
    shortest move (MIN_SEGMENT_S), everything after it the same script; a trial of either start
    repeats exactly (the pile and the arm planner's draws restored)."""
    from rockgrasp_drake.robot.execution.arm_motion import MIN_SEGMENT_S

    _, bench, good = one_rock
    home = bench.try_grasp(good.grasp, good.plan)
    pregrasp = bench.try_grasp(good.grasp, good.plan, start="pregrasp")
    assert (pregrasp.outcome, pregrasp.robot_outcome, pregrasp.lifted) == ("success", "success", 1)
    np.testing.assert_allclose(pregrasp.hand_q, home.hand_q, atol=0.05)
    executor = bench.episode.executor
    script = executor.state(
        executor.GetMyContextFromRoot(bench.simulator.get_context())
    ).action_script
    transit = script.segments[0]
    assert transit.name == "to_pregrasp"
    assert transit.path.duration == pytest.approx(MIN_SEGMENT_S)
    assert pregrasp.sim_s < home.sim_s - 1.0
    again = bench.try_grasp(good.grasp, good.plan, start="pregrasp")
    np.testing.assert_array_equal(again.hand_q, pregrasp.hand_q)
    with pytest.raises(InputError, match="start 'bin'"):
        bench.try_grasp(good.grasp, good.plan, start="bin")


def test_robot_and_referee_agree_on_an_empty_close(one_rock):
    _, bench, _ = one_rock
    points = bench.perception.points_W
    rock = bench.perception.graspable_points()[0].mean(axis=0)
    floor = points[np.linalg.norm(points[:, :2] - rock[:2], axis=1) > 0.15]
    spot = floor[np.argmin(np.linalg.norm(floor[:, :2] - bench.scenario.pile.center[:2], axis=1))]
    empty = bench.try_grasp(Grasp((0.0, 0.0, -1.0), 0.0, 0.12, tuple(spot)), None)
    assert (empty.outcome, empty.robot_outcome, empty.lifted) == ("empty_grasp", "empty_grasp", 0)
    proximal = empty.hand_q[hand_proximal_indices(bench.station.plant, bench.scenario.arms[0].hand)]
    assert not senses_object(proximal)  # every finger closed to its limit


def test_senses_object_from_the_proximal_joints():
    limit = HAND_PROXIMAL_LIMITS[1]
    assert not senses_object([limit, limit - 0.02, limit])
    assert senses_object([limit, limit - HELD_GAP - 0.01, limit])
    assert senses_object([1.0, 1.1, 0.9])


def test_executor_judges_a_slip_from_the_hand_alone(one_rock):
    """The executor alone, its hand input fixed by hand: closed on something at the end of
    ``lift``, open at the end of ``hold``: a slip, and the arm retreats."""
    scenario, bench, good = one_rock
    plant = bench.station.plant
    hand = scenario.arms[0].hand
    n_state = plant.num_multibody_states(plant.GetModelInstanceByName(hand))
    proximal = hand_proximal_indices(plant, hand)
    executor = GraspExecutor(
        ArmMotionPlanner(scenario, seed=0),
        [(arm.wam, arm.hand) for arm in scenario.arms],
        proximal,
        bins_of(bench.station),
        n_hand_state=n_state,
    )
    context = executor.CreateDefaultContext()
    executor.GetInputPort("selection").FixValue(context, good)
    executor.GetInputPort("served").FixValue(context, [1.0])

    def hand_closed_on(something: bool) -> None:
        q = np.zeros(n_state)
        q[proximal] = 1.2 if something else HAND_PROXIMAL_LIMITS[1]
        for arm in scenario.arms:
            executor.GetInputPort(f"{arm.hand}.state").FixValue(context, q)

    hand_closed_on(True)
    simulator = Simulator(executor, context)
    executor.start(context)
    simulator.AdvanceTo(0.1)
    st = executor.state(context)
    assert st.mode == "acting", st.records
    ends = {s.name: s.end_time for s in st.script.segments}
    simulator.AdvanceTo(ends["lift"] + 0.05)
    assert executor.state(context).held_after_lift
    hand_closed_on(False)
    simulator.AdvanceTo(ends["hold"] + 0.05)
    st = executor.state(context)
    assert (st.action.outcome, st.action.reason) == ("failure", "slipped")
    assert [s.name for s in st.script.segments] == ["release", "home"]  # the retreat


def _lone_rock_at_a_wall():
    """A scenario whose pile is one rock dropped within 1.5 cm of a tray wall, away from the
    corners (a corner rock is harder: the note of the issue *Grasps that hold* says why)."""
    from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
    from rockgrasp_drake.station.pile import drop_poses, make_pile_objects

    scenario = load_scenario(default_scenario_path())
    scenario.pile.count = 1
    center = np.asarray(scenario.pile.center)
    for seed in range(500):
        rock = make_pile_objects(scenario.pile, seed)[0]
        r = rock.bounding_radius()
        gap = np.abs(drop_poses([rock], scenario.pile, seed)[0].translation()[:2] - center[:2])
        at_wall = gap.max() > scenario.pile.area_half_extent - r - 0.015
        if 0.03 < r < 0.05 and at_wall and gap.min() < 0.08:
            scenario.seed = seed
            return scenario
    raise AssertionError("no rock dropped at a wall in 500 seeds")


def test_a_lone_rock_against_a_wall_is_cleared(small_examples):
    """The last-rock case: one rock at a wall, the real selector and executor; the robot keeps
    trying while its camera sees the rock, and stops when it sees the pile area empty."""
    from rockgrasp_drake.robot.detector import GraspDetector

    scenario = _lone_rock_at_a_wall()
    summary = run_episode(
        scenario,
        GraspDetector.from_file(small_examples),
        SelectorConfig(selector="ges", budget_s=None, budget_evals=8),
        max_actions=8,
        progress=lambda _: None,
    )
    assert summary["end_reason"] == "cleared", summary["actions_detail"]
    assert summary["robot_end_reason"] == "pile_empty"
    assert summary["cleared"] == 1
    assert summary["robot_referee_agreement"] == 1.0
