"""The objects of a pile: procedural rocks, household boxes and cylinders, and user meshes.

Each object is an :class:`ObjectSpec`: a triangle surface mesh in its body frame B (origin at the
centre of mass), plus material (density, friction) and a colour; a user's mesh
(:mod:`rockgrasp_drake.station.mesh_import`) also carries the convex pieces it collides with.
:func:`add_object_to_plant` turns one spec into a free rigid body of a ``MultibodyPlant`` with
visual geometry (illustration *and* perception roles, so an ``RgbdSensor`` sees it) and compliant
hydroelastic collision geometry.

Design choices
--------------
* **Rock shape.** An icosphere (2 subdivisions, 162 vertices) is deformed by a few random-direction
  Gaussian radial bumps and dents (low-frequency noise) plus ±4 % per-vertex roughness, "chipped" on
  2–5 random sides (the cap beyond a random plane is squashed to a gently curved facet; the first,
  deeper chip is a face to rest on) and scaled per axis so that the bounding-box extents in B are
  exactly ``(L, a L, b L)`` with ``L ~ U(5, 12) cm`` and ``a, b ~ U(0.5, 0.9)`` (x is the longest
  axis). The **convex hull** of that (Qhull via ``scipy.spatial.ConvexHull``; ~130–160 vertices,
  ~250–320 triangles) *is* the rock: the same hull is the collision ``Convex``, the
  visual/perception ``Mesh`` and the ``vertices``/``faces`` of the spec, so what the camera sees is
  exactly what the fingers touch and what the inertia is computed from (dents only show up as
  flatter regions of the hull).
* **Reproducibility.** Every generated object draws one 63-bit seed from the caller's generator
  and builds itself from a private ``np.random.default_rng(seed)``; the seed is recorded in
  ``source`` ("generated(seed=…, type=…)"), and :func:`rock_from_seed` rebuilds the same rock from
  it. The same generator state gives byte-identical arrays.
* **Materials.** A rock draws a type (granite, limestone, sandstone, basalt) that sets its density
  range (robot_facts §4: 2200–3000 kg/m³) and a natural grey/brown base colour, jittered per rock.
  Rock friction is the suggested rock–rock value μs 0.6 / μk 0.5. Household objects are
  cartons/cans of 150–800 kg/m³ whose mass is kept in 50–600 g, friction 0.5 / 0.4, in bright
  colours.
* **Mass properties** come from Drake: ``CalcSpatialInertia(TriangleSurfaceMesh, density)`` for
  meshes (vertices are re-centred at the COM Drake reports; a user's mesh: of its convex pieces),
  ``SpatialInertia.SolidBoxWithDensity``
  / ``SolidCylinderWithDensity`` for the primitives (the exact shapes used for collision).
* **Contact.** Every object is *compliant* hydroelastic (modulus 1e7 Pa by default: rocks come to
  rest, point contact keeps creeping, see drake_notes.md) with Coulomb friction. Rocks collide as
  ``Convex`` (their hull), user meshes as one ``Convex`` per piece of their convex decomposition
  (each with the same proximity properties), boxes as ``Box``, cylinders as ``Cylinder``
  (resolution hint radius / 3). No hydroelastic margin: in drake 1.51 the margin's inflation of a
  ``Convex`` hull throws "A mesh field element was degenerate" for most rock hulls (any margin
  from 1e-5 to 1e-4 m).
* **Drake sees only in-memory OBJ.** Drake cannot read STL, so every mesh handed to it is OBJ text
  made by :func:`obj_text`, *with* per-vertex normals (the VTK renderer refuses an in-memory OBJ
  without them). Normals are area-weighted with a crease angle: smooth across gentle hull edges,
  sharp across the flattened facets.
"""

from __future__ import annotations

import functools
import math
import re
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    Box,
    Convex,
    Cylinder,
    InMemoryMesh,
    Mesh,
    ProximityProperties,
    Shape,
    SurfaceTriangle,
    TriangleSurfaceMesh,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import CalcSpatialInertia, RigidBody, SpatialInertia
from scipy.spatial import ConvexHull

from rockgrasp_drake.core.errors import InputError

