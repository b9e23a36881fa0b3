"""Collision surfaces against the literal per-point definition (perception.collision_surface)."""

import math

import numpy as np
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.numerics.grasp import Grasp, GraspBatch
from rockgrasp_drake.numerics.learning.collision_surface import (
    GridSpec,
    _kd_blocks,
    collision_surface_reference,
    collision_surfaces,
)


def _bumpy_cloud(rng: np.random.Generator, n: int) -> np.ndarray:
    xy = rng.uniform(-0.3, 0.3, size=(n, 2))
    z = 0.02 * rng.standard_normal(n)
    for _ in range(5):
        c, r = rng.uniform(-0.2, 0.2, 2), rng.uniform(0.03, 0.08)
        z = np.maximum(z, np.sqrt(np.clip(r**2 - ((xy - c) ** 2).sum(axis=1), 0, None)))
    return np.column_stack([xy, z + 0.5])


def _random_grasps(rng: np.random.Generator, pts: np.ndarray, n: int) -> GraspBatch:
    a = rng.normal(size=(n, 3)) * [0.5, 0.5, 0.0] + [0, 0, -1.0]  # tilted up to ~45°
    a[0] = [0.0, 0.0, -1.0]
    a[1] = [1.0, 0.0, 0.0]  # horizontal (side) approach
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    contact = pts[rng.integers(0, len(pts), n)]
    contact[2] = [5.0, 5.0, 5.0]  # far from the cloud: no point at all
    return GraspBatch(a, rng.uniform(0, 2 * math.pi, n), np.full(n, 0.15), contact)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_equals_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pts = _bumpy_cloud(rng, 3000)
    spec = GridSpec() if seed % 2 == 0 else GridSpec(cell=0.02, subdiv=2, h_below=0.01)
    grasps = _random_grasps(rng, pts, 40)
    fast = collision_surfaces(pts, grasps, spec)
    assert fast.shape == (40, spec.n_features) and fast.dtype == np.float32
    for i in range(len(grasps)):
        ref = collision_surface_reference(pts, grasps[i], spec)
        np.testing.assert_allclose(fast[i], ref, atol=1e-6, err_msg=f"grasp {i}")
    np.testing.assert_array_equal(fast[2], 0.0)  # the grasp with no point
    assert np.count_nonzero(np.ptp(fast, axis=1) > 0) > 30  # most surfaces are not trivial


def test_block_size_does_not_change_the_result() -> None:
    rng = np.random.default_rng(7)
    pts = _bumpy_cloud(rng, 2000)
    grasps = _random_grasps(rng, pts, 30)
    a = collision_surfaces(pts, grasps, block=1)
    for block in (5, 32, 3000):  # 3000: one block holds the whole cloud
        np.testing.assert_array_equal(collision_surfaces(pts, grasps, block=block), a)


def test_kd_blocks_partition_the_cloud() -> None:
    pts = _bumpy_cloud(np.random.default_rng(8), 1001)
    blocks, centre, half = _kd_blocks(pts, 16)
    assert blocks.shape == (63, 3, 16)  # ⌈1001 / 16⌉: only one block is short
    stored = blocks.transpose(0, 2, 1).reshape(-1, 3)
    stored = stored[~np.isnan(stored[:, 0])]
    np.testing.assert_array_equal(np.unique(stored, axis=0), np.unique(pts, axis=0))
    inside = np.abs(blocks - centre[:, :, None]) <= half[:, :, None] + 1e-12
    assert np.all(inside | np.isnan(blocks))


def test_contact_point_on_the_sub_cell_edge() -> None:
    """The contact is a cloud point, at x_H = y_H = 0 exactly: a sub-cell edge (even counts)."""
    rng = np.random.default_rng(9)
    pts = rng.uniform(-0.2, 0.2, size=(500, 3)) + np.array([0.3, -0.1, 0.6])
    a = rng.normal(size=(20, 3))
    contact = pts[rng.integers(0, len(pts), 20)]
    grasps = GraspBatch(
        a / np.linalg.norm(a, axis=1, keepdims=True),
        rng.uniform(0, 6, 20),
        np.full(20, 0.1),
        contact,
    )
    fast = collision_surfaces(pts, grasps)
    for i in range(len(grasps)):
        np.testing.assert_array_equal(fast[i], collision_surface_reference(pts, grasps[i]))


