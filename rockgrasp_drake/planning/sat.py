"""Vectorised exact overlap tests between hand parts and the perceived scene's column boxes.

Used by the planner's ``method="vectorized"`` (:mod:`.hand_closing`) to reproduce the answers of
its time-stepped QueryObject reference without a query per step.

* **Boxes against boxes** by the separating-axis theorem: two boxes are disjoint iff one of 15
  axes (the 3 + 3 face normals and the 9 cross products of edge directions) separates their
  projections. All boxes of one set share their axes here (the columns are axis-aligned in W), so
  the axes are built per hand part. Along a straight-line motion ``x(s) = x0 + s·a`` each axis
  gives the interval of ``s`` on which the projections overlap, and the 15 intersected give the
  exact interval of travel over which the two boxes touch (:func:`line_intervals`). At a fixed
  pose, :func:`separation` is the largest normalised gap over the axes: positive iff disjoint
  (a lower bound on the distance), minus the penetration depth otherwise.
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

__all__ = ["axes_and_radii", "disk_column_z_range", "line_intervals", "pair_terms", "separation"]

#: Cross-product axes shorter than this (near-parallel edges) are dropped: for exactly parallel
#: edges the face normals already decide, and a normalised near-zero axis is numerically noise.
AXIS_EPS = 1e-6


def axes_and_radii(G: np.ndarray, half_G: np.ndarray, W: np.ndarray) -> tuple:
    """The 15 SAT axes of parts with axes ``G`` against boxes with the shared axes ``W``.

    ``G`` (n, 3, 3): each part's axes as columns; ``half_G`` (n, 3) its half-sizes; ``W`` (3, 3):
    the boxes' axes as rows, all in one frame. Returns ``L`` (n, 15, 3) unit axes (zero rows for
    dropped ones), ``rad_G`` (n, 15) the parts' projection radii (``inf`` on dropped axes, so they
    never separate) and ``W_abs`` (n, 15, 3) ``|L·w_j|`` for the boxes' radii.
    """
    n = G.shape[0]
    g = np.swapaxes(G, 1, 2)  # rows: part axes
    cross = np.cross(W[None, :, None, :], g[:, None, :, :]).reshape(n, 9, 3)
    L = np.concatenate([np.broadcast_to(W, (n, 3, 3)), g, cross], axis=1)
    norm = np.linalg.norm(L, axis=2)
    keep = norm > AXIS_EPS
    L = np.where(keep[..., None], L / np.where(keep, norm, 1.0)[..., None], 0.0)
    rad_G = np.abs(L @ G) @ half_G[:, :, None]
    rad_G = np.where(keep, rad_G[..., 0], np.inf)
    W_abs = np.abs(L @ W.T)
    return L, rad_G, W_abs


def pair_terms(L, rad_G, W_abs, part, box, d: np.ndarray, half_B: np.ndarray) -> tuple:
    """Per pair and axis: the projection of the centre offset ``d`` (pairs, 3) (box centre minus
    part centre) and the sum of both radii; ``part``/``box`` index the pairs' parts and boxes."""
    proj = np.einsum("pk,pak->pa", d, L[part])
    radius = rad_G[part] + np.einsum("pak,pk->pa", W_abs[part], half_B[box])
    return proj, radius


def separation(proj: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """SAT gap per pair at a fixed pose: max over axes of ``|proj| − radius`` (≤ 0: overlap)."""
    return np.max(np.abs(proj) - radius, axis=1)


def line_intervals(proj: np.ndarray, rate: np.ndarray, radius: np.ndarray) -> tuple:
    """Interval of ``s`` with ``|proj − s·rate| ≤ radius`` on every axis: (lo, hi) per pair.

    ``rate`` is the axis' component of the part's direction of motion (the offset shrinks by
    ``s·rate``). Empty intervals have ``lo > hi``.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        still = np.abs(rate) < 1e-12
        a = (proj - radius) / rate
        b = (proj + radius) / rate
        inside = np.abs(proj) <= radius
        lo = np.where(still, np.where(inside, -np.inf, np.inf), np.minimum(a, b))
        hi = np.where(still, np.where(inside, np.inf, -np.inf), np.maximum(a, b))
    return lo.max(axis=1), hi.min(axis=1)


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
