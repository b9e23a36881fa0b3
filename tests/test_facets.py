"""Facet segmentation and facet grasp candidates on synthetic box scenes with known answers.

Clouds are ray-cast (Open3D) from a pinhole camera above and in front of boxes on a table, at the
SR4000's 176 × 144 pixels, with Gaussian range noise along each ray; so the camera sees the top
and the front (and, from the side, one lateral) face, with the occlusion shadows a real camera has.
"""

import math

import numpy as np
import open3d as o3d
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.robot.perception.facets import (
    Facet,
    facet_grasp_candidates,
    opening_grid,
    segment_facets,
)

EYE = np.array([0.25, -0.6, 0.8])
BOX = (0.10, 0.06, 0.04)


def _box_mesh(size, center, yaw: float) -> o3d.geometry.TriangleMesh:
    mesh = o3d.geometry.TriangleMesh.create_box(*size)
    mesh.translate(-np.asarray(size) / 2.0)
    mesh.rotate(o3d.geometry.get_rotation_matrix_from_xyz((0.0, 0.0, yaw)), center=(0, 0, 0))
    mesh.translate(center)
    return mesh


def scan(boxes, eye=EYE, sigma=0.0015, seed=0, width=176, height=144) -> np.ndarray:
    """World points of boxes ``[(size, center, yaw)]`` on a table z ≤ 0, seen from ``eye``."""
    scene = o3d.t.geometry.RaycastingScene()
    table = o3d.geometry.TriangleMesh.create_box(0.8, 0.8, 0.01).translate((-0.4, -0.4, -0.01))
    for mesh in [table, *(_box_mesh(*b) for b in boxes)]:
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    rays = scene.create_rays_pinhole(
        fov_deg=34.6,
        center=[0, 0, 0],
        eye=list(eye),
        up=[0, 0, 1],
        width_px=width,
        height_px=height,
    )
    t_hit = scene.cast_rays(rays)["t_hit"].numpy().reshape(-1)
    r = rays.numpy().reshape(-1, 6)
    ok = np.isfinite(t_hit)
    scale = np.linalg.norm(r[ok, 3:], axis=1)
    rng = np.random.default_rng(seed)
    depth = t_hit[ok] * scale + rng.normal(0.0, sigma, ok.sum())
    return r[ok, :3] + (r[ok, 3:] / scale[:, None]) * depth[:, None]


def angle_deg(u, v, sign_free: bool = False) -> float:
    c = float(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v)))
    if sign_free:
        c = abs(c)
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def facet_with_normal(facets, n, tol_deg=5.0) -> Facet:
    hits = [f for f in facets if angle_deg(f.normal, n) < tol_deg]
    assert hits, f"no facet with normal {n}: {[np.round(f.normal, 2) for f in facets]}"
    return max(hits, key=lambda f: f.n_points)


@pytest.fixture(scope="module")
def one_box():
    # Twice the SR4000's resolution, so the grazing lateral face gets enough points.
    pts = scan([(BOX, (0.0, 0.0, BOX[2] / 2), 0.0)], width=352, height=288)
    return pts, segment_facets(pts, p_W_camera=EYE, exclude_support=True)


def test_single_box_faces(one_box):
    pts, facets = one_box
    top = facet_with_normal(facets, [0, 0, 1])
    assert angle_deg(top.principal_axis, [1, 0, 0], sign_free=True) < 5.0
    assert top.length == pytest.approx(0.10, abs=0.01)
    assert top.width == pytest.approx(0.06, abs=0.01)
    assert np.allclose(top.center, [0.0, 0.0, 0.04], atol=0.01)
    front = facet_with_normal(facets, [0, -1, 0])
    assert angle_deg(front.principal_axis, [1, 0, 0], sign_free=True) < 5.0
    assert front.length == pytest.approx(0.10, abs=0.01)
    assert front.width == pytest.approx(0.04, abs=0.01)
    assert np.allclose(front.center, [0.0, -0.03, 0.02], atol=0.01)
    side = facet_with_normal(facets, [1, 0, 0])
    assert side.length == pytest.approx(0.06, abs=0.01)
    assert side.width == pytest.approx(0.04, abs=0.01)
    # The table is dropped and nothing else (e.g. edge strips) is reported.
    assert len(facets) == 3
    assert all(f.center[2] > 0.01 for f in facets)
    # The facet frame is right-handed and orthonormal; indices point at the facet's points.
    for f in facets:
        R = np.column_stack([f.principal_axis, f.secondary_axis, f.normal])
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-9)
        assert np.linalg.det(R) == pytest.approx(1.0)
        assert f.length >= f.width
        assert f.n_points == len(f.point_indices) == len(np.unique(f.point_indices))
        assert np.abs((pts[f.point_indices] - f.center) @ f.normal).max() < 0.02
        assert np.dot(EYE - f.center, f.normal) > 0


def test_support_kept_unless_excluded():
    pts = scan([(BOX, (0.0, 0.0, BOX[2] / 2), 0.0)])
    facets = segment_facets(pts, p_W_camera=EYE)
    table = facets[0]  # the largest
    assert angle_deg(table.normal, [0, 0, 1]) < 2.0
    assert abs(table.center[2]) < 0.005
    assert table.n_points > 0.5 * len(pts)
    assert any(f.center[2] > 0.03 and angle_deg(f.normal, [0, 0, 1]) < 5 for f in facets)


