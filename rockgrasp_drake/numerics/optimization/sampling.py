"""Joint posterior samples at the candidates, kept current by rank-one updates (Eq. 2).

Paper, *Grasp optimization with Entropy Search*: ``P_max`` is estimated from joint samples
``f = μ + L z`` of the GP posterior at the candidates, with ``L`` a Cholesky factor of ``Σ`` and
``z ~ N(0, I)`` (Eq. 2; the paper's upper factor ``C`` is ``Lᵀ``).
:meth:`rockgrasp_drake.numerics.optimization.gp.GaussianProcess.sample` draws them that way, afresh;
:class:`PathwiseSampler` is the incremental alternative the optimizers use.

Pure numerics (NumPy / SciPy), no Drake imports.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular

from rockgrasp_drake.core.cores import single_threaded_blas
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import positive_int
from rockgrasp_drake.numerics.optimization.gp import GaussianProcess, RankOneUpdate, robust_cholesky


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
        self._Lk, _ = robust_cholesky(gp.prior_covariance, gp.jitter_scale, gp.jitter)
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
            L, V = gp.factors()
            with single_threaded_blas():  # as in robust_cholesky
                B = solve_triangular(L, rhs.T, lower=True, check_finite=False).T
            self._B[:, :t] = B
            self._H -= (B @ V).astype(self.dtype)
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


__all__ = ["PathwiseSampler"]
