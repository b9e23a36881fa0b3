"""The grasp type, its hand frame and the random sampler (rockgrasp_drake.numerics.grasp)."""

import math

import numpy as np
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.numerics.grasp import Grasp, GraspBatch, rotations_about, sample_grasps


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


APPROACHES = [
    _unit([0, 0, -1]),
    _unit([0.3, -0.2, -0.9]),
    _unit([1, 0, 0]),  # parallel to world x: the world-y fallback
    _unit([-1, 0, 0]),
    _unit([0, 1, 0]),
]


@pytest.mark.parametrize("a", APPROACHES)
@pytest.mark.parametrize("theta", [0.0, 0.7, -2.5, 4.0])
def test_hand_frame_axes(a: np.ndarray, theta: float) -> None:
    grasp = Grasp(approach=a, rotation=theta, opening=0.1, contact=(0.1, 0.2, 0.3))
    X_WH = grasp.X_WH()
    R = X_WH.rotation().matrix()
    np.testing.assert_allclose(R[:, 2], a, atol=1e-12)  # z = a
    assert abs(R[:, 0] @ a) < 1e-12  # thumb ⟂ a
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)  # right-handed
    np.testing.assert_allclose(np.cross(R[:, 0], R[:, 1]), R[:, 2], atol=1e-12)
    np.testing.assert_allclose(X_WH.translation(), [0.1, 0.2, 0.3])


def test_reference_axis_and_rotation_sense() -> None:
    # a = −z: reference axis = world x; θ = +90° turns the thumb about a = −z, i.e. to −y.
    down = (0.0, 0.0, -1.0)
    R0 = Grasp(down, 0.0, 0.1, (0, 0, 0)).R_WH()
    np.testing.assert_allclose(R0[:, 0], [1, 0, 0], atol=1e-12)
    R90 = Grasp(down, math.pi / 2, 0.1, (0, 0, 0)).R_WH()
    np.testing.assert_allclose(R90[:, 0], [0, -1, 0], atol=1e-12)
    # a = +x: world x is degenerate, the reference is world y.
    Rx = Grasp((1.0, 0.0, 0.0), 0.0, 0.1, (0, 0, 0)).R_WH()
    np.testing.assert_allclose(Rx[:, 0], [0, 1, 0], atol=1e-12)


@pytest.mark.parametrize("theta", [0.0, 1.0, 5.9, -3.0])
def test_theta_periodic(theta: float) -> None:
    a = APPROACHES[1]
    X1 = Grasp(a, theta, 0.1, (0, 0, 0)).X_WH()
    X2 = Grasp(a, theta + 2 * math.pi, 0.1, (0, 0, 0)).X_WH()
    assert X1.IsNearlyEqualTo(X2, 1e-12)
    X3 = Grasp(a, theta + 0.5, 0.1, (0, 0, 0)).X_WH()
    assert not X1.IsNearlyEqualTo(X3, 1e-3)


def test_batch_matches_single_grasps() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(50, 3))
    a[:3] = [[1, 0, 0], [-1, 0, 0], [0, 0, -1]]
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    batch = GraspBatch(
        a, rng.uniform(-7, 7, 50), rng.uniform(0.05, 0.2, 50), rng.normal(size=(50, 3))
    )
    R = batch.R_WH()
    assert R.shape == (50, 3, 3)
    for i in range(len(batch)):
        X_WH = batch[i].X_WH()
        np.testing.assert_allclose(R[i], X_WH.rotation().matrix(), atol=1e-12)
        np.testing.assert_allclose(batch.p_WH()[i], X_WH.translation())
    again = GraspBatch.from_arrays(batch.to_arrays())
    for name, arr in batch.to_arrays().items():
        np.testing.assert_array_equal(getattr(again, name), arr)
    assert len(batch[5:9]) == 4


def test_validation() -> None:
    with pytest.raises(InputError, match="approach"):
        Grasp((0, 0, -2), 0.0, 0.1, (0, 0, 0))
    with pytest.raises(InputError, match="contact"):
        Grasp((0, 0, -1), 0.0, 0.1, (0, np.nan, 0))
    with pytest.raises(InputError, match="opening"):
        Grasp((0, 0, -1), 0.0, -0.1, (0, 0, 0))
    with pytest.raises(InputError, match="rotation"):
        GraspBatch(np.tile([0, 0, -1.0], (2, 1)), np.zeros(3), np.ones(2), np.zeros((2, 3)))


def _cloud(rng: np.random.Generator, n: int = 500) -> tuple[np.ndarray, np.ndarray]:
    pts = rng.uniform(-0.2, 0.2, size=(n, 3))
    normals = rng.normal(size=(n, 3)) + np.array([0.0, 0.0, 3.0])
    return pts, normals / np.linalg.norm(normals, axis=1, keepdims=True)


