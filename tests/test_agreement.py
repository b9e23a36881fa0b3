"""Grasp trials and their statistics: AUC and reliability against worked examples and brute
force, stratified choice, and trials in real physics that agree with a full episode."""

from pathlib import Path

import numpy as np
import pytest
from conftest import rock_pile_file

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.experiments.agreement import run_agreement, stratified_choice, summarize
from rockgrasp_drake.experiments.classification import (
    auc_interval,
    quantile_bins,
    reliability,
    roc_auc,
    roc_curve,
)
from rockgrasp_drake.robot.planning.objectives import OBJECTIVES


def test_auc_of_a_hand_worked_example():
    # Pairs (positive, negative): (0.35, 0.1) yes, (0.35, 0.4) no, (0.8, 0.1) yes, (0.8, 0.4)
    # yes: 3 of 4.
    assert roc_auc([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1]) == pytest.approx(0.75)
    # A tie between a positive and a negative counts one half: (0.5 vs 0.5) and (0.9 vs 0.5).
    assert roc_auc([0.5, 0.5, 0.9], [0, 1, 1]) == pytest.approx(0.75)
    assert np.isnan(roc_auc([0.1, 0.2], [1, 1]))


def test_auc_equals_brute_force_pair_counting_with_ties():
    rng = np.random.default_rng(3)
    scores = rng.integers(0, 6, 200).astype(float)  # many ties
    labels = rng.random(200) < 0.3 + 0.1 * scores
    pos, neg = scores[labels], scores[~labels]
    brute = (np.sum(pos[:, None] > neg[None, :]) + 0.5 * np.sum(pos[:, None] == neg[None, :])) / (
        len(pos) * len(neg)
    )
    assert roc_auc(scores, labels) == pytest.approx(brute, abs=1e-12)
    fpr, tpr = roc_curve(scores, labels)
    assert np.trapezoid(tpr, fpr) == pytest.approx(brute, abs=1e-12)  # the curve's area


def test_auc_interval_covers_and_collapses_on_perfect_separation():
    rng = np.random.default_rng(0)
    scores = rng.normal(size=300)
    labels = scores + rng.normal(size=300) > 0
    interval = auc_interval(scores, labels, seed=1, n_resamples=500)
    assert interval.low < interval.value < interval.high
    assert interval.high - interval.low < 0.15
    perfect = auc_interval([0.1, 0.2, 0.8, 0.9], [0, 0, 1, 1], n_resamples=200)
    assert (perfect.value, perfect.high) == (1.0, 1.0)


def test_reliability_of_a_hand_worked_example():
    rows = reliability(np.arange(1, 11), [0, 0, 0, 0, 1, 0, 1, 1, 1, 1], n_bins=5)
    assert [r["success_rate"] for r in rows] == [0.0, 0.0, 0.5, 1.0, 1.0]
    assert [(r["score_low"], r["score_high"]) for r in rows][2] == (5.0, 6.0)
    assert all(r["ci_low"] <= r["success_rate"] <= r["ci_high"] for r in rows)


def test_quantile_bins_split_ties_by_order():
    bins = quantile_bins(np.zeros(20), 10)
    assert np.bincount(bins).tolist() == [2] * 10


def test_stratified_choice_spreads_over_every_decile():
    rng = np.random.default_rng(0)
    quality = rng.normal(size=1000)
    chosen = stratified_choice(quality, 55, rng)
    assert len(set(chosen.tolist())) == 55
    per_bin = np.bincount(quantile_bins(quality, 10)[chosen], minlength=10)
    assert per_bin.tolist() == [5] * 5 + [6] * 5
    again = stratified_choice(quality, 55, np.random.default_rng(0).spawn(1)[0])
    assert len(again) == 55


def test_stratified_choice_from_chosen_deciles_only():
    """Only the deciles asked for, the count spread over them (the remainder to the top)."""
    rng = np.random.default_rng(1)
    quality = rng.normal(size=1000)
    chosen = stratified_choice(quality, 25, rng, bins_wanted=(9, 0))
    per_bin = np.bincount(quantile_bins(quality, 10)[chosen], minlength=10)
    assert per_bin.tolist() == [12] + [0] * 8 + [13]
    top = stratified_choice(quality, 10, rng, bins_wanted=(9,))
    assert np.all(quality[top] >= np.sort(quality)[-100])  # the best 100 of 1,000