def test_two_boxes_with_coplanar_tops_give_two_facets():
    # 3 cm gap between them, wider than cluster_eps (2 cm).
    boxes = [(BOX, (-0.065, 0.0, 0.02), 0.0), (BOX, (0.065, 0.0, 0.02), 0.0)]
    facets = segment_facets(scan(boxes), p_W_camera=EYE, exclude_support=True)
    tops = [f for f in facets if angle_deg(f.normal, [0, 0, 1]) < 5.0]
    assert len(tops) == 2
    xs = sorted(f.center[0] for f in tops)
    assert xs == pytest.approx([-0.065, 0.065], abs=0.01)
    for f in tops:
        assert f.length == pytest.approx(0.10, abs=0.01)
        assert f.width == pytest.approx(0.06, abs=0.01)


def test_rotated_box_gives_rotated_principal_axis():
    yaw = math.radians(30.0)
    facets = segment_facets(
        scan([(BOX, (0.0, 0.0, 0.02), yaw)]), p_W_camera=EYE, exclude_support=True
    )
    top = facet_with_normal(facets, [0, 0, 1])
    assert angle_deg(top.principal_axis, [math.cos(yaw), math.sin(yaw), 0.0], True) < 5.0
    assert top.length == pytest.approx(0.10, abs=0.01)
    assert top.width == pytest.approx(0.06, abs=0.01)


def test_noisier_tof_cloud_still_finds_the_top():
    """σ = 6 mm range noise (SR4000 at about 1 m, docs/robot_facts.md §3)."""
    facets = segment_facets(
        scan([(BOX, (0.0, 0.0, 0.02), 0.0)], sigma=0.006), p_W_camera=EYE, exclude_support=True
    )
    top = facet_with_normal(facets, [0, 0, 1])
    assert angle_deg(top.principal_axis, [1, 0, 0], sign_free=True) < 5.0
    assert top.length == pytest.approx(0.10, abs=0.015)
    assert top.width == pytest.approx(0.06, abs=0.015)


def test_given_normals_orient_facets_without_camera():
    pts = scan([(BOX, (0.0, 0.0, 0.02), 0.0)])
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.015, max_nn=30))
    cloud.orient_normals_towards_camera_location(EYE)
    facets = segment_facets(pts, np.asarray(cloud.normals), exclude_support=True)
    facet_with_normal(facets, [0, 0, 1])
    facet_with_normal(facets, [0, -1, 0])


def test_deterministic(one_box):
    pts, facets = one_box
    again = segment_facets(pts, p_W_camera=EYE, exclude_support=True)
    assert len(again) == len(facets)
    for a, b in zip(facets, again, strict=True):
        assert np.array_equal(a.point_indices, b.point_indices)
        assert np.array_equal(a.center, b.center)
        assert np.array_equal(a.principal_axis, b.principal_axis)
        assert a.length == b.length and a.width == b.width


@pytest.mark.parametrize(
    "cloud",
    [np.zeros((0, 3)), np.array([[0.0, 0.0, np.nan]]), np.zeros((5, 2)), "points"],
)
def test_bad_cloud_raises(cloud):
    with pytest.raises(InputError):
        segment_facets(cloud)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"normals_W": np.ones((3, 3))},
        {"p_W_camera": [0.0, np.inf, 1.0]},
        {"distance_threshold": 0.0},
        {"min_points": 0},
        {"normal_angle_deg": 95.0},
        {"extent_percentiles": (60.0, 40.0)},
    ],
)
def test_bad_parameters_raise(kwargs):
    pts = np.random.default_rng(0).uniform(size=(10, 3))
    with pytest.raises(InputError):
        segment_facets(pts, **kwargs)


def _facet(length: float, width: float) -> Facet:
    return Facet(
        center=np.array([0.1, 0.2, 0.3]),
        normal=np.array([0.0, 0.0, 1.0]),
        principal_axis=np.array([1.0, 0.0, 0.0]),
        secondary_axis=np.array([0.0, 1.0, 0.0]),
        length=length,
        width=width,
        n_points=100,
        point_indices=np.arange(100),
    )


def test_candidates_openings_and_axes():
    facet = _facet(0.10, 0.06)
    along_principal, along_secondary = facet_grasp_candidates([facet])
    assert along_principal.orientation == "principal"
    assert np.allclose(along_principal.approach, [0, 0, -1])
    assert np.allclose(along_principal.thumb_axis, [1, 0, 0])
    assert np.allclose(along_secondary.thumb_axis, [0, 1, 0])
    assert np.allclose(along_principal.contact, facet.center)
    d = along_principal.openings
    assert d[0] == pytest.approx(0.105)
    assert np.allclose(np.diff(d), 0.005)
    assert d[-1] <= 0.20 + 1e-12 and d[-1] > 0.195
    assert len(d) == 20  # 10.5, 11.0, ..., 20.0 cm
    d2 = along_secondary.openings
    assert d2[0] == pytest.approx(0.065)
    assert len(d2) == 28  # 6.5 ... 20.0 cm
    assert np.all(d2 > facet.width)


def test_candidates_too_wide_facet_has_none_in_that_orientation():
    along_principal, along_secondary = facet_grasp_candidates([_facet(0.196, 0.05)])
    assert along_principal.openings.size == 0
    assert along_secondary.openings.size > 0
    # Exactly 19.5 cm still allows the 20 cm opening.
    assert opening_grid(0.195).tolist() == pytest.approx([0.20])
    assert opening_grid(0.196).size == 0


def test_candidates_from_segmentation(one_box):
    _, facets = one_box
    cands = facet_grasp_candidates(facets)
    assert len(cands) == 2 * len(facets)
    for c in cands:
        assert np.dot(c.approach, c.facet.normal) == pytest.approx(-1.0)
        assert abs(np.dot(c.thumb_axis, c.approach)) < 1e-9
        assert c.openings.size == 0 or c.openings[0] == pytest.approx(c.extent + 0.005)


def test_candidates_bad_input():
    with pytest.raises(InputError):
        facet_grasp_candidates([object()])
    with pytest.raises(InputError):
        facet_grasp_candidates([], opening_step=0.0)
