"""Collision surfaces: the contextual features of a grasp [paper, *Feature extraction*].

The paper projects a model of the fully open Barrett hand onto the point cloud, keeps the points
that may collide with it, transforms them to the hand frame H (origin ``c``, x = thumb, z = ``a``;
see :mod:`rockgrasp_drake.numerics.grasp`) and reads them as a function ``S(x, y)`` on a regular
grid over
``D = [-17.6, 17.6] × [-3.75, 3.75]`` cm. Conventions here:

* **Height.** ``z_H`` points along ``a``, *into* the surface, so a point's height above ``c``
  toward the hand is ``h = −z_H``. ``S`` stores ``h`` (m): higher values are closer to the palm.
  (The paper writes ``S = z`` in its own sign convention; only the sign differs, and the k-NN
  distance is sign-invariant.)
* **Which points can collide.** Those with ``(x_H, y_H) ∈ D`` (closed) and
  ``−h_below ≤ h ≤ h_above``. Points more than ``h_below`` (default 5 cm) below ``c`` lie under
  the surface the palm meets: a single-view cloud sees them only through gaps or on far slopes of
  a tilted approach, and the open fingers cannot reach them before the palm touches ``c``. Points
  more than ``h_above`` (default 20 cm) above ``c`` are beyond the open hand: the palm is already
  past them when it arrives (fingers ≈ 17 cm long fully open, ``docs/robot_facts.md`` §2).
* **Making S a function.** The paper keeps only the highest point when several share an
  ``(x, y)``. A cloud rarely repeats an ``(x, y)`` exactly, so "the same position" means the same
  *sub-cell*: each grid cell is split into ``subdiv × subdiv`` sub-cells (default 4 → ≈ 2.5 mm,
  the cloud's voxel size) and only the highest point of each sub-cell is kept. A cell's value is
  the mean height of its kept points; an empty cell (occlusion) gets the mean of the filled cells
  of that grasp; a grasp with no point at all gets 0 everywhere (the hand would meet nothing: "the
  surface at c's height" is the least-informative default).
* **Grid.** ``nx = ceil(2 x_half / cell)``, ``ny = ceil(2 y_half / cell)`` cells tile ``D``
  exactly, so actual cell sides are ``2 x_half / nx`` and ``2 y_half / ny`` (≤ ``cell``). The
  default 4 cm (9 × 2 = 18 features) was chosen by measurement (``rockgrasp experiment
  knn-params`` on the default 16 × 2,000 collection, leave-one-pile-out): RMSE 0.66 and top-5 %
  overlap 48 % at 4 cm, against 1.01 and 41 % at the paper-sized 1 cm (36 × 8 = 288 features)
  and 1.52 / 32 % at 5 mm: with the SR4000's millimetre noise, fine cells mostly measure noise.
  Feature ``ix * ny + iy`` is cell ``(ix, iy)``, ``ix`` along the thumb from ``−x_half``.

:func:`collision_surfaces` takes a whole batch of grasps in one compiled kernel (numba, no Python
loop per grasp or per point); :func:`collision_surface_reference` is a slow per-point loop that
defines the same result for tests.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numba
import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import as_points, finite, positive, positive_int
from rockgrasp_drake.numerics.grasp import Grasp, GraspBatch

#: Points per block of the cloud's candidate index; affects speed only, never the result.
#: Measured on a real 7,400-point ToF cloud, 2,000 grasps (2 cores): 8 → 0.15 s, 16 → 0.11 s,
#: 32 → 0.10 s (fewer blocks to test outweighs the looser bounding boxes; numpy version).
DEFAULT_BLOCK = 32


@dataclass(frozen=True)
class GridSpec:
    """The feature grid and the collision band (all in m; see the module docstring)."""

    x_half: float = 0.176
    y_half: float = 0.0375
    cell: float = 0.04
    subdiv: int = 4
    h_below: float = 0.05
    h_above: float = 0.20

    def __post_init__(self) -> None:
        for name in ("x_half", "y_half", "cell"):
            value = positive(getattr(self, name), f"GridSpec.{name}", " in m")
            object.__setattr__(self, name, value)
        for name in ("h_below", "h_above"):
            value = finite(getattr(self, name), f"GridSpec.{name}", " in m")
            object.__setattr__(self, name, value)
        if self.h_above < -self.h_below:
            raise InputError("GridSpec.h_above", "≥ −h_below (the band must not be empty)")
        object.__setattr__(self, "subdiv", positive_int(self.subdiv, "GridSpec.subdiv"))

    @property
    def shape(self) -> tuple[int, int]:
        """Cells (nx along the thumb, ny across)."""
        # The 1e-9 keeps an exact multiple (e.g. 0.08 / 0.01) from rounding up to one more cell.
        nx = max(1, math.ceil(2.0 * self.x_half / self.cell - 1e-9))
        ny = max(1, math.ceil(2.0 * self.y_half / self.cell - 1e-9))
        return nx, ny

    @property
    def n_features(self) -> int:
        nx, ny = self.shape
        return nx * ny

    @property
    def subcell_size(self) -> tuple[float, float]:
        """Sub-cell sides (dx, dy) in m."""
        nx, ny = self.shape
        return (
            2.0 * self.x_half / (nx * self.subdiv),
            2.0 * self.y_half / (ny * self.subdiv),
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able fields (floats round-trip exactly through ``json``)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GridSpec:
        """Inverse of :meth:`to_dict`; unknown or missing keys raise :class:`InputError`."""
        if not isinstance(data, dict):
            raise InputError("grid spec", f"a mapping of fields, got {type(data).__name__}")
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        missing = sorted(known - set(data))
        if unknown or missing:
            raise InputError(
                "grid spec",
                f"exactly the fields {sorted(known)}; unknown {unknown}, missing {missing}",
            )
        return cls(**data)


def _kd_blocks(points: np.ndarray, block: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split the cloud into compact blocks of ``block`` points by recursive splits of each
    segment along its longest side (a k-d tree's leaves).

    The left part of every split holds a whole number of blocks, so only one leaf is short and
    the padding is below ``block`` points in all. Returns ``(blocks (B, 3, block), centre (B, 3),
    half (B, 3))``: the coordinates of each block as rows x, y, z (NaN padding), and its
    axis-aligned bounding box as centre and half extents.
    """
    n = points.shape[0]
    order = np.arange(n)
    starts = np.zeros(1, dtype=np.int64)
    while True:
        size = np.diff(np.append(starts, n))
        split = size > block
        if not split.any():
            break
        p = points[order]
        extent = np.maximum.reduceat(p, starts, axis=0) - np.minimum.reduceat(p, starts, axis=0)
        segment = np.repeat(np.arange(len(starts)), size)
        along = p[np.arange(n), np.argmax(extent, axis=1)[segment]]
        order = order[np.lexsort((np.where(split[segment], along, 0.0), segment))]
        n_blocks = -(-size[split] // block)
        starts = np.sort(np.concatenate([starts, starts[split] + (n_blocks + 1) // 2 * block]))
    size = np.diff(np.append(starts, n))
    p = points[order]
    lo, hi = np.minimum.reduceat(p, starts, axis=0), np.maximum.reduceat(p, starts, axis=0)
    slot = np.repeat(np.arange(len(starts)) * block - starts, size) + np.arange(n)
    blocks = np.full((len(starts) * block, 3), np.nan)
    blocks[slot] = p
    blocks = np.ascontiguousarray(blocks.reshape(-1, block, 3).transpose(0, 2, 1))
    return blocks, 0.5 * (lo + hi), 0.5 * (hi - lo)


@numba.njit(parallel=True, cache=True)
def _cell_sums(
    blocks, centre, half, R_all, p_all, A_all, off_u, off_v, spec_box, nxs, nys, s, ny, total, count
):  # pragma: no cover - compiled
    """Per grasp (in parallel): the highest point of each sub-cell, then per cell the sum and
    count of its filled sub-cells, added in sub-cell order (the order ``np.bincount`` used).

    ``spec_box = (x_half, y_half, h_below, h_above, tol)``; ``A_all[g]`` maps a world offset
    from ``p_WH`` to ``(u, v, h)`` before the offsets ``off_u``, ``off_v`` are added."""
    x_half, y_half, h_below, h_above, tol = spec_box
    n_blocks, _, block = blocks.shape
    for g in numba.prange(R_all.shape[0]):
        R = R_all[g]
        p = p_all[g]
        A = A_all[g]
        submax = np.full(nxs * nys, -np.inf)
        for b in range(n_blocks):
            # The block's box in the hand frame: centre rotated, half extents through |R|.
            d0, d1, d2 = centre[b, 0] - p[0], centre[b, 1] - p[1], centre[b, 2] - p[2]
            e0, e1, e2 = half[b, 0], half[b, 1], half[b, 2]
            cx = d0 * R[0, 0] + d1 * R[1, 0] + d2 * R[2, 0]
            ex = e0 * abs(R[0, 0]) + e1 * abs(R[1, 0]) + e2 * abs(R[2, 0])
            if abs(cx) - ex > x_half + tol:
                continue
            cy = d0 * R[0, 1] + d1 * R[1, 1] + d2 * R[2, 1]
            ey = e0 * abs(R[0, 1]) + e1 * abs(R[1, 1]) + e2 * abs(R[2, 1])
            if abs(cy) - ey > y_half + tol:
                continue
            cz = d0 * R[0, 2] + d1 * R[1, 2] + d2 * R[2, 2]
            ez = e0 * abs(R[0, 2]) + e1 * abs(R[1, 2]) + e2 * abs(R[2, 2])
            if cz - ez > h_below + tol or cz + ez < -h_above - tol:
                continue
            for j in range(block):  # NaN padding fails every comparison
                r0 = blocks[b, 0, j] - p[0]
                r1 = blocks[b, 1, j] - p[1]
                r2 = blocks[b, 2, j] - p[2]
                u = (A[0, 0] * r0 + A[0, 1] * r1 + A[0, 2] * r2) + off_u
                v = (A[1, 0] * r0 + A[1, 1] * r1 + A[1, 2] * r2) + off_v
                h = A[2, 0] * r0 + A[2, 1] * r1 + A[2, 2] * r2
                if 0.0 <= u <= nxs and 0.0 <= v <= nys and -h_below <= h <= h_above:
                    k = min(int(u), nxs - 1) * nys + min(int(v), nys - 1)  # u, v ≥ 0: floor
                    if h > submax[k]:
                        submax[k] = h
        for k in range(nxs * nys):
            if submax[k] > -np.inf:
                row = k // nys
                cell = (row // s) * ny + (k - row * nys) // s
                total[g, cell] += submax[k]
                count[g, cell] += 1


def collision_surfaces(
    points_W,
    grasps: GraspBatch,
    spec: GridSpec | None = None,
    *,
    block: int = DEFAULT_BLOCK,
) -> np.ndarray:
    """Collision surfaces (G, n_features) float32 of a batch of grasps on one cloud.

    The cloud is split once into compact blocks of ``block`` points (:func:`_kd_blocks`). A
    compiled kernel (:func:`_cell_sums`, parallel over grasps) moves every block's bounding box
    to the hand frame (centre rotated, half extents projected through ``|R_WH|``); the points of
    the blocks whose box meets ``D × [−h_below, h_above]`` are mapped to sub-cell units and
    height, ``(u, v, h) = diag(1/dx, 1/dy, −1) R_WHᵀ (p_WQ − p_WH) + (x_half/dx, y_half/dy, 0)``,
    filtered exactly and binned (highest point per sub-cell), and the sub-cells are reduced to
    cell sums; numpy then takes the means and fills the empty cells. The difference
    ``p_WQ − p_WH`` is taken first, as in :func:`collision_surface_reference`: a grasp's contact
    point is a cloud point and lies exactly on a sub-cell edge (x_H = y_H = 0), so it must come
    out as exactly 0, not as a rounding error either side. The block stage only prunes, so the
    result equals the reference (float64 inside, float32 out).

    Against the numpy version it replaced (one batched matmul per chunk of grasps,
    ``np.maximum.at``, ``np.bincount``), on the 32,000 grasps of the default collection: 5 of
    576,000 float32 values differ, by at most 1.2e-18 m (heights within rounding of 0, where
    the products are summed in another order); 2.9× faster side by side (42 against 122 ms for
    2,000 grasps on a busy 2-core machine).
    """
    spec = GridSpec() if spec is None else spec
    if not isinstance(spec, GridSpec):
        raise InputError("spec", f"a GridSpec, got {type(spec).__name__}")
    if not isinstance(grasps, GraspBatch):
        raise InputError("grasps", f"a GraspBatch, got {type(grasps).__name__}")
    block = positive_int(block, "block")
    pts = as_points(points_W, "points_W")
    n_grasps = len(grasps)
    if n_grasps == 0 or pts.shape[0] == 0:
        return np.zeros((n_grasps, spec.n_features), dtype=np.float32)

    nx, ny = spec.shape
    nxs, nys = nx * spec.subdiv, ny * spec.subdiv
    dxs, dys = spec.subcell_size
    blocks, centre, half = _kd_blocks(pts, block)
    R_all = np.ascontiguousarray(grasps.R_WH())
    A_all = np.ascontiguousarray(
        (R_all * np.array([1.0 / dxs, 1.0 / dys, -1.0])).transpose(0, 2, 1)
    )
    total = np.zeros((n_grasps, spec.n_features))
    count = np.zeros((n_grasps, spec.n_features), dtype=np.int64)
    tol = 1e-9  # m, so that rounding in the box test can never drop a block that touches D
    _cell_sums(
        blocks,
        centre,
        half,
        R_all,
        np.ascontiguousarray(grasps.p_WH()),
        A_all,
        spec.x_half / dxs,
        spec.y_half / dys,
        (spec.x_half, spec.y_half, spec.h_below, spec.h_above, tol),
        nxs,
        nys,
        spec.subdiv,
        ny,
        total,
        count,
    )
    has = count > 0
    cells = np.divide(total, count, out=np.zeros_like(total), where=has)
    n_filled = has.sum(axis=1)
    mean = np.divide(cells.sum(axis=1), n_filled, out=np.zeros(n_grasps), where=n_filled > 0)
    return np.where(has, cells, mean[:, None]).astype(np.float32)


def collision_surface_reference(points_W, grasp: Grasp, spec: GridSpec | None = None) -> np.ndarray:
    """The collision surface (n_features,) float32 of one grasp, by a plain per-point loop.

    Slow and deliberately literal, to define :func:`collision_surfaces` in tests.
    """
    spec = GridSpec() if spec is None else spec
    pts = as_points(points_W, "points_W")
    nx, ny = spec.shape
    s = spec.subdiv
    dxs, dys = spec.subcell_size
    R_WH = grasp.R_WH()
    p_WH = grasp.p_WH()
    highest: dict[tuple[int, int], float] = {}
    for p_WQ in pts:
        p_HQ = R_WH.T @ (p_WQ - p_WH)
        x, y, h = float(p_HQ[0]), float(p_HQ[1]), -float(p_HQ[2])
        if abs(x) > spec.x_half or abs(y) > spec.y_half:
            continue
        if h < -spec.h_below or h > spec.h_above:
            continue
        ixs = min(max(math.floor((x + spec.x_half) / dxs), 0), nx * s - 1)
        iys = min(max(math.floor((y + spec.y_half) / dys), 0), ny * s - 1)
        key = (ixs, iys)
        if key not in highest or h > highest[key]:
            highest[key] = h
    per_cell: dict[tuple[int, int], list[float]] = {}
    for (ixs, iys), h in highest.items():
        per_cell.setdefault((ixs // s, iys // s), []).append(h)
    values = {cell: sum(hs) / len(hs) for cell, hs in per_cell.items()}
    default = sum(values.values()) / len(values) if values else 0.0
    surface = np.full(nx * ny, default)
    for (ix, iy), v in values.items():
        surface[ix * ny + iy] = v
    return surface.astype(np.float32)