def test_sampler_deterministic_and_valid() -> None:
    pts, normals = _cloud(np.random.default_rng(0))
    g1 = sample_grasps(pts, normals, 4000, np.random.default_rng(42))
    g2 = sample_grasps(pts, normals, 4000, np.random.default_rng(42))
    g3 = sample_grasps(pts, normals, 4000, np.random.default_rng(43))
    for name in ("approach", "rotation", "opening", "contact"):
        np.testing.assert_array_equal(getattr(g1, name), getattr(g2, name))
    assert not np.array_equal(g1.contact, g3.contact)
    # Contacts are cloud points.
    d = np.linalg.norm(g1.contact[:, None, :] - pts[None], axis=2).min(axis=1)
    assert d.max() == 0.0
    np.testing.assert_allclose(np.linalg.norm(g1.approach, axis=1), 1.0, atol=1e-12)
    # Rotations cover [0, 2π): every one of 16 bins is hit, all in range.
    assert g1.rotation.min() >= 0.0 and g1.rotation.max() < 2 * math.pi
    hist, _ = np.histogram(g1.rotation, bins=16, range=(0, 2 * math.pi))
    assert hist.min() > 0.5 * 4000 / 16
    # Normal-based approaches are minus the normal at their contact.
    idx = np.argmin(np.linalg.norm(g1.contact[:, None, :] - pts[None], axis=2), axis=1)
    is_normal = np.isclose(np.einsum("ij,ij->i", g1.approach, -normals[idx]), 1.0, atol=1e-12)
    assert 0.4 < is_normal.mean() < 0.6  # from_above_fraction = 0.5
    above = g1.approach[~is_normal]
    tilt = np.degrees(np.arccos(-above[:, 2]))
    assert above[:, 2].max() < 0 and 3 < np.median(tilt) < 25  # a small tilt off −z


def test_sampler_openings_and_all_from_above() -> None:
    pts, normals = _cloud(np.random.default_rng(1))
    g = sample_grasps(
        pts,
        normals,
        200,
        np.random.default_rng(0),
        from_above_fraction=1.0,
        tilt_std_rad=0.0,
        opening=(0.05, 0.15),
    )
    np.testing.assert_allclose(g.approach, np.tile([0, 0, -1.0], (200, 1)))
    assert g.opening.min() >= 0.05 and g.opening.max() < 0.15
    with pytest.raises(InputError, match="normals_W"):
        sample_grasps(pts, normals[:10], 5, np.random.default_rng(0))


def test_rotations_about() -> None:
    base = Grasp(APPROACHES[1], 0.4, 0.12, (0.0, 0.1, 0.2))
    rot = rotations_about(base, 100)
    assert len(rot) == 100
    assert rot[0] == base
    np.testing.assert_allclose(np.diff(rot.rotation), 2 * math.pi / 100)
    np.testing.assert_array_equal(rot.contact, np.tile(base.contact, (100, 1)))
    thumbs = rot.R_WH()[:, :, 0]
    # Regular over the full circle: consecutive thumbs 3.6° apart, and they sum to zero.
    np.testing.assert_allclose(np.linalg.norm(thumbs.sum(axis=0)), 0.0, atol=1e-9)


def test_tilt_from_walls_turns_every_other_near_wall_approach_toward_the_wall():
    from rockgrasp_drake.numerics.grasp import tilt_from_walls

    contacts = np.array([[0.17, 0.0, 0.1], [0.17, 0.0, 0.1], [0.0, 0.0, 0.1], [-0.17, -0.17, 0.1]])
    down = np.tile([0.0, 0.0, -1.0], (4, 1))
    batch = GraspBatch(down, np.zeros(4), np.full(4, 0.1), contacts)
    out = tilt_from_walls(batch, (-0.18, -0.18), (0.18, 0.18), near=0.05, tilt_rad=0.4)
    a = out.approach
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1.0)
    # Index 0 at the +x wall: tilted toward +x by 0.4 rad.
    assert a[0][0] > 0 and a[0][1] == 0
    assert math.acos(-a[0][2]) == pytest.approx(0.4)
    np.testing.assert_array_equal(a[1], down[1])  # odd index: kept for comparison
    np.testing.assert_array_equal(a[2], down[2])  # the middle: not near a wall
    # Index 2 is even but in the middle; index 3 is odd: kept. A corner contact at index 0
    # of another batch is tilted toward both walls.
    corner = tilt_from_walls(batch[3:4], (-0.18, -0.18), (0.18, 0.18), near=0.05, tilt_rad=0.4)
    assert corner.approach[0][0] < 0 and corner.approach[0][1] < 0
    np.testing.assert_array_equal(out.contact, contacts)
