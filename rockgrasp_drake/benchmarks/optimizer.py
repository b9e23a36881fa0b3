"""``rockgrasp bench optimizer``: the entropy-search optimizers' decision overhead per step
(planner excluded).

[paper, *Anytime optimization with Entropy Search*], Figure 5(f): Greedy ES "needs more time than
the Grid Search in order to select the next grasp", and MC ES's two nested sampling loops make
it slower still. This benchmark times, at m = 100 (the paper's rotations) and m = 1000 candidates
with 1000 joint samples, the median ``propose() + observe()`` per step of

* Greedy ES (incremental pathwise samples: O(S m) a step),
* MC ES (fantasies × shortlist × samples × m a step; n_fantasies = 8, max_proposals = 100),
* and, for reference, one Greedy step done the textbook way: a fresh Cholesky of the posterior
  covariance and ``μ + L z`` (Eq. 2) every step (O(m³ + S m²)),

and reports how many times slower MC ES is. Targets: Greedy ES ≤ 1 ms a step at m = 100 and
≤ 10 ms at m = 1000. The objective is a cheap sum of sinusoids of θ (it does not affect the
timings, only which candidates get chosen). Run ``rockgrasp bench optimizer [--json]``, or
``python -m rockgrasp_drake.benchmarks.optimizer [--m 100 1000] [--samples 1000]
[--repeats 20] [--json]`` for other sizes.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Sequence

import numpy as np

from rockgrasp_drake.numerics.optimization import (
    GaussianProcess,
    GreedyEntropySearch,
    MonteCarloEntropySearch,
    entropy_terms,
    grasp_kernel,
    p_max_from_samples,
    rotation_candidates,
)

TARGET_MS = {100: 1.0, 1000: 10.0}
N_FANTASIES = 8
MAX_PROPOSALS = 100
WARMUP_STEPS = 5


def _objective(X: np.ndarray) -> np.ndarray:
    th = X[:, 0]
    return np.sin(3 * th) + 0.5 * np.cos(5 * th + 1.0) + 0.2 * np.sin(11 * th)


def _time_steps(opt, f: np.ndarray, steps: int) -> list[float]:
    """Seconds of ``propose + observe`` for ``steps`` steps after a few warm-up steps."""
    for _ in range(WARMUP_STEPS):  # the start (free) and the first few proposals
        i = opt.propose()
        opt.observe(i, float(f[i]))
    out = []
    for _ in range(steps):
        t0 = time.perf_counter()
        i = opt.propose()
        opt.observe(i, float(f[i]))
        out.append(time.perf_counter() - t0)
    return out


def _time_fresh_eq2(X: np.ndarray, f: np.ndarray, samples: int, rng, steps: int) -> list[float]:
    """Greedy steps with a fresh Cholesky + ``μ + L z`` every step (the direct Eq. 2)."""
    gp = GaussianProcess(X, grasp_kernel(), empirical_mean=True)
    evaluated = np.zeros(len(X), dtype=bool)
    i = 0
    out = []
    for step in range(WARMUP_STEPS + steps):
        t0 = time.perf_counter()
        gp.observe(i, float(f[i]))
        evaluated[i] = True
        scores = entropy_terms(p_max_from_samples(gp.sample(samples, rng)))
        scores[evaluated] = -np.inf
        i = int(np.argmax(scores))
        if step >= WARMUP_STEPS:
            out.append(time.perf_counter() - t0)
    return out


def bench_optimizer(
    m_values: Sequence[int] = (100, 1000),
    samples: int = 1000,
    repeats: int = 20,
    seed: int = 0,
    *,
    mc_repeats: int = 3,
    fresh_repeats: int = 3,
) -> dict:
    """Median per-step decision overhead (ms) of Greedy ES and MC ES for each ``m``.

    ``repeats`` timed Greedy steps (``mc_repeats`` MC ES steps, ``fresh_repeats`` Eq. 2
    reference steps) after ``WARMUP_STEPS`` untimed ones. Returns a JSON-ready dict of medians
    keyed by ``str(m)``, the set-up (prior factorisation + base draws) times and the ratio.
    """
    out: dict = {
        "m_values": [int(m) for m in m_values],
        "samples": int(samples),
        "mc_es": {"n_fantasies": N_FANTASIES, "max_proposals": MAX_PROPOSALS},
        "greedy_es_ms": {},
        "mc_es_ms": {},
        "mc_over_greedy": {},
        "greedy_eq2_fresh_ms": {},
        "greedy_es_setup_ms": {},
        "greedy_target_ms": {},
        "greedy_meets_target": {},
    }
    for m in m_values:
        key = str(int(m))
        X = rotation_candidates(int(m))
        f = _objective(X)
        kernel = grasp_kernel()
        t0 = time.perf_counter()
        greedy = GreedyEntropySearch(X, kernel, np.random.default_rng(seed), samples, start_index=0)
        out["greedy_es_setup_ms"][key] = 1e3 * (time.perf_counter() - t0)
        g = 1e3 * statistics.median(_time_steps(greedy, f, repeats))
        mc = MonteCarloEntropySearch(
            X,
            kernel,
            np.random.default_rng(seed),
            samples,
            N_FANTASIES,
            max_proposals=MAX_PROPOSALS,
            start_index=0,
        )
        c = 1e3 * statistics.median(_time_steps(mc, f, mc_repeats))
        fresh = _time_fresh_eq2(X, f, samples, np.random.default_rng(seed), fresh_repeats)
        out["greedy_es_ms"][key] = g
        out["mc_es_ms"][key] = c
        out["mc_over_greedy"][key] = c / g
        out["greedy_eq2_fresh_ms"][key] = 1e3 * statistics.median(fresh)
        target = TARGET_MS.get(int(m))
        out["greedy_target_ms"][key] = target
        out["greedy_meets_target"][key] = None if target is None else bool(g <= target)
    return out


def _table(r: dict) -> str:
    lines = [
        f"Decision overhead per step (propose + observe, planner excluded), "
        f"{r['samples']} samples; MC ES: {r['mc_es']['n_fantasies']} fantasies, "
        f"≤ {r['mc_es']['max_proposals']} candidates scored",
        "",
        "| m | Greedy ES ms | target ms | MC ES ms | MC / Greedy | Eq. 2 fresh ms | setup ms |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for m in r["m_values"]:
        k = str(m)
        target = r["greedy_target_ms"][k]
        lines.append(
            f"| {m} | {r['greedy_es_ms'][k]:.3f} | {'-' if target is None else target:} | "
            f"{r['mc_es_ms'][k]:.1f} | {r['mc_over_greedy'][k]:.0f}× | "
            f"{r['greedy_eq2_fresh_ms'][k]:.2f} | {r['greedy_es_setup_ms'][k]:.1f} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Print the table (or the JSON with ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--m", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    r = bench_optimizer(a.m, a.samples, a.repeats, a.seed)
    print(json.dumps(r, indent=2) if a.json else _table(r))


if __name__ == "__main__":
    main()
