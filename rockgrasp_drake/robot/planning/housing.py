"""Exact overlap of the palm's motor housing with the perceived scene's column boxes.

The planner's vectorised method (:mod:`.vectorized`) needs, for the motor housing (a cylinder
whose axis is the approach direction), the interval of palm offsets over which it meets a
column box: the box meets the cylinder iff the part of the box above the housing's disk,
``B ∩ (D × ℝ)``, overlaps it in height, so :func:`disk_column_z_range` gives the lowest and
highest points of ``B ∩ (D × ℝ)``. The minimum of a linear function over that convex set is at a
box vertex inside the disk, at an edge crossing the disk's rim, or at the lowest / highest point
of a face over the rim (the extreme points of the intersection), so those candidates are
exhaustive.

Near exact contact the reference's libccd decides, so the planner widens and narrows these
ranges by its tie tolerance (see :mod:`.sat`). The test, rarely needed, forms its matrix
products in numpy (BLAS, whose rounding a loop does not reproduce) and its element-wise
candidates in a numba kernel (plain loops, no fast-math, cached on disk by ``cache=True``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["disk_column_z_range", "warm_up"]


_SIGNS = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
_EDGE_SIGNS = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=np.float64)


def disk_column_z_range(centers: np.ndarray, half: np.ndarray, W: np.ndarray, radii) -> tuple:
    """Lowest and highest z of each box's part above the disk ``x² + y² ≤ radius²``, per radius.

    ``centers``/``half`` (n, 3): boxes with the shared axes ``W`` (rows), in a frame whose z is the
    disk's axis. Returns ``(z_lo, z_hi)`` (len(radii), n), ``(inf, −inf)`` where a box misses the
    disk's prism. Candidates: vertices inside, edges ∩ rim, and each face's extreme points over the
    rim (plus the disk's centre, for faces level in z) that lie on the face.

    The vertices (and each edge direction's edge origins) are matrix products, which numpy hands
    to BLAS with its own rounding: they do not depend on the radius, so they are formed here once
    for all radii, and the element-wise rest runs in :func:`_disk_candidates`.
    """
    V = centers[:, None, :] + (_SIGNS[None] * half[:, None, :]) @ W  # (n, 8, 3)
    edge_j, edge_a, v0s = [], [], []
    for j in range(3):
        u = W[j]
        a = u[0] ** 2 + u[1] ** 2
        if a < 1e-18:  # edges along the disk's axis: their extremes are vertices
            continue
        others = [i for i in range(3) if i != j]
        edge_j.append(j)
        edge_a.append(a)
        v0s.append(centers[:, None, :] + (_EDGE_SIGNS[None] * half[:, None, others]) @ W[others])
    n_e = len(edge_j)
    v0 = np.stack(v0s) if n_e else np.empty((0, centers.shape[0], 4, 3))
    # The kernel's arguments in one layout and dtype whatever the caller's views are (the
    # products above keep the caller's, for their rounding), so that it has exactly one
    # signature and the warm-up (:func:`warm_up`) loads the code every call runs.
    k_centers, k_half, k_W = (np.ascontiguousarray(a, dtype=np.float64) for a in (centers, half, W))
    z_lo = np.empty((len(radii), centers.shape[0]))
    z_hi = np.empty_like(z_lo)
    for r, radius in enumerate(radii):
        faces = []  # (face axis j, g (2), point over the disk (2)) per face candidate
        for j in range(3):
            nrm = W[j]
            if abs(nrm[2]) < 1e-9:  # faces along the axis: extremes lie on their edges
                continue
            g = nrm[:2] / nrm[2]
            gn = float(np.hypot(*g))
            points = [np.zeros(2)]
            if gn > 1e-12:
                points += [radius * g / gn, -radius * g / gn]
            faces += [(j, *g, *xy) for xy in points]
        _disk_candidates(
            V,
            v0,
            np.array(edge_j, dtype=np.int64),
            np.array(edge_a, dtype=np.float64),
            np.array(faces, dtype=np.float64).reshape(-1, 5),
            k_centers,
            k_half,
            k_W,
            float(radius) * float(radius),
            z_lo[r],
            z_hi[r],
        )
    return z_lo, z_hi


@numba.njit(cache=True)
def _disk_candidates(
    V, v0, edge_j, edge_a, faces, centers, half, W, r2, z_lo, z_hi
) -> None:  # pragma: no cover - compiled
    """The candidates of :func:`disk_column_z_range` for one radius (``r2`` its square), their
    extremes written to ``z_lo``/``z_hi`` (n,). ``V``: the boxes' vertices (n, 8, 3); ``v0[e]``
    the origins (n, 4, 3) of the edges along ``W[edge_j[e]]`` (``edge_a[e]`` its squared length
    across the axis); ``faces`` rows (j, g, point): the faces ±``W[j]``, of slope ``g``, over
    ``point``. The same element-wise operations as in numpy, in the same order."""
    for i in range(V.shape[0]):
        lo, hi = np.inf, -np.inf
        for v in range(8):
            x, y = V[i, v, 0], V[i, v, 1]
            if x * x + y * y <= r2:
                lo, hi = min(lo, V[i, v, 2]), max(hi, V[i, v, 2])
        for e in range(edge_j.size):
            j, a = edge_j[e], edge_a[e]
            u0, u1, u2 = W[j, 0], W[j, 1], W[j, 2]
            for k in range(4):
                x, y, z0 = v0[e, i, k, 0], v0[e, i, k, 1], v0[e, i, k, 2]
                b = x * u0 + y * u1
                c = x * x + y * y - r2
                disc = b * b - a * c
                if not disc >= 0:
                    continue
                root = math.sqrt(max(disc, 0.0))
                for sign in (-1.0, 1.0):
                    lam = (-b + sign * root) / a
                    if abs(lam) <= half[i, j]:
                        z = z0 + lam * u2
                        lo, hi = min(lo, z), max(hi, z)
        for t in range(faces.shape[0]):
            j = int(faces[t, 0])
            g0, g1, px, py = faces[t, 1], faces[t, 2], faces[t, 3], faces[t, 4]
            for sign in (-1.0, 1.0):
                sh = sign * half[i, j]
                f0 = centers[i, 0] + sh * W[j, 0]
                f1 = centers[i, 1] + sh * W[j, 1]
                f2 = centers[i, 2] + sh * W[j, 2]
                z = f2 - ((px - f0) * g0 + (py - f1) * g1)
                d0, d1, d2 = px - centers[i, 0], py - centers[i, 1], z - centers[i, 2]
                inside = True
                for o in range(3):  # the point's coordinates on the face's own two axes
                    if o != j:
                        local = d0 * W[o, 0] + d1 * W[o, 1] + d2 * W[o, 2]
                        inside = inside and abs(local) <= half[i, o] * (1 + 1e-12)
                if inside:
                    lo, hi = min(lo, z), max(hi, z)
        z_lo[i], z_hi[i] = lo, hi


def warm_up() -> None:
    """Load :func:`_disk_candidates` (compiled, cached on disk) on one tilted box under a disk.

    The planner reaches this test only for column boxes near the palm's housing, which a given
    scene may or may not have (on a synthetic warm-up scene it depends on BLAS's rounding, so on
    the machine): :func:`rockgrasp_drake.robot.selection.load_compiled_kernels` calls this so that
    the first choice never spends its budget loading it."""
    c, s = math.cos(0.3), math.sin(0.3)
    W = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
    disk_column_z_range(np.array([[0.01, 0.0, 0.05]]), np.array([[0.02, 0.02, 0.02]]), W, [0.03])
