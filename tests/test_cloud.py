"""Point-cloud helpers (Open3D inside) on synthetic clouds with known answers."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.robot.perception.cloud import (
    crop,
    estimate_normals,
    remove_outliers,
    voxel_downsample,
)


def plane_points(n_W, centre, half=0.2, step=0.01, noise=0.0, seed=0) -> np.ndarray:
    """A square grid on the plane through ``centre`` with unit normal ``n_W``."""
    n = np.asarray(n_W, float) / np.linalg.norm(n_W)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    s = np.arange(-half, half + 1e-9, step)
    uu, vv = np.meshgrid(s, s)
    pts = np.asarray(centre) + uu.reshape(-1, 1) * a + vv.reshape(-1, 1) * b
    if noise:
        pts += np.random.default_rng(seed).normal(0.0, noise, size=pts.shape) * n
    return pts


@pytest.mark.parametrize("camera_side", [1.0, -1.0])
def test_plane_normals_point_to_camera(camera_side):
    n = np.array([0.3, -0.2, 0.93])
    n /= np.linalg.norm(n)
    centre = np.array([0.1, 0.2, 0.8])
    pts = plane_points(n, centre, noise=0.0005)
    camera = centre + camera_side * 1.2 * n + [0.2, 0.1, 0.0]
    normals = estimate_normals(pts, radius_m=0.03, max_nn=30, p_W_camera=camera)
    assert normals.shape == pts.shape
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    expected = camera_side * n
    assert np.min(normals @ expected) > 0.99
    assert np.all(np.einsum("ij,ij->i", camera - pts, normals) > 0)


def test_voxel_downsample_bounds_the_count():
    rng = np.random.default_rng(1)
    pts = rng.uniform([0, 0, 0], [0.5, 0.4, 0.3], size=(20000, 3))
    voxel = 0.05
    down = voxel_downsample(pts, voxel)
    n_cells = int(np.ceil(0.5 / voxel) * np.ceil(0.4 / voxel) * np.ceil(0.3 / voxel))
    # Voxel grids need not align with the box corner: at most one extra cell per axis.
    bound = int(np.ceil(0.5 / voxel + 1) * np.ceil(0.4 / voxel + 1) * np.ceil(0.3 / voxel + 1))
    assert 0.9 * n_cells <= len(down) <= bound
    # Every input point has an output point within one voxel diagonal (centroid of its cell),
    # and the centroids stay inside the input's bounding box.
    dist, _ = cKDTree(down).query(pts)
    assert dist.max() <= np.sqrt(3) * voxel
    assert np.all(down.min(axis=0) >= pts.min(axis=0) - 1e-12)
    assert np.all(down.max(axis=0) <= pts.max(axis=0) + 1e-12)
    # A cloud already sparser than the voxel size is unchanged in count.
    sparse = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    assert len(voxel_downsample(sparse, 0.01)) == 3
    assert voxel_downsample(np.zeros((0, 3)), 0.01).shape == (0, 3)


def test_crop_keeps_exactly_the_points_in_the_box():
    rng = np.random.default_rng(2)
    pts = rng.uniform(-1, 1, size=(5000, 3))
    lower, upper = np.array([-0.2, -0.5, 0.0]), np.array([0.3, 0.1, 0.7])
    kept = crop(pts, lower, upper)
    inside = np.all((pts >= lower) & (pts <= upper), axis=1)
    assert np.array_equal(kept, pts[inside])
    assert 0 < len(kept) < len(pts)
    on_faces = np.array([lower, upper, [0.0, 0.0, 0.7 + 1e-9]])
    assert len(crop(on_faces, lower, upper)) == 2  # bounds are inclusive


def test_remove_outliers_drops_far_points_only():
    pts = plane_points([0, 0, 1], [0, 0, 0], noise=0.001)
    far = np.array([[0.0, 0.0, 0.5], [0.1, -0.1, -0.6], [1.0, 1.0, 1.0]])
    cloud = np.vstack([pts, far])
    kept = remove_outliers(cloud, nb_neighbors=20, std_ratio=2.0)
    for p in far:
        assert not np.any(np.all(kept == p, axis=1))
    assert len(kept) > 0.95 * len(pts)
    # Kept points are input points, in input order.
    idx = [int(np.flatnonzero(np.all(cloud == p, axis=1))[0]) for p in kept[:50]]
    assert idx == sorted(idx)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: crop(np.zeros((4, 2)), [0, 0, 0], [1, 1, 1]), "points_W"),
        (lambda: crop(np.array([[0, 0, np.nan]]), [0, 0, 0], [1, 1, 1]), "points_W"),
        (lambda: crop(np.zeros((4, 3)), [0, 0], [1, 1, 1]), "lower"),
        (lambda: crop(np.zeros((4, 3)), [0, 0, 0], [1, -1, 1]), "upper"),
        (lambda: voxel_downsample(np.zeros((4, 3)), 0.0), "voxel_size_m"),
        (lambda: voxel_downsample(np.full((4, 3), np.inf), 0.01), "points"),
        (lambda: voxel_downsample("abc", 0.01), "points"),
        (lambda: estimate_normals(np.zeros((4, 3)), -1.0, 10, [0, 0, 1]), "radius_m"),
        (lambda: estimate_normals(np.zeros((4, 3)), 0.1, 0, [0, 0, 1]), "max_nn"),
        (lambda: estimate_normals(np.zeros((4, 3)), 0.1, 10, [0, np.nan, 1]), "p_W_camera"),
        (lambda: estimate_normals(np.zeros((0, 3)), 0.1, 10, [0, 0, 1]), "points"),
        (lambda: remove_outliers(np.zeros((4, 3)), 2.5, 2.0), "nb_neighbors"),
        (lambda: remove_outliers(np.zeros((4, 3)), 5, 0.0), "std_ratio"),
        (lambda: remove_outliers(np.zeros((3,)), 5, 1.0), "points"),
    ],
)
def test_bad_inputs_raise_input_error(call, name):
    with pytest.raises(InputError) as err:
        call()
    assert err.value.what == name


def test_workspace_regions_known_points() -> None:
    """The pile square (0.2 m half side) at the origin, walls 1 cm in, floor clearance 1.5 cm:
    a point on a wall top is neither graspable nor inside the walls; a point on the support
    surface is inside the walls but not graspable; a point on a rock is both."""
    from rockgrasp_drake.robot.perception.perceive import Workspace

    ws = Workspace.around_pile((0.0, 0.0, 0.0), 0.2)
    points = np.array(
        [
            [0.205, 0.0, 0.03],  # wall top (outside the 0.19 m graspable square)
            [0.0, 0.10, 0.002],  # support surface
            [0.05, 0.05, 0.06],  # a rock
            [0.0, 0.0, 0.50],  # above the workspace
        ]
    )
    assert ws.inside_walls(points).tolist() == [False, True, True, False]
    assert ws.graspable(points).tolist() == [False, False, True, False]


@pytest.mark.parametrize("bias", [-0.012, 0.0, 0.012])
def test_object_points_follow_the_frames_floor(bias) -> None:
    """A noisy floor (σ 4 mm) shifted by a frame's range bias, with one 3 cm rock on it: the
    rock's points and no floor point are the object's; without the rock, nothing is (the pile
    area looks empty), whichever way the bias moved the frame."""
    from rockgrasp_drake.robot.perception.perceive import Workspace, object_points, perceived_floor
    from rockgrasp_drake.robot.selection import MIN_OBJECT_POINTS

    rng = np.random.default_rng(7)
    ws = Workspace.around_pile((0.0, 0.0, 0.78), 0.2)
    xy = rng.uniform(-0.19, 0.19, size=(4000, 2))
    floor = np.column_stack([xy, 0.78 + bias + rng.normal(0.0, 0.004, 4000)])
    rock_xy = rng.uniform(-0.015, 0.015, size=(40, 2)) + np.array([0.1, -0.05])
    rock = np.column_stack([rock_xy, np.full(40, 0.78 + bias + 0.03)])
    cloud = np.vstack([floor, rock])
    assert perceived_floor(cloud, ws) == pytest.approx(0.78 + bias, abs=0.003)
    objects = object_points(cloud, ws)
    assert objects[len(floor) :].all()
    # A 3.7 σ tail of 4,000 floor points: about one, fewer than the selector's least object.
    assert objects[: len(floor)].sum() < MIN_OBJECT_POINTS
    assert object_points(floor, ws).sum() < MIN_OBJECT_POINTS


@pytest.mark.parametrize("bias", [-0.015, 0.01])
def test_range_bias_is_measured_on_the_table_and_undone(bias) -> None:
    """A frame whose every range is off by ``bias`` (the SR4000's per-frame offset): the table's
    points give it back, and undoing it puts the far wall's face where it is (it had moved by
    about ``bias`` toward or away from the camera)."""
    from rockgrasp_drake.robot.perception.perceive import (
        Workspace,
        range_bias,
        without_range_bias,
    )

    rng = np.random.default_rng(1)
    ws = Workspace.around_pile((0.75, 0.0, 0.78), 0.2)
    camera = np.array([0.18, 0.0, 1.78])
    xy = rng.uniform(-0.19, 0.19, size=(3000, 2)) + np.array([0.75, 0.0])
    floor = np.column_stack([xy, np.full(3000, 0.78) + rng.normal(0.0, 0.004, 3000)])
    face = np.array([[0.95, 0.0, 0.80], [0.95, 0.1, 0.805]])  # the far wall's inner face
    truth = np.vstack([floor, face])
    rays = truth - camera
    seen = truth + bias * rays / np.linalg.norm(rays, axis=1, keepdims=True)
    measured = range_bias(seen, camera, ws)
    assert measured == pytest.approx(bias, abs=0.0015)
    restored = without_range_bias(seen, camera, measured)
    np.testing.assert_allclose(restored[-2:], face, atol=0.0015)
    assert range_bias(truth, camera, ws) == pytest.approx(0.0, abs=0.0015)
