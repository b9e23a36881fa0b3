"""Objects as users have them: open, self-intersecting, concave, scaled meshes and URDF/SDF."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Convex, Mesh, Role
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from scipy.spatial import Delaunay
from test_objects import (
    _plant_with_ground,
    assert_closed_and_consistent,
    rotational_inertia,
    signed_volume_and_centroid,
)

from examples.mixed_meshes import lathe, write_mixed_meshes
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.station.mesh_import import MAX_TRIANGLES, load_object_files
from rockgrasp_drake.station.objects import add_object_to_plant

o3d = pytest.importorskip("open3d")


@pytest.fixture(autouse=True)
def _own_cache(tmp_path_factory, monkeypatch) -> None:
    """Decompositions go to a cache of this test run, not the user's."""
    monkeypatch.setenv("ROCKGRASP_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture(scope="module")
def mixed(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("mixed")
    write_mixed_meshes(folder)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("ROCKGRASP_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))
        specs = load_object_files(folder)
    return {"folder": folder, "specs": {s.name: s for s in specs}}


def _write(mesh, path: Path) -> Path:
    mesh.compute_vertex_normals()
    mesh.compute_triangle_normals()
    assert o3d.io.write_triangle_mesh(str(path), mesh)
    return path


def _inside_some_piece(spec, q) -> bool:
    return any(Delaunay(v).find_simplex(q) >= 0 for v, _ in spec.hulls)


@pytest.mark.slow
def test_closed_convex_meshes_are_their_own_hull(tmp_path: Path) -> None:
    radius, (a, b, c) = 0.04, (0.05, 0.03, 0.02)
    _write(o3d.geometry.TriangleMesh.create_sphere(radius, 40), tmp_path / "ball.obj")
    _write(o3d.geometry.TriangleMesh.create_box(a, b, c), tmp_path / "Brick 1.stl")
    (tmp_path / "notes.txt").write_text("not a mesh")
    brick, ball = load_object_files(tmp_path, density=2000.0)
    assert (brick.name, ball.name) == ("Brick_1", "ball")  # filename order, sanitised
    assert brick.source == str(tmp_path / "Brick 1.stl")
    assert len(brick.hulls) == len(ball.hulls) == 1
    assert brick.volume() == pytest.approx(a * b * c, rel=1e-5)
    assert brick.mass == pytest.approx(2000.0 * a * b * c, rel=1e-5)
    np.testing.assert_allclose(brick.vertices.max(axis=0), (a / 2, b / 2, c / 2), rtol=1e-5)
    exact = 4.0 / 3.0 * math.pi * radius**3
    assert ball.volume() == pytest.approx(exact, rel=0.01) and ball.volume() < exact
    i_sphere = 2.0 / 5.0 * ball.mass * radius**2
    np.testing.assert_allclose(
        np.diag(rotational_inertia(ball.spatial_inertia())), [i_sphere] * 3, rtol=0.02
    )
    for obj in (brick, ball):
        assert np.linalg.norm(signed_volume_and_centroid(*obj.solid())[1]) < 1e-9


@pytest.mark.slow
def test_very_fine_meshes_are_simplified_first(tmp_path: Path) -> None:
    fine = o3d.geometry.TriangleMesh.create_sphere(0.04, 120)
    assert len(fine.triangles) > 2 * MAX_TRIANGLES
    _write(fine, tmp_path / "fine.ply")
    (ball,) = load_object_files(tmp_path)
    assert len(ball.faces) <= MAX_TRIANGLES
    assert ball.volume() == pytest.approx(4.0 / 3.0 * math.pi * 0.04**3, rel=0.02)


def test_names_are_unique(tmp_path: Path) -> None:
    box = o3d.geometry.TriangleMesh.create_box(0.03, 0.03, 0.03)
    for name in ("stone.obj", "stone.stl", "3-stone.ply"):
        _write(box, tmp_path / name)
    assert [o.name for o in load_object_files(tmp_path)] == ["mesh_3_stone", "stone", "stone_2"]


def test_sixteen_mixed_files_all_load(mixed) -> None:
    specs = mixed["specs"]
    assert sorted(specs) == sorted(
        [
            "bolt_mm",
            "bowl",
            "can",
            "crossed_boxes",
            "cup",
            "l_bracket",
            "l_rock",
            "open_box",
            "pebble",
            "ring",
            "scan_stone",
            "stone",
            "thin_bowl",
            "two_boxes",
            "u_channel",
            "wedge_cm",
        ]
    )  # the meshes the URDF and SDF name are not objects of their own
    for spec in specs.values():
        assert 1 <= len(spec.hulls) <= 12, spec.name
        for v, f in spec.hulls:  # every piece is a closed, outward, convex solid
            assert_closed_and_consistent(f)
            assert signed_volume_and_centroid(v, f)[0] > 0
        assert spec.spatial_inertia().IsPhysicallyValid(), spec.name
        assert np.linalg.norm(signed_volume_and_centroid(*spec.solid())[1]) < 1e-9
        assert 0.02 < max(spec.dimensions) < 0.12, (spec.name, spec.dimensions)
    # Units: the millimetre bolt and centimetre wedge are scaled by objects.yaml, the URDF's
    # and SDF's meshes by their own scale.
    np.testing.assert_allclose(sorted(specs["bolt_mm"].dimensions)[-1], 0.070, rtol=1e-6)
    np.testing.assert_allclose(specs["wedge_cm"].dimensions, (0.09, 0.05, 0.04), rtol=1e-6)
    np.testing.assert_allclose(specs["stone"].dimensions, (0.096, 0.08, 0.064), rtol=1e-6)
    # Thin walls and touching parts diverge as compliant hydroelastic pieces: the settle check
    # gives them point contact (tests/test_diverging_meshes.py); the solid ones keep theirs.
    for name in ("l_bracket", "thin_bowl", "two_boxes"):
        assert specs[name].contact == "point", name
    for name in ("pebble", "stone", "can", "wedge_cm"):
        assert specs[name].contact == "hydroelastic", name
    # Masses the files give win over volume × density.
    assert specs["can"].mass == pytest.approx(0.35)
    assert specs["wedge_cm"].mass == pytest.approx(0.25)
    assert specs["pebble"].mass == pytest.approx(2650.0 * specs["pebble"].volume())
    # Concave objects keep their hollows: the cup's inside, the bowl's, the ring's hole.
    for name, height in (("cup", 0.6), ("bowl", 0.8), ("ring", 0.5)):
        spec = specs[name]
        lo, hi = spec.vertices.min(axis=0), spec.vertices.max(axis=0)
        centre = 0.5 * (lo + hi)
        probe = np.array([centre[0], centre[1], lo[2] + height * (hi[2] - lo[2])])
        assert not _inside_some_piece(spec, probe), name
        assert len(spec.hulls) > 1, name
    # The camera sees the file's own surface, open ones included: the bowl's rim is a border.
    f = specs["bowl"].faces
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert np.count_nonzero(uses == 1) >= 16


def test_decompositions_are_cached(mixed, tmp_path_factory) -> None:
    cached = list((tmp_path_factory.getbasetemp() / "cache" / "convex").glob("*.npz"))
    assert len(cached) >= 6  # one per non-convex mesh
    again = {s.name: s for s in load_object_files(mixed["folder"])}
    for name, spec in mixed["specs"].items():
        assert len(again[name].hulls) == len(spec.hulls)
        for (v1, _), (v2, _) in zip(again[name].hulls, spec.hulls, strict=True):
            np.testing.assert_array_equal(v1, v2)


@pytest.mark.slow
def test_a_ball_dropped_in_the_cup_stays_inside() -> None:
    """A concave object rests and holds like it looks: not like its convex hull."""
    folder_specs = None
    cup_mesh = lathe(
        np.array(
            [[0.0, 0.0], [0.045, 0.0], [0.045, 0.07], [0.038, 0.07], [0.038, 0.008], [0.0, 0.008]]
        )
    )
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        _write(cup_mesh, Path(folder) / "cup.obj")
        _write(o3d.geometry.TriangleMesh.create_sphere(0.012, 12), Path(folder) / "zball.obj")
        folder_specs = load_object_files(Path(folder))
    cup, ball = folder_specs
    builder = DiagramBuilder()
    plant, scene_graph = _plant_with_ground(builder)
    cup_body, ball_body = (add_object_to_plant(plant, s) for s in (cup, ball))
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    frame = plant.GetBodyFrameIdOrThrow(cup_body.index())
    pieces = inspector.GetGeometries(frame, Role.kProximity)
    assert len(pieces) == len(cup.hulls) > 1
    for g in pieces:
        assert isinstance(inspector.GetShape(g), Convex)
        assert inspector.GetProximityProperties(g).HasProperty("hydroelastic", "compliance_type")
    (visual,) = inspector.GetGeometries(frame, Role.kPerception)
    assert isinstance(inspector.GetShape(visual), Mesh)
    simulator = Simulator(builder.Build())
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    lowest = cup.vertices[:, 2].min()
    plant.SetFreeBodyPose(context, cup_body, RigidTransform([0.0, 0.0, 0.002 - lowest]))
    plant.SetFreeBodyPose(context, ball_body, RigidTransform([0.003, 0.0, 0.12]))
    simulator.AdvanceTo(1.5)
    p_ball = ball_body.EvalPoseInWorld(context).translation()
    rim = cup.vertices[:, 2].max() - lowest
    assert p_ball[2] < 0.5 * rim, p_ball  # in the cup, near its floor, not on a lid
    assert np.linalg.norm(p_ball[:2]) < 0.04


@pytest.mark.parametrize(
    ("filename", "content", "expected"),
    [
        ("empty.obj", b"", "has none"),
        ("words.obj", b"this is not an obj file\n", "has none"),
        ("nan.obj", b"v 0 0 0\nv 0.05 0 0\nv 0 nan 0\nf 1 2 3\n", "finite"),
        (
            "flat.obj",
            b"v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0.05 0.05 0\nf 1 2 3\nf 2 4 3\n",
            "volume",
        ),
        ("huge.obj", b"v 0 0 0\nv 40 0 0\nv 0 30 0\nv 0 0 20\nf 1 2 3\nf 1 3 4\n", "mm"),
        ("tiny.obj", b"v 0 0 0\nv 0.004 0 0\nv 0 0.003 0\nv 0 0 0.002\nf 1 2 3\n", "5 mm"),
    ],
)
def test_only_unusable_files_are_refused(tmp_path: Path, filename, content, expected) -> None:
    good = _write(o3d.geometry.TriangleMesh.create_box(0.03, 0.03, 0.03), tmp_path / "a.obj")
    path = tmp_path / filename
    path.write_bytes(content)
    with pytest.raises(InputError, match=expected) as err:
        load_object_files(tmp_path)
    assert str(path) in str(err.value) and str(good) not in str(err.value)


def test_scale_and_model_file_refusals(tmp_path: Path) -> None:
    _write(o3d.geometry.TriangleMesh.create_box(40.0, 30.0, 20.0), tmp_path / "mm.stl")
    (obj,) = load_object_files(tmp_path, scale="mm")
    np.testing.assert_allclose(obj.dimensions, (0.04, 0.03, 0.02), rtol=1e-6)
    with pytest.raises(InputError, match="object scale"):
        load_object_files(tmp_path, scale="inches")
    (tmp_path / "objects.yaml").write_text("mm.stl: {scale: 0.001, colour: red}\n")
    with pytest.raises(InputError, match=r"objects\.yaml: mm\.stl"):
        load_object_files(tmp_path)
    (tmp_path / "objects.yaml").unlink()
    ghost = tmp_path / "ghost.urdf"
    ghost.write_text(
        '<robot name="g"><link name="g"><visual><geometry>'
        '<mesh filename="nowhere.obj"/></geometry></visual></link></robot>'
    )
    with pytest.raises(InputError, match=r"nowhere\.obj") as err:
        load_object_files(tmp_path, scale="mm")
    assert str(ghost) in str(err.value)
    ghost.write_text("<robot><link name='g'/></robot>")
    with pytest.raises(InputError, match="a link with a <mesh>"):
        load_object_files(tmp_path, scale="mm")


def test_refuses_bad_folders(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="existing directory"):
        load_object_files(tmp_path / "nowhere")
    a_file = tmp_path / "file.obj"
    a_file.write_text("v 0 0 0\n")
    with pytest.raises(InputError, match="not a file"):
        load_object_files(a_file)
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "readme.md").write_text("no meshes here")
    with pytest.raises(InputError, match="at least one") as err:
        load_object_files(empty)
    assert str(empty) in str(err.value)
    with pytest.raises(InputError, match="density"):
        load_object_files(tmp_path, density=-1.0)
    with pytest.raises(InputError, match="friction"):
        load_object_files(tmp_path, friction=(0.3, 0.5))
