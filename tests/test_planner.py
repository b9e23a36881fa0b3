"""Known answers for the geometric planner [Boularias, Bagnell, Stentz, AAAI 2014, *Planning*]."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from rockgrasp_drake.errors import InputError
from rockgrasp_drake.grasp import Grasp
from rockgrasp_drake.planning import HandClosingPlanner, PerceivedScene, hand_model, sat
from rockgrasp_drake.station.models import (
    HAND_DISTAL_JOINTS,
    HAND_PALM_FRAME,
    HAND_PROXIMAL_JOINTS,
    add_bh8,
)

DOWN = (0.0, 0.0, -1.0)


def table_cloud(blocks=(), half=0.25, res=0.0025) -> np.ndarray:
    """A flat table z = 0 seen from above, raised to each block's top inside its x–y extent.

    ``blocks`` are ``(x_lo, x_hi, y_lo, y_hi, top)``.
    """
    g = np.arange(-half, half + 1e-9, res)
    X, Y = np.meshgrid(g, g, indexing="ij")
    Z = np.zeros_like(X)
    for x_lo, x_hi, y_lo, y_hi, top in blocks:
        inside = (x_lo <= X) & (x_hi >= X) & (y_lo <= Y) & (y_hi >= Y)
        Z[inside] = np.maximum(Z[inside], top)
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])


def clutter_cloud(rng: np.random.Generator, rocks: int = 8) -> np.ndarray:
    """Random ellipsoidal bumps ("rocks") on a table, seen from above."""
    g = np.arange(-0.2, 0.2 + 1e-9, 0.004)
    X, Y = np.meshgrid(g, g, indexing="ij")
    Z = np.zeros_like(X)
    for _ in range(rocks):
        cx, cy = rng.uniform(-0.1, 0.1, 2)
        rx, ry = rng.uniform(0.02, 0.05, 2)
        h = rng.uniform(0.03, 0.08)
        r2 = ((X - cx) / rx) ** 2 + ((Y - cy) / ry) ** 2
        Z = np.maximum(Z, np.where(r2 < 1, h * np.sqrt(np.clip(1 - r2, 0, 1)), 0))
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])


@pytest.fixture(scope="module")
def box_planner() -> HandClosingPlanner:
    return HandClosingPlanner(PerceivedScene(table_cloud([(-0.03, 0.03, -0.03, 0.03, 0.06)])))


def test_hand_kinematics_match_the_plant():
    """The numpy forward kinematics equal the MultibodyPlant's at random finger angles."""
    hand = hand_model()
    plant = MultibodyPlant(0.0)
    add_bh8(plant)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    P = plant.GetFrameByName(HAND_PALM_FRAME)
    rng = np.random.default_rng(3)
    for _ in range(5):
        qp, qd = rng.uniform(0, 2.4, 3), rng.uniform(0, 0.8, 3)
        for f in range(3):
            plant.GetJointByName(HAND_PROXIMAL_JOINTS[f]).set_angle(context, qp[f])
            plant.GetJointByName(HAND_DISTAL_JOINTS[f]).set_angle(context, qd[f])
        for f in range(3):
            X_PL, X_PD = hand.finger_poses(np.array([qp[f]]), np.array([qd[f]]), f)
            prox = plant.GetJointByName(HAND_PROXIMAL_JOINTS[f]).child_body().body_frame()
            dist = plant.GetJointByName(HAND_DISTAL_JOINTS[f]).child_body().body_frame()
            np.testing.assert_allclose(
                X_PL[0], plant.CalcRelativeTransform(context, P, prox).GetAsMatrix4(), atol=1e-12
            )
            np.testing.assert_allclose(
                X_PD[0], plant.CalcRelativeTransform(context, P, dist).GetAsMatrix4(), atol=1e-12
            )


def test_opening_is_fingertip_distance():
    """Flat fingers: thumb tip to F1/F2 midpoint = 2 × (knuckle 50 + 70 + 50 cos 42°) mm."""
    expected = 2 * (0.05 + 0.07 + 0.05 * np.cos(np.deg2rad(42.0)))
    assert hand_model().opening(np.array([0.0]))[0] == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("method", ["stepped", "vectorized"])
def test_lone_box_is_wrapped(box_planner: HandClosingPlanner, method: str):
    """Approached from above at its centre, wider than it: both finger sets wrap the box."""
    grasp = Grasp(DOWN, 0.0, 0.12, (0.0, 0.0, 0.06))
    plan = box_planner.simulate(grasp, method=method)
    assert np.all(plan.h > 0.5), plan.h
    assert plan.quality > 2.0
    assert plan.finger_contact.all()
    # Stopped at the faces: the final pose is free, one more finger step would touch.
    assert not box_planner.has_collision(plan.X_WP, plan.proximal, plan.distal)
    step = box_planner.config.finger_step
    for f in range(3):
        prox, dist = plan.proximal.copy(), plan.distal.copy()
        dist[f] = min(dist[f] + step, 0.84)
        if dist[f] < 0.84:
            assert box_planner.has_collision(plan.X_WP, prox, dist)


