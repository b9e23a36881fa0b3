"""Known-answer tests of the GP model (paper Eq. 1, Eq. 2), kernels, P_max and entropy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import cho_factor
from threadpoolctl import threadpool_limits

from rockgrasp_drake.core.cores import usable_cores
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.numerics.optimization import (
    TWO_PI,
    GaussianProcess,
    PathwiseSampler,
    PeriodicKernel,
    ProductKernel,
    RBFKernel,
    entropy,
    entropy_terms,
    fit_hyperparameters,
    grasp_kernel,
    p_max_from_samples,
    robust_cholesky,
    rotation_candidates,
)


def _grasps(m: int, rng: np.random.Generator) -> np.ndarray:
    """(m, 3) candidates: rotation θ, opening d (m), contact offset (m)."""
    return np.column_stack(
        [rng.uniform(0, TWO_PI, m), rng.uniform(0.02, 0.2, m), rng.normal(0, 0.01, m)]
    )


def _closed_form(kernel, Xc, Xo, y, noise, mu0):
    """Eq. 1 with the standard (K + σ²I)⁻¹, by an explicit inverse."""
    A = kernel(Xo, Xo) + noise**2 * np.eye(len(Xo))
    Ai = np.linalg.inv(A)
    Kco = kernel(Xc, Xo)
    mean = mu0 + Kco @ Ai @ (np.asarray(y) - mu0)
    cov = kernel(Xc, Xc) - Kco @ Ai @ Kco.T
    return mean, cov, A


KERNEL = grasp_kernel(0.5, (0.05, 0.02), variance=1.5)


@pytest.mark.parametrize("empirical", [False, True])
def test_posterior_equals_closed_form_after_each_update(empirical):
    rng = np.random.default_rng(1)
    Xc = _grasps(12, rng)
    noise = 0.05
    gp = GaussianProcess(Xc, KERNEL, noise=noise, prior_mean=0.3, empirical_mean=empirical)
    obs_points, ys = [], []
    steps = [("c", 3), ("c", 7), ("p", None), ("c", 0), ("c", 11), ("p", None), ("c", 5)]
    for kind, i in steps:
        y = float(rng.normal())
        if kind == "c":
            gp.observe(i, y)
            obs_points.append(Xc[i])
        else:
            x = _grasps(1, rng)[0]
            gp.observe_point(x, y)
            obs_points.append(x)
        ys.append(y)
        mu0 = float(np.mean(ys)) if empirical else 0.3
        mean, cov, A = _closed_form(KERNEL, Xc, np.stack(obs_points), ys, noise, mu0)
        np.testing.assert_allclose(gp.mean, mean, atol=1e-9)
        np.testing.assert_allclose(gp.covariance(), cov, atol=1e-9)
        np.testing.assert_allclose(gp.variance, np.clip(np.diag(cov), 0, None), atol=1e-9)
        idx = [1, 3, 8]
        np.testing.assert_allclose(gp.covariance_columns(idx), cov[:, idx], atol=1e-9)
        # Incremental Cholesky factor equals a fresh factorisation of K_XX + σ²I.
        fresh = np.tril(cho_factor(A, lower=True)[0])
        np.testing.assert_allclose(gp.cholesky(), fresh, atol=1e-10)
        # Log marginal likelihood, R&W Eq. 2.30.
        r = np.asarray(ys) - mu0
        lml = -0.5 * r @ np.linalg.solve(A, r) - 0.5 * np.linalg.slogdet(A)[1]
        lml -= 0.5 * len(ys) * math.log(TWO_PI)
        assert gp.log_marginal_likelihood() == pytest.approx(lml, abs=1e-8)
    assert gp.t == len(steps)


def test_prior_only_posterior_is_the_prior():
    Xc = rotation_candidates(9)
    k = PeriodicKernel(0.4)
    gp = GaussianProcess(Xc, k, prior_mean=-1.25)
    np.testing.assert_allclose(gp.mean, -1.25)
    np.testing.assert_allclose(gp.covariance(), k(Xc, Xc))


def test_many_close_observations_stay_stable():
    """100 rotations, all observed with a tiny nugget: the incremental factor stays finite."""
    Xc = rotation_candidates(100)
    gp = GaussianProcess(Xc, grasp_kernel(0.3), noise=1e-3)
    f = np.sin(Xc[:, 0])
    for i in range(100):
        gp.observe(i, f[i])
    assert np.all(np.isfinite(gp.mean)) and np.all(gp.variance >= 0)
    np.testing.assert_allclose(gp.mean, f, atol=1e-3)
    assert np.max(gp.std) < 2e-3


def _assert_moments(samples, mean, cov, n_sigma=5.0):
    n = samples.shape[0]
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    assert np.all(np.abs(samples.mean(0) - mean) <= n_sigma * sd / math.sqrt(n) + 1e-6)
    emp = np.cov(samples, rowvar=False)
    tol = n_sigma * np.sqrt((np.outer(sd**2, sd**2) + cov**2) / n) + 1e-6
    assert np.all(np.abs(emp - cov) <= tol)


def _observed_gp():
    rng = np.random.default_rng(3)
    Xc = _grasps(8, rng)
    gp = GaussianProcess(Xc, KERNEL, noise=0.1, prior_mean=0.5)
    return gp, rng


def test_eq2_samples_have_posterior_moments():
    gp, _ = _observed_gp()
    for i, y in [(2, 1.0), (5, -0.3)]:
        gp.observe(i, y)
    s = gp.sample(40_000, np.random.default_rng(0))
    _assert_moments(s, gp.mean, gp.covariance())


def test_pathwise_samples_have_posterior_moments_after_updates():
    gp, _ = _observed_gp()
    sampler = PathwiseSampler(gp, 40_000, np.random.default_rng(0), dtype=np.float64)
    for i, y in [(2, 1.0), (5, -0.3), (6, 0.7)]:
        sampler.apply(gp.observe(i, y))
        _assert_moments(sampler.samples(), gp.mean, gp.covariance())
    sampler.redraw()  # fresh base draws, conditioned in one batch
    _assert_moments(sampler.samples(), gp.mean, gp.covariance())


@pytest.mark.skipif(usable_cores() < 2, reason="needs 2 cores for a multi-threaded BLAS")
def test_samples_do_not_depend_on_the_blas_threads():
    """A worker process runs BLAS on one thread, a process alone on all its cores: the same seed
    must give the same samples in both, bit for bit. At m = 1,000 candidates (an episode's 10
    starts × 100 rotations) LAPACK's multi-threaded Cholesky and triangular solves round
    differently from the serial ones, so the GP must not depend on which it gets."""
    rng = np.random.default_rng(4)
    Xc = np.column_stack([rotation_candidates(1000)[:, 0], rng.normal(0, 0.01, (1000, 2))])
    kernel = grasp_kernel(0.3, (0.01, 0.01))

    def samples(threads: int) -> tuple[np.ndarray, np.ndarray]:
        with threadpool_limits(limits=threads, user_api="blas"):
            gp = GaussianProcess(Xc, kernel, noise=0.05)
            sampler = PathwiseSampler(gp, 500, np.random.default_rng(0), dtype=np.float64)
            for i in (0, 250, 500, 750, 999):
                sampler.apply(gp.observe(i, math.sin(i)))
            sampler.redraw()  # conditioned in one triangular solve with 500 right-hand sides
            return robust_cholesky(gp.prior_covariance, 1.0)[0], sampler.samples()

    (L_one, s_one), (L_two, s_two) = samples(1), samples(2)
    np.testing.assert_array_equal(L_one, L_two)
    np.testing.assert_array_equal(s_one, s_two)


def test_pathwise_sampler_rejects_out_of_order_updates():
    gp, _ = _observed_gp()
    sampler = PathwiseSampler(gp, 10, np.random.default_rng(0))
    u1 = gp.observe(1, 0.2)
    gp.observe(2, 0.1)
    with pytest.raises(InputError):
        sampler.apply(u1)


def test_periodic_kernel_is_periodic_and_rbf_like_locally():
    k = PeriodicKernel(length_scale=0.3)
    th = np.linspace(-4, 4, 17)[:, None]
    np.testing.assert_allclose(k(th, th), k(th + TWO_PI, th), atol=1e-12)
    np.testing.assert_allclose(k(th, th), k(th, th - 2 * TWO_PI), atol=1e-12)
    small = np.array([[0.0], [0.01]])
    rbf = RBFKernel(0.3)
    assert k(small, small)[0, 1] == pytest.approx(rbf(small, small)[0, 1], rel=1e-5)
    # Product kernel: periodic in θ (column 0), not in the opening (column 1).
    pk = ProductKernel((PeriodicKernel(0.3, dims=(0,)), RBFKernel((0.05,), dims=(1,))))
    a = np.array([[0.5, 0.1]])
    assert pk(a, a + np.array([TWO_PI, 0.0]))[0, 0] == pytest.approx(1.0)
    assert pk(a, a + np.array([0.0, 0.1]))[0, 0] < 0.2
    assert pk.variance == pytest.approx(1.0)


def test_kernel_gram_is_positive_semidefinite():
    K = KERNEL(_grasps(30, np.random.default_rng(5)), _grasps(30, np.random.default_rng(5)))
    assert np.min(np.linalg.eigvalsh(K)) > -1e-10
    L, eps = robust_cholesky(grasp_kernel(0.3)(*(2 * [rotation_candidates(100)])), 1.0)
    assert eps <= 1e-4 and np.all(np.isfinite(L))


def test_p_max_uniform_for_equal_means():
    gp = GaussianProcess(rotation_candidates(10), PeriodicKernel(0.5))
    p = p_max_from_samples(gp.sample(20_000, np.random.default_rng(0)))
    assert p.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(p, 0.1, atol=0.015)


def test_p_max_concentrates_on_a_dominant_mean():
    rng = np.random.default_rng(0)
    mu = np.zeros(20)
    mu[13] = 8.0
    p = p_max_from_samples(mu + rng.standard_normal((5000, 20)))
    assert p[13] > 0.999
    # Same through the GP: one high observation, short length scale (nearly independent).
    gp = GaussianProcess(rotation_candidates(20), PeriodicKernel(0.05), noise=0.01)
    gp.observe(13, 8.0)
    p = p_max_from_samples(gp.sample(5000, rng))
    assert p[13] > 0.99


def test_entropy_bounds_and_known_values():
    assert entropy(np.array([1.0, 0.0, 0.0])) == 0.0
    assert entropy(np.full(7, 1 / 7)) == pytest.approx(math.log(7))
    assert entropy(np.array([0.5, 0.5])) == pytest.approx(math.log(2))
    rng = np.random.default_rng(2)
    for _ in range(20):
        p = rng.dirichlet(np.full(30, 0.3))
        p[rng.random(30) < 0.3] = 0.0
        p /= p.sum()
        h = entropy(p)
        assert 0.0 <= h <= math.log(30) + 1e-12
        assert entropy_terms(p).sum() == pytest.approx(h)
        assert np.all(entropy_terms(p)[p == 0] == 0)
    np.testing.assert_allclose(entropy(np.array([[1.0, 0.0], [0.5, 0.5]])), [0, math.log(2)])


def test_marginal_likelihood_grid_recovers_the_length_scale():
    X = rotation_candidates(100)
    truth = grasp_kernel(0.3)
    L, _ = robust_cholesky(truth(X, X), 1.0)
    f = L @ np.random.default_rng(4).standard_normal(100)
    idx = list(range(0, 100, 3))
    grid = [{"theta_length_scale": s, "variance": v} for s in (0.05, 0.3, 2.0) for v in (0.3, 1)]
    params, kernel, lml = fit_hyperparameters(grasp_kernel, grid, X, idx, f[idx])
    assert params["theta_length_scale"] == 0.3
    assert math.isfinite(lml) and kernel.variance == params["variance"]


@pytest.mark.parametrize(
    "make",
    [
        lambda: GaussianProcess(np.zeros((0, 1)), PeriodicKernel()),
        lambda: GaussianProcess([], PeriodicKernel()),
        lambda: GaussianProcess([0.0, np.nan], PeriodicKernel()),
        lambda: GaussianProcess([0.0, 1.0], PeriodicKernel(), noise=0.0),
        lambda: GaussianProcess([0.0, 1.0], PeriodicKernel(), prior_mean=np.nan),
        lambda: GaussianProcess([0.0, 1.0], PeriodicKernel()).observe(0, np.nan),
        lambda: GaussianProcess([0.0, 1.0], PeriodicKernel()).observe(2, 1.0),
        lambda: GaussianProcess([0.0, 1.0], PeriodicKernel()).observe_point([0.0, 1.0], 1.0),
        lambda: PeriodicKernel(length_scale=-1.0),
        lambda: PeriodicKernel(period=0.0),
        lambda: RBFKernel((1.0, np.nan)),
        lambda: RBFKernel((1.0, 2.0), dims=(0, 1, 2)),
        lambda: rotation_candidates(0),
        lambda: PathwiseSampler(
            GaussianProcess([0.0, 1.0], PeriodicKernel()), 0, np.random.default_rng()
        ),
    ],
)
def test_bad_input_raises_input_error(make):
    with pytest.raises(InputError):
        make()
