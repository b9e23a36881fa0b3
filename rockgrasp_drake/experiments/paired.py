"""Paired comparison of two methods run on the same seeded piles.

Every method of a clearing experiment clears the same piles (the cell's pile seed is the pile's,
not the method's), so the evidence that method A beats method B is in the per-pile differences
``A − B``, not in two means whose spreads overlap: the pile's own difficulty cancels. Reported
for each pair: the mean difference, its bootstrap 95 % interval (piles resampled with
replacement, percentile interval) and the two-sided Wilcoxon signed-rank test's p-value (exact
for small samples, scipy's default).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import wilcoxon

from rockgrasp_drake.core.errors import InputError

#: Bootstrap resamples; a fixed seed, so the same results give the same interval.
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0


@dataclass(frozen=True)
class PairedDifference:
    """``a − b`` over ``n`` piles: mean, bootstrap 95 % interval, Wilcoxon p-value and how many
    piles went each way."""

    n: int
    mean: float
    ci_low: float
    ci_high: float
    p_value: float
    a_better: int
    b_better: int

    def row(self) -> dict:
        return {
            "piles": self.n,
            "mean_difference": round(self.mean, 3),
            "ci_low": round(self.ci_low, 3),
            "ci_high": round(self.ci_high, 3),
            "wilcoxon_p": round(self.p_value, 4),
            "a_better": self.a_better,
            "b_better": self.b_better,
        }


def bootstrap_mean_interval(
    values: Sequence[float],
    *,
    level: float = 0.95,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """The percentile bootstrap interval of the mean of ``values``."""
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)):
        raise InputError("paired values", f"a non-empty list of finite numbers, got {values!r}")
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(means, [tail, 1.0 - tail])
    return float(low), float(high)


def paired_difference(a: Sequence[float], b: Sequence[float]) -> PairedDifference:
    """``a[i] − b[i]`` for the same pile ``i`` (see the module docstring)."""
    a_ = np.asarray(a, dtype=float)
    b_ = np.asarray(b, dtype=float)
    if a_.shape != b_.shape or a_.ndim != 1 or a_.size == 0:
        raise InputError(
            "paired results", f"two equally long lists, one value per pile, got {a!r} and {b!r}"
        )
    d = a_ - b_
    low, high = bootstrap_mean_interval(d)
    # The signed-rank test has nothing to rank when every pile ties: no evidence either way.
    p = 1.0 if np.all(d == 0) else float(wilcoxon(d).pvalue)
    return PairedDifference(
        n=int(d.size),
        mean=float(d.mean()),
        ci_low=low,
        ci_high=high,
        p_value=p,
        a_better=int(np.count_nonzero(d > 0)),
        b_better=int(np.count_nonzero(d < 0)),
    )