def test_flat_plane_vertical_approach() -> None:
    g = np.linspace(-0.3, 0.3, 301)  # 2 mm spacing: every 1 cm cell is filled
    xx, yy = np.meshgrid(g, g)
    plane = np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, 0.40)])
    grasps = GraspBatch(
        np.tile([0.0, 0.0, -1.0], (3, 1)),
        np.array([0.0, 1.0, 2.5]),
        np.full(3, 0.1),
        np.array([[0.0, 0.0, 0.37], [0.05, -0.02, 0.40], [0.0, 0.0, 0.44]]),
    )
    S = collision_surfaces(plane, grasps)
    np.testing.assert_allclose(S[0], 0.03, atol=1e-6)  # plane 3 cm above c, toward the hand
    np.testing.assert_allclose(S[1], 0.0, atol=1e-6)
    np.testing.assert_allclose(S[2], -0.04, atol=1e-6)  # 4 cm below c (within h_below = 5 cm)


def test_empty_cells_get_the_mean_of_filled_cells() -> None:
    spec = GridSpec(cell=0.01)  # a fine grid, so the three filled cells are far apart
    nx, ny = spec.shape
    dx, dy = 2 * spec.x_half / nx, 2 * spec.y_half / ny
    # a = −z, θ = 0: H is world-aligned up to the sign of y and z (x_H = x_W, y_H = −y_W).
    grasp = Grasp((0.0, 0.0, -1.0), 0.0, 0.1, (0.0, 0.0, 0.0))

    def centre(ix: int, iy: int) -> tuple[float, float]:
        return -spec.x_half + (ix + 0.5) * dx, -(-spec.y_half + (iy + 0.5) * dy)

    cells = {(0, 0): [0.01, 0.03], (10, 3): [0.05], (35, 7): [-0.02]}
    pts = []
    for (ix, iy), heights in cells.items():
        x, y = centre(ix, iy)
        for j, h in enumerate(heights):  # distinct sub-cells of the same cell
            pts.append([x - 0.25 * dx + 0.5 * dx * j, y, h])
    pts.append([0.0, 0.0, 0.5])  # above h_above: ignored
    pts.append([0.5, 0.0, 0.0])  # outside D: ignored
    S = collision_surfaces(np.array(pts), GraspBatch.from_grasps([grasp]), spec)[0]
    S_ref = collision_surface_reference(np.array(pts), grasp, spec)
    np.testing.assert_allclose(S, S_ref, atol=1e-7)
    values = {k: np.mean(v) for k, v in cells.items()}
    for (ix, iy), v in values.items():
        assert S[ix * ny + iy] == pytest.approx(v, abs=1e-7)
    empty_value = np.mean(list(values.values()))  # mean over filled *cells*: (0.02+0.05−0.02)/3
    filled = {ix * ny + iy for ix, iy in cells}
    others = np.array([S[i] for i in range(nx * ny) if i not in filled])
    np.testing.assert_allclose(others, empty_value, atol=1e-7)


def test_highest_point_per_subcell_wins() -> None:
    grasp = Grasp((0.0, 0.0, -1.0), 0.0, 0.1, (0.0, 0.0, 0.0))
    pts = np.array([[0.001, 0.001, 0.02], [0.0012, 0.0011, 0.10], [0.0011, 0.0012, -0.03]])
    S = collision_surfaces(pts, GraspBatch.from_grasps([grasp]))[0]
    np.testing.assert_allclose(S, 0.10, atol=1e-7)


def test_grid_spec() -> None:
    spec = GridSpec()
    assert spec.shape == (9, 2) and spec.n_features == 18  # the measured default, 4 cm
    assert GridSpec(cell=0.01).shape == (36, 8)  # the paper-sized grid
    assert GridSpec.from_dict(spec.to_dict()) == spec
    assert GridSpec(cell=0.02) != spec
    assert GridSpec(x_half=0.04, y_half=0.04, cell=0.01).shape == (8, 8)
    with pytest.raises(InputError, match="cell"):
        GridSpec(cell=0.0)
    with pytest.raises(InputError, match="grid spec"):
        GridSpec.from_dict({**spec.to_dict(), "bogus": 1})
    with pytest.raises(InputError, match="points_W"):
        collision_surfaces(np.zeros((3, 2)), GraspBatch.from_grasps([]))
    assert collision_surfaces(np.zeros((0, 3)), GraspBatch.from_grasps([])).shape == (0, 18)
