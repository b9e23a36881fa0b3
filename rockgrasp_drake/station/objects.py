"""What every object of a pile is, whatever its kind, and how it enters the plant.

Each object is an :class:`ObjectSpec`: a triangle surface mesh in its body frame B (origin at the
centre of mass), plus material (density, friction) and a colour; a user's mesh also carries the
convex pieces it collides with. The kinds are made elsewhere: procedural rocks
(:mod:`.rocks`), household boxes and cylinders (:mod:`.household`) and the user's object files
(:mod:`.mesh_import`). :func:`add_object_to_plant` turns one spec into a free rigid body of a
``MultibodyPlant`` with visual geometry (illustration *and* perception roles, so an
``RgbdSensor`` sees it) and compliant hydroelastic collision geometry.

Design choices
--------------
* **Mass properties** come from Drake: ``CalcSpatialInertia(TriangleSurfaceMesh, density)`` for
  meshes (vertices are re-centred at the COM Drake reports; a user's mesh: of its convex pieces),
  ``SpatialInertia.SolidBoxWithDensity``
  / ``SolidCylinderWithDensity`` for the primitives (the exact shapes used for collision).
* **Contact.** Every object is *compliant* hydroelastic (modulus 1e7 Pa by default: rocks come to
  rest, point contact keeps creeping, see ``docs/drake_notes.md``, Physics) with Coulomb
  friction. Rocks collide as ``Convex`` (their hull), user meshes as one ``Convex`` per piece of
  their convex decomposition (each with the same proximity properties), boxes as ``Box``,
  cylinders as ``Cylinder`` (resolution hint radius / 3). No hydroelastic margin: in drake 1.51
  the margin's inflation of a ``Convex`` hull throws "A mesh field element was degenerate" for
  most rock hulls (any margin from 1e-5 to 1e-4 m).
* **Drake sees only in-memory OBJ.** Drake cannot read STL, so every mesh handed to it is OBJ text
  made by :func:`obj_text`, *with* per-vertex normals (the VTK renderer refuses an in-memory OBJ
  without them). Normals are area-weighted with a crease angle: smooth across gentle hull edges,
  sharp across the flattened facets.
"""

from __future__ import annotations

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
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import CalcSpatialInertia, RigidBody, SpatialInertia

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.station.materials import ROCK_TYPES, regular_colour, rock_colour
from rockgrasp_drake.station.mesh_geometry import (
    coarse_hull,
    face_normals,
    signed_volume,
    surface_mesh,
)

__all__ = [
    "ObjectSpec",
    "add_object_to_plant",
    "check_count",
    "check_name",
    "check_rng",
    "drake_shapes",
    "obj_text",
]

_CREASE_ANGLE_DEG = 30.0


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
            return rock_colour(rng, ROCK_TYPES["granite"][1])
        return regular_colour(rng)


# --------------------------------------------------------------------------------------------
# The generators' arguments (rocks and household objects)
# --------------------------------------------------------------------------------------------


def check_name(name: object) -> str:
    """``name`` if it is an identifier (it names the model instance, body and geometries)."""
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise InputError(
            f"object name {name!r}",
            "a non-empty identifier of letters, digits and '_' (not leading digit)",
        )
    return name


def check_rng(rng: object) -> np.random.Generator:
    """``rng`` if it is a numpy ``Generator``, else InputError."""
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng {rng!r}", "a numpy.random.Generator (np.random.default_rng(seed))")
    return rng


def check_count(count: object) -> int:
    """``count`` as an int if it is a non-negative integer, else InputError."""
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 0:
        raise InputError(f"object count {count!r}", "a non-negative integer")
    return int(count)


def numbered_names(count: object, prefix: str) -> list[str]:
    """``<prefix>_00``, ``<prefix>_01``, ... for ``count`` generated objects (checked names)."""
    count = check_count(count)
    width = max(2, len(str(count - 1)))
    return [check_name(f"{prefix}_{i:0{width}d}") for i in range(count)]


# --------------------------------------------------------------------------------------------
# Drake's shapes
# --------------------------------------------------------------------------------------------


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
    fn = face_normals(vertices, faces)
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


def drake_shapes(spec: ObjectSpec, max_vertices: int | None = None) -> tuple[Shape, list[Shape]]:
    """The visual Drake shape of ``spec`` and its collision shapes.

    Boxes and cylinders are the exact primitives. Rocks and meshes are drawn as a ``Mesh``; a
    rock collides as a ``Convex`` of the same in-memory OBJ (its hull), a user's mesh as one
    ``Convex`` per convex piece. With ``max_vertices``, each hull with more corners collides as
    a coarser one inside it (:func:`~.mesh_geometry.coarse_hull`).
    """
    if spec.kind == "box":
        return Box(*spec.dimensions), [Box(*spec.dimensions)]
    if spec.kind == "cylinder":
        return Cylinder(*spec.dimensions), [Cylinder(*spec.dimensions)]
    mesh = _in_memory_mesh(spec.name, spec.vertices, spec.faces)
    hulls = spec.hulls or [(spec.vertices, spec.faces)]

    def collision(i: int, vertices: np.ndarray, faces: np.ndarray) -> Convex:
        label = spec.name if not spec.hulls else f"{spec.name}_piece{i}"
        if max_vertices is not None and len(vertices) > max_vertices:
            corners = coarse_hull(vertices, faces, max_vertices)
            return Convex(np.ascontiguousarray(corners.T), f"{label}_coarse")
        return Convex(mesh if not spec.hulls else _in_memory_mesh(label, vertices, faces))

    return Mesh(mesh), [collision(i, v, f) for i, (v, f) in enumerate(hulls)]


# --------------------------------------------------------------------------------------------
# Plant registration
# --------------------------------------------------------------------------------------------


def add_object_to_plant(
    plant: MultibodyPlant,
    spec: ObjectSpec,
    hydroelastic_modulus: float = 1e7,
    rgba: Sequence[float] | None = None,
    collision_vertices: int | None = None,
) -> RigidBody:
    """Add ``spec`` as a free body (model instance and body both named ``spec.name``).

    Registers visual geometry with illustration and perception roles (diffuse ``rgba``, default
    the spec's colour) and compliant-hydroelastic collision geometry with the spec's friction
    (hulls of at most ``collision_vertices`` corners, :func:`drake_shapes`).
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
    visual, collisions = drake_shapes(spec, collision_vertices)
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