def test_blocked_thumb_gives_negative_h():
    """A tall block beside c on the thumb side stops the thumb above c: h_3 < 0."""
    scene = PerceivedScene(table_cloud([(0.06, 0.14, -0.05, 0.05, 0.10)]))
    planner = HandClosingPlanner(scene)
    grasp = Grasp(DOWN, 0.0, 0.16, (0.0, 0.0, 0.0))
    plan = planner.simulate(grasp, method="stepped")
    assert plan.h[2] < 0.0, plan.h
    assert plan.finger_contact[2]
    # The palm stopped on the block, high above c (the other fingers then close in the air).
    assert plan.palm_travel < -0.05
    assert_same_plan(planner.simulate(grasp, method="vectorized"), plan)


def _hand_points_P(q_prox: float, q_dist: float) -> list[np.ndarray]:
    """Surface samples of each finger in the palm-surface frame P (z along a)."""
    hand = hand_model()
    out = []
    for f in range(3):
        X_PL, X_PD = hand.finger_poses(np.array([q_prox]), np.array([q_dist]), f)
        pts = [
            local @ X[0, :3, :3].T + X[0, :3, 3]
            for X, local in ((X_PL, hand.proximal_samples[f]), (X_PD, hand.distal_samples[f]))
        ]
        out.append(np.concatenate(pts))
    return out


def test_flat_table_wide_opening_rests_on_plane():
    """Wide open (d = 20 cm) onto a bare table: the palm stops when the lowest finger corner
    reaches the plane; closing would push the tips into it, so they stay: each finger's best
    point is on the plane, h_i = a·(p−c)/‖p−c‖ = 0 (within one step of gap)."""
    planner = HandClosingPlanner(PerceivedScene(table_cloud()))
    plan = planner.simulate(Grasp(DOWN, 0.7, 0.20, (0.0, 0.0, 0.0)), method="stepped")
    k0 = planner.initial_proximal_index(0.20)
    assert plan.palm_travel == pytest.approx(-planner._reach[k0], abs=1.5e-3)
    # One finger step moves no finger point more than 0.2 m × finger_step (links < 0.2 m long).
    gap = max(planner.config.palm_step, 0.2 * planner.config.finger_step)
    assert np.all(plan.h <= 1e-9)
    assert np.all(plan.h >= -gap / 0.04), plan.h
    assert plan.quality == pytest.approx(0.0, abs=0.05)


def test_flat_table_narrow_opening_closes_in_the_air():
    """Narrower (d = 8 cm, fingers steep): touching the plane, closing lifts the tips, so every
    finger closes to its limits above the table. Closed form: palm height H = the hand's reach at
    q0, fingers at (2.44, 0.84), h_i = max (z_P − H) / ‖(x_P, y_P, z_P − H)‖ over the finger."""
    planner = HandClosingPlanner(PerceivedScene(table_cloud()))
    plan = planner.simulate(Grasp(DOWN, 0.7, 0.08, (0.0, 0.0, 0.0)), method="stepped")
    k0 = planner.initial_proximal_index(0.08)
    height = planner._reach[k0]
    np.testing.assert_allclose(plan.proximal, 2.44)
    np.testing.assert_allclose(plan.distal, 0.84)
    assert not plan.finger_contact.any()
    expected = []
    for pts in _hand_points_P(2.44, 0.84):
        v = pts - [0.0, 0.0, height]
        expected.append(np.max(v[:, 2] / np.linalg.norm(v, axis=1)))
    np.testing.assert_allclose(plan.h, expected, atol=0.02)
    assert np.all(plan.h < -0.5)


def assert_same_plan(fast, ref) -> None:
    """The vectorised plan is the stepped one: same floats, not merely close ones."""
    assert fast.quality == ref.quality
    assert fast.opening == ref.opening
    assert fast.palm_travel == ref.palm_travel
    assert fast.palm_blocked == ref.palm_blocked
    np.testing.assert_array_equal(fast.proximal, ref.proximal)
    np.testing.assert_array_equal(fast.distal, ref.distal)
    np.testing.assert_array_equal(fast.h, ref.h)
    np.testing.assert_array_equal(fast.finger_contact, ref.finger_contact)
    np.testing.assert_array_equal(fast.sweep_qualities, ref.sweep_qualities)


