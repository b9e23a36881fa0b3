"""Gaussian-process model of the planner's grasp quality over a fixed candidate set.

Paper, *Grasp optimization with Entropy Search*: the quality ``f(x)`` of the grasps around a k-NN
starting point is modelled as a GP; after ``t`` planner evaluations ``(X_t, Y_t)`` the values at
the ``m`` candidates ``X̃`` are jointly Gaussian with (Eq. 1)::

    μ_X̃ = μ₀ + K_X̃X (K_XX + σ²I)⁻¹ (Y_t − μ₀)
    Σ_X̃X̃ = K_X̃X̃ − K_X̃X (K_XX + σ²I)⁻¹ K_XX̃

The paper prints ``(I + σ²K_XX)⁻¹``; that is a typo for the standard ``(K_XX + σ²I)⁻¹`` of
Rasmussen & Williams (2006, Eq. 2.22-2.24), which is what is implemented here. Joint samples
(Eq. 2) are drawn by :meth:`GaussianProcess.sample` and, incrementally, by
:class:`rockgrasp_drake.numerics.optimization.sampling.PathwiseSampler`; the kernels are in
:mod:`rockgrasp_drake.numerics.optimization.kernels`.

**Incremental updates.** With ``A = K_XX + σ²I = L Lᵀ``, ``V = L⁻¹ K_XX̃`` (t × m) and
``a = L⁻¹ (Y − μ₀)``, Eq. 1 is ``μ = μ₀ + Vᵀa`` and ``Σ = K_X̃X̃ − VᵀV``. A new observation at
``x`` adds one row to each: ``l = L⁻¹ k_Xx``, ``d = √(k(x,x) + σ² − ‖l‖²)``,
``v = (k_X̃x − Vᵀl) / d`` and ``a_new = (y − μ₀ − l·a) / d``. So the mean moves by ``v·a_new``
(O(m)), the variances drop by ``v²`` (O(m)), and the full covariance drops by the rank-one term
``v vᵀ`` (computed on demand, never refactored). Every step costs O(m t) instead of the O(t³ + m t²)
of a fresh solve, and the result is the same factor (tested against ``cho_factor``).

**Threads.** LAPACK's Cholesky and triangular solves with many right-hand sides block their work
by the number of BLAS threads, so their rounding depends on it; they run on one BLAS thread
(:func:`rockgrasp_drake.core.cores.single_threaded_blas`), so the same seed makes the same
choices in a process on every core and in a worker with one.

**Prior mean.** A constant ``μ₀``: either given (e.g. the k-NN prediction for the start grasp,
which is the learnt estimate of the local quality level) or, with ``empirical_mean=True``, the
mean of the values observed so far (``μ₀`` given until the first observation). Both are cheap
incrementally because ``μ = μ₀ + Vᵀ L⁻¹ Y − μ₀ Vᵀ L⁻¹ 1``: the two vectors ``Vᵀ L⁻¹ Y`` and
``Vᵀ L⁻¹ 1`` are updated separately, so ``μ₀`` can change at no cost.

**Noise and jitter.** Defaults, and why:

* noise σ = 0.01: the planner is deterministic, so σ is only a nugget that keeps
  ``K_XX + σ²I`` well conditioned when evaluated rotations are close, and absorbs the small
  non-smoothness of a piecewise-differentiable quality.
* jitter: a relative diagonal term (``1e-10 · variance`` and up, grown tenfold until the Cholesky
  succeeds) for factorising the nearly singular candidate covariances ``K_X̃X̃`` and ``Σ``.

Pure numerics (NumPy / SciPy), no Drake imports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, solve_triangular

from rockgrasp_drake.core.cores import single_threaded_blas
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import finite, positive, positive_int
from rockgrasp_drake.numerics.optimization.candidates import as_candidates
from rockgrasp_drake.numerics.optimization.kernels import TWO_PI, Kernel, grasp_kernel

#: Default observation noise σ (quality units): a nugget, the planner is deterministic.
DEFAULT_NOISE = 0.01
#: Relative jitter tried first when factorising a candidate covariance.
DEFAULT_JITTER = 1e-10


def robust_cholesky(
    S: np.ndarray, scale: float, jitter: float = DEFAULT_JITTER, max_jitter: float = 1e-3
) -> tuple[np.ndarray, float]:
    """Lower Cholesky factor of ``S + εI``, smallest ``ε = jitter · scale · 10^k`` that works.

    Smooth kernels make ``K_X̃X̃`` numerically rank-deficient (its eigenvalues decay like a
    Gaussian), so a tiny diagonal term is needed; it is grown tenfold until LAPACK's Cholesky
    succeeds. Returns ``(L, ε)``.
    """
    S = 0.5 * (S + S.T)
    eps = jitter * scale
    eye = np.eye(S.shape[0])
    while True:
        try:
            with single_threaded_blas():  # LAPACK's blocking, hence rounding, depends on threads
                c, _ = cho_factor(S + eps * eye, lower=True, check_finite=False)
            return np.tril(c), eps
        except np.linalg.LinAlgError:
            eps *= 10.0
            if eps > max_jitter * scale:
                raise


@dataclass(frozen=True)
class RankOneUpdate:
    """What one observation added to the factorisation (consumed by the ``PathwiseSampler``).

    ``index`` is the candidate observed (``None`` for a point outside the candidate set),
    ``l = L⁻¹ k_Xx`` (length t, the previous observations), ``d`` the new diagonal of ``L`` and
    ``v`` the new row of ``V = L⁻¹ K_XX̃`` (length m).
    """

    index: int | None
    l: np.ndarray  # noqa: E741 - the paper's / R&W's name for the new row of L
    d: float
    v: np.ndarray


class GaussianProcess:
    """GP posterior over a fixed candidate set, updated incrementally (Eq. 1, Eq. 2).

    Parameters
    ----------
    candidates:
        ``(m, n)`` parameters of the candidate grasps (or ``(m,)`` rotations θ).
    kernel:
        Covariance function (:class:`~rockgrasp_drake.numerics.optimization.kernels.Kernel`); see
        :func:`~rockgrasp_drake.numerics.optimization.kernels.grasp_kernel`.
    noise:
        Observation noise standard deviation σ (quality units), > 0; a nugget for a
        deterministic planner (see the module docstring).
    prior_mean:
        Constant prior mean μ₀ (e.g. the k-NN prediction for the start grasp).
    empirical_mean:
        If true, μ₀ is the mean of the observed values once there are any.
    jitter:
        Relative jitter for factorising candidate covariances (:func:`robust_cholesky`).
    """

    def __init__(
        self,
        candidates,
        kernel: Kernel,
        *,
        noise: float = DEFAULT_NOISE,
        prior_mean: float = 0.0,
        empirical_mean: bool = False,
        jitter: float = DEFAULT_JITTER,
    ) -> None:
        self._X = as_candidates(candidates)
        if not callable(kernel):
            raise InputError("kernel", "a Kernel: callable(A, B) -> Gram matrix")
        self.kernel = kernel
        self.noise = positive(noise, "noise")
        self._mu0_given = finite(prior_mean, "prior_mean")
        self.empirical_mean = bool(empirical_mean)
        self.jitter = positive(jitter, "jitter")
        m = self._X.shape[0]
        K = np.asarray(kernel(self._X, self._X), dtype=np.float64)
        if K.shape != (m, m) or not np.all(np.isfinite(K)):
            raise InputError("kernel", f"a finite ({m}, {m}) Gram matrix, got {K.shape}")
        self._K = 0.5 * (K + K.T)
        self._kdiag = np.diag(self._K).copy()
        self._scale = float(max(np.max(self._kdiag), 1e-300))
        self._cap = 0
        self._t = 0
        self._L = np.zeros((0, 0))
        self._V = np.zeros((0, m))
        self._a_y = np.zeros(0)  # L⁻¹ Y
        self._a_1 = np.zeros(0)  # L⁻¹ 1
        self._w_y = np.zeros(m)  # Vᵀ L⁻¹ Y
        self._w_1 = np.zeros(m)  # Vᵀ L⁻¹ 1
        self._var = self._kdiag.copy()
        self._y: list[float] = []
        self._points: list[np.ndarray] = []
        self._indices: list[int | None] = []

    # ---- sizes and data -------------------------------------------------------------------
    @property
    def m(self) -> int:
        """Number of candidates."""
        return self._X.shape[0]

    @property
    def t(self) -> int:
        """Number of observations."""
        return self._t

    @property
    def prior_covariance(self) -> np.ndarray:
        """``K_X̃X̃`` (read-only view)."""
        v = self._K.view()
        v.flags.writeable = False
        return v

    @property
    def jitter_scale(self) -> float:
        """The largest prior variance ``max_i k(x̃_i, x̃_i)``: the unit of the relative jitter."""
        return self._scale

    @property
    def observed_points(self) -> np.ndarray:
        """``X_t`` as a ``(t, n)`` array."""
        if not self._points:
            return np.zeros((0, self._X.shape[1]))
        return np.stack(self._points)

    @property
    def observed_indices(self) -> list[int | None]:
        """Candidate index of each observation (``None`` for outside points)."""
        return list(self._indices)

    @property
    def prior_mean(self) -> float:
        """The constant μ₀ in use now (given, or the mean of the observations)."""
        if self.empirical_mean and self._y:
            return float(np.mean(self._y))
        return self._mu0_given

    # ---- posterior ------------------------------------------------------------------------
    @property
    def mean(self) -> np.ndarray:
        """Posterior mean at the candidates, ``μ₀ + Vᵀ L⁻¹ (Y − μ₀)`` (Eq. 1)."""
        mu0 = self.prior_mean
        return mu0 + self._w_y - mu0 * self._w_1

    @property
    def variance(self) -> np.ndarray:
        """Posterior marginal variances at the candidates, ``diag(K − VᵀV)`` (≥ 0)."""
        return np.maximum(self._var, 0.0)

    @property
    def std(self) -> np.ndarray:
        """Posterior marginal standard deviations at the candidates."""
        return np.sqrt(self.variance)

    def covariance(self) -> np.ndarray:
        """Posterior covariance ``Σ_X̃X̃ = K_X̃X̃ − VᵀV`` at the candidates (Eq. 1), m × m."""
        V = self._V[: self._t]
        return self._K - V.T @ V

    def covariance_columns(self, indices) -> np.ndarray:
        """Columns ``Σ[:, indices]`` of the posterior covariance, O(m t p)."""
        idx = np.asarray(indices, dtype=np.intp)
        V = self._V[: self._t]
        return self._K[:, idx] - V.T @ V[:, idx]

    def cholesky(self) -> np.ndarray:
        """The current lower factor ``L`` of ``K_XX + σ²I`` (t × t copy)."""
        return self._L[: self._t, : self._t].copy()

    def factors(self) -> tuple[np.ndarray, np.ndarray]:
        """Read-only views of ``L`` (t × t) and ``V = L⁻¹ K_XX̃`` (t × m), for the sampler."""
        L = self._L[: self._t, : self._t]
        V = self._V[: self._t]
        L.flags.writeable = False
        V.flags.writeable = False
        return L, V

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` joint posterior samples at the candidates, ``μ + L_Σ z`` (Eq. 2), shape (n, m).

        Factorises the posterior covariance afresh (O(m³));
        :class:`~rockgrasp_drake.numerics.optimization.sampling.PathwiseSampler` is the incremental
        alternative the optimizers use.
        """
        n = positive_int(n, "n")
        L, _ = robust_cholesky(self.covariance(), self._scale, self.jitter)
        z = rng.standard_normal((n, self.m))
        return self.mean[None, :] + z @ L.T

    # ---- observations ---------------------------------------------------------------------
    def _grow(self) -> None:
        cap = max(8, 2 * self._cap)
        m = self.m
        L = np.zeros((cap, cap))
        L[: self._t, : self._t] = self._L[: self._t, : self._t]
        V = np.zeros((cap, m))
        V[: self._t] = self._V[: self._t]
        a_y = np.zeros(cap)
        a_y[: self._t] = self._a_y[: self._t]
        a_1 = np.zeros(cap)
        a_1[: self._t] = self._a_1[: self._t]
        self._L, self._V, self._a_y, self._a_1, self._cap = L, V, a_y, a_1, cap

    def _add(
        self, x: np.ndarray, k_cand: np.ndarray, kxx: float, value: float, index: int | None
    ) -> RankOneUpdate:
        value = finite(value, "observed value")
        t = self._t
        if t == self._cap:
            self._grow()
        k_obs = (
            np.asarray(self.kernel(self.observed_points, x[None, :]), dtype=np.float64)[:, 0]
            if t
            else np.zeros(0)
        )
        L = self._L[:t, :t]
        l = (  # noqa: E741
            solve_triangular(L, k_obs, lower=True, check_finite=False) if t else np.zeros(0)
        )
        d2 = kxx + self.noise**2 - float(l @ l)
        # σ² > 0 bounds d² from below in exact arithmetic; guard against round-off.
        d = math.sqrt(max(d2, 0.5 * self.noise**2))
        V = self._V[:t]
        v = (k_cand - V.T @ l) / d
        self._L[t, :t] = l
        self._L[t, t] = d
        self._V[t] = v
        a_y = (value - float(l @ self._a_y[:t])) / d
        a_1 = (1.0 - float(l @ self._a_1[:t])) / d
        self._a_y[t] = a_y
        self._a_1[t] = a_1
        self._w_y += a_y * v
        self._w_1 += a_1 * v
        self._var -= v * v
        self._y.append(value)
        self._points.append(x.copy())
        self._indices.append(index)
        self._t = t + 1
        return RankOneUpdate(index, l, d, v)

    def observe(self, index: int, value: float) -> RankOneUpdate:
        """Condition on ``y = value`` at candidate ``index`` (one Cholesky row, O(m t))."""
        if isinstance(index, bool) or not isinstance(index, int | np.integer):
            raise InputError("index", f"an integer candidate index, got {index!r}")
        if not 0 <= index < self.m:
            raise InputError("index", f"a candidate index in [0, {self.m}), got {index}")
        i = int(index)
        return self._add(self._X[i], self._K[:, i], float(self._K[i, i]), value, i)

    def observe_point(self, x, value: float) -> RankOneUpdate:
        """Condition on ``y = value`` at a grasp ``x`` outside the candidate set."""
        try:
            xr = np.asarray(x, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as err:
            raise InputError("x", "an array of grasp parameters") from err
        if xr.shape != (self._X.shape[1],) or not np.all(np.isfinite(xr)):
            raise InputError("x", f"{self._X.shape[1]} finite grasp parameters")
        k_cand = np.asarray(self.kernel(self._X, xr[None, :]), dtype=np.float64)[:, 0]
        kxx = float(np.asarray(self.kernel(xr[None, :], xr[None, :]))[0, 0])
        return self._add(xr, k_cand, kxx, value, None)

    def log_marginal_likelihood(self) -> float:
        """``log p(Y | X)`` under the current kernel, noise and μ₀ (R&W Eq. 2.30)."""
        t = self._t
        if t == 0:
            return 0.0
        mu0 = self.prior_mean
        r = self._a_y[:t] - mu0 * self._a_1[:t]  # L⁻¹ (Y − μ₀)
        logdet = 2.0 * float(np.sum(np.log(np.diag(self._L[:t, :t]))))
        return -0.5 * float(r @ r) - 0.5 * logdet - 0.5 * t * math.log(TWO_PI)


# ``grasp_kernel`` is re-exported for the modules that still import it from here; its home is
# optimization.kernels, and every public name is importable from
# rockgrasp_drake.numerics.optimization.
__all__ = [
    "DEFAULT_JITTER",
    "DEFAULT_NOISE",
    "GaussianProcess",
    "RankOneUpdate",
    "grasp_kernel",
    "robust_cholesky",
]