__all__ = [
    "REGULAR_FRICTION",
    "ROCK_FRICTION",
    "ROCK_TYPES",
    "ObjectSpec",
    "add_object_to_plant",
    "convex_hull",
    "drake_shapes",
    "make_regular_objects",
    "make_rock",
    "make_rocks",
    "obj_text",
    "rock_from_seed",
    "signed_volume",
    "surface_mesh",
]

ROCK_FRICTION: tuple[float, float] = (0.6, 0.5)
"""Rock–rock (static, dynamic) friction, robot_facts §4 "Suggested Drake values"."""

REGULAR_FRICTION: tuple[float, float] = (0.5, 0.4)
"""Cardboard/plastic household objects (static, dynamic)."""

# Rock type -> (density range kg/m^3 [robot_facts §4], base RGB).
ROCK_TYPES: dict[str, tuple[tuple[float, float], tuple[float, float, float]]] = {
    "granite": ((2600.0, 2700.0), (0.58, 0.55, 0.53)),
    "limestone": ((2300.0, 2700.0), (0.74, 0.71, 0.63)),
    "sandstone": ((2200.0, 2800.0), (0.70, 0.56, 0.40)),
    "basalt": ((2800.0, 3000.0), (0.30, 0.30, 0.31)),
}

_REGULAR_COLOURS = (
    (0.85, 0.15, 0.15),
    (0.10, 0.45, 0.85),
    (0.95, 0.75, 0.10),
    (0.15, 0.65, 0.30),
    (0.90, 0.45, 0.10),
    (0.60, 0.25, 0.75),
    (0.10, 0.70, 0.75),
    (0.90, 0.35, 0.60),
)

_CYLINDER_SEGMENTS = 48
_CREASE_ANGLE_DEG = 30.0
_ROCK_SUBDIVISIONS = 2


