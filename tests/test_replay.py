"""Recorded proposals read back (the decision trials' memo of each method's optimizer)."""

from __future__ import annotations

import numpy as np
import pytest

from rockgrasp_drake.numerics.optimization import (
    GreedyEntropySearch,
    grasp_kernel,
    rotation_candidates,
)
from rockgrasp_drake.numerics.optimization.budget import Budget, run_optimizer
from rockgrasp_drake.numerics.optimization.replay import (
    RecordedProposals,
    remember,
    replay_for,
    steps_at_most,
)


def _greedy(m: int = 60) -> GreedyEntropySearch:
    X = rotation_candidates(m)
    return GreedyEntropySearch(X, grasp_kernel(), np.random.default_rng(5), 200, start_index=0)


def _value(index: int) -> float:
    return float(np.sin(3.0 * index / 10.0))


def test_a_shorter_run_read_back_from_a_longer_one_is_the_run_itself() -> None:
    """Greedy ES for 12 steps, recorded; 5 steps read back from it give the same proposals,
    the same best and the same bookkeeping as 5 steps of a fresh optimizer."""
    memo: dict[str, list[int]] = {}
    long = RecordedProposals(_greedy())
    run_optimizer(long, _value, Budget(evaluations=12))
    remember(memo, "ges", long.proposed)
    assert len(memo["ges"]) == 12
    fresh = _greedy()
    want = run_optimizer(fresh, _value, Budget(evaluations=5))
    replay = replay_for(memo, "ges", 5)
    assert replay is memo["ges"]
    again = RecordedProposals(_greedy(), replay)
    got = run_optimizer(again, _value, Budget(evaluations=5))
    assert [s.index for s in got.trace] == [s.index for s in want.trace]
    assert (got.best_index, got.best_value) == (want.best_index, want.best_value)
    assert again.best() == fresh.best()
    remember(memo, "ges", again.proposed)  # shorter: the longer record stays
    assert len(memo["ges"]) == 12


def test_a_replay_that_runs_out_refuses_to_go_on() -> None:
    """Going on with the optimizer's own proposals would not be the longer run's (its generator
    has not moved as that run's did): the replay raises instead."""
    opt = RecordedProposals(_greedy(), [0, 7])
    opt.propose(), opt.observe(0, 0.0)
    opt.propose(), opt.observe(7, 0.0)
    with pytest.raises(RuntimeError, match="ran out after 2 steps"):
        opt.propose()


def test_nothing_is_read_back_unless_the_record_is_long_enough() -> None:
    memo = {"ges": [0, 3, 5]}
    assert replay_for(memo, "ges", 3) == [0, 3, 5]
    assert replay_for(memo, "ges", 4) is None
    assert replay_for(memo, "grid", 1) is None
    assert replay_for(memo, "ges", None) is None  # unbounded: run it
    assert replay_for(None, "ges", 1) is None


def test_the_steps_a_model_budget_can_buy() -> None:
    """1 s at 0.1 s a call after 0.1 s of perception: 9 evaluations (the first step free), one
    more proposal the loop may make before it finds no time to evaluate it, and one for
    rounding (the bound must never be short)."""
    kw = {"overhead_s": 0.1, "m": 1000}
    assert steps_at_most(None, 1.0, planner_s=0.1, step_s=0.0, **kw) == 11
    assert steps_at_most(None, 1.0, planner_s=0.1, step_s=0.9, **kw) == 3
    assert steps_at_most(8, 1.0, planner_s=0.1, step_s=0.0, **kw) == 8
    assert steps_at_most(None, 5.0, planner_s=1.57e-3, step_s=0.0, **kw) == 1000  # m caps it
    assert steps_at_most(40, None, planner_s=None, step_s=None, **kw) == 40
    assert steps_at_most(None, 1.0, planner_s=0.1, step_s=None, **kw) is None  # unknown step
    assert steps_at_most(None, 0.05, planner_s=0.1, step_s=0.0, **kw) == 2