def random_grasps(rng: np.random.Generator, cloud: np.ndarray, n: int, tilt: float) -> list:
    """Grasps at random cloud points, approach tilted by ~``tilt`` rad, random rotations."""
    near = cloud[np.linalg.norm(cloud[:, :2], axis=1) < 0.12]
    out = []
    for _ in range(n):
        t = rng.normal(0.0, tilt, 2)
        a = np.array([t[0], t[1], -1.0])
        a /= np.linalg.norm(a)
        c = near[rng.integers(near.shape[0])]
        out.append(Grasp(tuple(a), float(rng.uniform(0, 2 * np.pi)), 0.12, tuple(c)))
    return out


@pytest.mark.parametrize("seed", [11, 12, 13, 14])
def test_vectorized_equals_stepped_on_random_clutter(seed: int):
    """4 clouds × 50 grasps (tilts up to ~35°), 7 openings each: identical plans and sweeps."""
    rng = np.random.default_rng(seed)
    cloud = clutter_cloud(rng)
    planner = HandClosingPlanner(PerceivedScene(cloud))
    openings = (0.05, 0.07, 0.09, 0.12, 0.15, 0.18, 0.2)
    for grasp in random_grasps(rng, cloud, 50, 0.3):
        ref = planner.plan(grasp, openings, method="stepped")
        assert_same_plan(planner.plan(grasp, openings), ref)


def test_vectorized_equals_stepped_full_sweep():
    """The default 31-opening sweep, on a few grasps."""
    rng = np.random.default_rng(5)
    cloud = clutter_cloud(rng, rocks=12)
    planner = HandClosingPlanner(PerceivedScene(cloud))
    for grasp in random_grasps(rng, cloud, 4, 0.2):
        assert_same_plan(planner.plan(grasp), planner.plan(grasp, method="stepped"))


@pytest.mark.parametrize("rotation", [0.0, 0.7, np.pi / 2])
@pytest.mark.parametrize("opening", [0.06, 0.12, 0.2])
def test_vectorized_equals_stepped_on_analytic_scenes(box_planner, rotation, opening):
    """Exact-contact ties: a vertical approach onto the lone box, the blocked thumb and the bare
    table, with the hand's faces parallel to the columns' (rotations 0 and 90°), and grazing
    offsets that put a finger's side face on a column face."""
    table = HandClosingPlanner(PerceivedScene(table_cloud()))
    blocked = HandClosingPlanner(PerceivedScene(table_cloud([(0.06, 0.14, -0.05, 0.05, 0.10)])))
    cases = [
        (box_planner, (0.0, 0.0, 0.06)),
        (box_planner, (0.03, 0.0, 0.06)),
        (box_planner, (0.0, 0.03 - 0.025 - 0.012, 0.06)),  # F1's side face on the box's face
        (blocked, (0.0, 0.0, 0.0)),
        (table, (0.0, 0.0, 0.0)),
        (table, (0.013, -0.021, 0.0)),
    ]
    for planner, contact in cases:
        for approach in (DOWN, (0.3, 0.0, -1.0)):
            a = np.asarray(approach) / np.linalg.norm(approach)
            grasp = Grasp(tuple(a), rotation, opening, contact)
            assert_same_plan(
                planner.simulate(grasp, method="vectorized"),
                planner.simulate(grasp, method="stepped"),
            )


