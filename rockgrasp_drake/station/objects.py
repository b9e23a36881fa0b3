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
* **Point contact where hydroelastic contact diverges.** A spec's ``contact`` is
  ``"hydroelastic"`` (every generated object, and a user's mesh that passes its settle check)
  or ``"point"``: its pieces carry friction but no hydroelastic properties, so the plant's
  ``hydroelastic_with_fallback`` model gives them point contact. Compliant hydroelastic pieces
  thin against one step's travel (a 1 cm wall at 5 ms) gain energy under SAP (Drake issue
  #18241); point contact on the same pieces does not (:func:`settle_check`,
  ``tests/test_diverging_meshes.py``).
* **Divergence is named.** :func:`settle_check` drops an object alone on a floor before it
  joins a pile; :func:`diverged_objects` names the objects whose state left the finite or
  plausible once a pile or an episode fails inside Drake.
"""

from __future__ import annotations

import math
import re
import time
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from pydrake.common import MemoryFile
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    Convex,
    Cylinder,
    InMemoryMesh,
    Mesh,
    ProximityProperties,
    Shape,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import CalcSpatialInertia, RigidBody, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.station.materials import ROCK_TYPES, regular_colour, rock_colour
from rockgrasp_drake.station.mesh_geometry import (
    coarse_hull,
    face_normals,
    signed_volume,
    surface_mesh,
)

__all__ = [
    "CONTACT_KINDS",
    "CheckPhysics",
    "ObjectSpec",
    "SettleVerdict",
    "add_object_to_plant",
    "check_count",
    "check_name",
    "check_rng",
    "diverged_objects",
    "divergence_error",
    "drake_shapes",
    "obj_text",
    "settle_check",
]

_CREASE_ANGLE_DEG = 30.0
#: How an object's collision pieces touch: compliant hydroelastic, or point contact (Drake's
#: ``hydroelastic_with_fallback`` gives a geometry without hydroelastic properties point contact).
CONTACT_KINDS = ("hydroelastic", "point")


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
    mesh. ``rgba`` is the display colour (None: a colour derived from the name). ``contact`` is
    one of :data:`CONTACT_KINDS`: how the collision pieces touch (``"point"`` for a user's mesh
    whose hydroelastic pieces diverged in :func:`settle_check`).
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
    contact: str = "hydroelastic"

    def __post_init__(self) -> None:
        if self.kind not in ("rock", "box", "cylinder", "mesh"):
            raise InputError(
                f"object {self.name!r} kind {self.kind!r}",
                "one of 'rock', 'box', 'cylinder', 'mesh'",
            )
        if self.contact not in CONTACT_KINDS:
            raise InputError(
                f"object {self.name!r} contact {self.contact!r}", "'hydroelastic' or 'point'"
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
    the spec's colour) and collision geometry with the spec's friction (hulls of at most
    ``collision_vertices`` corners, :func:`drake_shapes`): compliant hydroelastic, or without
    hydroelastic properties (point contact) when ``spec.contact`` is ``"point"``.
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
    if spec.contact == "hydroelastic":
        AddCompliantHydroelasticProperties(resolution_hint, hydroelastic_modulus, props)
    for i, collision in enumerate(collisions):
        # Every piece of a decomposed mesh is a compliant hydroelastic Convex of its own.
        name = f"{spec.name}_collision" + (f"_{i}" if len(collisions) > 1 else "")
        plant.RegisterCollisionGeometry(body, X_BG, collision, name, props)
    return body


# --------------------------------------------------------------------------------------------
# Does it settle? One object alone on a floor, before it joins a pile
# --------------------------------------------------------------------------------------------

_GRAVITY = 9.81


@dataclass(frozen=True)
class CheckPhysics:
    """The physics and the drop of :func:`settle_check`: the station's plant (``time_step``,
    SAP, ``contact_model``, the pile's ``hydroelastic_modulus`` and ``collision_vertices``,
    ``diagrams/rock_pile.yaml``) and a short drop: ``orientations`` copies of the object, each
    with its lowest point ``drop_m`` above a rigid hydroelastic floor, simulated for
    ``duration_s``. The object fails when its state becomes non-finite, or its kinetic energy
    exceeds the potential energy it has lost by more than ``max_energy_gain_m`` × m g (a
    passive object dropped on a floor cannot gain energy). Measured: sound objects (generated
    rocks, household objects, the example meshes) gain at most 0.05 m at their first bounce at
    5 ms, an open box or a cup up to about 0.1 m; a thin-walled U-channel (8 × 4 × 3.5 cm, 1 cm
    walls) gains 0.7 m and a 8 × 4 × 1 cm plate 4 m within 0.1 s. The bound, 0.25 m, lies
    between, so the cups keep their compliant contact.
    Ten orientations: the same U-channel triangulated otherwise (``examples/mixed_meshes.py``)
    gained 0.02 m in six of them and 0.97 m in ten (it rests still in some orientations and
    jitters in others). Not asked: that it comes to rest in the time (rocks
    still tumble and roll at 0.5 s).
    """

    time_step: float = 0.005
    contact_model: str = "hydroelastic_with_fallback"
    hydroelastic_modulus: float = 1.0e7
    collision_vertices: int | None = None
    duration_s: float = 0.5
    orientations: int = 10
    drop_m: float = 0.01
    max_energy_gain_m: float = 0.25
    sample_period_s: float = 0.01


@dataclass(frozen=True)
class SettleVerdict:
    """What :func:`settle_check` found: ``ok`` (settled finitely), ``reason`` (why not, one
    line), the largest energy gain [m of height] and point speed [m/s] seen, and the check's
    wall time [s]."""

    ok: bool
    reason: str
    energy_gain_m: float
    max_speed_mps: float
    wall_s: float


def _check_orientations(count: int) -> list[RotationMatrix]:
    """``count`` fixed orientations (the same for every object, so a verdict is the shape's)."""
    rng = np.random.default_rng(20261213)
    out = [RotationMatrix()]
    while len(out) < count:
        q = rng.normal(size=4)
        out.append(RotationMatrix(Quaternion(q / np.linalg.norm(q))))
    return out[:count]


def settle_check(spec: ObjectSpec, physics: CheckPhysics | None = None) -> SettleVerdict:
    """Drop ``spec`` alone (a few copies in fixed orientations, far apart) on a rigid floor in a
    tiny ``MultibodyPlant`` with the station's contact parameters, and say whether it stays
    finite and gains no energy (:class:`CheckPhysics`).

    Why: a divergence inside a pile ends in Drake's "SceneGraph encountered a non-finite value
    ... on a pose input port", naming no object. Measured on a thin-walled U-channel (three
    1 cm boxes): as compliant hydroelastic ``Convex`` pieces at 5 ms it gains energy on a floor
    within 0.2 s (speeds of 3-10 m/s at rest), and once it spins fast the free body's discrete
    step lets its angular speed grow without bound. A check costs 0.02-2 s of wall time (a
    12-piece mesh at 5 ms, ten copies; ``tests/test_diverging_meshes.py`` prints it).
    """
    physics = physics or CheckPhysics()
    started = time.perf_counter()
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=physics.time_step,
            discrete_contact_approximation="sap",
            contact_model=physics.contact_model,
        ),
        builder,
    )
    floor = ProximityProperties()
    AddRigidHydroelasticProperties(0.05, floor)
    AddContactMaterial(floor, friction=CoulombFriction(0.6, 0.5))
    plant.RegisterCollisionGeometry(
        plant.world_body(), RigidTransform([0.0, 0.0, -0.05]), Box(4.0, 4.0, 0.1), "floor", floor
    )
    radius = spec.bounding_radius()
    rotations = _check_orientations(physics.orientations)
    bodies = [
        add_object_to_plant(
            plant,
            replace(spec, name=f"{spec.name}__check{i}"),
            hydroelastic_modulus=physics.hydroelastic_modulus,
            collision_vertices=physics.collision_vertices,
        )
        for i in range(len(rotations))
    ]
    plant.Finalize()
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    z0 = []
    for i, (body, R_WB) in enumerate(zip(bodies, rotations, strict=True)):
        lowest = float((R_WB.matrix() @ spec.vertices.T)[2].min())
        p_WB = np.array([i * (2.0 * radius + 0.05), 0.0, physics.drop_m - lowest])
        plant.SetFreeBodyPose(plant_context, body, RigidTransform(R_WB, p_WB))
        z0.append(p_WB[2])
    M_BBo_B = spec.spatial_inertia()
    mass = M_BBo_B.get_mass()
    I_BBo_B = M_BBo_B.CalcRotationalInertia().CopyToFullMatrix3()
    gain, speed = -math.inf, 0.0

    def verdict(ok: bool, reason: str) -> SettleVerdict:
        return SettleVerdict(ok, reason, gain, speed, time.perf_counter() - started)

    steps = max(1, round(physics.duration_s / physics.sample_period_s))
    for k in range(steps):
        try:
            simulator.AdvanceTo((k + 1) * physics.sample_period_s)
        except RuntimeError as err:  # SceneGraph's non-finite pose, SAP not converging
            text = str(err).strip().splitlines()
            return verdict(
                False,
                f"the physics failed at t = {context.get_time():.3f} s "
                f"({text[0] if text else type(err).__name__})",
            )
        for body, z_start in zip(bodies, z0, strict=True):
            X_WB = body.EvalPoseInWorld(plant_context)
            V_WB = body.EvalSpatialVelocityInWorld(plant_context)
            v_WBo, w_WB = V_WB.translational(), V_WB.rotational()
            if not (
                np.all(np.isfinite(X_WB.GetAsMatrix4())) and np.all(np.isfinite(V_WB.get_coeffs()))
            ):
                return verdict(
                    False, f"its state became non-finite at t = {context.get_time():.3f} s"
                )
            w_B = X_WB.rotation().inverse() @ w_WB
            kinetic = 0.5 * mass * float(v_WBo @ v_WBo) + 0.5 * float(w_B @ I_BBo_B @ w_B)
            gain = max(gain, kinetic / (mass * _GRAVITY) - (z_start - X_WB.translation()[2]))
            speed = max(speed, float(np.linalg.norm(v_WBo) + np.linalg.norm(w_WB) * radius))
        if gain > physics.max_energy_gain_m:
            return verdict(
                False,
                f"it gained energy on a floor (as if lifted {gain:.3g} m; up to {speed:.3g} m/s) "
                f"by t = {context.get_time():.2f} s",
            )
    return verdict(True, "")


