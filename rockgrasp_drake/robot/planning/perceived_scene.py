"""Collision geometry of the *perceived* scene, built from the camera's point cloud.

The paper's planner [Boularias, Bagnell, Stentz, AAAI 2014, *Planning*] checks the simulated hand
against the point cloud ("Collisions with the clutter are checked at every time-step"). Here the
cloud becomes Drake collision geometry so the checks go through a SceneGraph ``QueryObject``
(docs/design.md, piece 4). Only what the camera saw enters: the input is an (N, 3) cloud in the
world frame W, never the pile's ground truth.

Representation: **height-field columns** (a 2.5-D map of a single top-down view).

* The cloud's x–y bounding box is cut into square cells of side ``cell`` (default 1 cm). A cell's
  height is the *highest* point in it (conservative: a single view sees the top of what is there
  and nothing of what is beneath, so everything under the surface is treated as solid).
* Empty cells surrounded by filled ones (occlusion shadows, dropouts) are filled with the mean of
  their filled 8-neighbours, ``fill_passes`` times; cells still empty get no geometry.
* Heights are rounded *up* to multiples of ``height_step`` (default 2 mm), then runs of equal
  height along x, and identical runs in consecutive rows, are merged into one box. Each box spans
  from ``floor_z`` (``floor_margin`` below the lowest cell) up to its height. A flat table becomes a
  handful of boxes; a pile becomes a few hundred.

The pieces are registered as *anchored* geometry, so a collision query costs the same ≈ 11 µs as
against an empty scene: SceneGraph's broadphase only updates the (few, dynamic) hand frames.
Measured alternatives (2-core machine, drake 1.51, 11 hand boxes, µs per ``HasCollisions`` /
``ComputePointPairPenetration`` call including the pose update):

=================================================  =================  =========================
representation                                     rebuild per scene  query (HasColl. / PPP)
=================================================  =================  =========================
300 anchored boxes, new SceneGraph + context       0.08 s             11 / 11 µs
1,000 anchored boxes, new SceneGraph + context     0.71 s             11 / 11 µs
300 anchored boxes, context-based registration     0.07 s             11 / 12 µs
1,000 anchored boxes, context-based registration   0.58 s             12 / 11 µs
fixed pool of 300 dynamic boxes, poses updated     0.003 s            76 / 71 µs
fixed pool of 1,000 dynamic boxes, poses updated   0.010 s            550 / 446 µs
=================================================  =================  =========================

A fixed pool of dynamic geometry is cheap to re-pose but every query then pays for re-posing the
whole pool in the broadphase; one box per voxel of a 20k-point cloud (thousands of pieces) is
ruled out by the quadratic registration cost (docs/drake_notes.md). Merged columns keep the piece
count in the hundreds, so a fresh registration per scene stays cheap and queries stay at the floor
cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    Box,
    GeometryId,
    GeometryInstance,
    ProximityProperties,
    SceneGraph,
    SourceId,
)
from pydrake.math import RigidTransform

from rockgrasp_drake.core.errors import InputError

__all__ = ["HeightFieldSpec", "PerceivedScene"]


@dataclass(frozen=True)
class HeightFieldSpec:
    """Resolution of the perceived scene (all lengths in m)."""

    cell: float = 0.01
    height_step: float = 0.002
    floor_margin: float = 0.05
    fill_passes: int = 2

    def __post_init__(self) -> None:
        for name in ("cell", "height_step", "floor_margin"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise InputError(
                    f"HeightFieldSpec.{name}", f"a positive length in m, got {value!r}"
                )
        if not (isinstance(self.fill_passes, int) and self.fill_passes >= 0):
            raise InputError("HeightFieldSpec.fill_passes", "a non-negative integer")


def _check_cloud(points_W) -> np.ndarray:
    try:
        pts = np.asarray(points_W, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError("points_W", "an (N, 3) array of floats") from err
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError("points_W", f"an (N, 3) array, got shape {pts.shape}")
    if pts.shape[0] == 0:
        raise InputError("points_W", "a non-empty point cloud")
    if not np.all(np.isfinite(pts)):
        raise InputError("points_W", "finite points only (drop the camera's invalid pixels first)")
    return pts


def _fill_holes(height: np.ndarray, passes: int) -> np.ndarray:
    """Fill NaN cells with the mean of their filled 8-neighbours, ``passes`` times."""
    h = height.copy()
    for _ in range(passes):
        empty = np.isnan(h)
        if not empty.any():
            break
        padded = np.pad(h, 1, constant_values=np.nan)
        filled = ~np.isnan(padded)
        values = np.where(filled, padded, 0.0)
        total = np.zeros_like(h)
        count = np.zeros_like(h)
        nx, ny = h.shape
        for dx in (0, 1, 2):
            for dy in (0, 1, 2):
                if dx == 1 and dy == 1:
                    continue
                total += values[dx : dx + nx, dy : dy + ny]
                count += filled[dx : dx + nx, dy : dy + ny]
        update = empty & (count > 0)
        h[update] = total[update] / count[update]
    return h


class PerceivedScene:
    """Axis-aligned column boxes (in W) approximating the seen surface from below.

    Attributes (read-only arrays):
        box_centers: (M, 3) box centres in W [m].
        box_sizes: (M, 3) box side lengths along W's axes [m].
        height: (nx, ny) cell heights z [m] (NaN where no geometry), cell ``(i, j)`` spanning
            ``[x0 + i·cell, x0 + (i+1)·cell] × [y0 + j·cell, …]``.
        origin: (x0, y0) of the grid; ``floor_z`` the boxes' common bottom.
    """

    def __init__(self, points_W, spec: HeightFieldSpec | None = None) -> None:
        """Build the columns from an (N, 3) world-frame cloud (finite, non-empty)."""
        self.spec = spec or HeightFieldSpec()
        pts = _check_cloud(points_W)
        cell = self.spec.cell
        lo = pts[:, :2].min(axis=0)
        idx = np.floor((pts[:, :2] - lo) / cell).astype(np.int64)
        nx, ny = (idx.max(axis=0) + 1).tolist()
        flat = idx[:, 0] * ny + idx[:, 1]
        top = np.full(nx * ny, -np.inf)
        np.maximum.at(top, flat, pts[:, 2])
        height = np.where(np.isfinite(top), top, np.nan).reshape(nx, ny)
        height = _fill_holes(height, self.spec.fill_passes)
        self.origin = lo
        self.floor_z = float(np.nanmin(height)) - self.spec.floor_margin
        step = self.spec.height_step
        # Quantise up (conservative), then merge equal-height runs into rectangles.
        level = np.where(np.isnan(height), -1, np.ceil((height - self.floor_z) / step - 1e-9))
        level = level.astype(np.int64)
        self.height = np.where(level >= 0, self.floor_z + level * step, np.nan)
        rects = self._merge(level)
        if rects.shape[0] == 0:  # pragma: no cover - a non-empty cloud always fills a cell
            raise InputError("points_W", "a cloud that fills at least one cell")
        i0, i1, j0, j1, lev = rects.T
        x_lo = lo[0] + i0 * cell
        x_hi = lo[0] + (i1 + 1) * cell
        y_lo = lo[1] + j0 * cell
        y_hi = lo[1] + (j1 + 1) * cell
        z_hi = self.floor_z + lev * step
        self.box_centers = np.column_stack(
            [(x_lo + x_hi) / 2, (y_lo + y_hi) / 2, (self.floor_z + z_hi) / 2]
        )
        self.box_sizes = np.column_stack(
            [x_hi - x_lo, y_hi - y_lo, np.maximum(z_hi - self.floor_z, 1e-4)]
        )
        for arr in (self.box_centers, self.box_sizes, self.height, self.origin):
            arr.setflags(write=False)

    @staticmethod
    def _merge(level: np.ndarray) -> np.ndarray:
        """Rectangles (i0, i1, j0, j1, level) covering the cells with level ≥ 0.

        Runs of equal level along i (x) in each row j, then identical runs in consecutive rows
        are merged.
        """
        nx, ny = level.shape
        open_runs: dict[tuple[int, int, int], int] = {}  # (i0, i1, level) -> j0
        out: list[tuple[int, int, int, int, int]] = []
        for j in range(ny + 1):
            runs: set[tuple[int, int, int]] = set()
            if j < ny:
                col = level[:, j]
                change = np.flatnonzero(np.diff(col)) + 1
                starts = np.concatenate([[0], change])
                ends = np.concatenate([change, [nx]]) - 1
                runs = {
                    (int(s), int(e), int(col[s]))
                    for s, e in zip(starts, ends, strict=True)
                    if col[s] >= 0
                }
            for key in list(open_runs):
                if key not in runs:
                    out.append((key[0], key[1], open_runs.pop(key), j - 1, key[2]))
            for key in runs:
                open_runs.setdefault(key, j)
        return np.array(out, dtype=np.int64).reshape(-1, 5)

    def __len__(self) -> int:
        """The number of column boxes."""
        return int(self.box_centers.shape[0])

    def column_instance(self, k: int) -> GeometryInstance:
        """Box ``k`` as a proximity geometry instance posed in W (to register anchored)."""
        instance = GeometryInstance(
            RigidTransform(self.box_centers[k]), Box(*self.box_sizes[k]), f"perceived_column_{k}"
        )
        instance.set_proximity_properties(ProximityProperties())
        return instance

    def register(self, scene_graph: SceneGraph, source_id: SourceId) -> list[GeometryId]:
        """Register every box as anchored proximity geometry of ``source_id``; return the ids.

        Call before the SceneGraph's context is created.
        """
        return [
            scene_graph.RegisterAnchoredGeometry(source_id, self.column_instance(k))
            for k in range(len(self))
        ]
