"""How well a score predicts a binary outcome: ROC AUC with a bootstrap interval, and success
rates per quantile bin of the score (a reliability table).

Used by :mod:`rockgrasp_drake.experiments.agreement` to ask whether the planner's quality (or the
k-NN's prediction of it) predicts whether a grasp holds in physics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import bootstrap, rankdata

from rockgrasp_drake.core.errors import InputError


def _check(scores, labels) -> tuple[np.ndarray, np.ndarray]:
    s = np.asarray(scores, dtype=float).ravel()
    y = np.asarray(labels).ravel()
    if s.shape != y.shape:
        raise InputError("labels", f"one label per score ({s.size}), got {y.size}")
    if not np.all(np.isfinite(s)):
        raise InputError("scores", "finite numbers")
    if not np.all((y == 0) | (y == 1)):
        raise InputError("labels", "0 or 1 (False or True) each")
    return s, y.astype(bool)


def roc_auc(scores, labels) -> float:
    """The area under the ROC curve: the probability that a random positive scores above a
    random negative, ties counting one half (the Mann-Whitney U statistic over n₊·n₋). NaN when
    one class is empty (no ranking to judge)."""
    s, y = _check(scores, labels)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(s)  # average ranks: ties count one half
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


@dataclass(frozen=True)
class Interval:
    """An estimate with its two-sided confidence interval."""

    value: float
    low: float
    high: float

    def __str__(self) -> str:
        return f"{self.value:.3f} [{self.low:.3f}, {self.high:.3f}]"


def auc_interval(
    scores, labels, *, seed: int = 0, n_resamples: int = 2000, level: float = 0.95
) -> Interval:
    """:func:`roc_auc` with a percentile bootstrap interval over the (score, label) pairs
    (scipy.stats.bootstrap, paired). Resamples that hold one class only are dropped."""
    s, y = _check(scores, labels)
    value = roc_auc(s, y)
    if not np.isfinite(value):
        return Interval(value, float("nan"), float("nan"))

    def statistic(a, b):
        auc = roc_auc(a, b)
        return 0.5 if not np.isfinite(auc) else auc

    result = bootstrap(
        (s, y.astype(float)),
        statistic,
        paired=True,
        vectorized=False,
        n_resamples=n_resamples,
        confidence_level=level,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    ci = result.confidence_interval
    return Interval(value, float(ci.low), float(ci.high))


def proportion_interval(successes: int, n: int, level: float = 0.95) -> Interval:
    """A success rate with its Wilson score interval (sound at 0 % and 100 %)."""
    if n <= 0:
        return Interval(float("nan"), float("nan"), float("nan"))
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(n)).proportion_ci(level, method="wilson")
    return Interval(successes / n, float(ci.low), float(ci.high))


def quantile_bins(scores, n_bins: int = 10) -> np.ndarray:
    """Each score's bin 0 … n_bins−1 by rank: equal counts (± 1), ties split by order of
    appearance (a stable sort), so a constant score still fills every bin."""
    s = np.asarray(scores, dtype=float).ravel()
    if n_bins < 1:
        raise InputError("n_bins", "a positive count")
    order = np.argsort(s, kind="stable")
    bins = np.empty(len(s), dtype=int)
    for b, part in enumerate(np.array_split(order, n_bins)):
        bins[part] = b
    return bins


def reliability(scores, labels, n_bins: int = 10) -> list[dict]:
    """Per quantile bin of the score (lowest first): its score range, count, and success rate
    with its Wilson interval."""
    s, y = _check(scores, labels)
    bins = quantile_bins(s, n_bins)
    rows = []
    for b in range(n_bins):
        inside = bins == b
        if not inside.any():
            continue
        rate = proportion_interval(int(y[inside].sum()), int(inside.sum()))
        rows.append(
            {
                "bin": b + 1,
                "score_low": float(s[inside].min()),
                "score_high": float(s[inside].max()),
                "n": int(inside.sum()),
                "success_rate": rate.value,
                "ci_low": rate.low,
                "ci_high": rate.high,
            }
        )
    return rows


def roc_curve(scores, labels) -> tuple[np.ndarray, np.ndarray]:
    """False and true positive rates at every threshold, from (0, 0) to (1, 1)."""
    s, y = _check(scores, labels)
    thresholds = np.unique(s)[::-1]
    n_pos, n_neg = max(int(y.sum()), 1), max(int((~y).sum()), 1)
    fpr = [0.0] + [float(np.sum(~y & (s >= t)) / n_neg) for t in thresholds]
    tpr = [0.0] + [float(np.sum(y & (s >= t)) / n_pos) for t in thresholds]
    return np.array(fpr), np.array(tpr)
