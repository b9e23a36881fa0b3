"""Triangle surfaces as numpy arrays (``vertices`` (N, 3) in metres, ``faces`` (F, 3) indices):
the enclosed volume, face normals, the outward convex hull and a coarser one, and Drake's
``TriangleSurfaceMesh`` of them (for ``CalcSpatialInertia``). Shared by the rocks, the imported
meshes and :class:`~rockgrasp_drake.station.objects.ObjectSpec`.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import SurfaceTriangle, TriangleSurfaceMesh
from scipy.spatial import ConvexHull

__all__ = ["coarse_hull", "convex_hull", "face_normals", "signed_volume", "surface_mesh"]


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


def coarse_hull(vertices: np.ndarray, faces: np.ndarray, max_vertices: int) -> np.ndarray:
    """The vertices (K, 3), K ≤ ``max_vertices``, of a coarser convex hull of a convex surface.

    A compliant hydroelastic ``Convex`` costs the physics in proportion to its faces (Drake
    builds its pressure field from one tetrahedron per hull face), and a generated rock's hull
    has about 300. Open3D's quadric decimation (Garland & Heckbert) keeps the shape's corners
    and flat facets with 2K − 4 triangles (fewer if the hull of those still has more than K
    corners); the hull of what it keeps lies inside the original. On 40 generated rocks (a
    median of 143 corners): at 64 corners at most 2.8 mm in, keeping at least 95.9 % of the
    volume (median 97.2 %); at 96, the default, at most 1.4 mm in and 98.9 % (median 99.3 %).
    A surface with no more than ``max_vertices`` vertices is returned as it is."""
    import open3d as o3d

    vertices = np.asarray(vertices, dtype=np.float64)
    if len(vertices) <= max_vertices:
        return vertices
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(vertices.copy()),
        o3d.utility.Vector3iVector(np.asarray(faces, dtype=np.int32).copy()),
    )
    target = 2 * max_vertices - 4  # triangles of a closed surface of max_vertices vertices
    while True:
        kept = np.asarray(mesh.simplify_quadric_decimation(target).vertices)
        corners = kept[np.sort(ConvexHull(kept).vertices)]
        if len(corners) <= max_vertices or target <= 4:
            return corners
        target -= 2 * (len(corners) - max_vertices)
