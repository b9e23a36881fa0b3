"""Gaussian-process model of the planner's grasp quality over a fixed candidate set.

Paper, *Grasp optimization with Entropy Search*: the quality ``f(x)`` of the grasps around a k-NN
starting point is modelled as a GP; after ``t`` planner evaluations ``(X_t, Y_t)`` the values at
the ``m`` candidates ``X̃`` are jointly Gaussian with (Eq. 1)::

    μ_X̃ = μ₀ + K_X̃X (K_XX + σ²I)⁻¹ (Y_t − μ₀)
    Σ_X̃X̃ = K_X̃X̃ − K_X̃X (K_XX + σ²I)⁻¹ K_XX̃

The paper prints ``(I + σ²K_XX)⁻¹``; that is a typo for the standard ``(K_XX + σ²I)⁻¹`` of
Rasmussen & Williams (2006, Eq. 2.22-2.24), which is what is implemented here. Joint samples are
``f = μ + L z`` with ``L`` a Cholesky factor of ``Σ`` and ``z ~ N(0, I)`` (Eq. 2; the paper's
upper factor ``C`` is ``Lᵀ``).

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

**Hyperparameters and noise.** Candidates are rows of a parameter array; for the paper's set-up
the first column is the hand rotation θ (m rotations over [0, 2π)) and any further columns are
other grasp parameters (opening d, contact offset, approach tilt). The kernel must be periodic in
θ (a grasp at θ and at θ + 2π is the same grasp): :class:`PeriodicKernel` on θ, multiplied by an
:class:`RBFKernel` with per-dimension length scales over the other columns
(:func:`grasp_kernel`). Defaults, and why:

* θ length scale 0.3 rad (≈ 5 spacings of the paper's 100 rotations): the planner's quality
  varies smoothly with rotation over a few candidate spacings (nearby rotations touch the same
  rock faces) but decorrelates across a quarter turn.
* variance 1.0: the planner quality ``Σ_i max_p a·(p−c)/‖p−c‖`` ranges over roughly −3 … 3, so a
  prior standard deviation of 1 spans it. When values are at hand, :func:`fit_hyperparameters`
  chooses length scale and variance on a small grid by the log marginal likelihood
  (Rasmussen & Williams Eq. 2.30).
* noise σ = 0.01: the planner is deterministic, so σ is only a nugget that keeps
  ``K_XX + σ²I`` well conditioned when evaluated rotations are close, and absorbs the small
  non-smoothness of a piecewise-differentiable quality.
* jitter: a relative diagonal term (``1e-10 · variance`` and up, grown tenfold until the Cholesky
  succeeds) for factorising the nearly singular candidate covariances ``K_X̃X̃`` and ``Σ``.

Pure numerics (NumPy / SciPy), no Drake imports.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.linalg import cho_factor, solve_triangular

from rockgrasp_drake.core.cores import single_threaded_blas
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import finite, positive, positive_int

TWO_PI = 2.0 * math.pi
#: Default θ length scale (rad), about five spacings of 100 rotations over [0, 2π).
DEFAULT_THETA_LENGTH_SCALE = 0.3
#: Default prior variance of the planner quality (quality units²).
DEFAULT_VARIANCE = 1.0
#: Default observation noise σ (quality units): a nugget, the planner is deterministic.
DEFAULT_NOISE = 0.01
#: Relative jitter tried first when factorising a candidate covariance.
DEFAULT_JITTER = 1e-10


# --------------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------------


def as_candidates(candidates, what: str = "candidates") -> np.ndarray:
    """Candidates as an ``(m, n)`` float64 array; a 1-D array is ``m`` rotations θ (n = 1)."""
    try:
        arr = np.array(candidates, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(what, "an array of floats, shape (m,) or (m, n)") from err
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise InputError(what, f"shape (m,) or (m, n), got {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InputError(what, f"at least one candidate with one parameter, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(what, "finite values (no NaN/inf)")
    return arr


def _dims(dims: Iterable[int] | None) -> tuple[int, ...] | None:
    if dims is None:
        return None
    out = tuple(int(d) for d in dims)
    if not out or any(d < 0 for d in out):
        raise InputError("kernel dims", f"non-negative column indices, got {out}")
    return out


def _columns(A: np.ndarray, dims: tuple[int, ...] | None, what: str) -> np.ndarray:
    A = np.asarray(A, dtype=np.float64)
    if A.ndim == 1:
        A = A[:, None]
    if dims is None:
        return A
    if max(dims) >= A.shape[1]:
        raise InputError(what, f"at least {max(dims) + 1} columns, got {A.shape[1]}")
    return A[:, list(dims)]


# --------------------------------------------------------------------------------------------
# Kernels
# --------------------------------------------------------------------------------------------


@runtime_checkable
class Kernel(Protocol):
    """Covariance function over candidate grasps (rows of a parameter array)."""

    @property
    def variance(self) -> float:
        """Prior variance ``k(x, x)`` (stationary kernels)."""
        ...

    def __call__(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Gram matrix ``K[i, j] = k(A[i], B[j])``, shape ``(len(A), len(B))``."""
        ...