# --------------------------------------------------------------------------------------------
# The spec
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ObjectSpec:
    """One object of a pile, in its body frame B (origin at the centre of mass).

    ``vertices``/``faces`` are the surface the camera sees (read-only arrays): closed and
    outward-oriented for the generated objects, as the file has it for a user's mesh (it may be
    open or self-intersecting). ``hulls`` are a user mesh's convex pieces ``(vertices, faces)``
    in B, each closed and outward-oriented: its collision geometry and the source of its mass
    properties (empty for the generated objects). ``dimensions`` are (lx, ly, lz) for a box,
    (radius, length) for a cylinder (axis = Bz) and the bounding-box extents in B for a rock or
    mesh. ``rgba`` is the display colour (None: a colour derived from the name).
    """

    name: str
    kind: str
    vertices: np.ndarray
    faces: np.ndarray
    mass: float
    density: float
    friction: tuple[float, float]
    dimensions: tuple[float, ...]
    source: str
    rgba: tuple[float, float, float, float] | None = None
    hulls: tuple[tuple[np.ndarray, np.ndarray], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in ("rock", "box", "cylinder", "mesh"):
            raise InputError(
                f"object {self.name!r} kind {self.kind!r}",
                "one of 'rock', 'box', 'cylinder', 'mesh'",
            )
        vertices = np.array(self.vertices, dtype=np.float64)
        faces = np.array(self.faces, dtype=np.int64)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 4:
            raise InputError(f"object {self.name!r} vertices", "an (N, 3) array with N >= 4")
        if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) < 4:
            raise InputError(f"object {self.name!r} faces", "an (F, 3) integer array with F >= 4")
        if faces.min() < 0 or faces.max() >= len(vertices):
            raise InputError(f"object {self.name!r} faces", "indices into vertices")
        vertices.setflags(write=False)
        faces.setflags(write=False)
        hulls = []
        for hull_vertices, hull_faces in self.hulls:
            hv = np.array(hull_vertices, dtype=np.float64)
            hf = np.array(hull_faces, dtype=np.int64)
            if hv.ndim != 2 or hv.shape[1] != 3 or hf.ndim != 2 or hf.shape[1] != 3:
                raise InputError(f"object {self.name!r} hulls", "(N, 3) vertices, (F, 3) faces")
            hv.setflags(write=False)
            hf.setflags(write=False)
            hulls.append((hv, hf))
        object.__setattr__(self, "hulls", tuple(hulls))
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "friction", (float(self.friction[0]), float(self.friction[1])))
        object.__setattr__(self, "dimensions", tuple(float(d) for d in self.dimensions))

    def spatial_inertia(self) -> SpatialInertia:
        """M_BBo_B: the spatial inertia about B's origin (= COM), from the shape and density."""
        if self.kind == "box":
            lx, ly, lz = self.dimensions
            return SpatialInertia.SolidBoxWithDensity(self.density, lx, ly, lz)
        if self.kind == "cylinder":
            radius, length = self.dimensions
            return SpatialInertia.SolidCylinderWithDensity(
                self.density, radius, length, np.array([0.0, 0.0, 1.0])
            )
        return CalcSpatialInertia(surface_mesh(*self.solid()), self.density)

    def solid(self) -> tuple[np.ndarray, np.ndarray]:
        """The closed surface the mass is computed from: the convex pieces together when there
        are any (overlaps count twice, as the physics' contacts of separate pieces do), else
        ``vertices``/``faces``."""
        if not self.hulls:
            return self.vertices, self.faces
        offsets = np.cumsum([0] + [len(v) for v, _ in self.hulls[:-1]])
        vertices = np.concatenate([v for v, _ in self.hulls])
        faces = np.concatenate([f + o for (_, f), o in zip(self.hulls, offsets, strict=True)])
        return vertices, faces

    def bounding_radius(self) -> float:
        """Largest distance of a vertex from B's origin (the COM), in metres."""
        return float(np.max(np.linalg.norm(self.vertices, axis=1)))

    def volume(self) -> float:
        """Enclosed volume of the surface mesh (m³); for primitives, of the exact shape."""
        if self.kind == "box":
            return float(np.prod(self.dimensions))
        if self.kind == "cylinder":
            radius, length = self.dimensions
            return math.pi * radius**2 * length
        return signed_volume(*self.solid())

    def display_rgba(self) -> tuple[float, float, float, float]:
        """``rgba`` if set, else a fixed colour derived from the name (stable across runs)."""
        if self.rgba is not None:
            return tuple(float(c) for c in self.rgba)  # type: ignore[return-value]
        rng = np.random.default_rng(zlib.crc32(self.name.encode()))
        if self.kind in ("rock", "mesh"):
            return _rock_colour(rng, ROCK_TYPES["granite"][1])
        return _regular_colour(rng)


# --------------------------------------------------------------------------------------------
# Mesh helpers
# --------------------------------------------------------------------------------------------


def surface_mesh(vertices: np.ndarray, faces: np.ndarray) -> TriangleSurfaceMesh:
    return TriangleSurfaceMesh(
        [SurfaceTriangle(int(a), int(b), int(c)) for a, b, c in faces],
        [np.asarray(v, dtype=np.float64) for v in vertices],
    )


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalised face normals (length = 2 × area)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return np.cross(b - a, c - a)


def _recentre(vertices: np.ndarray, faces: np.ndarray, density: float) -> tuple[np.ndarray, float]:
    """Shift vertices so the COM (per Drake) is at the origin; return them and the mass."""
    M = CalcSpatialInertia(surface_mesh(vertices, faces), density)
    vertices = vertices - M.get_com()
    # One more pass removes the rounding left by the first shift (|com| ~ 1e-18 m after it).
    M = CalcSpatialInertia(surface_mesh(vertices, faces), density)
    vertices = vertices - M.get_com()
    return vertices, float(M.get_mass())


def convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hull vertices (in input order) and outward-oriented triangles indexing them."""
    hull = ConvexHull(points)
    keep = np.sort(hull.vertices)
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    faces = remap[hull.simplices]
    vertices = points[keep]
    normals = _face_normals(vertices, faces)
    inward = np.einsum("ij,ij->i", normals, hull.equations[:, :3]) < 0.0
    faces[inward] = faces[inward][:, ::-1]
    return np.ascontiguousarray(vertices), np.ascontiguousarray(faces)


def obj_text(
    vertices: np.ndarray, faces: np.ndarray, *, crease_angle_deg: float | None = None
) -> str:
    """Wavefront OBJ text of a triangle mesh, with per-vertex normals (``vn``, ``f a//a ...``).

    ``crease_angle_deg`` None: smooth normals (area-weighted over each vertex's faces). Otherwise
    each face corner averages only the adjacent faces within that angle of its own face, and a
    vertex is duplicated once per distinct normal (0 gives flat, faceted shading).
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    fn = _face_normals(vertices, faces)
    unit = fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    if crease_angle_deg is None:
        vn = np.zeros_like(vertices)
        np.add.at(vn, faces.ravel(), np.repeat(fn, 3, axis=0))
        out_v, out_n, out_f = vertices, vn, faces
    else:
        cos_limit = math.cos(math.radians(crease_angle_deg)) - 1e-12
        # Pair every face corner with every face around the corner's vertex (vectorised).
        corner_vertex = faces.reshape(-1)
        corner_face = np.repeat(np.arange(len(faces)), 3)
        by_vertex = np.argsort(corner_vertex, kind="stable")
        degree = np.bincount(corner_vertex, minlength=len(vertices))
        start = np.concatenate([[0], np.cumsum(degree)[:-1]])
        count = degree[corner_vertex]
        pair_corner = np.repeat(np.arange(len(corner_vertex)), count)
        offset = np.arange(len(pair_corner)) - np.repeat(np.cumsum(count) - count, count)
        pair_face = corner_face[by_vertex[start[corner_vertex[pair_corner]] + offset]]
        near = np.einsum("ij,ij->i", unit[pair_face], unit[corner_face[pair_corner]]) >= cos_limit
        corner_normals = np.stack(
            [
                np.bincount(
                    pair_corner[near],
                    weights=fn[pair_face[near], axis],
                    minlength=len(corner_vertex),
                )
                for axis in range(3)
            ],
            axis=1,
        )
        corner_normals = corner_normals.reshape(-1, 3, 3)
        corner_unit = corner_normals / np.maximum(
            np.linalg.norm(corner_normals, axis=2, keepdims=True), 1e-300
        )
        # One output vertex per (vertex, rounded normal) pair, in first-use order.
        keys = np.column_stack(
            [faces.reshape(-1).astype(np.float64), np.round(corner_unit.reshape(-1, 3), 9)]
        )
        _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        order = np.argsort(first)
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        new_index = rank[inverse.ravel()]
        out_f = new_index.reshape(-1, 3)
        corners = faces.ravel()[first[order]]
        out_v = vertices[corners]
        out_n = corner_normals.reshape(-1, 3)[first[order]]
    norms = np.linalg.norm(out_n, axis=1, keepdims=True)
    out_n = np.where(norms > 0, out_n / np.maximum(norms, 1e-300), np.array([0.0, 0.0, 1.0]))
    lines = ["# rockgrasp_drake.station.objects"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in out_v]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in out_n]
    lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in out_f + 1]
    return "\n".join(lines) + "\n"


def _in_memory_mesh(name: str, vertices: np.ndarray, faces: np.ndarray) -> InMemoryMesh:
    mesh = InMemoryMesh()
    text = obj_text(vertices, faces, crease_angle_deg=_CREASE_ANGLE_DEG)
    mesh.mesh_file = MemoryFile(text, ".obj", name)
    return mesh


def drake_shapes(spec: ObjectSpec) -> tuple[Shape, list[Shape]]:
    """The visual Drake shape of ``spec`` and its collision shapes.

    Boxes and cylinders are the exact primitives. Rocks and meshes are drawn as a ``Mesh``; a
    rock collides as a ``Convex`` of the same in-memory OBJ (its hull), a user's mesh as one
    ``Convex`` per convex piece.
    """
    if spec.kind == "box":
        return Box(*spec.dimensions), [Box(*spec.dimensions)]
    if spec.kind == "cylinder":
        return Cylinder(*spec.dimensions), [Cylinder(*spec.dimensions)]
    mesh = _in_memory_mesh(spec.name, spec.vertices, spec.faces)
    if not spec.hulls:
        return Mesh(mesh), [Convex(mesh)]
    pieces = [
        Convex(_in_memory_mesh(f"{spec.name}_piece{i}", v, f))
        for i, (v, f) in enumerate(spec.hulls)
    ]
    return Mesh(mesh), pieces