def _intervals(proj, rate, radius):
    """Reference: per pair, the ``s`` with ``|proj − s·rate| ≤ radius`` on every axis (rows)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        still = np.abs(rate) < 1e-12
        a, b = (proj - radius) / rate, (proj + radius) / rate
        inside = np.abs(proj) <= radius
        lo = np.where(still, np.where(inside, -np.inf, np.inf), np.minimum(a, b))
        hi = np.where(still, np.where(inside, np.inf, -np.inf), np.maximum(a, b))
    return lo.max(axis=0), hi.min(axis=0)


def _assert_same_intervals(got, ref) -> None:
    (lo, hi), (ref_lo, ref_hi) = got, ref
    empty = ref_lo > ref_hi
    np.testing.assert_array_equal(lo > hi, empty)
    np.testing.assert_allclose(lo[~empty], ref_lo[~empty], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(hi[~empty], ref_hi[~empty], rtol=1e-12, atol=1e-12)


def _interval_data(rng, n_axes: int, tol: float) -> tuple:
    """Offsets, rates (a fifth of them 0) and radii, some offsets at rest within tol of contact."""
    proj = rng.normal(0.0, 0.1, (n_axes, 4000))
    rate = rng.normal(0.0, 1.0, (n_axes, 4000))
    rate[rng.random(rate.shape) < 0.2] = 0.0
    radius = rng.uniform(0.05, 0.15, (n_axes, 4000))
    edge = rng.random(proj.shape) < 0.05
    proj[edge] = radius[edge] + rng.uniform(-tol, tol, int(edge.sum()))
    return proj, rate, radius


def test_line_bands_are_the_intervals_at_both_radii():
    """The one-pass bands equal the intervals at ``radius ± tol`` (to rounding), including axes
    the motion does not change (rate 0: all or nothing) and offsets within ``tol`` of contact."""
    tol = 1e-3
    proj, rate, radius = _interval_data(np.random.default_rng(4), 15, tol)
    may, sure = sat.line_bands(proj, rate, radius, tol)
    _assert_same_intervals(may, _intervals(proj, rate, radius + tol))
    _assert_same_intervals(sure, _intervals(proj, rate, radius - tol))


@pytest.mark.parametrize("rate", [(0.3, -0.5, 0.81), (0.0, 0.0, 1.0), (0.0, -0.6, -0.8)])
def test_axis_intervals_with_shared_rates(rate):
    """Rates shared by all pairs (the columns' axes), vertical approaches included."""
    proj, _, radius = _interval_data(np.random.default_rng(6), 3, 1e-3)
    r = np.array(rate)
    _assert_same_intervals(
        sat.axis_intervals(proj, r, radius), _intervals(proj, r[:, None], radius)
    )


@pytest.mark.parametrize("cloud", [np.full((10, 3), np.nan), np.zeros((0, 3)), np.zeros((5, 2))])
def test_bad_cloud_raises(cloud):
    with pytest.raises(InputError):
        PerceivedScene(cloud)


def test_bad_opening_and_method_raise(box_planner: HandClosingPlanner):
    grasp = Grasp(DOWN, 0.0, 0.12, (0.0, 0.0, 0.06))
    with pytest.raises(InputError):
        box_planner.simulate(grasp, opening=0.5)
    with pytest.raises(InputError):
        box_planner.simulate(grasp, method="exact")


def test_scene_graph_is_built_on_first_query():
    """The vectorised method needs no SceneGraph unless a step is within the tie tolerance; the
    stepped method builds it (registering every column) on its first query."""
    rng = np.random.default_rng(21)
    cloud = clutter_cloud(rng)
    planner = HandClosingPlanner(PerceivedScene(cloud))
    grasp = random_grasps(rng, cloud, 1, 0.3)[0]
    fast = planner.plan(grasp)
    assert fast.queries == 0
    assert planner._scene_graph is None
    ref = planner.plan(grasp, method="stepped")
    assert planner._scene_graph is not None
    assert_same_plan(fast, ref)


def test_ties_are_resolved_on_their_own_columns(monkeypatch):
    """Exact-contact ties amid a rough floor of hundreds of columns: the hand landing on the lone
    box's top (approach), and F1 closing with its inner side face in the plane of the box's face
    (c_y = 0.03 − 0.025 + 0.012; closing). The vectorised method agrees with the stepped one,
    never builds the SceneGraph of every column, and puts each tie to a SceneGraph holding the
    hand and that step's tie columns only (a few registered, not the scene's hundreds). How fast
    that is is measured by ``rockgrasp bench planner``, not here."""
    cloud = table_cloud([(-0.03, 0.03, -0.03, 0.03, 0.06)])
    far = np.abs(cloud[:, :2]).max(axis=1) > 0.17
    cloud[far, 2] = np.random.default_rng(0).uniform(0.0, 0.02, int(far.sum()))
    scene = PerceivedScene(cloud)
    assert len(scene) > 400
    fast, ref = HandClosingPlanner(scene), HandClosingPlanner(scene)
    calls = []

    def recorded(name):
        method = getattr(fast, name)

        def run(*args):
            calls.append(name)
            return method(*args)

        return run

    for name in ("_tie_graph_with", "_any_collision", "_colliding_fingers"):
        monkeypatch.setattr(fast, name, recorded(name))
    queries = 0
    for contact in [(0.0, 0.0, 0.06), (0.03, 0.0, 0.06), (0.0, 0.03 - 0.025 + 0.012, 0.06)]:
        for rotation in (0.0, 0.7, np.pi / 2):
            for opening in (0.06, 0.12, 0.2):
                grasp = Grasp(DOWN, rotation, opening, contact)
                plan = fast.simulate(grasp)
                queries += plan.queries
                assert_same_plan(plan, ref.simulate(grasp, method="stepped"))
    assert fast._scene_graph is None
    assert 0 < int(fast._tie_graph._registered.sum()) <= 10
    # A tie is one registration (the tie graph when new, and the tie columns) and one query.
    assert calls[0::2] == ["_tie_graph_with"] * queries
    assert "_any_collision" in calls[1::2]
    assert "_colliding_fingers" in calls[1::2]
