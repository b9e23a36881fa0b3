"""Trials set beside episodes: the reweighting and the episodes' pile sizes, worked by hand."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.experiments.trials_vs_episodes import compare, episode_actions


def test_the_trials_are_weighted_by_the_episodes_pile_sizes() -> None:
    """Trials: half of the 1-rock states succeed, all of the 2-rock ones. Episodes: two of
    three actions on 1 rock. Predicted: 2/3 · 0.5 + 1/3 · 1 = 0.667, as the episodes' own 2/3."""
    trials = {1: [True, False, True, False], 2: [True, True, True, True]}
    episodes = [[(2, True), (1, False), (1, True)], [(2, True), (1, True), (1, False)]]
    row = compare(trials, episodes)
    assert row["trials"] == 0.75 and row["trials_reweighted"] == 0.667
    assert row["episodes_per_action"] == 0.667 and row["actions"] == 6
    assert row["difference"] == 0.0 and row["agree"]
    assert row["ci_low"] <= 0.0 <= row["ci_high"]
    assert compare(trials, episodes) == row  # seeded: the same interval again


def test_a_clear_disagreement_is_said() -> None:
    trials = {3: [True] * 60}
    episodes = [[(3, False)] * 5 for _ in range(12)]
    row = compare(trials, episodes)
    assert row["difference"] == 1.0 and not row["agree"]


def test_the_pile_size_of_each_action_counts_the_objects_delivered_before_it(
    tmp_path: Path,
) -> None:
    episode = {
        "objects": 3, "selector": "ges", "budget_evals": 8, "budget_s": None,
        "actions_detail": [
            {"referee": {"success": True, "delivered": 1}},
            {"referee": {"success": False, "delivered": 0}},
            {"referee": None},  # not executed: not judged
            {"referee": {"success": True, "delivered": 2}},
        ],
    }  # fmt: skip
    (tmp_path / "a.json").write_text(json.dumps(episode))
    timed = {**episode, "budget_s": 1.0, "budget_evals": None}
    (tmp_path / "b.json").write_text(json.dumps(timed))
    assert episode_actions(tmp_path) == {("ges", 8): [[(3, True), (2, False), (2, True)]]}
    with pytest.raises(InputError, match="Figure 6 folder"):
        episode_actions(tmp_path / "missing")
