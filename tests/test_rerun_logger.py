"""RerunLogger and recording helpers on a real Drake diagram, checked by reading the .rrd back."""

from __future__ import annotations

import time

import numpy as np
import pytest
import rerun as rr
from pydrake.common import MemoryFile
from pydrake.common.schema import Transform
from pydrake.geometry import (
    Box,
    Capsule,
    Convex,
    Cylinder,
    Ellipsoid,
    HalfSpace,
    InMemoryMesh,
    Mesh,
    RenderEngineVtkParams,
    Sphere,
)
from pydrake.lcm import DrakeLcm
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import SpatialInertia
from pydrake.perception import BaseField, DepthImageToPointCloud
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.sensors import ApplyCameraConfig, CameraConfig

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.recording import (
    RecordingVerifyError,
    close_recording,
    entity_paths,
    open_recording,
    partial_path,
    read_transform_track,
    recording,
    recording_id_for_seed,
    verify_recording,
)
from rockgrasp_drake.systems.rerun_logger import (
    RerunLogger,
    parse_obj,
    sanitize_entity_part,
    shape_to_archetype,
)

# A tetrahedron with normals (the VTK renderer needs `vn`).
TET_OBJ = """# tetrahedron
v 0 0 0
v 0.1 0 0
v 0 0.1 0
v 0 0 0.1
vn 0 0 -1
vn 0 -1 0
vn -1 0 0
vn 0.577 0.577 0.577
f 1//1 3//1 2//1
f 1//2 2//2 4//2
f 1//3 4//3 3//3
f 2//4 3//4 4//4
"""

INSTANCE = "scene"
BOX_ENTITY = f"world/bodies/{INSTANCE}/falling_box"
TABLE_ENTITY = f"world/bodies/{INSTANCE}/table"
ROCK_ENTITY = f"world/bodies/{INSTANCE}/rock"
BALL_ENTITY = f"world/bodies/{INSTANCE}/ball"


@pytest.fixture(scope="module")
def rerun_env(tmp_path_factory):
    """No analytics, and any Rerun/VTK config under tmp."""
    home = tmp_path_factory.mktemp("home")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RERUN_ANALYTICS", "0")
        mp.setenv("XDG_CONFIG_HOME", str(home / "config"))
        mp.setenv("XDG_DATA_HOME", str(home / "data"))
        mp.setenv("XDG_CACHE_HOME", str(home / "cache"))
        yield home


def _in_memory_mesh() -> Mesh:
    m = InMemoryMesh()
    m.mesh_file = MemoryFile(TET_OBJ, ".obj", "tet")
    return Mesh(m)