# --------------------------------------------------------------------------------------------
# Rocks
# --------------------------------------------------------------------------------------------


@functools.cache
def _icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    t = (1.0 + math.sqrt(5.0)) / 2.0
    v = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        dtype=np.float64,
    )
    f = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ],
        dtype=np.int64,
    )
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(subdivisions):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        mid = v[unique[:, 0]] + v[unique[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = len(f)
        m01, m12, m20 = (inverse[i * m : (i + 1) * m] + len(v) for i in range(3))
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        f = np.concatenate(
            [
                np.stack([a, m01, m20], axis=1),
                np.stack([b, m12, m01], axis=1),
                np.stack([c, m20, m12], axis=1),
                np.stack([m01, m12, m20], axis=1),
            ]
        )
        v = np.concatenate([v, mid])
    v.setflags(write=False)
    f.setflags(write=False)
    return v, f


def _unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _rock_colour(rng: np.random.Generator, base: Sequence[float]) -> tuple[float, ...]:
    brightness = rng.uniform(0.85, 1.15)
    tint = rng.uniform(-0.03, 0.03, size=3)
    rgb = np.clip(np.asarray(base) * brightness + tint, 0.05, 0.95)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


def _regular_colour(rng: np.random.Generator) -> tuple[float, ...]:
    base = np.asarray(_REGULAR_COLOURS[int(rng.integers(len(_REGULAR_COLOURS)))])
    rgb = np.clip(base + rng.uniform(-0.05, 0.05, size=3), 0.0, 1.0)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


def rock_from_seed(seed: int, name: str) -> ObjectSpec:
    """The rock that :func:`make_rock` records as ``generated(seed=<seed>, ...)``."""
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"rock seed {seed!r}", "a non-negative integer")
    rng = np.random.default_rng(int(seed))
    rock_type = sorted(ROCK_TYPES)[int(rng.integers(len(ROCK_TYPES)))]
    (rho_lo, rho_hi), base_rgb = ROCK_TYPES[rock_type]
    density = float(rng.uniform(rho_lo, rho_hi))
    rgba = _rock_colour(rng, base_rgb)

    sphere, _ = _icosphere(_ROCK_SUBDIVISIONS)
    # Low-frequency radial noise: a few broad Gaussian bumps (+) and dents (-), plus a little
    # per-vertex roughness that gives the hull its irregular facets.
    n_bumps = int(rng.integers(4, 9))
    directions = _unit_vectors(rng, n_bumps)
    amplitudes = rng.uniform(-0.22, 0.30, size=n_bumps)
    widths = rng.uniform(0.35, 0.9, size=n_bumps)  # radians
    angles = np.arccos(np.clip(sphere @ directions.T, -1.0, 1.0))
    radius = 1.0 + (amplitudes * np.exp(-0.5 * (angles / widths) ** 2)).sum(axis=1)
    radius = radius * (1.0 + rng.uniform(-0.04, 0.04, size=len(sphere)))
    points = sphere * np.maximum(radius, 0.45)[:, None]
    # Chipped faces: squash the cap beyond a random plane into a gently curved facet (the first,
    # deeper one is a face to rest on).
    n_chips = int(rng.integers(2, 6))
    for k, normal in enumerate(_unit_vectors(rng, n_chips)):
        h = points @ normal
        depth = rng.uniform(0.12, 0.25) if k == 0 else rng.uniform(0.03, 0.12)
        cut = h.max() - depth * (h.max() - h.min())
        excess = np.maximum(h - cut, 0.0)
        points = points - (rng.uniform(0.8, 0.95) * excess)[:, None] * normal
    # Anisotropic scale: extents (L, aL, bL), L ~ U(5, 12) cm, a, b ~ U(0.5, 0.9).
    longest = rng.uniform(0.05, 0.12)
    target = longest * np.array([1.0, rng.uniform(0.5, 0.9), rng.uniform(0.5, 0.9)])
    points = points - 0.5 * (points.max(axis=0) + points.min(axis=0))
    points = points * (target / np.ptp(points, axis=0))

    vertices, faces = convex_hull(points)
    vertices, mass = _recentre(vertices, faces, density)
    return ObjectSpec(
        name=name,
        kind="rock",
        vertices=vertices,
        faces=faces,
        mass=mass,
        density=density,
        friction=ROCK_FRICTION,
        dimensions=tuple(np.ptp(vertices, axis=0)),
        source=f"generated(seed={int(seed)}, type={rock_type})",
        rgba=rgba,
    )


def _check_name(name: object) -> str:
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise InputError(
            f"object name {name!r}",
            "a non-empty identifier of letters, digits and '_' (not leading digit)",
        )
    return name


def _check_rng(rng: object) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng {rng!r}", "a numpy.random.Generator (np.random.default_rng(seed))")
    return rng


def _check_count(count: object) -> int:
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 0:
        raise InputError(f"object count {count!r}", "a non-negative integer")
    return int(count)


def make_rock(rng: np.random.Generator, name: str) -> ObjectSpec:
    """A procedural irregular rock (convex hull of a noisy, squashed, scaled icosphere).

    Draws one seed from ``rng`` (so the same generator state gives the same rock) and records it in
    ``source``; :func:`rock_from_seed` rebuilds the rock from it.
    """
    _check_rng(rng)
    _check_name(name)
    return rock_from_seed(int(rng.integers(0, 2**63 - 1)), name)


def make_rocks(count: int, rng: np.random.Generator, prefix: str = "rock") -> list[ObjectSpec]:
    """``count`` rocks named ``<prefix>_00``, ``<prefix>_01``, ..."""
    count = _check_count(count)
    _check_rng(rng)
    width = max(2, len(str(count - 1)))
    return [make_rock(rng, _check_name(f"{prefix}_{i:0{width}d}")) for i in range(count)]


# --------------------------------------------------------------------------------------------
# Household boxes and cylinders
# --------------------------------------------------------------------------------------------


def _box_mesh(lx: float, ly: float, lz: float) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    vertices = corners * (0.5 * np.array([lx, ly, lz]))
    # Index = 4 * (x > 0) + 2 * (y > 0) + (z > 0); two outward triangles per side.
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],  # -x, +x
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],  # -y, +y
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],  # -z, +z
        ],
        dtype=np.int64,
    )
    return vertices, faces


