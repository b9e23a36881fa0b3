"""A Drake system that records a MultibodyPlant scene (and optionally a depth camera) to Rerun.

Entity layout (all under ``world``, which is logged as right-handed Z-up)::

    world/bodies/<instance>/<body>                 Transform3D X_WB (time-varying on "sim_time";
                                                   static for bodies welded to the world)
    world/bodies/<instance>/<body>/<geometry>      static Transform3D X_BG + shape archetype
    world/camera/<name>                            Transform3D X_WC + static Pinhole (RDF)
    world/camera/<name>/depth                      DepthImage (metres; 0 = no return)
    world/cloud                                    Points3D (finite points, coloured by height)

How names become entity paths is :mod:`.rerun_bodies`'s; how shapes are drawn,
:mod:`.rerun_shapes`'s; the camera's archetypes, :mod:`.rerun_camera`'s.

The system keeps Python-side caches (the last logged pose per body); use one logger per
simulation, i.e. per context. The caches are reset by each initialization event.

Moving bodies' poses are kept per body and sent as columns (:mod:`.rerun_poses`: one chunk of up
to :data:`POSE_ROWS_PER_CHUNK` rows per body), not one ``log`` call each. :meth:`RerunLogger.flush`
sends what is kept; :func:`~rockgrasp_drake.core.recording.close_recording` calls it for a logger
on a stream from :func:`~rockgrasp_drake.core.recording.open_recording`.

An exception that escapes one of its events is the logger's own
:class:`~rockgrasp_drake.core.errors.SystemFault` ("the Rerun logger"), not a physics fault.
"""

from __future__ import annotations

import time

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from pydrake.common.value import Value
from pydrake.geometry import Role, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.perception import PointCloud
from pydrake.systems.framework import Context, InputPort, LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F

from rockgrasp_drake.core.errors import FaultGuard, SystemFault
from rockgrasp_drake.core.recording import on_close
from rockgrasp_drake.systems.rerun_bodies import (
    body_entity_path,
    collect_bodies,
    sanitize_entity_part,
)
from rockgrasp_drake.systems.rerun_camera import cloud_points, depth_image, pinhole
from rockgrasp_drake.systems.rerun_poses import POSE_ROWS_PER_CHUNK, PoseColumnBuffer, transform3d
from rockgrasp_drake.systems.rerun_shapes import (
    mesh_vertices_triangles,
    parse_obj,
    shape_to_archetype,
)

__all__ = [
    "POSE_ROWS_PER_CHUNK",
    "RerunLogger",
    "body_entity_path",
    "mesh_vertices_triangles",
    "parse_obj",
    "sanitize_entity_part",
    "shape_to_archetype",
]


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
        self._camera_info = camera_info
        self._camera_name = sanitize_entity_part(camera_name)
        self._camera_entity = f"world/camera/{self._camera_name}"
        self._motion_tolerance = float(motion_tolerance)
        self._bodies = collect_bodies(plant, scene_graph.model_inspector(), role)
        self._last_pose: dict[int, np.ndarray] = {}
        self._pending = PoseColumnBuffer(recording)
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

        self._guard = guard = FaultGuard("the Rerun logger")
        self.DeclareInitializationPublishEvent(guard.wrap(self._on_initialize))
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, guard.wrap(self._on_publish_bodies))
        self.DeclareForcedPublishEvent(guard.wrap(self._on_forced_publish))
        if camera_info is not None:
            period = publish_period if camera_period is None else float(camera_period)
            if period <= 0:
                raise ValueError(f"camera_period must be > 0, got {period}")
            self.DeclarePeriodicPublishEvent(period, 0.0, guard.wrap(self._on_publish_camera))
        if send_blueprint:
            recording.send_blueprint(self.make_blueprint())
        on_close(recording, self.flush)

    # ---------------------------------------------------------------- blueprint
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
    def fault(self) -> SystemFault | None:
        """The first fault raised out of this system's events (None while all is well)."""
        return self._guard.fault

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
        self._pending.flush()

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
                    geometry.entity, transform3d(geometry.X_BG), geometry.archetype, static=True
                )
        if self._camera_info is not None:
            rec.log(self._camera_entity, pinhole(self._camera_info), static=True)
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
                    rec.log(body.entity, transform3d(X), static=True)
                continue
            M = X.GetAsMatrix34()
            last = self._last_pose.get(body.index)
            if last is not None and np.max(np.abs(M - last)) <= tol:
                continue
            self._last_pose[body.index] = M
            self._pending.add(body.entity, self._sim_time, X)

    def _log_camera(self, context: Context) -> None:
        rec = self._rec
        if self._X_WC_port is not None and self._X_WC_port.HasValue(context):
            X_WC = self._X_WC_port.Eval(context)
            M = X_WC.GetAsMatrix34()
            if self._last_X_WC is None or np.max(np.abs(M - self._last_X_WC)) > (
                self._motion_tolerance
            ):
                self._last_X_WC = M
                rec.log(self._camera_entity, transform3d(X_WC))
        if self._depth_port is not None and self._depth_port.HasValue(context):
            rec.log(f"{self._camera_entity}/depth", depth_image(self._depth_port.Eval(context)))
        if self._cloud_port is not None and self._cloud_port.HasValue(context):
            rec.log("world/cloud", cloud_points(self._cloud_port.Eval(context)))
