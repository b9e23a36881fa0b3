"""MC ES's compiled step against the dense computation it replaces (a second method)."""

from __future__ import annotations

import numpy as np
import pytest

from rockgrasp_drake.numerics.optimization import MonteCarloEntropySearch, grasp_kernel
from rockgrasp_drake.numerics.optimization.entropy import entropy
from rockgrasp_drake.numerics.optimization.mc_winners import moved_sample_winners


def dense_winners(f: np.ndarray, c: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``argmax_j (f[s, j] + δ[i, k, s] c[i, j])`` in numpy, as MC ES computed it before."""
    moved = np.multiply(delta[..., None], c[:, None, None, :])
    moved += f[None, None, :, :]
    return np.argmax(moved, axis=-1)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_winners_are_the_dense_steps_on_random_problems(dtype) -> None:
    rng = np.random.default_rng(7)
    for m in (1, 2, 3, 50, 400):
        f = rng.standard_normal((60, m)).astype(dtype)
        c = rng.standard_normal((9, m)) * np.exp(-rng.uniform(0, 12, (9, m)))  # near and far
        c = c.astype(dtype)
        delta = (3 * rng.standard_normal((9, 4, 60))).astype(dtype)
        np.testing.assert_array_equal(moved_sample_winners(f, c, delta), dense_winners(f, c, delta))


def test_ties_go_to_the_lowest_index_as_argmax_gives_them() -> None:
    """Equal maxima, among the near candidates, the far ones and between them."""
    f = np.array([[1.0, 1.0, 0.0, 1.0, 1.0], [0.0, 2.0, 2.0, 0.0, 2.0]], np.float32)
    c = np.array([[1.0, 0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0, 0.0]], np.float32)
    delta = np.zeros((2, 1, 2), np.float32)
    want = dense_winners(f, c, delta)
    np.testing.assert_array_equal(moved_sample_winners(f, c, delta), want)
    assert want.ravel().tolist() == [0, 1, 0, 1]


def test_mc_es_chooses_as_with_the_dense_step() -> None:
    """A real MC ES on 1,000 candidates (10 contact points × 100 rotations): its expected
    entropies after a few observations are the dense step's, value for value."""
    rng = np.random.default_rng(3)
    points = rng.uniform([-0.15, -0.15, 0.0], [0.15, 0.15, 0.08], (10, 3))
    theta = np.linspace(0.0, 2 * np.pi, 100, endpoint=False)
    X = np.array([[t, *p] for p in points for t in theta])
    value = np.sin(3 * X[:, 0]) + 5 * X[:, 1]
    mc = MonteCarloEntropySearch(
        X, grasp_kernel(), np.random.default_rng(0), 300, 8, max_proposals=40, start_index=0
    )
    for _ in range(4):
        i = mc.propose()
        mc.observe(i, float(value[i]))
    proposals = mc._shortlist()
    state = mc.rng.bit_generator.state
    fast = mc.expected_entropies(proposals)
    mc.rng.bit_generator.state = state  # the same fantasies for the dense reference
    gp, f, S, F = mc.gp, mc.sampler.samples(), mc.sampler.n_samples, mc.n_fantasies
    cols = gp.covariance_columns(proposals)
    s2 = np.maximum(cols[proposals, np.arange(proposals.size)], 0.0) + gp.noise**2
    c = (cols / s2).T.astype(np.float32)
    u = mc.rng.standard_normal(F)
    eps = gp.noise * mc.rng.standard_normal(S)
    y = gp.mean[proposals, None] + np.sqrt(s2)[:, None] * u[None, :]
    delta = (y[:, :, None] - f[:, proposals].T[:, None, :] - eps[None, None, :]).astype(np.float32)
    winners = dense_winners(f, c, delta)
    counts = np.stack([np.bincount(w, minlength=len(X)) for w in winners.reshape(-1, S)])
    dense = entropy(counts.reshape(proposals.size, F, -1) / S, axis=-1).mean(axis=1)
    np.testing.assert_array_equal(fast, dense)