def _cylinder_mesh(
    radius: float, length: float, segments: int = _CYLINDER_SEGMENTS
) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder about Bz: rim vertices on the true circle, a centre vertex per cap."""
    theta = 2.0 * math.pi * np.arange(segments) / segments
    ring = np.stack([radius * np.cos(theta), radius * np.sin(theta)], axis=1)
    half = 0.5 * length
    bottom = np.column_stack([ring, np.full(segments, -half)])
    top = np.column_stack([ring, np.full(segments, half)])
    vertices = np.concatenate([bottom, top, [[0.0, 0.0, -half], [0.0, 0.0, half]]])
    i = np.arange(segments)
    j = (i + 1) % segments
    cb, ct = 2 * segments, 2 * segments + 1
    faces = np.concatenate(
        [
            np.stack([i, j, segments + j], axis=1),
            np.stack([i, segments + j, segments + i], axis=1),
            np.stack([np.full(segments, cb), j, i], axis=1),
            np.stack([np.full(segments, ct), segments + i, segments + j], axis=1),
        ]
    ).astype(np.int64)
    return vertices, faces


def _regular_from_seed(seed: int, name: str) -> ObjectSpec:
    rng = np.random.default_rng(seed)
    kind = "box" if rng.random() < 0.5 else "cylinder"
    if kind == "box":
        dims = tuple(float(d) for d in rng.uniform(0.04, 0.12, size=3))
        vertices, faces = _box_mesh(*dims)
        volume = float(np.prod(dims))
    else:
        dims = (float(rng.uniform(0.025, 0.045)), float(rng.uniform(0.06, 0.14)))
        vertices, faces = _cylinder_mesh(*dims)
        volume = math.pi * dims[0] ** 2 * dims[1]
    # Density 150–800 kg/m^3 restricted so that the mass is 50–600 g (always feasible here).
    lo, hi = max(150.0, 0.05 / volume), min(800.0, 0.6 / volume)
    density = float(rng.uniform(lo, hi))
    return ObjectSpec(
        name=name,
        kind=kind,
        vertices=vertices,
        faces=faces,
        mass=density * volume,
        density=density,
        friction=REGULAR_FRICTION,
        dimensions=dims,
        source=f"generated(seed={seed}, type={kind})",
        rgba=_regular_colour(rng),
    )


def make_regular_objects(
    count: int, rng: np.random.Generator, prefix: str = "object"
) -> list[ObjectSpec]:
    """``count`` household boxes (4–12 cm sides) and cylinders (r 2.5–4.5 cm, 6–14 cm long).

    Each is a box or a cylinder with equal probability; 50–600 g at 150–800 kg/m³, friction
    0.5 / 0.4. ``vertices``/``faces`` tessellate the primitive (48 segments for a cylinder); the
    inertia and the collision shape are the exact primitive.
    """
    count = _check_count(count)
    _check_rng(rng)
    width = max(2, len(str(count - 1)))
    return [
        _regular_from_seed(int(rng.integers(0, 2**63 - 1)), _check_name(f"{prefix}_{i:0{width}d}"))
        for i in range(count)
    ]


# --------------------------------------------------------------------------------------------
# Plant registration
# --------------------------------------------------------------------------------------------


def add_object_to_plant(
    plant: MultibodyPlant,
    spec: ObjectSpec,
    hydroelastic_modulus: float = 1e7,
    rgba: Sequence[float] | None = None,
) -> RigidBody:
    """Add ``spec`` as a free body (model instance and body both named ``spec.name``).

    Registers visual geometry with illustration and perception roles (diffuse ``rgba``, default
    the spec's colour) and compliant-hydroelastic collision geometry with the spec's friction.
    The plant must be registered with a SceneGraph and not yet finalised.
    """
    if not isinstance(spec, ObjectSpec):
        raise InputError(f"object spec {spec!r}", "an ObjectSpec")
    if not plant.geometry_source_is_registered():
        # Registering geometry on a plant without a SceneGraph kills the interpreter.
        raise InputError(
            f"plant for object {spec.name!r}",
            "a MultibodyPlant registered with a SceneGraph (AddMultibodyPlant)",
        )
    if plant.is_finalized():
        raise InputError(f"plant for object {spec.name!r}", "a plant that is not finalised yet")
    if plant.HasModelInstanceNamed(spec.name):
        raise InputError(f"object name {spec.name!r}", "unique among the plant's model instances")
    if not (math.isfinite(hydroelastic_modulus) and hydroelastic_modulus > 0):
        raise InputError(f"hydroelastic modulus {hydroelastic_modulus!r}", "a positive value in Pa")
    colour = np.asarray(spec.display_rgba() if rgba is None else rgba, dtype=np.float64)
    if colour.shape != (4,) or not np.all((colour >= 0) & (colour <= 1)):
        raise InputError(f"rgba {rgba!r} for object {spec.name!r}", "four values in [0, 1]")

    instance = plant.AddModelInstance(spec.name)
    body = plant.AddRigidBody(spec.name, instance, spec.spatial_inertia())
    X_BG = RigidTransform()
    visual, collisions = drake_shapes(spec)
    plant.RegisterVisualGeometry(body, X_BG, visual, f"{spec.name}_visual", colour)

    props = ProximityProperties()
    AddContactMaterial(props, friction=CoulombFriction(*spec.friction))
    resolution_hint = spec.dimensions[0] / 3.0 if spec.kind == "cylinder" else 0.01
    AddCompliantHydroelasticProperties(resolution_hint, hydroelastic_modulus, props)
    for i, collision in enumerate(collisions):
        # Every piece of a decomposed mesh is a compliant hydroelastic Convex of its own.
        name = f"{spec.name}_collision" + (f"_{i}" if len(collisions) > 1 else "")
        plant.RegisterCollisionGeometry(body, X_BG, collision, name, props)
    return body
