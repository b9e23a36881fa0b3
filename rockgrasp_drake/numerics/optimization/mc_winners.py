"""MC ES's inner step, compiled: which candidate each moved sample puts on top.

Monte Carlo Entropy Search (:class:`~rockgrasp_drake.numerics.optimization.optimizers.
MonteCarloEntropySearch`) asks, for each scored candidate ``i``, fantasy ``k`` and joint sample
``s``, which candidate maximises the moved sample ``f_s + δ_iks c_i``. Done densely, that is
``p F S m`` multiply-adds (8·10⁸ at the defaults) and as many bytes of temporaries. Most of it
is wasted: ``c_i = Σ[:, i] / (Σ_ii + σ²)`` is the covariance of candidate ``i`` with the others,
and it is tiny for every candidate the kernel sees as far from ``i``. So, exactly:

* ``J_i``: the candidates with ``|c_ij| ≥`` :data:`NEAR` ``· max_j |c_ij|``; for the rest,
  ``R_i``, ``|c_ij| ≤ c_R``;
* for each sample, the two largest values of ``f_s`` over ``R_i``: ``f¹`` at ``j¹`` and ``f²``;
* for each fantasy, the moved values over ``J_i`` and at ``j¹``, computed as the dense step
  computes them (float32, ``δ·c`` then ``+ f``). Every other candidate of ``R_i`` is at most
  ``f² + |δ| c_R``. When the best value found is above that bound (by a rounding margin), it is
  the maximum; otherwise the sample is scanned densely.

The winners are the dense step's, index for index (the lowest index among equal maxima, as
``numpy.argmax``); ``tests/test_mc_winners.py`` checks them against the dense computation.
"""

from __future__ import annotations

import numba
import numpy as np

#: ``J_i``'s threshold, relative to candidate ``i``'s largest ``|c_ij|``.
NEAR = 1e-3
#: Relative margin on the bound of the far candidates, for float32 rounding (a few ulps).
_MARGIN = 1e-6


@numba.njit(cache=True)
def _winners(f, c, delta, near):  # pragma: no cover - compiled
    p, n_fantasies, n_samples = delta.shape
    m = f.shape[1]
    out = np.empty((p, n_fantasies, n_samples), dtype=np.int64)
    in_near = np.zeros(m, dtype=np.bool_)
    for i in range(p):
        top = 0.0
        for j in range(m):
            top = max(top, abs(c[i, j]))
        count = 0
        c_far = 0.0
        for j in range(m):
            a = abs(c[i, j])
            in_near[j] = a >= near * top
            if in_near[j]:
                count += 1
            else:
                c_far = max(c_far, a)
        J = np.empty(count, dtype=np.int64)
        count = 0
        for j in range(m):
            if in_near[j]:
                J[count] = j
                count += 1
        for s in range(n_samples):
            f1 = -np.inf
            f2 = -np.inf
            j1 = -1
            for j in range(m):
                if not in_near[j]:
                    v = f[s, j]
                    if v > f1:
                        f2 = f1
                        f1 = v
                        j1 = j
                    elif v > f2:
                        f2 = v
            for k in range(n_fantasies):
                d = delta[i, k, s]
                best = -np.inf
                arg = -1
                for q in range(count):
                    j = J[q]
                    v = d * c[i, j] + f[s, j]
                    if v > best:
                        best = v
                        arg = j
                if j1 >= 0:
                    v = d * c[i, j1] + f[s, j1]
                    if v > best or (v == best and j1 < arg):
                        best = v
                        arg = j1
                bound = f2 + abs(d) * c_far
                bound += _MARGIN * (abs(f2) + abs(d) * c_far) + 1e-30
                if f2 == -np.inf or best > bound:
                    out[i, k, s] = arg
                    continue
                best = -np.inf
                arg = -1
                for j in range(m):  # too close to call: the dense scan
                    v = d * c[i, j] + f[s, j]
                    if v > best:
                        best = v
                        arg = j
                out[i, k, s] = arg
        for j in range(m):
            in_near[j] = False
    return out


def moved_sample_winners(f: np.ndarray, c: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``argmax_j (f[s, j] + δ[i, k, s] c[i, j])`` for every ``(i, k, s)``: (p, F, S) indices.

    ``f`` (S, m) samples, ``c`` (p, m) directions and ``delta`` (p, F, S) innovations, in one
    floating dtype (float32 as MC ES keeps them, or float64)."""
    dtype = np.result_type(f, c, delta)
    f, c, delta = (np.ascontiguousarray(a, dtype=dtype) for a in (f, c, delta))
    return _winners(f, c, delta, dtype.type(NEAR))


def warm_up() -> None:
    """Load the compiled kernel (cached on disk) for MC ES's float32, before a timed choice."""
    rng = np.random.default_rng(0)
    f = rng.standard_normal((3, 5)).astype(np.float32)
    c = rng.standard_normal((2, 5)).astype(np.float32)
    moved_sample_winners(f, c, rng.standard_normal((2, 2, 3)).astype(np.float32))


__all__ = ["NEAR", "moved_sample_winners", "warm_up"]
