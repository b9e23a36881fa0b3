"""Anytime optimizers over a finite list of candidate grasps, behind one small interface.

Paper, *Grasp optimization with Entropy Search* and *Anytime optimization with Entropy Search*:
the candidates are ``m`` hand rotations around a k-NN starting point (100 over [0, 2π)); each
evaluation is one call of the (expensive) planner. An :class:`Optimizer` proposes the index of
the next candidate, is told its value, and always knows the best candidate evaluated so far, so
the loop in :mod:`rockgrasp_drake.numerics.optimization.budget` can stop it at any time.

* :class:`GreedyEntropySearch` — the paper's method: estimate ``P_max`` by Monte Carlo over
  joint GP samples (Eq. 1, Eq. 2) and evaluate the candidate with the largest term
  ``−P_max(x) log P_max(x)`` of the entropy.
* :class:`MonteCarloEntropySearch` — Hennig & Schuler (2012) as the paper describes it: for each
  candidate, fantasise outcomes ``y`` from the posterior predictive, condition on them and
  re-estimate ``P_max``; evaluate the candidate with the lowest expected entropy.
* :class:`GridSearch` — rotations in order from the initial (k-NN) one, wrapping around.
* :class:`RandomSearch`, :class:`KnnOnly` — baselines (random order; no planner at all).

The ES optimizers evaluate the k-NN start first (when given): it is the learnt prediction of a
good grasp, and with a flat prior every candidate has ``P_max = 1/m`` so the start is as
informative as any. Ties between scores are broken by the lowest index (``np.argmax`` /
``np.argmin`` return the first extremum), so runs are deterministic given the generator.
"""

from __future__ import annotations

import math
import time
from typing import Protocol, runtime_checkable

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import finite, positive_int
from rockgrasp_drake.numerics.optimization.candidates import as_candidates
from rockgrasp_drake.numerics.optimization.entropy import entropy, entropy_terms, p_max_from_samples
from rockgrasp_drake.numerics.optimization.gp import DEFAULT_NOISE, GaussianProcess
from rockgrasp_drake.numerics.optimization.kernels import Kernel
from rockgrasp_drake.numerics.optimization.mc_winners import moved_sample_winners
from rockgrasp_drake.numerics.optimization.sampling import PathwiseSampler


@runtime_checkable
class Optimizer(Protocol):
    """The interface every anytime optimizer shares (``docs/design.md``, piece 6)."""

    name: str

    def propose(self) -> int:
        """Index of the next candidate to evaluate (one not yet evaluated)."""
        ...

    def observe(self, index: int, value: float) -> None:
        """Record the planner's value for candidate ``index``."""
        ...

    def best(self) -> tuple[int, float]:
        """Best evaluated ``(index, value)``; before any evaluation, the start."""
        ...

    def diagnostics(self) -> dict:
        """Arrays for logging and plots (e.g. mean, std, p_max, entropy)."""
        ...

    def done(self) -> bool:
        """True when every candidate has been evaluated (nothing left to propose)."""
        ...


def _index(x, m: int, what: str) -> int:
    if isinstance(x, bool) or not isinstance(x, int | np.integer):
        raise InputError(what, f"an integer candidate index, got {x!r}")
    if not 0 <= x < m:
        raise InputError(what, f"a candidate index in [0, {m}), got {x}")
    return int(x)


def _start_value(x) -> float:
    """The start's predicted value; ``None`` means unknown (−inf, beaten by any evaluation)."""
    if x is None:
        return -math.inf
    return finite(x, "start_value")


class _Bookkeeping:
    """Evaluated set, values and best-so-far shared by all optimizers."""

    name = "base"

    def __init__(self, m: int, start_index: int | None, start_value: float | None) -> None:
        self.m = positive_int(m, "m")
        self.start_index = None if start_index is None else _index(start_index, self.m, "start")
        self.start_value = _start_value(start_value)
        self.evaluated = np.zeros(self.m, dtype=bool)
        self.values = np.full(self.m, np.nan)
        self.order: list[int] = []
        self._best: tuple[int, float] | None = None

    def _record(self, index, value) -> tuple[int, float]:
        i = _index(index, self.m, "index")
        if self.evaluated[i]:
            raise InputError("index", f"a candidate not yet evaluated, {i} already is")
        v = finite(value, "value")
        self.evaluated[i] = True
        self.values[i] = v
        self.order.append(i)
        if self._best is None or v > self._best[1]:
            self._best = (i, v)
        return i, v

    def _check_not_done(self) -> None:
        if self.done():
            raise RuntimeError(f"{self.name}: every candidate has been evaluated")

    def observe(self, index: int, value: float) -> None:
        """Record the planner's value for candidate ``index``."""
        self._record(index, value)

    def best(self) -> tuple[int, float]:
        """Best evaluated ``(index, value)``; before any evaluation ``(start, start_value)``."""
        if self._best is not None:
            return self._best
        return (0 if self.start_index is None else self.start_index, self.start_value)

    def done(self) -> bool:
        """True when every candidate has been evaluated."""
        return len(self.order) == self.m

    def diagnostics(self) -> dict:
        """Evaluated mask and count."""
        return {"evaluated": self.evaluated.copy(), "n_evaluated": len(self.order)}


