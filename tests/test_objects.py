"""Objects of a pile: procedural rocks, household primitives, user meshes and their Drake bodies."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import (
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    ClippingRange,
    ColorRenderCamera,
    Convex,
    Cylinder,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    Mesh,
    ProximityProperties,
    RenderCameraCore,
    RenderEngineVtkParams,
    Role,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import CalcSpatialInertia, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor
from scipy.spatial import ConvexHull

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.station.household import make_regular_objects
from rockgrasp_drake.station.mesh_import import load_object_files
from rockgrasp_drake.station.objects import ObjectSpec, add_object_to_plant, obj_text
from rockgrasp_drake.station.rocks import make_rock, make_rocks, rock_from_seed

o3d = pytest.importorskip("open3d")


# ------------------------------------------------------------------------------------------
# Independent geometry helpers (plain numpy, not the module's own code)
# ------------------------------------------------------------------------------------------


def signed_volume_and_centroid(v: np.ndarray, f: np.ndarray) -> tuple[float, np.ndarray]:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    vol6 = np.einsum("ij,ij->i", a, np.cross(b, c))
    volume = vol6.sum() / 6.0
    centroid = (vol6[:, None] * (a + b + c)).sum(axis=0) / 24.0 / volume
    return float(volume), centroid


def assert_closed_and_consistent(f: np.ndarray) -> None:
    """Every directed edge appears once and its reverse once: closed, consistently wound."""
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    as_set = {tuple(e) for e in directed.tolist()}
    assert len(as_set) == len(directed), "a directed edge is used twice (inconsistent winding)"
    assert all((b, a) in as_set for a, b in as_set), "an edge has no opposite (mesh not closed)"


def rotational_inertia(M: SpatialInertia) -> np.ndarray:
    return M.CalcRotationalInertia().CopyToFullMatrix3()


# ------------------------------------------------------------------------------------------
# Rocks
# ------------------------------------------------------------------------------------------


def test_same_seed_gives_byte_identical_rocks() -> None:
    first = make_rocks(4, np.random.default_rng(11))
    second = make_rocks(4, np.random.default_rng(11))
    for a, b in zip(first, second, strict=True):
        assert a.name == b.name and a.source == b.source
        assert a.vertices.tobytes() == b.vertices.tobytes()
        assert a.faces.tobytes() == b.faces.tobytes()
        assert a.mass == b.mass and a.density == b.density and a.rgba == b.rgba
    # The recorded seed rebuilds the rock on its own.
    seed = int(first[2].source.split("seed=")[1].split(",")[0])
    again = rock_from_seed(seed, first[2].name)
    assert again.vertices.tobytes() == first[2].vertices.tobytes()


def test_different_seeds_give_different_rocks() -> None:
    a = make_rock(np.random.default_rng(1), "rock_00")
    b = make_rock(np.random.default_rng(2), "rock_00")
    assert a.source != b.source
    assert a.vertices.shape != b.vertices.shape or not np.allclose(a.vertices, b.vertices)
    # Successive rocks from one generator differ too.
    rocks = make_rocks(3, np.random.default_rng(1))
    assert [r.name for r in rocks] == ["rock_00", "rock_01", "rock_02"]
    assert len({r.vertices.tobytes() for r in rocks}) == 3


ROCKS = make_rocks(40, np.random.default_rng(2024))


def test_rock_sizes_and_materials() -> None:
    longest = []
    for rock in ROCKS:
        assert rock.kind == "rock"
        dims = np.array(rock.dimensions)
        np.testing.assert_allclose(dims, np.ptp(rock.vertices, axis=0), rtol=0, atol=1e-15)
        assert 0.05 <= dims.max() <= 0.12
        assert dims.argmax() == 0
        assert np.all(dims[1:] / dims[0] >= 0.5 - 1e-9) and np.all(dims[1:] / dims[0] <= 0.9 + 1e-9)
        assert 2200 <= rock.density <= 3000
        assert rock.friction == (0.6, 0.5)
        assert rock.source.startswith("generated(seed=")
        r, g, b, alpha = rock.rgba
        assert alpha == 1.0 and max(r, g, b) - min(r, g, b) < 0.35  # greys and browns
        longest.append(dims.max())
    assert max(longest) - min(longest) > 0.04  # the size actually varies over the range


def test_rock_mass_volume_com_and_orientation() -> None:
    for rock in ROCKS:
        hull = ConvexHull(rock.vertices)
        assert len(hull.vertices) == len(rock.vertices)  # the mesh is its own convex hull
        assert rock.mass == pytest.approx(hull.volume * rock.density, rel=1e-9)
        volume, centroid = signed_volume_and_centroid(rock.vertices, rock.faces)
        assert volume == pytest.approx(hull.volume, rel=1e-9)  # positive: faces point outwards
        assert np.linalg.norm(centroid) < 1e-9
        # Convex and the COM inside: every face normal points away from the origin.
        a, b, c = (rock.vertices[rock.faces[:, i]] for i in range(3))
        assert np.all(np.einsum("ij,ij->i", np.cross(b - a, c - a), a) > 0)
        assert_closed_and_consistent(rock.faces)
        M = rock.spatial_inertia()
        assert M.IsPhysicallyValid()
        assert M.get_mass() == pytest.approx(rock.mass, rel=1e-12)
        assert np.linalg.norm(M.get_com()) < 1e-9
        assert rock.bounding_radius() == pytest.approx(np.linalg.norm(rock.vertices, axis=1).max())
        assert rock.bounding_radius() <= 0.5 * np.linalg.norm(rock.dimensions) + 1e-12


def test_rocks_are_irregular() -> None:
    """Not ellipsoids: the hull deviates from the best-fitting ellipsoid by several percent."""
    deviations = []
    for rock in ROCKS[:10]:
        v = rock.vertices
        # Least-squares quadric through the vertices: x^T A x = 1.
        q = np.column_stack(
            [
                v[:, 0] ** 2,
                v[:, 1] ** 2,
                v[:, 2] ** 2,
                2 * v[:, 0] * v[:, 1],
                2 * v[:, 0] * v[:, 2],
                2 * v[:, 1] * v[:, 2],
            ]
        )
        coef, *_ = np.linalg.lstsq(q, np.ones(len(v)), rcond=None)
        deviations.append(np.abs(q @ coef - 1.0).max())
    assert np.median(deviations) > 0.1


def test_bad_generator_inputs() -> None:
    with pytest.raises(InputError, match="count"):
        make_rocks(-1, np.random.default_rng(0))
    with pytest.raises(InputError, match="rng"):
        make_rocks(2, 42)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="name"):
        make_rock(np.random.default_rng(0), "bad name/")
    assert make_rocks(0, np.random.default_rng(0)) == []


# ------------------------------------------------------------------------------------------
# Household boxes and cylinders
# ------------------------------------------------------------------------------------------

REGULAR = make_regular_objects(30, np.random.default_rng(5))


def test_regular_objects_ranges() -> None:
    kinds = {obj.kind for obj in REGULAR}
    assert kinds == {"box", "cylinder"}
    assert [obj.name for obj in REGULAR[:2]] == ["object_00", "object_01"]
    for obj in REGULAR:
        assert 0.05 - 1e-12 <= obj.mass <= 0.6 + 1e-12
        assert 150 <= obj.density <= 800
        assert obj.mass == pytest.approx(obj.density * obj.volume(), rel=1e-12)
        assert obj.friction == (0.5, 0.4)
        assert_closed_and_consistent(obj.faces)
        if obj.kind == "box":
            assert all(0.04 <= d <= 0.12 for d in obj.dimensions)
        else:
            radius, length = obj.dimensions
            assert 0.025 <= radius <= 0.045 and 0.06 <= length <= 0.14
    again = make_regular_objects(30, np.random.default_rng(5))
    for a, b in zip(REGULAR, again, strict=True):
        assert a.vertices.tobytes() == b.vertices.tobytes() and a.rgba == b.rgba


def test_box_inertia_is_the_closed_form() -> None:
    box = next(obj for obj in REGULAR if obj.kind == "box")
    lx, ly, lz = box.dimensions
    m = box.density * lx * ly * lz
    expected = m / 12.0 * np.diag([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2])
    M = box.spatial_inertia()
    assert M.get_mass() == pytest.approx(m, rel=1e-12)
    np.testing.assert_allclose(rotational_inertia(M), expected, rtol=1e-12, atol=1e-15)
    # The box's mesh encloses exactly the box and has the same inertia.
    volume, centroid = signed_volume_and_centroid(box.vertices, box.faces)
    assert volume == pytest.approx(lx * ly * lz, rel=1e-12)
    assert np.linalg.norm(centroid) < 1e-12
    mesh_M = CalcSpatialInertia(Box(lx, ly, lz), box.density)
    np.testing.assert_allclose(rotational_inertia(mesh_M), expected, rtol=1e-12, atol=1e-15)


def test_cylinder_inertia_within_tessellation_error() -> None:
    cyl = next(obj for obj in REGULAR if obj.kind == "cylinder")
    r, length = cyl.dimensions
    m = cyl.density * math.pi * r**2 * length
    ixx = m * (3 * r**2 + length**2) / 12.0
    expected = np.diag([ixx, ixx, m * r**2 / 2.0])
    M = cyl.spatial_inertia()
    np.testing.assert_allclose(rotational_inertia(M), expected, rtol=1e-12, atol=1e-15)
    # Its tessellated mesh (the renderer-independent one) agrees to tessellation error.
    from pydrake.geometry import SurfaceTriangle, TriangleSurfaceMesh

    tri = TriangleSurfaceMesh(
        [SurfaceTriangle(*map(int, f)) for f in cyl.faces], list(cyl.vertices)
    )
    mesh_M = CalcSpatialInertia(tri, cyl.density)
    assert mesh_M.get_mass() == pytest.approx(m, rel=0.01)
    assert mesh_M.get_mass() < m  # an inscribed polygon
    np.testing.assert_allclose(rotational_inertia(mesh_M), expected, rtol=0.01, atol=1e-9)
    assert cyl.bounding_radius() == pytest.approx(math.hypot(r, length / 2), rel=1e-12)


# ------------------------------------------------------------------------------------------
# User meshes
# ------------------------------------------------------------------------------------------


def _write(mesh: object, path: Path) -> Path:
    mesh.compute_vertex_normals()
    assert o3d.io.write_triangle_mesh(str(path), mesh)
    return path


# ------------------------------------------------------------------------------------------
# OBJ text
# ------------------------------------------------------------------------------------------


def _parse_obj(text: str) -> tuple[np.ndarray, np.ndarray, list[list[tuple[int, int]]]]:
    v, n, f = [], [], []
    for line in text.splitlines():
        head, *rest = line.split() or [""]
        if head == "v":
            v.append([float(x) for x in rest])
        elif head == "vn":
            n.append([float(x) for x in rest])
        elif head == "f":
            f.append([tuple(int(i) for i in corner.split("//")) for corner in rest])
    return np.array(v), np.array(n), f


@pytest.mark.parametrize("crease", [None, 0.0, 30.0])
def test_obj_text_has_outward_unit_normals(crease: float | None) -> None:
    rock = ROCKS[0]
    v, n, f = _parse_obj(obj_text(rock.vertices, rock.faces, crease_angle_deg=crease))
    assert len(v) == len(n) >= len(rock.vertices)
    assert len(f) == len(rock.faces)
    assert all(a == b for face in f for a, b in face)  # f a//a b//b c//c
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    assert np.all(np.einsum("ij,ij->i", n, v) > 0)  # convex, COM inside: normals point out
    faces = np.array([[a for a, _ in face] for face in f]) - 1
    volume, _ = signed_volume_and_centroid(v, faces)
    assert volume == pytest.approx(rock.volume(), rel=1e-6)
    if crease == 0.0:
        assert len(v) == 3 * len(rock.faces)  # flat shading: one vertex per corner


# ------------------------------------------------------------------------------------------
# Into a MultibodyPlant
# ------------------------------------------------------------------------------------------


def _plant_with_ground(builder: DiagramBuilder) -> tuple[MultibodyPlant, object]:
    config = MultibodyPlantConfig(
        time_step=0.002,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    ground = plant.AddRigidBody(
        "ground",
        plant.AddModelInstance("ground"),
        SpatialInertia.SolidBoxWithMass(10.0, 1.0, 1.0, 0.1),
    )
    plant.WeldFrames(plant.world_frame(), ground.body_frame(), RigidTransform([0, 0, -0.05]))
    props = ProximityProperties()
    AddRigidHydroelasticProperties(0.05, props)
    AddContactMaterial(props, friction=CoulombFriction(0.5, 0.5))
    plant.RegisterCollisionGeometry(ground, RigidTransform(), Box(1.0, 1.0, 0.1), "ground", props)
    return plant, scene_graph


def test_dropped_rock_comes_to_rest_on_the_ground() -> None:
    rock = make_rocks(1, np.random.default_rng(0))[0]
    builder = DiagramBuilder()
    plant, _ = _plant_with_ground(builder)
    body = add_object_to_plant(plant, rock)
    plant.Finalize()
    simulator = Simulator(builder.Build())
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    R = RollPitchYaw(0.3, 0.2, 0.1).ToRotationMatrix()
    lowest = (rock.vertices @ R.matrix().T)[:, 2].min()
    plant.SetFreeBodyPose(context, body, RigidTransform(R, [0.0, 0.0, 0.05 - lowest]))
    simulator.AdvanceTo(0.1)
    V = body.EvalSpatialVelocityInWorld(context)
    assert V.translational()[2] < -0.5  # it is falling (from 5 cm, ~1 m/s at impact)
    simulator.AdvanceTo(1.5)
    V = body.EvalSpatialVelocityInWorld(context)
    X = body.EvalPoseInWorld(context)
    assert np.linalg.norm(V.translational()) < 0.005
    assert np.linalg.norm(V.rotational()) < 0.1
    world_vertices = rock.vertices @ X.rotation().matrix().T + X.translation()
    assert abs(world_vertices[:, 2].min()) < 0.002  # resting on (slightly in) the ground top
    assert np.linalg.norm(X.translation()[:2]) < 0.05


def test_geometry_roles_and_shapes() -> None:
    builder = DiagramBuilder()
    plant, scene_graph = _plant_with_ground(builder)
    rock = ROCKS[3]
    box = next(obj for obj in REGULAR if obj.kind == "box")
    cyl = next(obj for obj in REGULAR if obj.kind == "cylinder")
    bodies = [
        add_object_to_plant(plant, spec, hydroelastic_modulus=2e7) for spec in (rock, box, cyl)
    ]
    with pytest.raises(InputError, match="unique"):
        add_object_to_plant(plant, rock)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    for spec, body, collision_type in zip(
        (rock, box, cyl), bodies, (Convex, Box, Cylinder), strict=True
    ):
        assert body.name() == spec.name
        assert plant.GetModelInstanceName(body.model_instance()) == spec.name
        assert body.is_floating_base_body()  # a free body
        assert body.default_mass() == pytest.approx(spec.mass, rel=1e-9)
        frame = plant.GetBodyFrameIdOrThrow(body.index())
        (visual,) = inspector.GetGeometries(frame, Role.kPerception)
        assert inspector.GetIllustrationProperties(visual) is not None
        assert isinstance(
            inspector.GetShape(visual), Mesh if spec.kind == "rock" else collision_type
        )
        (collision,) = inspector.GetGeometries(frame, Role.kProximity)
        assert isinstance(inspector.GetShape(collision), collision_type)
        props = inspector.GetProximityProperties(collision)
        assert props.GetProperty("hydroelastic", "hydroelastic_modulus") == 2e7
        friction = props.GetProperty("material", "coulomb_friction")
        assert (friction.static_friction(), friction.dynamic_friction()) == spec.friction
        diffuse = inspector.GetPerceptionProperties(visual).GetProperty("phong", "diffuse")
        np.testing.assert_allclose(diffuse.rgba, spec.rgba)


def test_refuses_a_plant_without_scene_graph() -> None:
    plant = MultibodyPlant(0.002)
    with pytest.raises(InputError, match="SceneGraph"):
        add_object_to_plant(plant, ROCKS[0])
    assert plant.num_model_instances() == 2  # nothing was added


def _top_of_hull_at_origin(spec: ObjectSpec, X: RigidTransform) -> float:
    """Height of the convex body's top surface above (x, y) = X's origin, along world z."""
    hull = ConvexHull(spec.vertices @ X.rotation().matrix().T + X.translation())
    n, d = hull.equations[:, :3], hull.equations[:, 3]
    p0 = np.array([X.translation()[0], X.translation()[1], 0.0])
    up = n[:, 2] > 1e-9
    return float(np.min(-(d[up] + n[up] @ p0) / n[up, 2]))


@pytest.mark.parametrize("renderer_first", [True, False])
def test_depth_camera_sees_the_objects(tmp_path: Path, renderer_first: bool) -> None:
    _write(o3d.geometry.TriangleMesh.create_box(0.05, 0.04, 0.03), tmp_path / "brick.stl")
    (brick,) = load_object_files(tmp_path)
    rock = ROCKS[5]
    cyl = next(obj for obj in REGULAR if obj.kind == "cylinder")
    specs = [rock, brick, cyl]
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.002), builder)
    if renderer_first:
        scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    bodies = [add_object_to_plant(plant, spec) for spec in specs]
    if not renderer_first:
        scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    plant.Finalize()
    # Principal point on the centre pixel (odd sizes); a narrow view keeps pixels ~1 mm wide.
    core = RenderCameraCore(
        "vtk", CameraInfo(129, 97, math.pi / 18), ClippingRange(0.05, 2.0), RigidTransform()
    )
    height = 0.5
    xs = (-0.12, 0.0, 0.12)
    sensors = []
    for x in xs:
        X_WC = RigidTransform(RollPitchYaw(math.pi, 0.0, 0.0), [x, 0.0, height])  # looking down
        sensor = builder.AddSystem(
            RgbdSensor(
                parent_id=scene_graph.world_frame_id(),
                X_PB=X_WC,
                color_camera=ColorRenderCamera(core, False),
                depth_camera=DepthRenderCamera(core, DepthRange(0.05, 2.0)),
            )
        )
        builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
        sensors.append(sensor)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    poses = [RigidTransform(RollPitchYaw(0.4, -0.3, 0.7), [x, 0.0, 0.0]) for x in xs]
    for body, X in zip(bodies, poses, strict=True):
        plant.SetFreeBodyPose(plant_context, body, X)
    for spec, X, sensor in zip(specs, poses, sensors, strict=True):
        depth = sensor.depth_image_32F_output_port().Eval(sensor.GetMyContextFromRoot(context))
        centre = float(depth.data[48, 64, 0])
        if spec.kind == "cylinder":
            # On the vertical through the centre: |z a_z| <= L/2 and |z| sqrt(1 - a_z²) <= r.
            radius, length = spec.dimensions
            a_z = abs(X.rotation().matrix()[2, 2])
            top = min(length / 2 / a_z, radius / math.sqrt(1.0 - a_z**2))
        else:
            top = _top_of_hull_at_origin(spec, X)
        assert centre == pytest.approx(height - top, abs=1e-3)
        colour = sensor.color_image_output_port().Eval(sensor.GetMyContextFromRoot(context))
        background = np.array(RenderEngineVtkParams().default_clear_color)
        assert np.abs(colour.data[48, 64, :3] / 255.0 - background).max() > 0.1


def test_coarse_hull_lies_inside_the_full_one_with_at_most_k_corners() -> None:
    """A coarser collision hull: at most K corners, every one on or inside the full hull, most
    of its volume kept; a hull with K corners or fewer (a cube) is returned as it is."""
    from rockgrasp_drake.station.mesh_geometry import coarse_hull, convex_hull

    for seed in range(6):
        rock = rock_from_seed(seed, "r")
        full = ConvexHull(rock.vertices)
        for k in (16, 64, 96):
            corners = coarse_hull(rock.vertices, rock.faces, k)
            assert 4 <= len(corners) <= k < len(rock.vertices)
            outside = corners @ full.equations[:, :3].T + full.equations[:, 3]
            assert outside.max() < 1e-9  # on or inside every face plane of the full hull
            assert ConvexHull(corners).volume > {16: 0.6, 64: 0.9, 96: 0.97}[k] * full.volume
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    vertices, faces = convex_hull(cube)
    np.testing.assert_array_equal(coarse_hull(vertices, faces, 8), vertices)


def test_collision_hulls_are_coarse_only_when_asked() -> None:
    from rockgrasp_drake.station.objects import drake_shapes

    rock = rock_from_seed(3, "r")
    _, (full,) = drake_shapes(rock)
    _, (coarse,) = drake_shapes(rock, max_vertices=32)
    assert full.GetConvexHull().num_vertices() == len(rock.vertices)
    assert coarse.GetConvexHull().num_vertices() <= 32
