"""Triangle surfaces as numpy arrays (``vertices`` (N, 3) in metres, ``faces`` (F, 3) indices):
the enclosed volume, face normals, the outward convex hull, and Drake's ``TriangleSurfaceMesh``
of them (for ``CalcSpatialInertia``). Shared by the rocks, the imported meshes and
:class:`~rockgrasp_drake.station.objects.ObjectSpec`.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import SurfaceTriangle, TriangleSurfaceMesh
from scipy.spatial import ConvexHull

__all__ = ["convex_hull", "face_normals", "signed_volume", "surface_mesh"]


def surface_mesh(vertices: np.ndarray, faces: np.ndarray) -> TriangleSurfaceMesh:
    """Drake's surface mesh of ``vertices``/``faces``."""
    return TriangleSurfaceMesh(
        [SurfaceTriangle(int(a), int(b), int(c)) for a, b, c in faces],
        [np.asarray(v, dtype=np.float64) for v in vertices],
    )


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume (m³): positive for a closed, outward-oriented surface."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalised face normals (length = 2 × area)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return np.cross(b - a, c - a)


def convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hull vertices (in input order) and outward-oriented triangles indexing them."""
    hull = ConvexHull(points)
    keep = np.sort(hull.vertices)
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    faces = remap[hull.simplices]
    vertices = points[keep]
    normals = face_normals(vertices, faces)
    inward = np.einsum("ij,ij->i", normals, hull.equations[:, :3]) < 0.0
    faces[inward] = faces[inward][:, ::-1]
    return np.ascontiguousarray(vertices), np.ascontiguousarray(faces)
