"""Decision trials: the paired statistics against worked examples, and real trials on real
settled states (every method on the same frame, a shared plan or grasp computed once)."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binom

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.experiments.decisions import (
    Level,
    level_rows,
    levels_of,
    mcnemar_exact,
    paired_rows,
    state_scenario,
)
from rockgrasp_drake.experiments.paired import bootstrap_mean_interval


@pytest.mark.parametrize(("a_only", "b_only"), [(0, 0), (5, 0), (1, 9), (3, 4), (12, 30)])
def test_mcnemar_exact_is_the_two_sided_binomial_tail(a_only: int, b_only: int) -> None:
    """Against the closed form: twice the smaller tail of Binomial(a_only + b_only, 1/2)."""
    n = a_only + b_only
    expected = 1.0 if n == 0 else min(1.0, 2 * binom.cdf(min(a_only, b_only), n, 0.5))
    assert mcnemar_exact(a_only, b_only) == pytest.approx(expected, rel=1e-9)
    assert mcnemar_exact(5, 0) == pytest.approx(2 / 32)  # the worked example: 2 · (1/2)^5


def _states(outcomes: dict[str, list[bool | None]]) -> list[dict]:
    n = len(next(iter(outcomes.values())))
    return [
        {"levels": {name: {"success": values[i]} for name, values in outcomes.items()}}
        for i in range(n)
    ]


def test_paired_rows_on_a_worked_example() -> None:
    """Ten states: a holds on 7, b on 4; a alone on 4 states, b alone on 1; a state where b
    found no candidate is left out of the pair (and of b's rate)."""
    a = [True, True, True, True, True, True, True, False, False, False]
    b = [True, True, False, False, False, False, True, True, False, None]
    levels = [Level("ges", 8), Level("grid", 8)]
    states = _states({"ges@8": a, "grid@8": b})
    (row,) = paired_rows(states, levels)
    assert (row["a"], row["b"], row["states"]) == ("grid@8", "ges@8", 9)
    assert (row["a_only"], row["b_only"]) == (1, 4)  # a is grid: grid alone on state 7
    d = [float(y) - float(x) for x, y in zip(a[:9], b[:9], strict=True)]
    assert row["mean_difference"] == round(np.mean(d), 3) == -0.333
    low, high = bootstrap_mean_interval(d)
    assert (row["ci_low"], row["ci_high"]) == (round(low, 3), round(high, 3))
    assert row["mcnemar_p"] == round(2 * binom.cdf(1, 5, 0.5), 4) == 0.375
    rates = {r["selector"]: r for r in level_rows(states, levels)}
    assert (rates["ges"]["states"], rates["ges"]["successes"]) == (10, 7)
    assert (rates["grid"]["states"], rates["grid"]["successes"]) == (9, 4)


def test_a_method_without_a_budget_is_one_level_paired_at_every_budget() -> None:
    levels = levels_of(("ges", "knn"), (2, 8))
    assert [lv.name for lv in levels] == ["ges@2", "ges@8", "knn"]
    states = _states({"ges@2": [True, False], "ges@8": [True, True], "knn": [False, False]})
    pairs = [(r["budget_evals"], r["a"], r["b"]) for r in paired_rows(states, levels)]
    assert pairs == [(2, "knn", "ges@2"), (8, "knn", "ges@8")]


def test_the_state_mix_runs_from_one_object_to_the_full_pile() -> None:
    scenario = load_scenario(default_scenario_path())
    mix = [state_scenario(scenario, 0, i) for i in range(12)]
    assert [s.pile.count for s in mix] == [*range(1, 12), 1]
    assert len({s.seed for s in mix}) == 12  # each state its own pile
    assert state_scenario(scenario, 0, 3).seed == mix[3].seed  # seeded: the same again
    assert scenario.pile.count == 11  # the base scenario is not changed


@pytest.mark.slow
def test_decision_trials_share_plans_and_grasps_and_the_memo_changes_nothing(
    tmp_path: Path, small_examples: Path
) -> None:
    """Real decision trials on two settled states (1 and 2 rocks), Greedy ES, MC ES and Grid
    at 2 and 4 evaluations and in 0.3 and 0.5 model seconds at the paper's planner cost, and
    the k-NN: with the memo, each distinct grasp ran in physics once, each method's optimizer
    once (its shorter runs read back) and a plan made for one level was read back for
    another; without it, every choice ran afresh, with the same choices and outcomes."""
    from rockgrasp_drake.experiments.decisions import Questions, run_decisions
    from rockgrasp_drake.robot.detector import GraspDetector

    scenario = load_scenario(default_scenario_path())
    detector = GraspDetector.from_file(small_examples)
    questions = Questions(
        methods=("ges", "mces", "grid", "knn"), budgets=(2, 4), budgets_s=(0.3, 0.5),
        curve_costs=(),
    )  # fmt: skip
    runs = {}
    for memo in (True, False):
        runs[memo] = run_decisions(
            scenario, detector, tmp_path / f"memo_{memo}", questions=questions, states=2,
            memo=memo,
        )  # fmt: skip
    with_memo, without = runs[True], runs[False]
    for key in ("rows", "paired", "model_rows", "model_paired"):
        assert with_memo[key] == without[key], key
    assert with_memo["cost"]["decisions"] == without["cost"]["decisions"] == 2 * 13
    assert without["cost"]["physics_executions"] == 26
    assert with_memo["cost"]["planner_calls_saved"] >= 2 * 2  # ges@2's two, on each state
    assert without["cost"]["planner_calls_saved"] == 0
    # Each state's choices are stored, so a rerun resumes without trials; with the memo, one
    # execution per distinct grasp chosen on a state.
    items = sorted((tmp_path / "memo_True" / "items").glob("*.json"))
    assert len(items) == 2
    stored = [json.loads(p.read_text())["result"] for p in items]
    assert sorted(s["objects"] for s in stored) == [1, 2]
    distinct = sum(len({v["grasp"] for v in s["levels"].values()}) for s in stored)
    assert with_memo["cost"]["physics_executions"] == distinct
    # 0.5 s at 0.1 s a call, after 0.1 s of perception, buys Greedy ES 3 evaluations (a fourth
    # does not fit with the loop's safety factor).
    assert stored[0]["levels"]["ges@0.5s/100ms"]["evaluations"] == 3
    # Choice by choice the same: a shorter run read back from the longer one (the anytime
    # property) is what a run of that budget chooses.
    fresh = sorted((tmp_path / "memo_False" / "items").glob("*.json"))
    for a, b in zip(items, fresh, strict=True):
        mine, theirs = (json.loads(x.read_text())["result"]["levels"] for x in (a, b))
        assert mine == theirs
    again = run_decisions(
        scenario, detector, tmp_path / "memo_True", questions=questions, states=2
    )
    assert again["rows"] == with_memo["rows"]
    for name in ("decisions.png", "decisions_model.png"):
        assert (tmp_path / "memo_True" / name).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_a_later_run_on_the_same_states_reuses_the_memo_folder(
    tmp_path: Path, small_examples: Path
) -> None:
    """Decision trials in evaluations, then in model seconds on the same state and memo
    folder: the second executes only grasps the first did not choose and reads each method's
    proposals back, and its results are those of the same run with no memo at all."""
    from rockgrasp_drake.experiments.decisions import Questions, run_decisions
    from rockgrasp_drake.robot.detector import GraspDetector

    scenario = load_scenario(default_scenario_path())
    detector = GraspDetector.from_file(small_examples)
    methods = ("ges", "mces", "grid")
    memo = tmp_path / "memo"
    first = Questions(methods=methods, budgets=(2, 4), budgets_s=(), curve_costs=())
    run_decisions(scenario, detector, tmp_path / "evals", questions=first, states=1, memo_dir=memo)
    (kept,) = memo.glob("state_*.json")
    proposals = json.loads(kept.read_text())["proposals"]
    assert sorted(k.split(":")[0] for k in proposals) == sorted(methods)
    assert all(len(v) == 4 for v in proposals.values())  # each method's longest run, recorded
    later = Questions(methods=methods, budgets=(), budgets_s=(0.3, 0.5), curve_costs=())
    runs = {}
    for name, kw in (("shared", {"memo_dir": memo}), ("alone", {"memo": False})):
        runs[name] = run_decisions(
            scenario, detector, tmp_path / name, questions=later, states=1, **kw
        )
    shared, alone = runs["shared"], runs["alone"]
    assert shared["model_rows"] == alone["model_rows"]
    levels = {
        name: json.loads(next((tmp_path / name / "items").glob("*.json")).read_text())["result"]
        for name in runs
    }
    assert levels["shared"]["levels"] == levels["alone"]["levels"]
    assert shared["cost"]["physics_executions"] < alone["cost"]["physics_executions"] == 6


@pytest.mark.slow
def test_trials_from_the_pregrasp_pose_keep_their_own_memo_and_store(
    tmp_path: Path, small_examples: Path
) -> None:
    """--trial-start pregrasp on the same state and memo folder: the same choices (a trial's
    start does not change what is chosen), executed again under their own memo key rather
    than read from the trials from home; a folder of one start refuses a run of the other."""
    from rockgrasp_drake.experiments.decisions import Questions, run_decisions
    from rockgrasp_drake.robot.detector import GraspDetector

    scenario = load_scenario(default_scenario_path())
    detector = GraspDetector.from_file(small_examples)
    questions = Questions(methods=("ges",), budgets=(2,), budgets_s=(), curve_costs=())
    memo = tmp_path / "memo"
    runs = {}
    for start in ("home", "pregrasp"):
        runs[start] = run_decisions(
            scenario, detector, tmp_path / start, questions=questions, states=1,
            memo_dir=memo, trial_start=start,
        )  # fmt: skip
        assert runs[start]["cost"]["physics_executions"] == 1
    assert len(list(memo.glob("state_*.json"))) == 2
    stored = {
        start: json.loads(next((tmp_path / start / "items").glob("*.json")).read_text())
        for start in runs
    }
    home, pregrasp = (stored[s]["result"]["levels"]["ges@2"] for s in ("home", "pregrasp"))
    assert home["grasp"] == pregrasp["grasp"]
    if home["outcome"] in ("no_ik", "collision"):  # unreachable from either start
        assert pregrasp["outcome"] == home["outcome"]
    else:
        assert pregrasp["outcome"] in ("success", "empty_grasp", "slipped")
    assert stored["pregrasp"]["fingerprint"]["trial_start"] == "pregrasp"
    assert "trial_start" not in stored["home"]["fingerprint"]
    with pytest.raises(InputError, match="trial_start"):
        run_decisions(
            scenario, detector, tmp_path / "home", questions=questions, states=1,
            memo_dir=memo, trial_start="pregrasp",
        )  # fmt: skip


def test_a_difference_is_turned_around_when_its_pair_is_stored_the_other_way() -> None:
    from rockgrasp_drake.experiments.decisions import difference

    stored = [
        {"budget_s": 1.0, "a": "grid@1s/100ms", "b": "ges@1s/100ms", "mean_difference": -0.2,
         "ci_low": -0.3, "ci_high": -0.1, "a_only": 1, "b_only": 5, "states": 20,
         "mcnemar_p": 0.2},
    ]  # fmt: skip
    row = difference(stored, "ges", "grid", 1.0)
    assert (row["a"], row["b"], row["mean_difference"]) == ("ges@1s/100ms", "grid@1s/100ms", 0.2)
    assert (row["ci_low"], row["ci_high"], row["a_only"], row["b_only"]) == (0.1, 0.3, 5, 1)
    assert difference(stored, "grid", "ges", 1.0)["mean_difference"] == -0.2
    assert difference(stored, "ges", "grid", 5.0) is None


def test_every_level_of_every_question_once() -> None:
    """The questions share levels where they meet: the curve at the paper's cost is the
    model sweep's 1 s and 5 s, and the k-NN is one level."""
    from rockgrasp_drake.experiments.decisions import Questions

    questions = Questions(
        methods=("ges", "grid", "mces", "knn"), budgets=(8,), budgets_s=(1.0, 5.0),
        planner_cost_s=0.1, curve_costs=(0.1, 1.0), curve_budgets_s=(1.0, 5.0),
    )  # fmt: skip
    names = [lv.name for lv in questions.levels()]
    assert len(names) == len(set(names))
    assert names[:4] == ["ges@8", "grid@8", "mces@8", "knn"]
    assert "ges@5s/100ms" in names and "mces@1s/1000ms" in names
    assert len(names) == 4 + 6 + 6  # evaluations, model seconds, the curve at 1 s a call
    with pytest.raises(InputError, match="at least one of them"):
        Questions(budgets=(), budgets_s=(), curve_costs=())
    with pytest.raises(InputError, match="--curve-costs"):
        Questions(curve_costs=(0.0,))


@pytest.mark.slow
def test_the_planner_cost_curve_runs_decision_trials_at_each_cost(
    tmp_path: Path, small_examples: Path
) -> None:
    """One state, two costs: at 1 s a call a 1 s budget buys one evaluation at most (the
    perception takes 0.1 s), at this planner's own cost many; a row per cost and pair."""
    from rockgrasp_drake.experiments.decisions import Questions, run_decisions
    from rockgrasp_drake.robot.detector import GraspDetector

    scenario = load_scenario(default_scenario_path(), text="{pile: {count: 2}}")
    questions = Questions(
        methods=("ges",), budgets=(), budgets_s=(), curve_costs=(1.57e-3, 1.0),
        curve_budgets_s=(1.0,),
    )  # fmt: skip
    result = run_decisions(
        scenario, GraspDetector.from_file(small_examples), tmp_path, questions=questions, states=1
    )
    assert [(r["planner_cost_s"], r["difference"]) for r in result["curve"]] == [
        (1.57e-3, "ges - grid"), (1.57e-3, "mces - ges"), (1.0, "ges - grid"), (1.0, "mces - ges")
    ]  # fmt: skip
    (item,) = (tmp_path / "items").glob("*.json")
    levels = json.loads(item.read_text())["result"]["levels"]
    evaluations = {name: level["evaluations"] for name, level in levels.items()}
    assert evaluations["ges@1s/1.57ms"] > 50
    assert max(v for k, v in evaluations.items() if k.endswith("/1000ms")) <= 1
    assert (tmp_path / "planner_cost.png").read_bytes()[:4] == b"\x89PNG"
    # Claims 1 (at 1 s a call) and 3 (the growth from this planner's cost) are judged.
    assert {r["claim"][0] for r in result["claims"]} == {"1", "3"}
    assert "Greedy ES beats Grid" in (tmp_path / "claims.md").read_text()


def test_a_state_memo_is_read_back_refused_when_torn_and_ignored_when_another_states(
    tmp_path: Path,
) -> None:
    from rockgrasp_drake.experiments.decisions import StateMemo

    memo = StateMemo.load(tmp_path, "abc")
    memo.proposals["ges:1"] = [0, 4, 2]
    memo.outcomes["g1"] = {"outcome": "success", "robot_outcome": "success", "success": True}
    memo.save()
    again = StateMemo.load(tmp_path, "abc")
    assert (again.proposals, again.outcomes) == (memo.proposals, memo.outcomes)
    path = tmp_path / "state_abc.json"
    path.write_text(path.read_text().replace('"key": "abc"', '"key": "xyz"'))
    assert StateMemo.load(tmp_path, "abc").proposals == {}  # another state's: not used
    path.write_text('{"key": "abc", "propos')
    with pytest.raises(InputError, match=r"decision memo .*state_abc.json: a readable JSON memo"):
        StateMemo.load(tmp_path, "abc")
    assert StateMemo.load(None, "abc").path is None  # no folder: a memo of this run only
