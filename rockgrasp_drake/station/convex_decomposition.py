"""Convex decomposition of a user's mesh: the closed convex pieces the physics collides with.

An imported surface may be open, self-intersecting or non-convex; the physics only needs closed
convex pieces, so the object collides as one compliant-hydroelastic ``Convex`` per piece
(:func:`convex_pieces`): one hull when the mesh is closed and nearly convex (its volume at least
:data:`CONVEX_FILL` of its hull's), else V-HACD's pieces (:class:`DecompositionParams`, at most
12), cached under ``<cache>/convex/`` (:func:`~rockgrasp_drake.core.cache.cache_dir`) by a hash
of the scaled surface and the parameters, so a folder is decomposed once per machine.
"""

from __future__ import annotations

import hashlib
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import QhullError

from rockgrasp_drake.core.cache import cache_dir
from rockgrasp_drake.core.outputs import atomic_write
from rockgrasp_drake.station.mesh_geometry import convex_hull, signed_volume

__all__ = ["CONVEX_FILL", "MIN_PIECE_SHARE", "DecompositionParams", "convex_pieces"]

#: A closed mesh filling at least this share of its convex hull is its own hull (one piece).
CONVEX_FILL = 0.97
#: Pieces smaller than this share of the pieces' total volume are dropped (slivers).
MIN_PIECE_SHARE = 1e-3
_CACHE_VERSION = 1


@dataclass(frozen=True)
class DecompositionParams:
    """V-HACD's settings for non-convex meshes (``vhacdx.compute_vhacd``).

    ``max_hulls`` bounds the pieces (each is one compliant-hydroelastic contact geometry, so
    the physics' cost grows with them); ``resolution`` is the voxel count of the mesh's
    bounding box (50,000: about 1/40 of the longest side, ~2-3 mm for a 10 cm object);
    ``max_hull_vertices`` bounds each piece's vertices.
    """

    max_hulls: int = 12
    resolution: int = 50_000
    max_hull_vertices: int = 32
    volume_error_percent: float = 3.0


def _cache_path(vertices: np.ndarray, faces: np.ndarray, params: DecompositionParams) -> Path:
    """The cache file of this surface's pieces with these parameters (named by a hash of both)."""
    digest = hashlib.sha256()
    digest.update(f"v{_CACHE_VERSION} {sorted(asdict(params).items())}".encode())
    digest.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    return cache_dir() / "convex" / f"{digest.hexdigest()[:32]}.npz"


def _hull_or_none(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    try:
        return convex_hull(points)
    except (QhullError, ValueError):  # flat or too few points: no solid piece
        return None


def _vhacd(
    vertices: np.ndarray, faces: np.ndarray, params: DecompositionParams
) -> list[np.ndarray]:
    """V-HACD's pieces' points (it works on a unit-sized copy, for its voxel grid)."""
    import vhacdx

    centre = 0.5 * (vertices.max(axis=0) + vertices.min(axis=0))
    size = float(np.ptp(vertices, axis=0).max())
    parts = vhacdx.compute_vhacd(
        (vertices - centre) / size,
        faces.astype(np.uint32),
        maxConvexHulls=params.max_hulls,
        resolution=params.resolution,
        minimumVolumePercentErrorAllowed=params.volume_error_percent,
        maxNumVerticesPerCH=params.max_hull_vertices,
    )
    return [np.asarray(points, dtype=np.float64) * size + centre for points, _ in parts]


def convex_pieces(
    vertices: np.ndarray,
    faces: np.ndarray,
    closed: bool,
    params: DecompositionParams | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Closed, outward-oriented convex pieces ``(vertices, faces)`` covering the surface.

    One piece, the hull, when the surface is ``closed`` and fills at least
    :data:`CONVEX_FILL` of it; else V-HACD's (cached: see :func:`_cache_path`). Slivers
    (less than :data:`MIN_PIECE_SHARE` of the volume) and flat pieces are dropped. An empty
    list means nothing solid could be made.
    """
    params = params or DecompositionParams()
    hull = _hull_or_none(vertices)
    if hull is None:
        return []
    if closed and signed_volume(vertices, faces) >= CONVEX_FILL * signed_volume(*hull):
        return [hull]
    cache = _cache_path(vertices, faces, params)
    cached = _read_cached_pieces(cache)
    if cached is not None:
        return cached
    pieces = [p for p in map(_hull_or_none, _vhacd(vertices, faces, params)) if p is not None]
    volumes = np.array([signed_volume(*p) for p in pieces])
    if len(pieces):
        pieces = [
            p for p, v in zip(pieces, volumes, strict=True) if v > MIN_PIECE_SHARE * volumes.sum()
        ]
    arrays = {f"v{i}": v for i, (v, _) in enumerate(pieces)}
    arrays.update({f"f{i}": f for i, (_, f) in enumerate(pieces)})
    atomic_write(cache, lambda f: np.savez(f, count=len(pieces), **arrays))
    return pieces


def _read_cached_pieces(cache: Path) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """The pieces stored in ``cache``, or None when there are none or the file is damaged (a
    cache is only a cache: it is computed again, never trusted or fatal)."""
    if not cache.is_file():
        return None
    try:
        with np.load(cache, allow_pickle=False) as stored:
            pieces = [
                (np.asarray(stored[f"v{i}"], float), np.asarray(stored[f"f{i}"], np.int64))
                for i in range(int(stored["count"]))
            ]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None
    if not all(np.all(np.isfinite(v)) and v.ndim == 2 and v.shape[1] == 3 for v, _ in pieces):
        return None
    return pieces