class GridSearch(_Bookkeeping):
    """Rotations in order from the initial one: ``start, start+1, …`` modulo ``m``.

    The paper's baseline: naïve but justified because the k-NN start is already a good rotation
    and its neighbours are likely good too. Skips any candidate observed out of order.
    """

    name = "grid"

    def __init__(self, m: int, start_index: int = 0, start_value: float | None = None) -> None:
        super().__init__(m, start_index, start_value)
        self._next = self.start_index

    def propose(self) -> int:
        """The next rotation in order that is not yet evaluated."""
        self._check_not_done()
        while self.evaluated[self._next]:
            self._next = (self._next + 1) % self.m
        return self._next


class RandomSearch(_Bookkeeping):
    """Candidates in a uniformly random order drawn once from ``rng`` (the start first if given)."""

    name = "random"

    def __init__(
        self,
        m: int,
        rng: np.random.Generator,
        start_index: int | None = None,
        start_value: float | None = None,
    ) -> None:
        super().__init__(m, start_index, start_value)
        perm = rng.permutation(self.m)
        if self.start_index is not None:
            perm = np.concatenate(([self.start_index], perm[perm != self.start_index]))
        self._perm = [int(i) for i in perm]
        self._pos = 0

    def propose(self) -> int:
        """The next candidate of the permutation that is not yet evaluated."""
        self._check_not_done()
        while self.evaluated[self._perm[self._pos]]:
            self._pos += 1
        return self._perm[self._pos]


class KnnOnly:
    """No planner: the k-NN start is the answer. Done at once; never proposes."""

    name = "knn"

    def __init__(self, start_index: int, start_value: float) -> None:
        if isinstance(start_index, bool) or not isinstance(start_index, int | np.integer):
            raise InputError("start_index", f"an integer, got {start_index!r}")
        if start_index < 0:
            raise InputError("start_index", f"a non-negative index, got {start_index}")
        self.start_index = int(start_index)
        self.start_value = finite(start_value, "start_value")

    def propose(self) -> int:
        """Never valid: there is nothing to evaluate."""
        raise RuntimeError("knn: the k-NN baseline evaluates nothing")

    def observe(self, index: int, value: float) -> None:
        """Never valid: there is nothing to evaluate."""
        raise RuntimeError("knn: the k-NN baseline evaluates nothing")

    def best(self) -> tuple[int, float]:
        """The k-NN start and its predicted value."""
        return (self.start_index, self.start_value)

    def diagnostics(self) -> dict:
        """Nothing evaluated."""
        return {"n_evaluated": 0}

    def done(self) -> bool:
        """Always true."""
        return True


class _EntropySearchBase(_Bookkeeping):
    """GP model, incremental joint samples and the ``P_max`` estimate shared by both ES methods.

    ``P_max`` is estimated over all candidates (evaluated and not: the paper's ``X_t ∪ X̃``, the
    evaluated points being candidates) from ``n_samples`` joint samples kept current by
    :class:`PathwiseSampler` (one rank-one update per observation; the prior draws are made once,
    like the paper's covariance "calculated only once"). The estimate is cached until the next
    observation, so :meth:`diagnostics` after :meth:`observe` costs nothing extra at the
    following :meth:`propose`.
    """

    def __init__(
        self,
        candidates,
        kernel: Kernel,
        rng: np.random.Generator,
        *,
        n_samples: int,
        noise: float,
        start_index: int | None,
        start_value: float | None,
        prior_mean: float | None,
        empirical_mean: bool,
        dtype: type,
    ) -> None:
        X = as_candidates(candidates)
        super().__init__(X.shape[0], start_index, start_value)
        if not isinstance(rng, np.random.Generator):
            raise InputError("rng", "a numpy.random.Generator")
        self.rng = rng
        if prior_mean is None:
            prior_mean = 0.0 if start_value is None else self.start_value
        self.gp = GaussianProcess(
            X, kernel, noise=noise, prior_mean=prior_mean, empirical_mean=empirical_mean
        )
        n_samples = positive_int(n_samples, "n_samples")
        self.sampler = PathwiseSampler(self.gp, n_samples, rng, dtype=dtype)
        self._p_max: np.ndarray | None = None

    def p_max(self) -> np.ndarray:
        """Monte Carlo ``P_max`` over the candidates (cached until the next observation)."""
        if self._p_max is None:
            self._p_max = p_max_from_samples(self.sampler.samples())
        return self._p_max

    def observe(self, index: int, value: float) -> None:
        """Record the value, extend the GP's Cholesky factor and the samples by one row."""
        i, v = self._record(index, value)
        self.sampler.apply(self.gp.observe(i, v))
        self._p_max = None

    def _first(self) -> int | None:
        if self.start_index is not None and not self.order:
            return self.start_index
        return None

    def diagnostics(self) -> dict:
        """Posterior mean/std, ``P_max``, its entropy and the Greedy scores ``−P log P``."""
        p = self.p_max()
        return {
            "evaluated": self.evaluated.copy(),
            "n_evaluated": len(self.order),
            "mean": self.gp.mean,
            "std": self.gp.std,
            "p_max": p.copy(),
            "entropy": entropy(p),
            "scores": entropy_terms(p),
        }


