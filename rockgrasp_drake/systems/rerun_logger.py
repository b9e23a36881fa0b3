"""A Drake system that records a MultibodyPlant scene (and optionally a depth camera) to Rerun.

Entity layout (all under ``world``, which is logged as right-handed Z-up)::

    world/bodies/<instance>/<body>                 Transform3D X_WB (time-varying on "sim_time";
                                                   static for bodies welded to the world)
    world/bodies/<instance>/<body>/<geometry>      static Transform3D X_BG + shape archetype
    world/camera/<name>                            Transform3D X_WC + static Pinhole (RDF)
    world/camera/<name>/depth                      DepthImage (metres; 0 = no return)
    world/cloud                                    Points3D (finite points, coloured by height)

``<instance>`` is the model instance name with ``::`` turned into ``/`` (nested SDFormat models
become nested entities); ``<body>`` and ``<geometry>`` have ``::`` and unsafe characters turned
into ``_`` (a plant's geometry names carry their model-instance scope, which is dropped).

The system keeps Python-side caches (the last logged pose per body); use one logger per
simulation, i.e. per context. The caches are reset by each initialization event.

Moving bodies' poses are kept per body and sent as columns (``send_columns``: one chunk of up to
:data:`POSE_ROWS_PER_CHUNK` rows per body), not one ``log`` call each: a logged row becomes a
chunk of its own each time the stream's batcher flushes (every 200 ms of wall time), and a
20-action episode wrote thousands of chunks of one to three rows (60 MB, each chunk carrying its
own schema). :meth:`RerunLogger.flush` sends what is kept; :func:`~rockgrasp_drake.core.recording.
close_recording` calls it for a logger on a stream from
:func:`~rockgrasp_drake.core.recording.open_recording`. Column rows carry only ``sim_time`` (no
``log_time``: the wall clock of a pose is not what the recording is about).
"""

from __future__ import annotations