def _build_and_simulate(path, duration=0.5, publish_period=0.05):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.002, discrete_contact_approximation="sap"), builder
    )
    inst = plant.AddModelInstance(INSTANCE)
    friction = CoulombFriction(0.6, 0.6)

    table = plant.AddRigidBody("table", inst, SpatialInertia.SolidBoxWithMass(10, 1, 1, 0.1))
    plant.WeldFrames(plant.world_frame(), table.body_frame(), RigidTransform([0, 0, -0.05]))
    plant.RegisterVisualGeometry(table, RigidTransform(), Box(1, 1, 0.1), "top", [0.5, 0.4, 0.3, 1])
    plant.RegisterCollisionGeometry(table, RigidTransform(), Box(1, 1, 0.1), "top", friction)

    box = plant.AddRigidBody(
        "falling_box", inst, SpatialInertia.SolidBoxWithMass(0.5, 0.1, 0.1, 0.1)
    )
    plant.RegisterVisualGeometry(box, RigidTransform(), Box(0.1, 0.1, 0.1), "vis", [1, 0, 0, 1])
    plant.RegisterCollisionGeometry(box, RigidTransform(), Box(0.1, 0.1, 0.1), "col", friction)

    rock = plant.AddRigidBody("rock", inst, SpatialInertia.SolidSphereWithMass(0.2, 0.05))
    plant.RegisterVisualGeometry(
        rock, RigidTransform([0.01, 0, 0]), _in_memory_mesh(), "vis", [0.3, 0.3, 0.3, 1]
    )
    plant.RegisterCollisionGeometry(rock, RigidTransform(), Sphere(0.05), "col", friction)

    ball = plant.AddRigidBody("ball", inst, SpatialInertia.SolidSphereWithMass(0.1, 0.03))
    plant.RegisterVisualGeometry(ball, RigidTransform(), Sphere(0.03), "vis", [0, 0, 1, 1])
    plant.RegisterCollisionGeometry(ball, RigidTransform(), Sphere(0.03), "col", friction)
    plant.Finalize()
    plant.SetDefaultFloatingBaseBodyPose(box, RigidTransform([0.0, 0.0, 0.8]))
    plant.SetDefaultFloatingBaseBodyPose(rock, RigidTransform([0.2, 0.0, 0.06]))
    plant.SetDefaultFloatingBaseBodyPose(ball, RigidTransform([-0.2, 0.1, 0.4]))

    config = CameraConfig()
    config.name = "tof"
    config.width, config.height = 176, 144
    config.rgb, config.depth = False, True
    config.renderer_name = "vtk"
    config.renderer_class = RenderEngineVtkParams()
    config.fps = 1.0 / publish_period
    # 1.5 m above the table, looking straight down (camera +z forward = world -z).
    config.X_PB = Transform(RigidTransform(RollPitchYaw(np.pi, 0, 0), [0, 0, 1.5]))
    ApplyCameraConfig(config=config, builder=builder, lcm=DrakeLcm("memq://"))
    sensor = builder.GetSubsystemByName("rgbd_sensor_tof")
    camera_info = sensor.default_depth_render_camera().core().intrinsics()
    to_cloud = builder.AddSystem(
        DepthImageToPointCloud(camera_info=camera_info, fields=BaseField.kXYZs)
    )
    builder.Connect(sensor.depth_image_32F_output_port(), to_cloud.depth_image_input_port())
    builder.Connect(sensor.body_pose_in_world_output_port(), to_cloud.camera_pose_input_port())

    rec = open_recording(path, recording_id=recording_id_for_seed(1))
    logger = builder.AddSystem(
        RerunLogger(plant, scene_graph, rec, publish_period=publish_period, camera_info=camera_info)
    )
    builder.Connect(plant.get_body_poses_output_port(), logger.GetInputPort("body_poses"))
    builder.Connect(sensor.depth_image_32F_output_port(), logger.GetInputPort("depth_image"))
    builder.Connect(sensor.body_pose_in_world_output_port(), logger.GetInputPort("X_WC"))
    builder.Connect(to_cloud.point_cloud_output_port(), logger.GetInputPort("point_cloud"))
    diagram = builder.Build()

    simulator = Simulator(diagram)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    rock.Lock(plant_context)  # a body that never moves: logged once, at t = 0
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    X_WBox = plant.EvalBodyPoseInWorld(plant_context, box)
    partial_existed = partial_path(path).exists()
    close_recording(rec, path)
    return {
        "X_WBox": X_WBox,
        "partial_existed": partial_existed,
        "logger": logger,
        "path": path,
    }