class GreedyEntropySearch(_EntropySearchBase):
    """Greedy Entropy Search (the paper's method).

    At each step ``P_max`` is estimated from ``n_samples`` joint posterior samples over all
    candidates, and the not-yet-evaluated candidate with the largest contribution
    ``−P_max(x) log P_max(x)`` to the entropy ``H(P_max)`` is evaluated next: one loop of
    sampling instead of MC ES's two. Cost per step O(S m) (sample update + argmax) plus O(m t)
    for the GP.

    ``prior_mean`` defaults to ``start_value`` (the k-NN prediction) or 0; with
    ``empirical_mean`` (default) it becomes the mean of the evaluated values once there are any.
    """

    name = "greedy_es"

    def __init__(
        self,
        candidates,
        kernel: Kernel,
        rng: np.random.Generator,
        n_samples: int = 1000,
        noise: float = DEFAULT_NOISE,
        *,
        start_index: int | None = None,
        start_value: float | None = None,
        prior_mean: float | None = None,
        empirical_mean: bool = True,
        dtype: type = np.float32,
    ) -> None:
        super().__init__(
            candidates,
            kernel,
            rng,
            n_samples=n_samples,
            noise=noise,
            start_index=start_index,
            start_value=start_value,
            prior_mean=prior_mean,
            empirical_mean=empirical_mean,
            dtype=dtype,
        )

    def propose(self) -> int:
        """The unevaluated candidate with the largest ``−P_max log P_max`` (lowest index on ties).

        The first proposal is the start, when given.
        """
        self._check_not_done()
        first = self._first()
        if first is not None:
            return first
        scores = entropy_terms(self.p_max())
        scores[self.evaluated] = -np.inf
        return int(np.argmax(scores))


