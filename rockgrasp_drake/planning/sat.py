"""Vectorised exact overlap tests between hand parts and the perceived scene's column boxes.

Used by the planner's ``method="vectorized"`` (:mod:`.hand_closing`) to reproduce the answers of
its time-stepped QueryObject reference without a query per step.

* **Boxes against boxes** by the separating-axis theorem: two boxes are disjoint iff one of 15
  axes (the 3 + 3 face normals and the 9 cross products of edge directions) separates their
  projections. All boxes of one set share their axes here (the columns are axis-aligned in W), so
  the axes are built per hand part. Along a straight-line motion ``x(s) = x0 + s·a`` each axis
  gives the interval of ``s`` on which the projections overlap, and the 15 intersected give the
  exact interval of travel over which the two boxes touch (:func:`line_bands`, widened and
  narrowed by a tolerance in one pass; :func:`axis_intervals` for a few axes shared by all
  pairs, the planner's prefilter on the columns' own axes).
* **The palm's motor housing** (a cylinder whose axis is the approach direction) against a box:
  the box meets the cylinder iff the part of the box above the housing's disk, ``B ∩ (D × ℝ)``,
  overlaps it in height, so :func:`disk_column_z_range` gives the lowest and highest points of
  ``B ∩ (D × ℝ)``: the minimum of a linear function over that convex set is at a box vertex
  inside the disk, at an edge crossing the disk's rim, or at the lowest / highest point of a face
  over the rim (the extreme points of the intersection), so those candidates are exhaustive.

Near exact contact the reference's floating-point arithmetic (FCL's box–box routine, libccd for
the cylinder) decides, so every test also reports a band: "surely" colliding or free beyond
``tol`` of contact, else ambiguous, and the planner asks the QueryObject about ambiguous steps.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "axes_and_radii",
    "axis_intervals",
    "disk_column_z_range",
    "line_bands",
    "pair_terms",
]

#: Cross-product axes shorter than this (near-parallel edges) are dropped: for exactly parallel
#: edges the face normals already decide, and a normalised near-zero axis is numerically noise.
AXIS_EPS = 1e-6


def axes_and_radii(G: np.ndarray, half_G: np.ndarray, W: np.ndarray) -> tuple:
    """The 15 SAT axes of parts with axes ``G`` against boxes with the shared axes ``W``.

    ``G`` (n, 3, 3): each part's axes as columns; ``half_G`` (n, 3) its half-sizes; ``W`` (3, 3):
    the boxes' axes as rows, all in one frame F whose z is the direction of motion. The axes are
    built in the boxes' frame (coordinates along ``W``'s rows), where the boxes' axes are the
    unit vectors and the cross products mere permutations of the parts' axes. Returned
    axis-major (the per-pair arrays built from them are (15, pairs), so reductions over the axes
    run along contiguous rows, ~20× faster than along a short last axis): ``L`` (3, 15, n) the
    unit axes' components in the boxes' frame (zero for dropped axes), ``rate`` (15, n) their
    components along F's z, ``rad_G`` (15, n) the parts' projection radii (``inf`` on dropped
    axes, so they never separate); the boxes' radii are ``Σ_j |L[j]|·half_j``.
    """
    n = G.shape[0]
    g = W @ G  # (n, 3, 3): component i of part axis j, in the boxes' frame
    L = np.zeros((3, 15, n))
    for i in range(3):
        L[i, i] = 1.0
        L[:, 3 + i] = g[:, :, i].T
    for i in range(3):  # e_i × g_j: components (i+1, i+2) = (−g_{i+2}, g_{i+1}) cyclically
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            L[i1, 6 + 3 * i + j] = -g[:, i2, j]
            L[i2, 6 + 3 * i + j] = g[:, i1, j]
    cross = L[:, 6:]
    norm = np.sqrt(cross[0] ** 2 + cross[1] ** 2 + cross[2] ** 2)
    keep = norm > AXIS_EPS
    cross *= np.where(keep, 1.0 / np.where(keep, norm, 1.0), 0.0)
    rad_G = np.zeros((15, n))
    for j in range(3):
        rad_G += np.abs(L[0] * g[:, 0, j] + L[1] * g[:, 1, j] + L[2] * g[:, 2, j]) * half_G[:, j]
    rad_G[6:][~keep] = np.inf
    rate = L[0] * W[0, 2] + L[1] * W[1, 2] + L[2] * W[2, 2]
    return L, rate, rad_G


def pair_terms(axes: tuple, part, box, d: np.ndarray, half_B: np.ndarray) -> tuple:
    """Per axis and pair (15, pairs): the projection of the centre offset ``d`` (pairs, 3) (box
    centre minus part centre, in the boxes' frame), the axis' rate (the projection shrinks by
    ``s·rate`` as the part moves by ``s`` along F's z) and the sum of both radii; ``axes`` is
    :func:`axes_and_radii`'s, ``part``/``box`` index the pairs' parts and boxes."""
    L, rate, rad_G = axes
    Lx, Ly, Lz = L[0][:, part], L[1][:, part], L[2][:, part]
    proj = Lx * d[:, 0]
    proj += Ly * d[:, 1]
    proj += Lz * d[:, 2]
    hb = half_B[box]
    radius = rad_G[:, part]
    radius += np.abs(Lx) * hb[:, 0]
    radius += np.abs(Ly) * hb[:, 1]
    radius += np.abs(Lz) * hb[:, 2]
    return proj, rate[:, part], radius


def axis_intervals(proj: np.ndarray, rate: np.ndarray, radius: np.ndarray) -> tuple:
    """Interval of ``s`` with ``|proj − s·rate| ≤ radius`` on every axis: (lo, hi) per pair.

    Arrays are axis-major, (axes, pairs); ``rate`` (axes,) is shared by all pairs (the columns'
    own axes): the axis' component of the part's direction of motion (the offset shrinks by
    ``s·rate``). An axis with ``|rate| < 1e-12`` does not change: it only rules out the pairs
    apart on it. Empty intervals have ``lo > hi``. One axis at a time, so the few axes cost a
    few 1-D operations each (the planner's prefilter, padded by a margin far above rounding).
    """
    lo = np.full(proj.shape[1], -np.inf)
    hi = np.full(proj.shape[1], np.inf)
    for a, r in enumerate(rate):
        if abs(r) < 1e-12:
            out = np.abs(proj[a]) > radius[a]
            lo[out] = np.inf
            hi[out] = -np.inf
            continue
        p = proj[a] if r > 0 else -proj[a]
        np.maximum(lo, (p - radius[a]) * (1.0 / abs(r)), out=lo)
        np.minimum(hi, (p + radius[a]) * (1.0 / abs(r)), out=hi)
    return lo, hi


def line_bands(proj: np.ndarray, rate: np.ndarray, radius: np.ndarray, tol: float) -> tuple:
    """Intervals of ``s`` with ``|proj − s·rate| ≤ radius ± tol`` on every axis, in one pass.

    Arrays (axes, pairs), any rates (an axis with ``|rate| < 1e-12`` is all or nothing, by the
    offset at rest). Returns ``((lo, hi) may, (lo, hi) sure)`` per pair, for ``radius + tol`` and
    ``radius − tol``; empty intervals have ``lo > hi``. Computed as ``proj/rate ± (radius ±
    tol)/|rate|``, whose rounding differs from other forms far below ``tol``: the planner only
    uses the bands to tell surely colliding or free grid steps from ambiguous ones.
    """
    still = np.abs(rate) < 1e-12
    inv = 1.0 / np.where(still, 1.0, rate)
    ainv = np.abs(inv)
    c = proj * inv
    w = radius * ainv
    t = ainv * tol
    lo = c - w
    hi = np.add(c, w, out=c)
    any_still = bool(still.any())
    if any_still:  # no constraint from axes the motion does not change (unless apart, below)
        np.copyto(lo, -np.inf, where=still)
        np.copyto(hi, np.inf, where=still)
    may_lo = np.subtract(lo, t, out=w).max(axis=0)
    sure_lo = np.add(lo, t, out=lo).max(axis=0)
    may_hi = (hi + t).min(axis=0)
    sure_hi = np.subtract(hi, t, out=hi).min(axis=0)
    if any_still:  # apart at rest on such an axis: never in contact
        gap = np.abs(proj) - radius
        for band, g in (((may_lo, may_hi), gap - tol), ((sure_lo, sure_hi), gap + tol)):
            out = np.any(still & (g > 0), axis=0)
            band[0][out] = np.inf
            band[1][out] = -np.inf
    return (may_lo, may_hi), (sure_lo, sure_hi)


_SIGNS = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T


def disk_column_z_range(centers: np.ndarray, half: np.ndarray, W: np.ndarray, radius: float):
    """Lowest and highest z of each box's part above the disk ``x² + y² ≤ radius²``.

    ``centers``/``half`` (n, 3): boxes with the shared axes ``W`` (rows), in a frame whose z is the
    disk's axis. Returns ``(z_lo, z_hi)`` (n,), ``(inf, −inf)`` where a box misses the disk's
    prism. Candidates: vertices inside, edges ∩ rim, and each face's extreme points over the rim
    (plus the disk's centre, for faces level in z) that lie on the face.
    """
    r2 = radius * radius
    zs, oks = [], []
    V = centers[:, None, :] + (_SIGNS[None] * half[:, None, :]) @ W  # (n, 8, 3)
    zs.append(V[..., 2])
    oks.append(V[..., 0] ** 2 + V[..., 1] ** 2 <= r2)
    for j in range(3):
        u = W[j]
        a = u[0] ** 2 + u[1] ** 2
        if a < 1e-18:  # edges along the disk's axis: their extremes are vertices
            continue
        others = [i for i in range(3) if i != j]
        signs = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=np.float64)
        v0 = centers[:, None, :] + (signs[None] * half[:, None, others]) @ W[others]  # (n, 4, 3)
        b = v0[..., 0] * u[0] + v0[..., 1] * u[1]
        c = v0[..., 0] ** 2 + v0[..., 1] ** 2 - r2
        disc = b * b - a * c
        root = np.sqrt(np.maximum(disc, 0.0))
        for sign in (-1.0, 1.0):
            lam = (-b + sign * root) / a
            zs.append(v0[..., 2] + lam * u[2])
            oks.append((disc >= 0) & (np.abs(lam) <= half[:, None, j]))
    for j in range(3):
        nrm = W[j]
        if abs(nrm[2]) < 1e-9:  # faces along the axis: extremes lie on their edges
            continue
        g = nrm[:2] / nrm[2]
        gn = float(np.hypot(*g))
        points = [np.zeros(2)]
        if gn > 1e-12:
            points += [radius * g / gn, -radius * g / gn]
        others = [i for i in range(3) if i != j]
        for sign in (-1.0, 1.0):
            f = centers + sign * half[:, j : j + 1] * nrm  # face centres (n, 3)
            for xy in points:
                z = f[:, 2] - ((xy[0] - f[:, 0]) * g[0] + (xy[1] - f[:, 1]) * g[1])
                p = np.column_stack([np.full_like(z, xy[0]), np.full_like(z, xy[1]), z])
                local = (p - centers) @ W[others].T
                zs.append(z[:, None])
                oks.append(np.all(np.abs(local) <= half[:, others] * (1 + 1e-12), axis=1)[:, None])
    z = np.concatenate(zs, axis=1)
    ok = np.concatenate(oks, axis=1)
    return np.where(ok, z, np.inf).min(axis=1), np.where(ok, z, -np.inf).max(axis=1)