@pytest.fixture(scope="module")
def simulated(rerun_env, tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "sub" / "scene.rrd"
    return _build_and_simulate(path)


def test_recording_verifies_and_partial_is_gone(simulated):
    path = simulated["path"]
    assert simulated["partial_existed"], "the recording must stream to the .partial file"
    assert path.is_file()
    assert not partial_path(path).exists()
    verify_recording(path)
    reader = rr.chunk.RrdReader(path)
    assert [r.recording_id for r in reader.recordings()] == [recording_id_for_seed(1)]
    assert reader.blueprints(), "the logger sends a blueprint"


def test_entity_paths_cover_bodies_camera_and_cloud(simulated):
    paths = entity_paths(simulated["path"])
    expected = {
        BOX_ENTITY,
        TABLE_ENTITY,
        ROCK_ENTITY,
        BALL_ENTITY,
        f"{BOX_ENTITY}/vis",
        f"{ROCK_ENTITY}/vis",
        "world/camera/tof",
        "world/camera/tof/depth",
        "world/cloud",
    }
    assert expected <= paths, expected - paths
    # Illustration role only: collision geometry is not drawn.
    assert f"{BOX_ENTITY}/col" not in paths
    assert not any(p.startswith("world/bodies/WorldModelInstance") for p in paths)


def test_falling_box_track_matches_plant(simulated):
    times, translations = read_transform_track(simulated["path"], BOX_ENTITY)
    assert len(times) >= 8, times
    assert np.all(np.diff(times) > 0)
    assert times[0] == pytest.approx(0.0)
    assert times[-1] == pytest.approx(0.5, abs=1e-9)
    z = translations[:, 2]
    assert z[0] == pytest.approx(0.8, abs=1e-6)
    # Free fall for the first ~0.3 s: strictly decreasing while airborne.
    airborne = times <= 0.3
    assert np.all(np.diff(z[airborne]) < 0), z
    assert z[-1] < z[0] - 0.5
    X = simulated["X_WBox"]
    np.testing.assert_allclose(translations[-1], X.translation(), atol=1e-5)
    _, quats = read_transform_track(
        simulated["path"], BOX_ENTITY, component="Transform3D:quaternion"
    )
    q = X.rotation().ToQuaternion()
    q_xyzw = np.array([q.x(), q.y(), q.z(), q.w()])
    assert abs(float(np.dot(quats[-1], q_xyzw))) == pytest.approx(1.0, abs=1e-5)


def test_welded_table_logged_once_as_static(simulated):
    times, _ = read_transform_track(simulated["path"], TABLE_ENTITY)
    assert len(times) == 0  # no temporal rows ...
    chunks = rr.chunk.RrdReader(simulated["path"]).stream().filter(content=TABLE_ENTITY).to_chunks()
    static = [c for c in chunks if c.is_static]
    assert static, "... but a static Transform3D"
    batch = static[0].to_record_batch()
    translation = batch.column("Transform3D:translation").to_pylist()[-1][0]
    np.testing.assert_allclose(translation, [0, 0, -0.05], atol=1e-6)


def test_unmoving_body_not_relogged(simulated):
    rock_times, rock_xyz = read_transform_track(simulated["path"], ROCK_ENTITY)
    np.testing.assert_allclose(rock_times, [0.0])
    np.testing.assert_allclose(rock_xyz[0], [0.2, 0.0, 0.06], atol=1e-6)
    ball_times, ball_xyz = read_transform_track(simulated["path"], BALL_ENTITY)
    box_times, _ = read_transform_track(simulated["path"], BOX_ENTITY)
    assert len(box_times) == 11  # t = 0, 0.05, ..., 0.5: the box moves at every publish
    assert len(ball_times) >= 6 and ball_xyz[-1, 2] < 0.1


def test_depth_and_cloud_content(simulated):
    chunks = rr.chunk.RrdReader(simulated["path"]).stream().to_chunks()
    depth_rows = 0
    cloud_sizes = []
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if (
            chunk.entity_path == "/world/camera/tof/depth"
            and "DepthImage:buffer" in batch.schema.names
        ):
            depth_rows += chunk.num_rows
            fmt = batch.column("DepthImage:format").to_pylist()[-1][0]
            assert (fmt["width"], fmt["height"]) == (176, 144)
        if chunk.entity_path == "/world/cloud" and "Points3D:positions" in batch.schema.names:
            for cell in batch.column("Points3D:positions").to_pylist():
                pts = np.asarray(cell, dtype=float)
                cloud_sizes.append(len(pts))
                assert np.all(np.isfinite(pts))
                # Everything the camera sees is on or above the table top (z = 0), in world.
                assert pts[:, 2].min() > -0.01
        if (
            chunk.entity_path == "/world/camera/tof"
            and "Pinhole:image_from_camera" in batch.schema.names
        ):
            assert chunk.is_static
    assert depth_rows >= 10
    assert cloud_sizes and min(cloud_sizes) > 1000


def test_unwritable_path_raises_input_error(rerun_env, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    bad = blocker / "run.rrd"
    with pytest.raises(InputError, match=r"run\.rrd"):
        open_recording(bad)
    with pytest.raises(InputError):
        open_recording(tmp_path)  # a directory
    assert list(tmp_path.iterdir()) == [blocker]


def test_context_manager_keeps_partial_on_error(rerun_env, tmp_path):
    path = tmp_path / "x.rrd"
    with pytest.raises(RuntimeError, match="boom"), recording(path) as rec:
        rec.log("world/p", rr.Points3D([[0, 0, 0]]))
        raise RuntimeError("boom")
    assert not path.exists()
    assert partial_path(path).exists()
    with recording(path, recording_id=recording_id_for_seed(3), wall_clock=False) as rec:
        rec.set_time("sim_time", duration=0.25)
        rec.log("world/p", rr.Points3D([[0, 0, 1]]))
    assert path.exists() and not partial_path(path).exists()
    assert entity_paths(path) == {"world/p"}
    (store,) = rr.chunk.RrdReader(path).recordings()
    assert store.recording_id == recording_id_for_seed(3)
    for chunk in rr.chunk.RrdReader(path).stream().to_chunks():
        assert "log_time" not in chunk.timeline_names


def test_recording_id_for_seed_is_deterministic():
    assert recording_id_for_seed(7) == recording_id_for_seed(7)
    assert recording_id_for_seed(7) != recording_id_for_seed(8)
    assert recording_id_for_seed(7) != recording_id_for_seed(7, "other_app")


def _values(archetype, name):
    """All values of component ``name`` (e.g. "half_sizes") of an archetype, as a numpy array."""
    for described in archetype.as_component_batches():
        if described.component_descriptor().component.endswith(f":{name}"):
            return np.asarray(described.as_arrow_array().to_pylist(), dtype=float)
    raise KeyError(name)


def _component(archetype, name):
    """The first value of component ``name`` of an archetype."""
    return _values(archetype, name)[0]


def test_shape_to_archetype_sizes(tmp_path):
    box = shape_to_archetype(Box(0.2, 0.4, 0.6), [1, 0, 0, 1])
    assert isinstance(box, rr.Boxes3D)
    np.testing.assert_allclose(_component(box, "half_sizes"), [0.1, 0.2, 0.3], rtol=1e-6)
    assert _component(box, "colors") == 0xFF0000FF

    sphere = shape_to_archetype(Sphere(0.05))
    assert isinstance(sphere, rr.Ellipsoids3D)
    np.testing.assert_allclose(_component(sphere, "half_sizes"), [0.05] * 3, rtol=1e-6)
    ellipsoid = shape_to_archetype(Ellipsoid(0.1, 0.2, 0.3))
    np.testing.assert_allclose(_component(ellipsoid, "half_sizes"), [0.1, 0.2, 0.3], rtol=1e-6)

    cylinder = shape_to_archetype(Cylinder(0.05, 0.3))
    assert isinstance(cylinder, rr.Cylinders3D)
    assert _component(cylinder, "lengths") == pytest.approx(0.3)
    assert _component(cylinder, "radii") == pytest.approx(0.05)

    capsule = shape_to_archetype(Capsule(0.02, 0.1))
    assert isinstance(capsule, rr.Capsules3D)
    assert _component(capsule, "lengths") == pytest.approx(0.1)
    np.testing.assert_allclose(_component(capsule, "translations"), [0, 0, -0.05], atol=1e-7)

    # In-memory OBJ mesh, scaled.
    m = InMemoryMesh()
    m.mesh_file = MemoryFile(TET_OBJ, ".obj", "tet")
    mesh = shape_to_archetype(Mesh(m, 2.0))
    assert isinstance(mesh, rr.Mesh3D)
    positions = _values(mesh, "vertex_positions")
    np.testing.assert_allclose(np.max(positions, axis=0), [0.2, 0.2, 0.2], rtol=1e-6)
    # File-backed OBJ as a Convex: its hull (4 triangles for a tetrahedron).
    obj = tmp_path / "tet.obj"
    obj.write_text(TET_OBJ)
    hull = shape_to_archetype(Convex(str(obj)))
    triangles = _values(hull, "triangle_indices")
    assert len(triangles) == 4
    assert isinstance(shape_to_archetype(HalfSpace()), rr.Mesh3D)


def test_parse_obj_polygons_and_negative_indices():
    v, t = parse_obj("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4/1/1 -3/2/1 -2/3/1 -1/4/1\n")
    assert v.shape == (4, 3)
    np.testing.assert_array_equal(t, [[0, 1, 2], [0, 2, 3]])
    with pytest.raises(ValueError):
        parse_obj("v 0 0 0\nf 1 2 3\n")


def test_sanitize_entity_part():
    assert sanitize_entity_part("wam::link 1") == "wam_link_1"
    assert sanitize_entity_part("left::hand", nested=True) == "left/hand"
    assert sanitize_entity_part("") == "_"


def test_log_points_and_text_use_current_sim_time(simulated, rerun_env, tmp_path):
    # A logger can be driven without a simulator: log at t = 0 via the helpers.
    del simulated
    path = tmp_path / "helpers.rrd"
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.002), builder)
    plant.Finalize()
    with recording(path) as rec:
        logger = RerunLogger(plant, scene_graph, rec)
        logger.log_points("world/debug/pts", np.zeros((3, 5)))
        logger.log_text("log/events", "hello", level="WARN")
    paths = entity_paths(path)
    assert {"world/debug/pts", "log/events"} <= paths
    for chunk in rr.chunk.RrdReader(path).stream().filter(content="/world/debug/pts").to_chunks():
        batch = chunk.to_record_batch()
        assert "sim_time" in batch.schema.names
        assert len(batch.column("Points3D:positions").to_pylist()[0]) == 5


