"""``P_max`` and its entropy [paper, *Grasp optimization with Entropy Search*].

Entropy Search scores candidates by the distribution ``P_max(x) = P(x = argmax f)`` over the
discretised domain ``X_t ∪ X̃``, estimated by Monte Carlo from joint GP samples (Eq. 2), and by
its Shannon entropy ``H(P_max)``: Greedy ES evaluates the candidate with the largest term
``−P_max(x) log P_max(x)``, MC ES the one with the lowest expected entropy after the evaluation.
"""

from __future__ import annotations

import numpy as np

from rockgrasp_drake.core.errors import InputError


def p_max_from_samples(samples: np.ndarray) -> np.ndarray:
    """Monte Carlo ``P_max``: the fraction of sample rows in which each column is the largest.

    The paper's estimate of ``P(x = argmax f)`` over the discretised domain ``X_t ∪ X̃``.
    """
    s = np.asarray(samples)
    if s.ndim != 2 or s.shape[0] < 1 or s.shape[1] < 1:
        raise InputError("samples", f"a non-empty (S, m) array, got shape {s.shape}")
    winners = np.argmax(s, axis=1)
    return np.bincount(winners, minlength=s.shape[1]) / s.shape[0]


def entropy(p: np.ndarray, axis: int = -1) -> np.ndarray | float:
    """Shannon entropy ``H(P) = −Σ P log P`` (nats), with ``0 log 0 = 0``.

    Lies in ``[0, log m]`` for a distribution over ``m`` points.
    """
    h = entropy_terms(p).sum(axis=axis)
    return float(h) if np.ndim(h) == 0 else h


def entropy_terms(p: np.ndarray) -> np.ndarray:
    """Per-point contributions ``−P log P`` (0 where P = 0): the Greedy ES score."""
    p = np.asarray(p, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p > 0.0, -p * np.log(np.where(p > 0.0, p, 1.0)), 0.0)


__all__ = ["entropy", "entropy_terms", "p_max_from_samples"]
