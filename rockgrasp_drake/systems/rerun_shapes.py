"""Drake shapes as Rerun archetypes: what :class:`~.rerun_logger.RerunLogger` draws per geometry.

Each shape is drawn in its own geometry frame G (the logger places it with X_BG). Meshes are read
as Wavefront OBJ (file-backed or in-memory); what is not OBJ, and every Convex, is drawn as
Drake's convex hull, which is what Drake itself uses for such shapes in contact.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
from pydrake.geometry import (
    Box,
    Capsule,
    Convex,
    Cylinder,
    Ellipsoid,
    HalfSpace,
    Mesh,
    PolygonSurfaceMesh,
    Shape,
    Sphere,
)

__all__ = ["mesh_vertices_triangles", "parse_obj", "shape_to_archetype"]

_DEFAULT_RGBA = (0.7, 0.7, 0.7, 1.0)


def parse_obj(text: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(n, 3)`` and fan-triangulated faces ``(m, 3)`` (0-based) of Wavefront OBJ text.

    Handles ``f v``, ``f v/t``, ``f v//n``, ``f v/t/n`` and negative (relative) indices; all
    objects and groups are merged; everything but ``v`` and ``f`` is ignored.
    """
    vertices: list[list[float]] = []
    triangles: list[tuple[int, int, int]] = []
    for line in text.splitlines():
        fields = line.split()
        if not fields:
            continue
        if fields[0] == "v" and len(fields) >= 4:
            vertices.append([float(fields[1]), float(fields[2]), float(fields[3])])
        elif fields[0] == "f" and len(fields) >= 4:
            idx = []
            for f in fields[1:]:
                i = int(f.split("/", 1)[0])
                idx.append(i - 1 if i > 0 else len(vertices) + i)
            for k in range(1, len(idx) - 1):
                triangles.append((idx[0], idx[k], idx[k + 1]))
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(triangles, dtype=np.uint32).reshape(-1, 3)
    if t.size and int(t.max()) >= len(v):
        raise ValueError(f"OBJ face index {int(t.max()) + 1} exceeds the {len(v)} vertices")
    return v, t


def _polygon_mesh_to_triangles(mesh: PolygonSurfaceMesh) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.array([mesh.vertex(i) for i in range(mesh.num_vertices())], dtype=float)
    data = mesh.face_data()
    triangles = []
    k = 0
    while k < len(data):
        n = data[k]
        face = data[k + 1 : k + 1 + n]
        triangles.extend((face[0], face[j], face[j + 1]) for j in range(1, n - 1))
        k += n + 1
    return vertices.reshape(-1, 3), np.asarray(triangles, dtype=np.uint32).reshape(-1, 3)


def _mesh_source_text(shape: Mesh | Convex) -> str | None:
    """The OBJ text of a Mesh/Convex shape (file-backed or in-memory), or None if not OBJ."""
    source = shape.source()
    if source.extension().lower() != ".obj":
        return None
    if source.is_in_memory():
        contents = source.in_memory().mesh_file.contents()
        return contents.decode() if isinstance(contents, bytes) else str(contents)
    with open(source.path(), encoding="utf-8", errors="replace") as f:
        return f.read()


def mesh_vertices_triangles(shape: Mesh | Convex) -> tuple[np.ndarray, np.ndarray]:
    """Scaled vertices and triangles of a Mesh (its surface) or Convex (its convex hull).

    OBJ surfaces are read directly (file or in-memory); Convex shapes and non-OBJ meshes use
    Drake's convex hull, which is what Drake itself uses for such shapes in contact.
    """
    if isinstance(shape, Mesh):
        text = _mesh_source_text(shape)
        if text is not None:
            vertices, triangles = parse_obj(text)
            return vertices * np.asarray(shape.scale3()), triangles
    # GetConvexHull() already applies the shape's scale.
    return _polygon_mesh_to_triangles(shape.GetConvexHull())


def _vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    normals = np.zeros_like(vertices)
    if triangles.size:
        tri = vertices[triangles.astype(np.int64)]
        face = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
        for k in range(3):
            np.add.at(normals, triangles[:, k].astype(np.int64), face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def _rgba8(rgba) -> np.ndarray:
    return np.clip(np.round(np.asarray(rgba, dtype=float) * 255.0), 0, 255).astype(np.uint8)


def shape_to_archetype(shape: Shape, rgba=None, *, halfspace_extent: float = 5.0):
    """The Rerun archetype drawing ``shape`` in its own geometry frame, or ``None`` if unsupported.

    Box → ``Boxes3D`` (half sizes), Sphere/Ellipsoid → ``Ellipsoids3D``, Cylinder →
    ``Cylinders3D`` (centred, along z), Capsule → ``Capsules3D`` (shifted so it is centred),
    Mesh/Convex → ``Mesh3D`` (with vertex normals), HalfSpace → a ``2·halfspace_extent`` square
    ``Mesh3D`` in the z = 0 plane. ``rgba`` is 4 floats in [0, 1] (default light grey).
    """
    color = _rgba8(_DEFAULT_RGBA if rgba is None else rgba)
    solid = rr.components.FillMode.Solid
    if isinstance(shape, Box):
        return rr.Boxes3D(
            half_sizes=[np.asarray(shape.size()) / 2.0], colors=[color], fill_mode=solid
        )
    if isinstance(shape, Sphere):
        r = shape.radius()
        return rr.Ellipsoids3D(half_sizes=[[r, r, r]], colors=[color], fill_mode=solid)
    if isinstance(shape, Ellipsoid):
        return rr.Ellipsoids3D(
            half_sizes=[[shape.a(), shape.b(), shape.c()]], colors=[color], fill_mode=solid
        )
    if isinstance(shape, Cylinder):
        return rr.Cylinders3D(
            lengths=[shape.length()], radii=[shape.radius()], colors=[color], fill_mode=solid
        )
    if isinstance(shape, Capsule):
        # Rerun capsules run from z = 0 to z = length (cap centres); Drake's are centred.
        length = shape.length()
        return rr.Capsules3D(
            lengths=[length],
            radii=[shape.radius()],
            translations=[[0.0, 0.0, -length / 2.0]],
            colors=[color],
            fill_mode=solid,
        )
    if isinstance(shape, Mesh | Convex):
        vertices, triangles = mesh_vertices_triangles(shape)
        return rr.Mesh3D(
            vertex_positions=vertices,
            triangle_indices=triangles,
            vertex_normals=_vertex_normals(vertices, triangles),
            albedo_factor=color,
        )
    if isinstance(shape, HalfSpace):
        e = halfspace_extent
        return rr.Mesh3D(
            vertex_positions=[[-e, -e, 0], [e, -e, 0], [e, e, 0], [-e, e, 0]],
            triangle_indices=[[0, 1, 2], [0, 2, 3]],
            vertex_normals=[[0, 0, 1]] * 4,
            albedo_factor=color,
        )
    return None