def test_publish_cost_20_bodies(rerun_env, tmp_path):
    """Cost of one periodic publish for 20 moving free bodies (printed, loosely bounded)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.002), builder)
    bodies = []
    for i in range(20):
        b = plant.AddRigidBody(f"b{i}", SpatialInertia.SolidBoxWithMass(0.1, 0.05, 0.05, 0.05))
        plant.RegisterVisualGeometry(
            b, RigidTransform(), Box(0.05, 0.05, 0.05), f"g{i}", [1, 1, 1, 1]
        )
        bodies.append(b)
    plant.Finalize()
    path = tmp_path / "cost.rrd"
    rec = open_recording(path)
    logger = builder.AddSystem(RerunLogger(plant, scene_graph, rec, publish_period=0.01))
    builder.Connect(plant.get_body_poses_output_port(), logger.get_body_poses_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    logger_context = logger.GetMyContextFromRoot(context)
    diagram.ExecuteInitializationEvents(context)
    n = 100
    elapsed = 0.0
    for k in range(n):
        context.SetTime(0.01 * (k + 1))
        for i, b in enumerate(bodies):
            plant.SetFreeBodyPose(plant_context, b, RigidTransform([i, 0.0, 0.001 * k]))
        start = time.perf_counter()
        logger.ForcedPublish(logger_context)
        elapsed += time.perf_counter() - start
    close_recording(rec, path)
    per_publish = elapsed / n
    print(f"\nRerunLogger publish, 20 moving bodies: {per_publish * 1e3:.3f} ms")
    assert per_publish < 0.05
    times, _ = read_transform_track(path, "world/bodies/DefaultModelInstance/b3")
    assert len(times) == n + 1  # initialization + every forced publish


def test_verify_rejects_corrupt_file(rerun_env, tmp_path):
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"RRF2" + b"\x00garbage" * 50)
    with pytest.raises(RecordingVerifyError):
        verify_recording(bad)
    with pytest.raises(InputError):
        verify_recording(tmp_path / "missing.rrd")


class _RowByRowPoses(LeafSystem):
    """The RerunLogger's poses as they were logged before they were sent in columns: one
    ``log`` call per moved body and publish (the reference the columns must reproduce)."""

    def __init__(self, plant, logger: RerunLogger, rec, publish_period: float) -> None:
        super().__init__()
        self._plant = plant
        self._rec = rec
        self._entities = {
            int(plant.GetBodyByName(name.rsplit("::", 1)[-1]).index()): entity
            for name, entity in logger.body_entities().items()
        }
        welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
        self._moving = {i: e for i, e in self._entities.items() if i not in welded and i != 0}
        self._last: dict[int, np.ndarray] = {}
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self.DeclareInitializationPublishEvent(self._publish)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._publish)

    def _publish(self, context) -> None:
        self._rec.set_time("sim_time", duration=context.get_time())
        poses = self._poses.Eval(context)
        for index, entity in self._moving.items():
            M = poses[index].GetAsMatrix34()
            last = self._last.get(index)
            if last is not None and np.max(np.abs(M - last)) <= 1e-6:
                continue
            self._last[index] = M
            q = poses[index].rotation().ToQuaternion()
            self._rec.log(
                entity,
                rr.Transform3D(
                    translation=poses[index].translation(),
                    quaternion=rr.Quaternion(xyzw=[q.x(), q.y(), q.z(), q.w()]),
                ),
            )


def test_pose_columns_hold_what_row_by_row_logging_held(rerun_env, tmp_path):
    """Issue 19: the poses sent in columns are the rows the old one-log-per-pose code wrote,
    body by body (times, translations, quaternions), and no body entity is lost or added."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.002, discrete_contact_approximation="sap"), builder
    )
    ground = plant.AddRigidBody("ground", SpatialInertia.SolidBoxWithMass(10, 1, 1, 0.1))
    plant.WeldFrames(plant.world_frame(), ground.body_frame(), RigidTransform([0, 0, -0.05]))
    plant.RegisterVisualGeometry(ground, RigidTransform(), Box(1, 1, 0.1), "top", [1, 1, 1, 1])
    plant.RegisterCollisionGeometry(
        ground, RigidTransform(), Box(1, 1, 0.1), "top", CoulombFriction(0.6, 0.6)
    )
    boxes = []
    for i in range(3):
        b = plant.AddRigidBody(f"box{i}", SpatialInertia.SolidBoxWithMass(0.2, 0.1, 0.1, 0.1))
        plant.RegisterVisualGeometry(b, RigidTransform(), Box(0.1, 0.1, 0.1), "v", [1, 0, 0, 1])
        plant.RegisterCollisionGeometry(
            b, RigidTransform(), Box(0.1, 0.1, 0.1), "c", CoulombFriction(0.6, 0.6)
        )
        boxes.append(b)
    plant.Finalize()
    for i, b in enumerate(boxes):
        X = RigidTransform(RollPitchYaw(0.3 * i, 0.2, 0.1 * i), [0.2 * i, 0.0, 0.3 + 0.2 * i])
        plant.SetDefaultFloatingBaseBodyPose(b, X)
    columns_path, rows_path = tmp_path / "columns.rrd", tmp_path / "rows.rrd"
    columns_rec, rows_rec = open_recording(columns_path), open_recording(rows_path)
    logger = builder.AddSystem(
        RerunLogger(plant, scene_graph, columns_rec, publish_period=0.01, send_blueprint=False)
    )
    builder.Connect(plant.get_body_poses_output_port(), logger.get_body_poses_input_port())
    reference = builder.AddSystem(_RowByRowPoses(plant, logger, rows_rec, 0.01))
    builder.Connect(plant.get_body_poses_output_port(), reference.GetInputPort("body_poses"))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.6)  # falling, landing, tipping over and coming to rest
    close_recording(columns_rec, columns_path)
    close_recording(rows_rec, rows_path)

    columns_bodies = {p for p in entity_paths(columns_path) if p.count("/") == 3}
    rows_bodies = set(entity_paths(rows_path))
    assert rows_bodies == {f"world/bodies/DefaultModelInstance/box{i}" for i in range(3)}
    assert rows_bodies <= columns_bodies  # the welded ground is there too, static
    for entity in sorted(rows_bodies):
        for component in ("Transform3D:translation", "Transform3D:quaternion"):
            t_rows, v_rows = read_transform_track(rows_path, entity, component=component)
            t_cols, v_cols = read_transform_track(columns_path, entity, component=component)
            assert len(t_rows) > 30, entity
            np.testing.assert_array_equal(t_cols, t_rows)
            np.testing.assert_array_equal(v_cols, v_rows)
    temporal = [c for c in rr.chunk.RrdReader(columns_path).stream().to_chunks() if not c.is_static]
    assert len(temporal) == 3  # one chunk per moving body