class MonteCarloEntropySearch(_EntropySearchBase):
    """Monte Carlo Entropy Search (Hennig & Schuler 2012, as described in the paper).

    For each candidate ``i`` in a shortlist of unevaluated ones, ``n_fantasies`` outcomes
    ``y = μ_i + √(Σ_ii + σ²) u_j`` are drawn from the posterior predictive; conditioning on
    ``(x_i, y)`` is a rank-one update whose covariance part does not depend on ``y``: every
    current joint sample ``f_s`` becomes (Matheron's rule, exact in distribution)::

        f'_s = f_s + c_i (y − f_s(x_i) − ε_s),   c_i = Σ[:, i] / (Σ_ii + σ²),

    i.e. the sample moves along the known direction ``c_i``. ``P_max`` under each fantasy is
    re-estimated from the moved samples, and the candidate with the lowest expected entropy
    ``E_y[H(P_max | y)]`` is evaluated next. Common random numbers: the same samples ``f_s``,
    noises ``ε_s`` and fantasy quantiles ``u_j`` for every candidate, so differences between
    candidates are not Monte Carlo noise. Each moved sample's maximum is found by a compiled
    step that scans only the candidates near ``x_i`` and bounds the rest
    (:mod:`~rockgrasp_drake.numerics.optimization.mc_winners`, exact): O(p S m + p F S |J|) per step
    against the dense O(p F S m), and Greedy's O(S m).

    ``max_proposals`` bounds the shortlist ``p``: the unevaluated candidates ranked by the
    Greedy score ``−P log P``, then by the upper bound ``μ + 2σ`` (candidates that could still
    be the maximum), then by index. ``None`` scores every unevaluated candidate.
    """

    name = "mc_es"

    def __init__(
        self,
        candidates,
        kernel: Kernel,
        rng: np.random.Generator,
        n_samples: int = 1000,
        n_fantasies: int = 8,
        noise: float = DEFAULT_NOISE,
        *,
        max_proposals: int | None = 100,
        start_index: int | None = None,
        start_value: float | None = None,
        prior_mean: float | None = None,
        empirical_mean: bool = True,
        dtype: type = np.float32,
    ) -> None:
        super().__init__(
            candidates,
            kernel,
            rng,
            n_samples=n_samples,
            noise=noise,
            start_index=start_index,
            start_value=start_value,
            prior_mean=prior_mean,
            empirical_mean=empirical_mean,
            dtype=dtype,
        )
        self.n_fantasies = positive_int(n_fantasies, "n_fantasies")
        self.max_proposals = (
            None if max_proposals is None else positive_int(max_proposals, "max_proposals")
        )
        self._expected = np.full(self.m, np.nan)
        self._seconds_per_proposal: float | None = None

    def _shortlist(self) -> np.ndarray:
        unevaluated = np.flatnonzero(~self.evaluated)
        if self.max_proposals is None or unevaluated.size <= self.max_proposals:
            return unevaluated
        score = entropy_terms(self.p_max())[unevaluated]
        ucb = (self.gp.mean + 2.0 * self.gp.std)[unevaluated]
        order = np.lexsort((unevaluated, -ucb, -score))  # last key is primary
        return np.sort(unevaluated[order[: self.max_proposals]])

    def expected_entropies(self, proposals: np.ndarray) -> np.ndarray:
        """``E_y[H(P_max | data, (x_i, y))]`` for each candidate index in ``proposals``."""
        proposals = np.asarray(proposals, dtype=np.intp)
        gp, S, m, F = self.gp, self.sampler.n_samples, self.m, self.n_fantasies
        dt = self.sampler.dtype
        f = self.sampler.samples()  # (S, m)
        cols = gp.covariance_columns(proposals)  # (m, p)
        s2 = np.maximum(cols[proposals, np.arange(proposals.size)], 0.0) + gp.noise**2
        c = (cols / s2).T.astype(dt)  # (p, m): direction each sample moves per unit innovation
        u = self.rng.standard_normal(F)  # fantasy quantiles, shared by every candidate
        eps = gp.noise * self.rng.standard_normal(S)  # fantasised observation noise per sample
        mu = gp.mean
        y = mu[proposals, None] + np.sqrt(s2)[:, None] * u[None, :]  # (p, F)
        # innovation y − f_s(x_i) − ε_s: (p, F, S); the winner of each moved sample, compiled
        delta = (y[:, :, None] - f[:, proposals].T[:, None, :] - eps[None, None, :]).astype(dt)
        winners = moved_sample_winners(f, c, delta).reshape(proposals.size * F, S)
        rows = np.arange(proposals.size * F)[:, None] * m
        counts = np.bincount((winners + rows).ravel(), minlength=proposals.size * F * m)
        h = entropy(counts.reshape(proposals.size, F, m) / S, axis=-1)  # (p, F)
        return np.mean(h, axis=1)

    def propose(self) -> int:
        """The shortlisted candidate with the lowest expected entropy (lowest index on ties)."""
        self._check_not_done()
        first = self._first()
        if first is not None:
            return first
        proposals = self._shortlist()
        t0 = time.perf_counter()
        expected = self.expected_entropies(proposals)
        self._seconds_per_proposal = (time.perf_counter() - t0) / proposals.size
        self._expected = np.full(self.m, np.nan)
        self._expected[proposals] = expected
        return int(proposals[int(np.argmin(expected))])

    def propose_cost_hint(self) -> float:
        """Expected seconds of the next :meth:`propose`, for the anytime loop's time check.

        MC ES's first proposal (the start) is free and the next one is not, so the loop's
        "longest step seen" would underestimate it. The cost is linear in the shortlist size:
        seconds per scored candidate from the last proposal, or, before any, from timing one
        candidate now (a small overhead that overestimates, i.e. errs on the safe side). The
        calibration draws from ``rng``, so a timed run's later draws differ from an untimed
        run's; runs under an evaluation budget never call it.
        """
        if self.done() or self._first() is not None:
            return 0.0
        n = int(np.count_nonzero(~self.evaluated))
        if self.max_proposals is not None:
            n = min(n, self.max_proposals)
        if self._seconds_per_proposal is None:
            one = np.flatnonzero(~self.evaluated)[:1]
            t0 = time.perf_counter()
            self.expected_entropies(one)
            self._seconds_per_proposal = time.perf_counter() - t0
        return n * self._seconds_per_proposal

    def diagnostics(self) -> dict:
        """As Greedy's, plus ``expected_entropy`` of the last proposal step (NaN: not scored)."""
        d = super().diagnostics()
        d["expected_entropy"] = self._expected.copy()
        return d


__all__ = [
    "GreedyEntropySearch",
    "GridSearch",
    "KnnOnly",
    "MonteCarloEntropySearch",
    "Optimizer",
    "RandomSearch",
]
