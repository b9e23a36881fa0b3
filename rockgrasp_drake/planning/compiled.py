"""The vectorised planner's per-grasp arithmetic besides the overlap tests, compiled.

:mod:`.hand_closing` did these steps in numpy, as a few hundred calls on small arrays per grasp,
where the per-call cost dominated. The kernels here are numba (plain loops, no fast-math, cached
on disk by ``cache=True``) and perform the same element-wise operations in the same order, so
their floats are the numpy code's, bit for bit. They use no matrix products: numpy hands those
to BLAS, whose rounding (fused multiply-adds, summation order) a loop does not reproduce, so
any product stays with the caller.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["sweep_h"]


@numba.njit(cache=True)
def _h_max(xy2, z_P, s) -> float:  # pragma: no cover - compiled
    """``max h`` over points with ``x² + y²`` and ``z`` in P, the palm at offset ``s``:
    ``z / max(‖p‖, 1e-12)`` with ``z = z_P + s``, ``‖p‖² = (x² + y²) + z²``."""
    best = -np.inf
    for t in range(z_P.size):
        z = z_P[t] + s
        norm = max(math.sqrt(xy2[t] + z * z), 1e-12)
        best = max(best, z / norm)
    return best


@numba.njit(cache=True)
def sweep_h(
    s, k_prox, free, coupled, xy2_PL, z_PL, xy2_PDc, z_PDc, X_PL, samples_LD
):  # pragma: no cover - compiled
    """Per opening and finger, ``max h`` over the samples of its proximal and distal links.

    Opening ``i`` has its palm at ``s[i]``; finger ``f`` its proximal link at grid index
    ``k_prox[i, f]`` (samples tabulated in P as ``x² + y²`` and ``z``: ``xy2_PL[f, k]``,
    ``z_PL[f, k]``), and its distal link coupled (``coupled[i, f]``: tabulated likewise in
    ``*_PDc``) or at distal index ``free[i, f]``, its samples ``samples_LD[f, j]`` (3, N) in the
    proximal link's frame then posed by ``X_PL[f, k]`` (4 × 4). Returns (n, 3).
    """
    n = s.size
    h = np.empty((n, k_prox.shape[1]))
    n_d = samples_LD.shape[3]
    xy2 = np.empty(n_d)
    z_d = np.empty(n_d)
    for i in range(n):
        for f in range(k_prox.shape[1]):
            k = k_prox[i, f]
            h_p = _h_max(xy2_PL[f, k], z_PL[f, k], s[i])
            if coupled[i, f]:
                h_d = _h_max(xy2_PDc[f, k], z_PDc[f, k], s[i])
            else:
                X = X_PL[f, k]
                p = samples_LD[f, free[i, f]]
                for t in range(n_d):
                    x = X[0, 0] * p[0, t] + X[0, 1] * p[1, t] + X[0, 2] * p[2, t] + X[0, 3]
                    y = X[1, 0] * p[0, t] + X[1, 1] * p[1, t] + X[1, 2] * p[2, t] + X[1, 3]
                    z_d[t] = X[2, 0] * p[0, t] + X[2, 1] * p[1, t] + X[2, 2] * p[2, t] + X[2, 3]
                    xy2[t] = x * x + y * y
                h_d = _h_max(xy2, z_d, s[i])
            h[i, f] = max(h_p, h_d)
    return h


@numba.njit(cache=True)
def _first_step(lo, hi, s0, kmax, step, travel_past, none) -> int:  # pragma: no cover - compiled
    """The first palm step ``k ∈ [0, kmax]`` whose offset ``min(s0 + k·step, travel_past)``
    lies in ``[lo, hi]``, else ``none`` (``kmax`` a float)."""
    k = np.ceil((lo - s0) / step)
    k = float(none) if math.isnan(k) or k == np.inf else max(k, 0.0)
    k = min(k, float(none))
    kc = min(k, kmax)
    s = min(s0 + kc * step, travel_past)
    if k <= kmax and s <= hi and lo <= hi:
        return int(kc)
    return none


@numba.njit(cache=True)
def opening_first_steps(
    lo, hi, own, s0, kmax, step, travel_past, none, out
) -> None:  # pragma: no cover - compiled
    """Lower ``out`` (per opening) to the first step inside any of the intervals ``[lo, hi]``
    of its pairs (``own``: the pair's opening, −1 for the palm's pairs, shared by all); opening
    ``i`` starts at ``s0[i]`` and has steps ``0 … kmax[i]`` (:func:`_first_step`)."""
    for t in range(lo.size):
        if own[t] < 0:
            first, end = 0, s0.size
        else:
            first, end = own[t], own[t] + 1
        for i in range(first, end):
            k = _first_step(lo[t], hi[t], s0[i], kmax[i], step, travel_past, none)
            if k < out[i]:
                out[i] = k
