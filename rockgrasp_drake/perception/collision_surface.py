"""Collision surfaces: the contextual features of a grasp [paper, *Feature extraction*].

The paper projects a model of the fully open Barrett hand onto the point cloud, keeps the points
that may collide with it, transforms them to the hand frame H (origin ``c``, x = thumb, z = ``a``;
see :mod:`rockgrasp_drake.grasp`) and reads them as a function ``S(x, y)`` on a regular grid over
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
  past them when it arrives (fingers ≈ 17 cm long fully open, ``robot_facts.md`` §2).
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

:func:`collision_surfaces` is vectorised over a batch of grasps (no Python loop per grasp or per
point); :func:`collision_surface_reference` is a slow per-point loop that defines the same result
for tests.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from rockgrasp_drake.errors import InputError
from rockgrasp_drake.grasp import Grasp, GraspBatch
from rockgrasp_drake.validation import as_points, finite, positive, positive_int

#: Points per block of the cloud's candidate index; affects speed only, never the result.
#: Measured on a real 7,400-point ToF cloud, 2,000 grasps (2 cores): 8 → 0.15 s, 16 → 0.11 s,
#: 32 → 0.10 s (fewer blocks to test outweighs the looser bounding boxes).
DEFAULT_BLOCK = 32
#: Grasps processed together. Small on purpose: temporaries stay below glibc's mmap threshold,
#: so they are recycled instead of page-faulted in again for every chunk (32 vs 64: 0.10 vs 0.12 s).
DEFAULT_CHUNK = 32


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


def _surfaces_from_subcells(submax: np.ndarray, spec: GridSpec) -> np.ndarray:
    """(g · nxs · nys,) per-sub-cell maxima (−inf = empty) → (g, F) cell means, empties filled."""
    nx, ny = spec.shape
    s = spec.subdiv
    nys = ny * s
    n_features = nx * ny
    g = submax.size // (nx * s * nys)
    filled = np.flatnonzero(submax > -np.inf)
    row = filled // nys  # = (grasp · nx + ix) · s + sub-row, as the sub-cell key is row · nys + iys
    cell = (row // s) * ny + (filled - row * nys) // s
    total = np.bincount(cell, weights=submax[filled], minlength=g * n_features)
    count = np.bincount(cell, minlength=g * n_features)
    total, count = total.reshape(g, n_features), count.reshape(g, n_features)
    has = count > 0
    cells = np.divide(total, count, out=np.zeros_like(total), where=has)
    n_filled = has.sum(axis=1)
    mean = np.divide(cells.sum(axis=1), n_filled, out=np.zeros(g), where=n_filled > 0)
    return np.where(has, cells, mean[:, None])


def collision_surfaces(
    points_W,
    grasps: GraspBatch,
    spec: GridSpec | None = None,
    *,
    block: int = DEFAULT_BLOCK,
    chunk: int = DEFAULT_CHUNK,
) -> np.ndarray:
    """Collision surfaces (G, n_features) float32 of a batch of grasps on one cloud.

    Vectorised: the cloud is split once into compact blocks of ``block`` points
    (:func:`_kd_blocks`). For each chunk of grasps, every block's bounding box is moved to every
    hand frame at once (centre rotated, half extents projected through ``|R_WH|``); blocks whose
    box meets ``D × [−h_below, h_above]`` become (grasp, block) candidates. Their points are
    mapped by one batched matmul straight to sub-cell units and height, ``(u, v, h) =
    diag(1/dx, 1/dy, −1) R_WHᵀ (p_WQ − p_WH) + (x_half/dx, y_half/dy, 0)``, filtered exactly,
    binned with ``np.maximum.at`` (highest point per sub-cell) and reduced to cells with
    ``np.bincount``. The difference ``p_WQ − p_WH`` is taken first, as in
    :func:`collision_surface_reference`: a grasp's contact point is a cloud point and lies exactly
    on a sub-cell edge (x_H = y_H = 0), so it must come out as exactly 0, not as a rounding error
    either side. The block stage only prunes, so the result equals the reference (float64
    inside, float32 out; identical to the previous voxel-sphere version on real clouds).

    Measured (2 cores), 2,000 grasps on a real 7,400-point ToF cloud of an 11-rock pile:
    ≈ 0.10 s (was 0.24 s with voxel blocks and sphere pruning, which padded half the block
    slots). float64 stays: float32 rounding (≈ 10⁻⁸ m at these coordinates, an estimate, not
    measured) could move a point across a sub-cell edge, and the arithmetic is no longer the
    bottleneck.
    """
    spec = GridSpec() if spec is None else spec
    if not isinstance(spec, GridSpec):
        raise InputError("spec", f"a GridSpec, got {type(spec).__name__}")
    if not isinstance(grasps, GraspBatch):
        raise InputError("grasps", f"a GraspBatch, got {type(grasps).__name__}")
    block = positive_int(block, "block")
    chunk = positive_int(chunk, "chunk")
    pts = as_points(points_W, "points_W")
    n_grasps = len(grasps)
    out = np.zeros((n_grasps, spec.n_features), dtype=np.float32)
    if n_grasps == 0 or pts.shape[0] == 0:
        return out

    nx, ny = spec.shape
    nxs, nys = nx * spec.subdiv, ny * spec.subdiv
    dxs, dys = spec.subcell_size
    blocks, centre, half = _kd_blocks(pts, block)
    R_all = grasps.R_WH()
    p_all = grasps.p_WH()
    # Rows of A_Hᵀ map a hand-frame offset to (u, v, h); offset added after the rotation.
    A_T_all = np.ascontiguousarray(
        (R_all * np.array([1.0 / dxs, 1.0 / dys, -1.0])).transpose(0, 2, 1)
    )
    offset = np.array([spec.x_half / dxs, spec.y_half / dys, 0.0])[None, :, None]
    tol = 1e-9  # m, so that rounding in the box test can never drop a block that touches D
    for g0 in range(0, n_grasps, chunk):
        R = R_all[g0 : g0 + chunk]
        p = p_all[g0 : g0 + chunk]
        g = len(R)
        # Block boxes in every hand frame of the chunk: centres (g, B, 3), half extents (g, B, 3).
        c_H = np.matmul(centre[None, :, :] - p[:, None, :], R)
        e_H = np.matmul(half[None, :, :], np.abs(R))
        near = (
            (np.abs(c_H[..., 0]) - e_H[..., 0] <= spec.x_half + tol)
            & (np.abs(c_H[..., 1]) - e_H[..., 1] <= spec.y_half + tol)
            & (c_H[..., 2] - e_H[..., 2] <= spec.h_below + tol)
            & (c_H[..., 2] + e_H[..., 2] >= -spec.h_above - tol)
        )
        gi, bi = np.nonzero(near)
        if gi.size == 0:
            continue
        # Every point of every candidate block as rows (u, v, h): (pairs, 3, block).
        rel = blocks[bi]
        rel -= p[gi][:, :, None]
        uvh = np.matmul(A_T_all[g0 : g0 + chunk][gi], rel)
        uvh += offset
        u, v, h = uvh[:, 0], uvh[:, 1], uvh[:, 2]
        keep = (  # NaN padding fails every comparison
            (u >= 0.0)
            & (u <= nxs)
            & (v >= 0.0)
            & (v <= nys)
            & (h >= -spec.h_below)
            & (h <= spec.h_above)
        )
        flat = np.flatnonzero(keep)  # pair · block + column
        pair = flat // block
        at = flat + pair * (2 * block)  # position of u in uvh.ravel(); v, h follow by block
        flat_uvh = uvh.ravel()
        ixs = np.minimum(flat_uvh[at].astype(np.int64), nxs - 1)  # u ≥ 0: truncation = floor
        iys = np.minimum(flat_uvh[at + block].astype(np.int64), nys - 1)
        submax = np.full(g * nxs * nys, -np.inf)
        np.maximum.at(submax, (gi[pair] * nxs + ixs) * nys + iys, flat_uvh[at + 2 * block])
        out[g0 : g0 + g] = _surfaces_from_subcells(submax, spec)
    return out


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
