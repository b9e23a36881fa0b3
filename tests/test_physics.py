"""Named physics: the reference configuration, a trial bench that starts from another's pile,
and the agreement table of ``experiment physics`` against a hand-worked example."""

import numpy as np
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.physics import REFERENCE_TIME_STEP, describe, with_physics
from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.experiments.physics import candidate_scenario, floor_candidate, summarize
from rockgrasp_drake.jobs.trials import TrialBench
from tests.test_trials import one_rock  # noqa: F401  (the fixture)


def test_reference_is_sap_at_2_ms_and_leaves_the_scenario_alone():
    scenario = load_scenario(default_scenario_path())
    own_step = scenario.plant_config.time_step
    reference = with_physics(scenario, "reference")
    plant = reference.plant_config
    assert plant.time_step == REFERENCE_TIME_STEP == 0.002
    assert plant.discrete_contact_approximation == "sap"
    assert plant.contact_model == "hydroelastic_with_fallback"
    assert plant.penetration_allowance == scenario.plant_config.penetration_allowance
    assert reference.pile.collision_vertices is None  # the full hulls
    assert reference.pile.wake_gap is None  # the grasp's neighbours awake for the whole action
    assert scenario.plant_config.time_step == own_step  # a copy, not the scenario changed
    assert with_physics(scenario, "scenario") is scenario
    assert candidate_scenario(scenario, "5 ms").plant_config.time_step == pytest.approx(0.005)
    with pytest.raises(InputError, match="--physics fast"):
        with_physics(scenario, "fast")


def test_a_candidate_file_brings_its_plant_hulls_and_wake_gap(tmp_path):
    scenario = load_scenario(default_scenario_path())
    lines = [
        ln
        for ln in default_scenario_path().read_text().splitlines()
        if not ln.startswith(("  collision_vertices:", "  wake_gap:"))
    ]
    text = "\n".join(lines).replace("  time_step: 0.005", "  time_step: 0.004")
    text = text.replace("pile:\n", "pile:\n  collision_vertices: 40\n  wake_gap: 0.07\n", 1)
    other = tmp_path / "candidate.yaml"
    other.write_text(text + "\n")
    candidate = candidate_scenario(scenario, str(other))
    assert candidate.plant_config.time_step == pytest.approx(0.004)
    assert (candidate.pile.collision_vertices, candidate.pile.wake_gap) == (40, 0.07)
    assert candidate.pile.count == scenario.pile.count and candidate.seed == scenario.seed
    assert "woken within 7 cm" in describe(candidate)
    reference = with_physics(candidate, "reference")
    assert (reference.pile.collision_vertices, reference.pile.wake_gap) == (None, None)


def test_the_floor_is_the_reference_with_a_step_5_percent_longer():
    scenario = load_scenario(default_scenario_path())
    assert floor_candidate() == "reference 2.1 ms"
    floor = candidate_scenario(scenario, floor_candidate())
    reference = with_physics(scenario, "reference")
    assert floor.plant_config.time_step == pytest.approx(1.05 * REFERENCE_TIME_STEP)
    assert floor.pile == reference.pile  # the full hulls, whatever the scenario's
    for field in ("discrete_contact_approximation", "contact_model", "penetration_allowance"):
        assert getattr(floor.plant_config, field) == getattr(reference.plant_config, field)
    assert reference.plant_config.time_step == REFERENCE_TIME_STEP  # a copy was changed


@pytest.mark.slow
def test_a_bench_started_from_another_tries_grasps_on_the_same_pile(one_rock):  # noqa: F811
    scenario, bench, good = one_rock
    twin = TrialBench(scenario, start_from=bench)
    plant, twin_plant = bench.station.plant, twin.station.plant
    np.testing.assert_array_equal(
        twin_plant.GetPositions(twin_plant.GetMyContextFromRoot(twin._saved)),
        plant.GetPositions(plant.GetMyContextFromRoot(bench._saved)),
    )
    assert twin.perception is bench.perception
    trial, again = bench.try_grasp(good.grasp, good.plan), twin.try_grasp(good.grasp, good.plan)
    assert (again.outcome, again.lifted) == (trial.outcome, trial.lifted) == ("success", 1)
    np.testing.assert_allclose(again.hand_q, trial.hand_q, atol=1e-6)


def _row(reference: str, candidate: str, walls: tuple[float, float]) -> dict:
    return {
        "reference: outcome": reference,
        "reference: wall_s": walls[0],
        "4 ms: outcome": candidate,
        "4 ms: wall_s": walls[1],
    }


def test_agreement_table_of_a_hand_worked_example():
    rows = [
        _row("success", "success", (8.0, 4.0)),
        _row("empty_grasp", "success", (6.0, 2.0)),
        _row("empty_grasp", "slipped", (9.0, 3.0)),
        _row("slipped", "empty_grasp", (10.0, 5.0)),
        _row("no_ik", "no_ik", (0.1, 0.1)),  # not executed: not counted
    ]
    (row,) = summarize(rows, ("4 ms",))
    assert row["trials"] == 4
    assert row["agree_held"] == 3  # held or not: all but the second
    assert row["agreement"] == pytest.approx(0.75)
    assert row["ci_low"] < 0.75 < row["ci_high"]
    assert row["agree_class"] == 1  # the same class: only the first
    assert (row["held_only_reference"], row["held_only_candidate"]) == (0, 1)
    assert row["held_by_both"] == 1
    assert row["success_reference"] == pytest.approx(0.25)
    assert row["success_candidate"] == pytest.approx(0.5)
    assert row["speedup"] == pytest.approx(np.median([2.0, 3.0, 3.0, 2.0]))
    assert row["trial_wall_s"] == pytest.approx(3.5)


@pytest.mark.slow
def test_the_reference_as_its_own_candidate_agrees_on_every_trial(
    tmp_path, small_scenario, small_examples
):
    """``run_physics`` end to end, with a known answer: a candidate that is the reference itself
    (SAP at its 2 ms step) holds or drops every grasp as the reference does, outcome class and
    all; the tables and the page are written."""
    from rockgrasp_drake.experiments.physics import REFERENCE_AT, run_physics
    from rockgrasp_drake.robot.detector import GraspDetector

    same = f"{REFERENCE_AT}{REFERENCE_TIME_STEP * 1000:g} ms"
    result = run_physics(
        small_scenario,
        GraspDetector.from_file(small_examples),
        tmp_path,
        candidates=(same,),
        piles=1,
        trials=3,
        seed=5,
    )
    (row,) = result["physics"]
    assert row["trials"] >= 1
    assert row["agree_held"] == row["agree_class"] == row["trials"] and row["agreement"] == 1.0
    assert row["held_only_reference"] == row["held_only_candidate"] == 0
    assert row["success_reference"] == row["success_candidate"]
    assert (tmp_path / "physics.md").is_file() and (tmp_path / "physics_trials.csv").is_file()