@dataclass(frozen=True)
class PeriodicKernel:
    """Exp-sine-squared kernel ``v · exp(−2 Σ_d sin²(π |a_d − b_d| / p) / ℓ²)`` (R&W Eq. 4.31).

    Periodic with period ``p`` in every selected column, so ``k(θ, θ + 2π) = k(θ, θ)`` for the
    hand rotation. For small differences ``sin(πΔ/p) ≈ πΔ/p`` and, with ``p = 2π``, the kernel
    is ``v · exp(−Δ² / (2ℓ²))``: ``ℓ`` is a length scale in radians like an RBF's.
    ``dims`` selects the columns it acts on (default: column 0, the rotation θ).
    """

    length_scale: float = DEFAULT_THETA_LENGTH_SCALE
    period: float = TWO_PI
    variance: float = DEFAULT_VARIANCE
    dims: tuple[int, ...] | None = (0,)

    def __post_init__(self) -> None:
        positive(self.length_scale, "PeriodicKernel length_scale")
        positive(self.period, "PeriodicKernel period")
        positive(self.variance, "PeriodicKernel variance")
        object.__setattr__(self, "dims", _dims(self.dims))

    def __call__(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Gram matrix between the rows of ``A`` and ``B``."""
        a = _columns(A, self.dims, "PeriodicKernel A")
        b = _columns(B, self.dims, "PeriodicKernel B")
        s = np.sin((math.pi / self.period) * (a[:, None, :] - b[None, :, :]))
        r = np.einsum("ijk,ijk->ij", s, s)
        return self.variance * np.exp((-2.0 / self.length_scale**2) * r)


@dataclass(frozen=True)
class RBFKernel:
    """Squared-exponential kernel ``v · exp(−½ Σ_d ((a_d − b_d) / ℓ_d)²)`` (R&W Eq. 5.1).

    ``length_scales`` is one value for all selected columns or one per column (automatic
    relevance determination: opening, contact offset and tilt have different units and scales).
    ``dims`` selects the columns (default: all).
    """

    length_scales: float | Sequence[float] = 1.0
    variance: float = DEFAULT_VARIANCE
    dims: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        ls = np.atleast_1d(np.asarray(self.length_scales, dtype=np.float64))
        if ls.ndim != 1 or ls.size < 1 or not np.all(np.isfinite(ls)) or np.any(ls <= 0):
            raise InputError("RBFKernel length_scales", "positive finite numbers")
        positive(self.variance, "RBFKernel variance")
        dims = _dims(self.dims)
        if dims is not None and ls.size not in (1, len(dims)):
            raise InputError("RBFKernel length_scales", f"1 or {len(dims)} values")
        object.__setattr__(self, "length_scales", tuple(float(v) for v in ls))
        object.__setattr__(self, "dims", dims)

    def __call__(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Gram matrix between the rows of ``A`` and ``B``."""
        a = _columns(A, self.dims, "RBFKernel A")
        b = _columns(B, self.dims, "RBFKernel B")
        ls = np.asarray(self.length_scales)
        if ls.size not in (1, a.shape[1]):
            raise InputError("RBFKernel length_scales", f"1 or {a.shape[1]} values")
        a = a / ls
        b = b / ls
        d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)
        return self.variance * np.exp(-0.5 * np.maximum(d2, 0.0))