def diverged_objects(
    plant: MultibodyPlant,
    plant_context,
    bodies: Sequence[RigidBody],
    specs: Sequence[ObjectSpec],
    max_speed_mps: float = 20.0,
) -> list[ObjectSpec]:
    """The objects whose pose or velocity in ``plant_context`` is non-finite, or whose fastest
    point moves faster than ``max_speed_mps`` (nothing dropped into a tray does): the ones a
    failed physics step is about. Empty when every object looks sound."""
    out = []
    for body, spec in zip(bodies, specs, strict=True):
        q = plant.GetPositions(plant_context, body.model_instance())
        v = plant.GetVelocities(plant_context, body.model_instance())
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            out.append(spec)
            continue
        speed = np.linalg.norm(v[3:]) + np.linalg.norm(v[:3]) * spec.bounding_radius()
        if speed > max_speed_mps:
            out.append(spec)
    return out


def divergence_error(
    plant: MultibodyPlant,
    plant_context,
    bodies: Sequence[RigidBody],
    specs: Sequence[ObjectSpec],
    during: str,
    err: Exception,
) -> InputError | None:
    """The InputError that names the objects a failed physics step ``err`` is about
    (:func:`diverged_objects`, with their files), or None when no object's state is unsound
    (then it is not the objects' doing and ``err`` should stand)."""
    culprits = diverged_objects(plant, plant_context, bodies, specs)
    if not culprits:
        return None
    text = str(err).strip().splitlines()
    names = ", ".join(f"{s.name} ({s.source})" for s in culprits)
    return InputError(
        f"object{'s' if len(culprits) > 1 else ''} {names}",
        f"shapes the physics can settle: it diverged during {during} at "
        f"t = {plant_context.get_time():.3f} s ({text[0] if text else type(err).__name__}); "
        "leave the file out of the folder",
    )
