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
  exactly, so actual cell sides are ``2 x_half / nx`` and ``2 y_half / ny`` (≤ ``cell``). With the
  default 1 cm: 36 × 8 = 288 features, the paper's size. The paper picks the resolution by
  measurement; that needs labelled examples, so ``cell`` is a parameter to be tuned once the
  collection exists. Feature ``ix * ny + iy`` is cell ``(ix, iy)``, ``ix`` along the thumb from
  ``−x_half``.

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

#: Voxel edge (m) of the cloud's candidate index; affects speed only, never the result.
DEFAULT_VOXEL_M = 0.025
#: Points per block inside a voxel (blocks are padded; a (grasp, block) pair is the work unit).
BLOCK = 16
#: Grasps processed together. Small on purpose: temporaries stay below glibc's mmap threshold,
#: so they are recycled instead of page-faulted in again for every chunk (measured 2× faster).
DEFAULT_CHUNK = 32


@dataclass(frozen=True)
class GridSpec:
    """The feature grid and the collision band (all in m; see the module docstring)."""

    x_half: float = 0.176
    y_half: float = 0.0375
    cell: float = 0.01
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


def _voxel_blocks(points: np.ndarray, voxel: float, block: int) -> tuple[np.ndarray, np.ndarray]:
    """Bucket points by voxel, in blocks of ``block`` points padded with NaN.

    Returns ``(blocks (B, block, 3), centres (B, 3))``: each block holds points of one voxel and
    carries that voxel's centre, so a block lies inside the voxel's bounding sphere.
    """
    lo = points.min(axis=0)
    ijk = np.floor((points - lo) / voxel).astype(np.int64)
    dims = ijk.max(axis=0) + 1
    flat = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    order = np.argsort(flat, kind="stable")
    uniq, start, count = np.unique(flat[order], return_index=True, return_counts=True)
    centre = lo + (np.stack(np.unravel_index(uniq, tuple(dims)), axis=1) + 0.5) * voxel
    n_blocks = (count + block - 1) // block
    first_block = np.cumsum(n_blocks) - n_blocks
    slot = np.repeat(first_block * block - start, count) + np.arange(points.shape[0])
    blocks = np.full((int(n_blocks.sum()) * block, 3), np.nan)
    blocks[slot] = points[order]
    return blocks.reshape(-1, block, 3), np.repeat(centre, n_blocks, axis=0)


def _surfaces_from_subcells(submax: np.ndarray, spec: GridSpec) -> np.ndarray:
    """(g · nxs · nys,) per-sub-cell maxima (−inf = empty) → (g, F) cell means, empties filled."""
    nx, ny = spec.shape
    s = spec.subdiv
    nxs, nys = nx * s, ny * s
    n_features = nx * ny
    g = submax.size // (nxs * nys)
    filled = np.flatnonzero(submax > -np.inf)
    grasp, rest = np.divmod(filled, nxs * nys)
    ixs, iys = np.divmod(rest, nys)
    cell = (grasp * nx + ixs // s) * ny + iys // s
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
    voxel_m: float = DEFAULT_VOXEL_M,
    chunk: int = DEFAULT_CHUNK,
) -> np.ndarray:
    """Collision surfaces (G, n_features) float32 of a batch of grasps on one cloud.

    Vectorised: the cloud is bucketed into voxels of edge ``voxel_m``, each voxel's points stored
    as padded blocks of ``BLOCK`` points. For each chunk of grasps, all block centres are moved to
    every hand frame at once; blocks whose voxel's bounding sphere meets the box
    ``D × [−h_below, h_above]`` become (grasp, block) candidates, whose points are transformed by
    one batched matmul (``p_HQ = R_WHᵀ (p_WQ − p_WH)``), filtered exactly, binned with
    ``np.maximum.at`` (highest point per sub-cell) and reduced to cells with ``np.bincount``. The
    voxel stage only prunes, so the result equals :func:`collision_surface_reference` (float64
    inside, float32 out). Measured (2 cores): 2,000 grasps on 20,000 points, ≈ 0.4 s when the
    cloud covers 50 × 50 cm (8 points/cm², ≈ 1,500 points under each footprint) and ≈ 0.2 s for
    1 m × 1 m; the cost grows with the (grasp, point) pairs under the footprints (≈ 6 M
    candidates, 3 M kept, in the first case).
    """
    spec = GridSpec() if spec is None else spec
    if not isinstance(spec, GridSpec):
        raise InputError("spec", f"a GridSpec, got {type(spec).__name__}")
    if not isinstance(grasps, GraspBatch):
        raise InputError("grasps", f"a GraspBatch, got {type(grasps).__name__}")
    voxel_m = positive(voxel_m, "voxel_m", " in m")
    chunk = positive_int(chunk, "chunk")
    pts = as_points(points_W, "points_W")
    n_grasps = len(grasps)
    out = np.zeros((n_grasps, spec.n_features), dtype=np.float32)
    if n_grasps == 0 or pts.shape[0] == 0:
        return out

    nx, ny = spec.shape
    nxs, nys = nx * spec.subdiv, ny * spec.subdiv
    dxs, dys = spec.subcell_size
    blocks, centre = _voxel_blocks(pts, voxel_m, BLOCK)
    margin = 0.5 * math.sqrt(3.0) * voxel_m  # voxel bounding-sphere radius

    R_all = grasps.R_WH()
    p_all = grasps.p_WH()
    for g0 in range(0, n_grasps, chunk):
        R = R_all[g0 : g0 + chunk]
        p = p_all[g0 : g0 + chunk]
        g = len(R)
        # Block centres in every hand frame of the chunk: (g, B, 3), row i = R_WHᵀ (centre − c).
        c_H = np.matmul(centre[None, :, :] - p[:, None, :], R)
        near = (
            (np.abs(c_H[..., 0]) <= spec.x_half + margin)
            & (np.abs(c_H[..., 1]) <= spec.y_half + margin)
            & (c_H[..., 2] <= spec.h_below + margin)
            & (c_H[..., 2] >= -spec.h_above - margin)
        )
        gi, bi = np.nonzero(near)
        if gi.size == 0:
            continue
        # Every point of every candidate block in its grasp's frame: (pairs, BLOCK, 3).
        p_HQ = np.matmul(blocks[bi] - p[gi][:, None, :], R[gi])
        x, y, h = p_HQ[..., 0].ravel(), p_HQ[..., 1].ravel(), -p_HQ[..., 2].ravel()
        keep = (  # NaN padding fails every comparison
            (np.abs(x) <= spec.x_half)
            & (np.abs(y) <= spec.y_half)
            & (h >= -spec.h_below)
            & (h <= spec.h_above)
        )
        x, y, h = x[keep], y[keep], h[keep]
        pair_g = np.repeat(gi, BLOCK)[keep]
        ixs = np.clip(np.floor((x + spec.x_half) / dxs).astype(np.int64), 0, nxs - 1)
        iys = np.clip(np.floor((y + spec.y_half) / dys).astype(np.int64), 0, nys - 1)
        submax = np.full(g * nxs * nys, -np.inf)
        np.maximum.at(submax, (pair_g * nxs + ixs) * nys + iys, h)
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
