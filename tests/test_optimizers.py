"""Known-answer tests of the anytime optimizers and the budgeted loop (fixed seeds)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.numerics.optimization import (
    Budget,
    GreedyEntropySearch,
    GridSearch,
    KnnOnly,
    MonteCarloEntropySearch,
    Optimizer,
    RandomSearch,
    grasp_kernel,
    robust_cholesky,
    rotation_candidates,
    run_optimizer,
)

M = 100
X = rotation_candidates(M)
KERNEL = grasp_kernel(0.3)


def _gp_function(seed: int) -> np.ndarray:
    """A random smooth periodic function of θ at the 100 rotations (a periodic-GP draw)."""
    L, _ = robust_cholesky(KERNEL(X, X), 1.0)
    return L @ np.random.default_rng(seed).standard_normal(M)


def _sinusoids(seed: int) -> np.ndarray:
    """A sum of three sinusoids of θ with random frequencies 1-4, phases and amplitudes."""
    rng = np.random.default_rng(1000 + seed)
    th = X[:, 0]
    f = np.zeros(M)
    for _ in range(3):
        f += rng.uniform(0.3, 1.0) * np.sin(rng.integers(1, 5) * th + rng.uniform(0, 2 * np.pi))
    return f


def _evaluations_to_optimum(opt, f: np.ndarray) -> int:
    """Evaluations until a candidate with the true maximum value has been evaluated."""
    top = float(np.max(f))
    n = 0
    while not opt.done():
        i = opt.propose()
        opt.observe(i, float(f[i]))
        n += 1
        if f[i] >= top - 1e-12:  # sinusoids with even frequencies have two equal maxima
            assert opt.best()[1] == float(f[i])
            return n
    raise AssertionError("all candidates evaluated without reaching the optimum")


def _mc(seed: int, start: int, **kw) -> MonteCarloEntropySearch:
    # Fewer samples and a shortlist keep the test fast; the benchmark uses the defaults.
    return MonteCarloEntropySearch(
        X,
        KERNEL,
        np.random.default_rng(seed),
        n_samples=300,
        n_fantasies=5,
        max_proposals=30,
        start_index=start,
        **kw,
    )


@pytest.mark.slow
@pytest.mark.parametrize("family", ["gp_draw", "sinusoids"])
def test_entropy_search_reaches_zero_regret_before_grid(family):
    make = _gp_function if family == "gp_draw" else _sinusoids
    counts: dict[str, list[int]] = {"grid": [], "greedy_es": [], "mc_es": []}
    for seed in range(10):
        f = make(seed)
        start = int(np.random.default_rng(500 + seed).integers(M))
        counts["grid"].append(_evaluations_to_optimum(GridSearch(M, start), f))
        greedy = GreedyEntropySearch(X, KERNEL, np.random.default_rng(seed), start_index=start)
        counts["greedy_es"].append(_evaluations_to_optimum(greedy, f))
        counts["mc_es"].append(_evaluations_to_optimum(_mc(seed, start), f))
    means = {k: float(np.mean(v)) for k, v in counts.items()}
    print(f"\nevaluations to zero regret ({family}, m={M}, 10 seeds): {means}")
    assert means["greedy_es"] < means["grid"]
    assert means["mc_es"] < means["grid"]


def test_greedy_first_proposal_is_the_start_then_follows_the_entropy_rule():
    f = _gp_function(0)
    opt = GreedyEntropySearch(X, KERNEL, np.random.default_rng(0), start_index=42)
    assert opt.best() == (42, -math.inf)
    assert opt.propose() == 42
    opt.observe(42, f[42])
    d = opt.diagnostics()
    scores = d["scores"].copy()
    scores[d["evaluated"]] = -np.inf
    assert opt.propose() == int(np.argmax(scores))
    assert 0.0 <= d["entropy"] <= math.log(M)
    assert d["p_max"].sum() == pytest.approx(1.0)


def test_greedy_ties_go_to_the_lowest_index():
    # No start, two joint samples: P_max is 1/2 at the two sample winners (equal scores
    # −½ log ½) and 0 elsewhere, so the lower of the two winners is proposed.
    opt = GreedyEntropySearch(X, KERNEL, np.random.default_rng(0), n_samples=2)
    winners = np.argmax(opt.sampler.samples(), axis=1)
    assert winners[0] != winners[1]
    assert opt.propose() == int(winners.min())
    # One sample: P_max is one-hot, every score is 0 (1 log 1 = 0 log 0 = 0) → index 0.
    one = GreedyEntropySearch(X, KERNEL, np.random.default_rng(0), n_samples=1)
    assert one.propose() == 0


def test_budget_counts_and_remaining():
    b = Budget(evaluations=3)
    assert b.remaining() == 3 and not b.exhausted()
    for _ in range(3):
        b.charge_evaluation()
    assert b.remaining() == 0 and b.exhausted()
    t = Budget(seconds=0.5)
    t.start()
    assert 0.0 < t.remaining() <= 0.5 and t.remaining_evaluations() == math.inf


def test_optimizers_are_deterministic_given_the_seed():
    f = _sinusoids(3)

    def run(seed):
        opt = GreedyEntropySearch(X, KERNEL, np.random.default_rng(seed), start_index=5)
        res = run_optimizer(opt, lambda i: float(f[i]), Budget(evaluations=15))
        return [s.index for s in res.trace]

    assert run(7) == run(7)


def test_grid_order_wraps_from_the_start():
    g = GridSearch(5, start_index=3, start_value=0.4)
    assert g.best() == (3, 0.4)
    order = []
    while not g.done():
        i = g.propose()
        order.append(i)
        g.observe(i, -float(i))
    assert order == [3, 4, 0, 1, 2]
    assert g.best() == (0, -0.0)


def test_random_search_is_a_permutation_with_the_start_first():
    r = RandomSearch(20, np.random.default_rng(1), start_index=7)
    order = []
    while not r.done():
        i = r.propose()
        order.append(i)
        r.observe(i, 1.0)
    assert order[0] == 7 and sorted(order) == list(range(20))


def test_knn_only_evaluates_nothing():
    k = KnnOnly(start_index=12, start_value=1.7)
    assert k.done() and k.best() == (12, 1.7)
    res = run_optimizer(k, lambda i: pytest.fail("must not evaluate"), Budget(seconds=1.0))
    assert res.evaluations == 0 and (res.best_index, res.best_value) == (12, 1.7)
    with pytest.raises(RuntimeError):
        k.propose()


def _all_optimizers(m: int, seed: int = 0) -> list[Optimizer]:
    Xm = rotation_candidates(m)
    return [
        GreedyEntropySearch(Xm, KERNEL, np.random.default_rng(seed), start_index=1),
        MonteCarloEntropySearch(
            Xm, KERNEL, np.random.default_rng(seed), n_samples=200, n_fantasies=4, start_index=1
        ),
        GridSearch(m, start_index=1),
        RandomSearch(m, np.random.default_rng(seed), start_index=1),
    ]


@pytest.mark.parametrize("n", [1, 7, 12, 30])
def test_evaluation_budgets_are_exact(n):
    m = 12
    f = np.cos(rotation_candidates(m)[:, 0])
    for opt in _all_optimizers(m):
        assert isinstance(opt, Optimizer)
        calls: list[int] = []

        def evaluate(i: int, calls: list[int] = calls) -> float:
            calls.append(i)
            return float(f[i])

        res = run_optimizer(opt, evaluate, Budget(evaluations=n))
        assert res.evaluations == len(calls) == min(n, m), opt.name
        assert len(set(calls)) == len(calls)
        assert res.stop_reason == ("done" if n >= m else "evaluations")
        assert res.best_value == max(f[calls])
        assert [s.best_value for s in res.trace] == list(np.maximum.accumulate(f[calls]))
        if opt.name.endswith("_es"):
            assert all(s.entropy is not None and s.entropy >= 0 for s in res.trace)


@pytest.mark.parametrize("seconds", [0.1, 0.25])
def test_wall_clock_budgets_hold_within_5_percent(seconds):
    f = _sinusoids(0)

    def slow(i: int) -> float:
        time.sleep(0.005)  # a fake planner: real time, no clock mocking
        return float(f[i])

    for opt in _all_optimizers(M):
        budget = Budget(seconds=seconds)
        res = run_optimizer(opt, slow, budget)
        assert res.elapsed <= 1.05 * seconds, (opt.name, res.elapsed)
        assert res.trace[-1].wall_time <= 1.05 * seconds
        assert res.evaluations >= 1, opt.name
        assert res.stop_reason in ("time", "no_time_for_next_step")
        assert res.best_value == max(s.value for s in res.trace)


@pytest.mark.slow
def test_a_cpu_time_budget_counts_computation_not_waiting():
    # A planner that waits 20 ms (another process has the core) and one that computes 20 ms:
    # on the CPU clock the waiting is free, on the wall clock both spend the budget.
    f = _sinusoids(1)

    def waits(i: int) -> float:
        time.sleep(0.02)
        return float(f[i])

    def computes(i: int) -> float:
        end = time.process_time() + 0.02
        while time.process_time() < end:
            pass
        return float(f[i])

    def run(evaluate, clock):
        return run_optimizer(GridSearch(M), evaluate, Budget(seconds=0.2, clock=clock))

    assert run(waits, time.perf_counter).evaluations <= 10
    waited = run(waits, time.process_time)
    assert waited.evaluations == M and waited.stop_reason == "done"
    computed = run(computes, time.process_time)
    assert 5 <= computed.evaluations <= 10 and computed.elapsed <= 1.05 * 0.2


def test_step_cost_estimate_guards_the_first_step():
    res = run_optimizer(
        GridSearch(5), lambda i: pytest.fail("no time"), Budget(0.01), step_cost_estimate=0.02
    )
    assert res.evaluations == 0 and res.stop_reason == "no_time_for_next_step"


@pytest.mark.parametrize(
    "make",
    [
        lambda: GridSearch(0),
        lambda: RandomSearch(0, np.random.default_rng()),
        lambda: GreedyEntropySearch(np.zeros((0, 1)), KERNEL, np.random.default_rng()),
        lambda: MonteCarloEntropySearch([], KERNEL, np.random.default_rng()),
        lambda: GreedyEntropySearch(X, KERNEL, np.random.default_rng(), start_index=M),
        lambda: GreedyEntropySearch(X, KERNEL, np.random.default_rng(), n_samples=0),
        lambda: GreedyEntropySearch(X, KERNEL, rng=0),
        lambda: GridSearch(5).observe(0, float("nan")),
        lambda: GreedyEntropySearch(X, KERNEL, np.random.default_rng()).observe(0, np.nan),
        lambda: GridSearch(5).observe(5, 1.0),
        lambda: KnnOnly(0, float("nan")),
        lambda: Budget(),
        lambda: Budget(seconds=0.0),
        lambda: Budget(seconds=-1.0),
        lambda: Budget(evaluations=0),
        lambda: Budget(seconds=float("nan")),
        lambda: run_optimizer(GridSearch(3), lambda i: 0.0, Budget(1), step_cost_estimate=-1),
    ],
)
def test_bad_input_raises_input_error(make):
    with pytest.raises(InputError):
        make()


def test_re_observing_and_nan_from_the_planner_raise():
    g = GridSearch(4)
    g.observe(0, 1.0)
    with pytest.raises(InputError):
        g.observe(0, 2.0)
    with pytest.raises(InputError):
        run_optimizer(GridSearch(4), lambda i: float("nan"), Budget(evaluations=2))