import logging
import re
import time
from dataclasses import dataclass

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from pydrake.common.value import Value
from pydrake.geometry import (
    Box,
    Capsule,
    Convex,
    Cylinder,
    Ellipsoid,
    GeometryId,
    HalfSpace,
    Mesh,
    PolygonSurfaceMesh,
    Role,
    SceneGraph,
    SceneGraphInspector,
    Shape,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.perception import PointCloud
from pydrake.systems.framework import Context, InputPort, LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F

from rockgrasp_drake.core.recording import on_close

__all__ = [
    "POSE_ROWS_PER_CHUNK",
    "RerunLogger",
    "body_entity_path",
    "mesh_vertices_triangles",
    "parse_obj",
    "sanitize_entity_part",
    "shape_to_archetype",
]

_log = logging.getLogger(__name__)

_UNSAFE = re.compile(r"[^A-Za-z0-9_\-.]+")
_DEFAULT_RGBA = (0.7, 0.7, 0.7, 1.0)
#: Poses kept per body before they are sent as one chunk (4,096 rows of translation and
#: quaternion: 115 KB, a 5-minute episode's poses of one body at 20 Hz in two chunks).
POSE_ROWS_PER_CHUNK = 4096


# --------------------------------------------------------------------------------------------
# Names
# --------------------------------------------------------------------------------------------
def sanitize_entity_part(name: str, *, nested: bool = False) -> str:
    """Make ``name`` one safe entity-path part (or several when ``nested``: ``::`` → ``/``)."""
    if nested:
        parts = [sanitize_entity_part(p) for p in name.split("::")]
        return "/".join(p for p in parts if p) or "_"
    cleaned = _UNSAFE.sub("_", name.replace("::", "_")).strip("_")
    return cleaned or "_"


def body_entity_path(plant: MultibodyPlant, body) -> str:
    """``world/bodies/<instance>/<body>`` for a plant body."""
    instance = plant.GetModelInstanceName(body.model_instance())
    return (
        f"world/bodies/{sanitize_entity_part(instance, nested=True)}/"
        f"{sanitize_entity_part(body.name())}"
    )


# --------------------------------------------------------------------------------------------
# Shapes → Rerun archetypes
# --------------------------------------------------------------------------------------------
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


def _transform3d(X: RigidTransform) -> rr.Transform3D:
    q = X.rotation().ToQuaternion()
    return rr.Transform3D(
        translation=X.translation(),
        quaternion=rr.Quaternion(xyzw=[q.x(), q.y(), q.z(), q.w()]),
    )


def _height_colors(z: np.ndarray) -> np.ndarray:
    """Blue (low) → green → red (high) colours for heights ``z``."""
    if z.size == 0:
        return np.zeros((0, 3), dtype=np.uint8)
    lo, hi = float(np.min(z)), float(np.max(z))
    s = (z - lo) / (hi - lo) if hi > lo else np.zeros_like(z)
    r = np.clip(2.0 * s - 1.0, 0.0, 1.0)
    b = np.clip(1.0 - 2.0 * s, 0.0, 1.0)
    g = 1.0 - r - b
    return (np.stack([r, g, b], axis=1) * 255.0).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# The system
# --------------------------------------------------------------------------------------------
@dataclass
class _GeometryEntry:
    entity: str
    X_BG: RigidTransform
    archetype: object


@dataclass
class _BodyEntry:
    index: int
    entity: str
    welded: bool
    geometries: list[_GeometryEntry]


@dataclass
class _PoseColumns:
    """A moving body's poses not yet sent: ``sim_time`` [s], translations, quaternions (xyzw)."""

    times: list[float]
    translations: list[np.ndarray]
    quaternions: list[np.ndarray]


class RerunLogger(LeafSystem):
    """Logs body poses (and optionally a depth camera and its cloud) to a Rerun recording.

    Input ports (all abstract):

    - ``body_poses``: ``list[RigidTransform]`` indexed by BodyIndex; connect
      ``plant.get_body_poses_output_port()``. Required.
    - only when ``camera_info`` is given, each optional to connect:
      ``depth_image`` (``ImageDepth32F``), ``X_WC`` (``RigidTransform`` of the depth camera
      frame in world, e.g. ``RgbdSensor.body_pose_in_world_output_port()`` when X_BD = I),
      ``point_cloud`` (``PointCloud`` in the world frame, e.g. from ``DepthImageToPointCloud``
      with its ``camera_pose`` connected).

    Events: an initialization publish logs the blueprint-independent static content (world
    view coordinates, geometry, pinhole, welded bodies) and the first poses; a periodic publish
    every ``publish_period`` (and every ``ForcedPublish``) logs moved bodies and the camera
    (the camera every ``camera_period``, default ``publish_period``). A body is re-logged only
    when it moved more than ``motion_tolerance`` (metres, or rotation-matrix entries) since its
    last logged pose.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        scene_graph: SceneGraph,
        recording: rr.RecordingStream,
        publish_period: float = 0.05,
        camera_info: CameraInfo | None = None,
        camera_name: str = "tof",
        role: Role = Role.kIllustration,
        *,
        camera_period: float | None = None,
        motion_tolerance: float = 1e-6,
        send_blueprint: bool = True,
    ) -> None:
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("RerunLogger needs a finalized MultibodyPlant")
        if publish_period <= 0:
            raise ValueError(f"publish_period must be > 0, got {publish_period}")
        self._plant = plant
        self._rec = recording
        self._role = role
        self._camera_info = camera_info
        self._camera_name = sanitize_entity_part(camera_name)
        self._camera_entity = f"world/camera/{self._camera_name}"
        self._motion_tolerance = float(motion_tolerance)
        self._bodies = self._collect_bodies(plant, scene_graph.model_inspector(), role)
        self._entity_of = {body.index: body.entity for body in self._bodies}
        self._last_pose: dict[int, np.ndarray] = {}
        self._pending: dict[int, _PoseColumns] = {}
        self._last_X_WC: np.ndarray | None = None
        self._sim_time = 0.0
        #: Seconds spent in the last and in all publish handlers (for profiling).
        self.last_publish_seconds = 0.0
        self.publish_count = 0

        self._body_poses_port = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self._depth_port: InputPort | None = None
        self._X_WC_port: InputPort | None = None
        self._cloud_port: InputPort | None = None
        if camera_info is not None:
            self._depth_port = self.DeclareAbstractInputPort("depth_image", Value(ImageDepth32F()))
            self._X_WC_port = self.DeclareAbstractInputPort("X_WC", Value(RigidTransform()))
            self._cloud_port = self.DeclareAbstractInputPort("point_cloud", Value(PointCloud()))

        self.DeclareInitializationPublishEvent(self._on_initialize)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._on_publish_bodies)
        self.DeclareForcedPublishEvent(self._on_forced_publish)
        if camera_info is not None:
            period = publish_period if camera_period is None else float(camera_period)
            if period <= 0:
                raise ValueError(f"camera_period must be > 0, got {period}")
            self.DeclarePeriodicPublishEvent(period, 0.0, self._on_publish_camera)
        if send_blueprint:
            recording.send_blueprint(self.make_blueprint())
        on_close(recording, self.flush)

    # ---------------------------------------------------------------- set-up
    @staticmethod
    def _collect_bodies(
        plant: MultibodyPlant, inspector: SceneGraphInspector, role: Role
    ) -> list[_BodyEntry]:
        welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
        entries: list[_BodyEntry] = []
        used_entities: set[str] = set()
        for i in range(plant.num_bodies()):
            body = plant.get_body(BodyIndex(i))
            frame_id = plant.GetBodyFrameIdIfExists(body.index())
            if frame_id is None:
                continue
            geometry_ids = inspector.GetGeometries(frame_id, role)
            if not geometry_ids:
                continue
            entity = body_entity_path(plant, body)
            while entity in used_entities:
                entity += "_"
            used_entities.add(entity)
            geometries = []
            names: set[str] = set()
            for gid in geometry_ids:
                entry = _geometry_entry(inspector, gid, role, entity, names)
                if entry is not None:
                    geometries.append(entry)
            entries.append(
                _BodyEntry(
                    index=int(body.index()),
                    entity=entity,
                    welded=int(body.index()) in welded,
                    geometries=geometries,
                )
            )
        return entries

    def make_blueprint(self) -> rrb.Blueprint:
        """A 3-D view of ``world`` (+ the depth image in 2-D when there is a camera)."""
        view3d = rrb.Spatial3DView(origin="world", name="scene")
        if self._camera_info is None:
            top = view3d
        else:
            top = rrb.Horizontal(
                view3d,
                rrb.Spatial2DView(origin=self._camera_entity, name=f"{self._camera_name} depth"),
                column_shares=[3, 2],
            )
        return rrb.Blueprint(
            rrb.Vertical(top, rrb.TextLogView(origin="/", name="log"), row_shares=[4, 1]),
            collapse_panels=True,
        )

    # ---------------------------------------------------------------- accessors
    def get_body_poses_input_port(self) -> InputPort:
        return self._body_poses_port

    def get_depth_image_input_port(self) -> InputPort:
        if self._depth_port is None:
            raise RuntimeError("RerunLogger was built without camera_info: no depth_image port")
        return self._depth_port

    def get_X_WC_input_port(self) -> InputPort:
        if self._X_WC_port is None:
            raise RuntimeError("RerunLogger was built without camera_info: no X_WC port")
        return self._X_WC_port

    def get_point_cloud_input_port(self) -> InputPort:
        if self._cloud_port is None:
            raise RuntimeError("RerunLogger was built without camera_info: no point_cloud port")
        return self._cloud_port

    @property
    def recording(self) -> rr.RecordingStream:
        return self._rec

    @property
    def camera_entity(self) -> str:
        return self._camera_entity

    def body_entities(self) -> dict[str, str]:
        """``{scoped body name: entity path}`` of every body that is logged."""
        out = {}
        for entry in self._bodies:
            body = self._plant.get_body(BodyIndex(entry.index))
            out[body.scoped_name().get_full()] = entry.entity
        return out

    def flush(self) -> None:
        """Send every body's kept poses (call before the stream is closed, unless it is closed
        by :func:`~rockgrasp_drake.core.recording.close_recording`, which calls it)."""
        for index in list(self._pending):
            self._send_poses(index)

    def _send_poses(self, index: int) -> None:
        columns = self._pending.pop(index, None)
        if columns is None or not columns.times:
            return
        self._rec.send_columns(
            self._entity_of[index],
            indexes=[rr.TimeColumn("sim_time", duration=np.asarray(columns.times))],
            columns=rr.Transform3D.columns(
                translation=np.asarray(columns.translations),
                quaternion=np.asarray(columns.quaternions),
            ),
        )

    # ---------------------------------------------------------------- logging helpers
    def _set_time(self, t: float) -> None:
        self._sim_time = float(t)
        self._rec.set_time("sim_time", duration=self._sim_time)

    def log_points(
        self, entity_path: str, points, colors=None, *, radii: float | None = 0.002
    ) -> None:
        """Log ``points`` (``(n, 3)``, or Drake's ``(3, n)`` when n != 3) at the current sim time.

        The current sim time is the time of the last publish (0 before the first one).
        """
        p = np.asarray(points, dtype=np.float32)
        if p.ndim == 2 and p.shape[0] == 3 and p.shape[1] != 3:
            p = p.T
        p = p.reshape(-1, 3)
        self._set_time(self._sim_time)
        self._rec.log(entity_path, rr.Points3D(p, colors=colors, radii=radii))

    def log_text(self, entity_path: str, text: str, level: str = "INFO") -> None:
        """Log a ``TextLog`` line at the current sim time (``level``: rr.TextLogLevel names)."""
        self._set_time(self._sim_time)
        self._rec.log(entity_path, rr.TextLog(text, level=level))

    # ---------------------------------------------------------------- events
    def _on_initialize(self, context: Context) -> None:
        start = time.perf_counter()
        self.flush()
        self._last_pose.clear()
        self._last_X_WC = None
        rec = self._rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for body in self._bodies:
            for geometry in body.geometries:  # pose and shape in one row: one chunk
                rec.log(
                    geometry.entity, _transform3d(geometry.X_BG), geometry.archetype, static=True
                )
        if self._camera_info is not None:
            info = self._camera_info
            rec.log(
                self._camera_entity,
                rr.Pinhole(
                    image_from_camera=info.intrinsic_matrix(),
                    resolution=[info.width(), info.height()],
                    camera_xyz=rr.ViewCoordinates.RDF,
                    image_plane_distance=0.05,
                ),
                static=True,
            )
        self._set_time(context.get_time())
        self._log_bodies(context, initial=True)
        if self._camera_info is not None:
            self._log_camera(context)
        self.last_publish_seconds = time.perf_counter() - start

    def _on_publish_bodies(self, context: Context) -> None:
        start = time.perf_counter()
        self._set_time(context.get_time())
        self._log_bodies(context, initial=False)
        self.last_publish_seconds = time.perf_counter() - start
        self.publish_count += 1

    def _on_publish_camera(self, context: Context) -> None:
        self._set_time(context.get_time())
        self._log_camera(context)

    def _on_forced_publish(self, context: Context) -> None:
        self._on_publish_bodies(context)
        if self._camera_info is not None:
            self._log_camera(context)

    def _log_bodies(self, context: Context, *, initial: bool) -> None:
        poses = self._body_poses_port.Eval(context)
        tol = self._motion_tolerance
        rec = self._rec
        for body in self._bodies:
            if body.index == 0:  # the world body: identity, never logged
                continue
            X = poses[body.index]
            if body.welded:
                if initial:
                    rec.log(body.entity, _transform3d(X), static=True)
                continue
            M = X.GetAsMatrix34()
            last = self._last_pose.get(body.index)
            if last is not None and np.max(np.abs(M - last)) <= tol:
                continue
            self._last_pose[body.index] = M
            q = X.rotation().ToQuaternion()
            columns = self._pending.setdefault(body.index, _PoseColumns([], [], []))
            columns.times.append(self._sim_time)
            columns.translations.append(X.translation())
            columns.quaternions.append(np.array([q.x(), q.y(), q.z(), q.w()]))
            if len(columns.times) >= POSE_ROWS_PER_CHUNK:
                self._send_poses(body.index)

    def _log_camera(self, context: Context) -> None:
        rec = self._rec
        if self._X_WC_port is not None and self._X_WC_port.HasValue(context):
            X_WC = self._X_WC_port.Eval(context)
            M = X_WC.GetAsMatrix34()
            if self._last_X_WC is None or np.max(np.abs(M - self._last_X_WC)) > (
                self._motion_tolerance
            ):
                self._last_X_WC = M
                rec.log(self._camera_entity, _transform3d(X_WC))
        if self._depth_port is not None and self._depth_port.HasValue(context):
            image = self._depth_port.Eval(context)
            depth = np.array(image.data, dtype=np.float32, copy=True).reshape(
                image.height(), image.width()
            )
            depth[~np.isfinite(depth)] = 0.0
            rec.log(f"{self._camera_entity}/depth", rr.DepthImage(depth, meter=1.0))
        if self._cloud_port is not None and self._cloud_port.HasValue(context):
            cloud = self._cloud_port.Eval(context)
            xyz = np.asarray(cloud.xyzs()).T if cloud.size() else np.zeros((0, 3))
            xyz = xyz[np.all(np.isfinite(xyz), axis=1)]
            rec.log(
                "world/cloud",
                rr.Points3D(xyz.astype(np.float32), colors=_height_colors(xyz[:, 2]), radii=0.002),
            )


# --------------------------------------------------------------------------------------------
# helpers for the set-up
# --------------------------------------------------------------------------------------------
def _geometry_entry(
    inspector: SceneGraphInspector,
    gid: GeometryId,
    role: Role,
    body_entity: str,
    used_names: set[str],
) -> _GeometryEntry | None:
    shape = inspector.GetShape(gid)
    props = inspector.GetProperties(gid, role)
    rgba = None
    if props is not None and props.HasProperty("phong", "diffuse"):
        rgba = np.asarray(props.GetProperty("phong", "diffuse").rgba, dtype=float)
    try:
        archetype = shape_to_archetype(shape, rgba)
    except (OSError, ValueError, RuntimeError) as err:
        _log.warning("RerunLogger: cannot draw geometry %s: %s", inspector.GetName(gid), err)
        return None
    if archetype is None:
        _log.warning(
            "RerunLogger: no Rerun archetype for %s (%s)",
            inspector.GetName(gid),
            type(shape).__name__,
        )
        return None
    name = inspector.GetName(gid).rsplit("::", 1)[-1]
    part = sanitize_entity_part(name)
    while part in used_names:
        part += "_"
    used_names.add(part)
    return _GeometryEntry(
        entity=f"{body_entity}/{part}",
        X_BG=inspector.GetPoseInFrame(gid),
        archetype=archetype,
    )