@dataclass(frozen=True)
class ProductKernel:
    """Product ``k(a, b) = Π_i k_i(a, b)`` of kernels (each on its own columns).

    A product of valid kernels is a valid kernel (Schur product theorem); its variance is the
    product of the factors' variances. Used for periodic-in-θ × RBF-in-the-rest.
    """

    kernels: tuple[Kernel, ...]

    def __post_init__(self) -> None:
        ks = tuple(self.kernels)
        if not ks:
            raise InputError("ProductKernel kernels", "at least one kernel")
        object.__setattr__(self, "kernels", ks)

    @property
    def variance(self) -> float:
        """Product of the factors' variances."""
        return float(np.prod([k.variance for k in self.kernels]))

    def __call__(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Elementwise product of the factors' Gram matrices."""
        out = self.kernels[0](A, B)
        for k in self.kernels[1:]:
            out = out * k(A, B)
        return out


def grasp_kernel(
    theta_length_scale: float = DEFAULT_THETA_LENGTH_SCALE,
    other_length_scales: Sequence[float] = (),
    variance: float = DEFAULT_VARIANCE,
) -> Kernel:
    """Kernel over grasps ``[θ, p_1, …, p_k]``: periodic on θ (column 0) × RBF on the others.

    With no other parameters it is the periodic kernel on θ alone (the paper's rotation-only
    candidates). The variance sits on the periodic factor; the RBF factor has unit variance.
    """
    periodic = PeriodicKernel(theta_length_scale, TWO_PI, variance, (0,))
    if len(other_length_scales) == 0:
        return periodic
    dims = tuple(range(1, 1 + len(other_length_scales)))
    return ProductKernel((periodic, RBFKernel(tuple(other_length_scales), 1.0, dims)))


def rotation_candidates(m: int, theta0: float = 0.0) -> np.ndarray:
    """``m`` regular rotations ``θ0 + 2π i / m`` as an ``(m, 1)`` array (the paper: m = 100)."""
    m = positive_int(m, "m")
    theta0 = finite(theta0, "theta0")
    return (theta0 + TWO_PI * np.arange(m) / m)[:, None]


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


# --------------------------------------------------------------------------------------------
# The Gaussian process
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RankOneUpdate:
    """What one observation added to the factorisation (consumed by :class:`PathwiseSampler`).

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
        Covariance function (:class:`Kernel`); see :func:`grasp_kernel`.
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
    def candidates(self) -> np.ndarray:
        """``(m, n)`` candidate parameters (read-only view)."""
        v = self._X.view()
        v.flags.writeable = False
        return v

    @property
    def prior_covariance(self) -> np.ndarray:
        """``K_X̃X̃`` (read-only view)."""
        v = self._K.view()
        v.flags.writeable = False
        return v

    @property
    def observed_values(self) -> np.ndarray:
        """``Y_t`` in observation order."""
        return np.asarray(self._y, dtype=np.float64)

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

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` joint posterior samples at the candidates, ``μ + L_Σ z`` (Eq. 2), shape (n, m).

        Factorises the posterior covariance afresh (O(m³)); :class:`PathwiseSampler` is the
        incremental alternative the optimizers use.
        """
        n = positive_int(n, "n")
        L, _ = robust_cholesky(self.covariance(), self._scale, self.jitter)
        z = rng.standard_normal((n, self.m))
        return self.mean[None, :] + z @ L.T

    def predictive_variance(self, indices) -> np.ndarray:
        """Variance of a noisy observation ``y = f(x̃_i) + ε`` at candidates ``indices``."""
        return self.variance[np.asarray(indices, dtype=np.intp)] + self.noise**2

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


# --------------------------------------------------------------------------------------------
# Incremental joint samples (Matheron's rule)
# --------------------------------------------------------------------------------------------


class PathwiseSampler:
    """``S`` joint posterior samples at the candidates, kept current by rank-one updates.

    Eq. 2 draws ``μ + L_Σ z`` with a fresh Cholesky of the posterior covariance at every step:
    O(m³ + S m²) per step, ≈ 1 GFLOP at m = S = 1000. Here the prior samples ``g_s ~ N(0, K)``
    are drawn once, at the beginning (the paper: the covariance "is calculated only once"), and
    conditioned by Matheron's rule (Wilson et al. 2020, "Efficiently sampling functions from GP
    posteriors")::

        f_s = μ + g_s − K_X̃X (K_XX + σ²I)⁻¹ (g_s(X) + ε_s) = μ + g_s − Vᵀ β_s,
        β_s = L⁻¹ (g_s(X) + ε_s),   ε_s ~ N(0, σ² I),

    which has exactly the posterior distribution ``N(μ, Σ)`` of Eq. 1. Each observation appends
    one entry to every ``β_s`` (O(S t)) and subtracts the rank-one term ``β_new vᵀ`` from the
    stored residuals ``g_s − Vᵀβ_s`` (O(S m)). The same base draws serve every step (common random
    numbers: successive ``P_max`` estimates differ only through the data); :meth:`redraw` takes
    fresh ones. Storage is ``float32`` by default (halves the memory traffic; the residuals are
    O(1) and the round-off, ~1e-7, is far below the nugget σ).
    """

    def __init__(
        self,
        gp: GaussianProcess,
        n_samples: int,
        rng: np.random.Generator,
        *,
        dtype: type = np.float32,
    ) -> None:
        self.gp = gp
        self.n_samples = positive_int(n_samples, "n_samples")
        self.rng = rng
        self.dtype = np.dtype(dtype)
        self._Lk, _ = robust_cholesky(gp.prior_covariance, gp._scale, gp.jitter)
        self.redraw()

    def redraw(self) -> None:
        """Draw fresh prior samples and condition them on all observations so far (O(S m²))."""
        gp = self.gp
        if any(i is None for i in gp.observed_indices):
            raise InputError("PathwiseSampler", "observations at candidate indices only")
        S, m, t = self.n_samples, gp.m, gp.t
        z = self.rng.standard_normal((S, m))
        self._G = np.ascontiguousarray((z @ self._Lk.T).astype(self.dtype))
        self._cap = max(8, t)
        self._B = np.zeros((S, self._cap))
        self._H = self._G.copy()
        if t:
            idx = np.asarray(gp.observed_indices, dtype=np.intp)
            eps = gp.noise * self.rng.standard_normal((S, t))
            rhs = self._G[:, idx].astype(np.float64) + eps
            L = gp._L[:t, :t]
            with single_threaded_blas():  # as in robust_cholesky
                B = solve_triangular(L, rhs.T, lower=True, check_finite=False).T
            self._B[:, :t] = B
            self._H -= (B @ gp._V[:t]).astype(self.dtype)
        self._t = t

    def apply(self, update: RankOneUpdate) -> None:
        """Condition the samples on the observation that produced ``update``."""
        if update.index is None:
            raise InputError("PathwiseSampler", "observations at candidate indices only")
        t = self._t
        if t != self.gp.t - 1:
            raise InputError("PathwiseSampler.apply", "each GP update exactly once, in order")
        if t == self._cap:
            B = np.zeros((self.n_samples, 2 * self._cap))
            B[:, :t] = self._B
            self._B, self._cap = B, 2 * self._cap
        eps = self.gp.noise * self.rng.standard_normal(self.n_samples)
        g = self._G[:, update.index].astype(np.float64)
        beta = (g + eps - self._B[:, :t] @ update.l) / update.d
        self._B[:, t] = beta
        self._H -= np.outer(beta.astype(self.dtype), update.v.astype(self.dtype))
        self._t = t + 1

    def samples(self) -> np.ndarray:
        """``(S, m)`` joint posterior samples ``μ + g_s − Vᵀβ_s`` at the candidates."""
        return self._H + self.gp.mean.astype(self.dtype)[None, :]

    @property
    def residuals(self) -> np.ndarray:
        """``(S, m)`` zero-mean parts ``g_s − Vᵀβ_s`` (read-only view)."""
        v = self._H.view()
        v.flags.writeable = False
        return v


# --------------------------------------------------------------------------------------------
# P_max, entropy and hyperparameters
# --------------------------------------------------------------------------------------------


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


def fit_hyperparameters(
    make_kernel: Callable[..., Kernel],
    grid: Iterable[dict],
    candidates,
    indices: Sequence[int],
    values: Sequence[float],
    *,
    noise: float = DEFAULT_NOISE,
    prior_mean: float = 0.0,
    empirical_mean: bool = True,
) -> tuple[dict, Kernel, float]:
    """Pick kernel hyperparameters on a small grid by the log marginal likelihood.

    ``make_kernel(**params)`` builds a kernel for each ``params`` in ``grid`` (e.g.
    ``{"theta_length_scale": 0.2, "variance": 1.0}`` with :func:`grasp_kernel`); the data are
    the values observed at candidate ``indices``. Returns ``(params, kernel, log_ml)`` of the
    best. A grid (not gradient ascent) because only a handful of evaluations are available
    within one planning cycle and the likelihood surface is then flat and multi-modal.
    """
    idx = list(indices)
    vals = [finite(v, "values") for v in values]
    if len(idx) != len(vals) or not idx:
        raise InputError("indices/values", "equal, non-zero numbers of indices and values")
    best: tuple[dict, Kernel, float] | None = None
    for params in grid:
        kernel = make_kernel(**params)
        gp = GaussianProcess(
            candidates, kernel, noise=noise, prior_mean=prior_mean, empirical_mean=empirical_mean
        )
        for i, y in zip(idx, vals, strict=True):
            gp.observe(i, y)
        lml = gp.log_marginal_likelihood()
        if best is None or lml > best[2]:
            best = (dict(params), kernel, lml)
    if best is None:
        raise InputError("grid", "at least one hyperparameter setting")
    return best


__all__ = [
    "DEFAULT_JITTER",
    "DEFAULT_NOISE",
    "DEFAULT_THETA_LENGTH_SCALE",
    "DEFAULT_VARIANCE",
    "TWO_PI",
    "GaussianProcess",
    "Kernel",
    "PathwiseSampler",
    "PeriodicKernel",
    "ProductKernel",
    "RBFKernel",
    "RankOneUpdate",
    "as_candidates",
    "entropy",
    "entropy_terms",
    "fit_hyperparameters",
    "grasp_kernel",
    "p_max_from_samples",
    "robust_cholesky",
    "rotation_candidates",
]