def test_agreement_refuses_deciles_outside_one_to_ten(tmp_path):
    with pytest.raises(InputError, match="deciles"):
        run_agreement(None, None, tmp_path / "out", deciles=(0, 10))
    assert not (tmp_path / "out").exists()


def _row(outcome, **scores):
    base = dict.fromkeys(OBJECTIVES, 0.0) | {"knn": 0.0}
    return (
        base
        | scores
        | {
            "outcome": outcome,
            "success": outcome == "success",
            "robot_outcome": "success" if outcome in ("success", "slipped") else outcome,
        }
    )


def test_summary_leaves_out_grasps_the_arm_never_executed():
    rows = [
        _row("success", sum_max_h=2.0),
        _row("empty_grasp", sum_max_h=1.0),
        _row("no_ik", sum_max_h=3.0),  # not a physical outcome
        _row("slipped", sum_max_h=0.5),
    ]
    summary = summarize(rows)
    assert summary["executed"] == 3
    assert summary["robot_referee_agreement"] == pytest.approx(2 / 3)  # the slip seen as held
    auc = {r["score"]: r["auc"] for r in summary["auc"]}
    assert auc["sum_max_h"] == 1.0
    assert {r["outcome"]: r["count"] for r in summary["outcomes"]}["no_ik"] == 1


def test_experiment_agreement_small_writes_its_report_and_resumes(tmp_path, small_examples):
    """One 5-rock pile, 10 trials, through the CLI: the tables, the plots, one recording per
    outcome class, all readable; a rerun reads the stored block back instead of simulating."""
    import json
    import subprocess
    import sys

    from rockgrasp_drake.core.recording import verify_recording

    scenario = rock_pile_file(tmp_path, 5)
    out = tmp_path / "agreement"
    command = [
        sys.executable, "-m", "rockgrasp_drake.cli", "experiment", "agreement",
        "--scenario", str(scenario), "--examples", str(small_examples),
        "--piles", "1", "--trials", "10", "--seed", "3", "--out", str(out), "--json",
    ]  # fmt: skip
    first = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stderr[-2000:]
    result = json.loads(first.stdout.strip().splitlines()[-1])
    assert result["trials"] == 10
    counted = sum(row["count"] for row in result["outcomes"])
    assert counted == 10
    for name in ("agreement.md", "agreement_trials.csv", "agreement_auc.csv"):
        assert (out / name).stat().st_size > 0
    assert (out / "agreement_roc.png").read_bytes()[:4] == b"\x89PNG"
    for outcome, recording in result["recordings"].items():
        verify_recording(Path(recording["rrd"]))
        assert recording["outcome_again"] == outcome  # the same pile, the same trial
    stored = {p: p.stat().st_mtime_ns for p in (out / "items").glob("*.json")}
    assert len(stored) == 1
    again = subprocess.run([*command, "--no-record"], capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stderr[-2000:]
    assert json.loads(again.stdout.strip().splitlines()[-1])["outcomes"] == result["outcomes"]
    assert {p: p.stat().st_mtime_ns for p in stored} == stored  # read back, not run again


def test_a_block_on_the_pile_its_worker_kept_gives_a_fresh_settles_rows(
    small_scenario, small_examples
):
    """A worker keeps the pile it settled for its next block of that pile: the rows of block 1
    after block 0 are the rows of block 1 on a pile settled for it alone (each trial restores
    the settled state), and the pile is not settled again."""
    from pydrake.common.yaml import yaml_dump_typed

    from rockgrasp_drake.experiments import agreement
    from rockgrasp_drake.robot.detector import GraspDetector

    text = yaml_dump_typed(small_scenario)
    detector = GraspDetector.from_file(small_examples)
    agreement._last_pile.clear()
    fresh = agreement.trial_block(text, detector, 5, 0, 12, 1)["rows"]
    agreement._last_pile.clear()
    agreement.trial_block(text, detector, 5, 0, 12, 0)
    bench = agreement._last_pile["value"][1]
    kept = agreement.trial_block(text, detector, 5, 0, 12, 1)["rows"]
    assert agreement._last_pile["value"][1] is bench
    assert [r["trial"] for r in kept] == [10, 11]
    assert kept == fresh
    agreement.trial_block(text, detector, 6, 0, 12, 1)  # another pile: settled anew
    assert agreement._last_pile["value"][1] is not bench
    agreement._last_pile.clear()
