"""Known answers for the geometric planner [Boularias, Bagnell, Stentz, AAAI 2014, *Planning*]."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.models import (
    HAND_DISTAL_JOINTS,
    HAND_PALM_FRAME,
    HAND_PROXIMAL_JOINTS,
    add_bh8,
)
from rockgrasp_drake.numerics.grasp import DEFAULT_OPENING, Grasp
from rockgrasp_drake.robot.planning import HandClosingPlanner, PerceivedScene, hand_model, sat
from rockgrasp_drake.robot.planning.plans import (
    MAX_OPENING,
    PAPER_OPENINGS,
    PlannerConfig,
    sweep_up_to,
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
    """The paper's 31-opening sweep (5-20 cm) and the default one, on a few grasps."""
    rng = np.random.default_rng(5)
    cloud = clutter_cloud(rng, rocks=12)
    planner = HandClosingPlanner(PerceivedScene(cloud))
    for grasp in random_grasps(rng, cloud, 4, 0.2):
        assert_same_plan(planner.plan(grasp), planner.plan(grasp, method="stepped"))
        paper = planner.plan(grasp, PAPER_OPENINGS)
        assert_same_plan(paper, planner.plan(grasp, PAPER_OPENINGS, method="stepped"))


def test_default_sweep_is_the_papers_up_to_the_max_opening():
    """The paper's sweep is 5 to 20 cm in 0.5 cm steps; the default stops at MAX_OPENING; a
    sweep that holds another's openings plans at least as well (its best is a maximum over
    more), and equally when the other's best opening is the overall best."""
    assert len(PAPER_OPENINGS) == 31
    assert (PAPER_OPENINGS[0], PAPER_OPENINGS[-1]) == (0.05, 0.2)
    np.testing.assert_allclose(np.diff(PAPER_OPENINGS), 0.005, atol=1e-9)
    default = PlannerConfig().openings
    assert default == tuple(o for o in PAPER_OPENINGS if o <= MAX_OPENING + 1e-9)
    assert default[-1] == MAX_OPENING and sweep_up_to(MAX_OPENING + 0.003) == default
    assert DEFAULT_OPENING == MAX_OPENING  # the sampler's opening is the planner's widest
    rng = np.random.default_rng(11)
    cloud = clutter_cloud(rng, rocks=10)
    scene = PerceivedScene(cloud)
    narrow = HandClosingPlanner(scene)
    paper = HandClosingPlanner(scene, PlannerConfig(openings=PAPER_OPENINGS))
    wider = 0
    for grasp in random_grasps(rng, cloud, 40, 0.2):
        mine, theirs = narrow.plan(grasp), paper.plan(grasp)
        assert mine.requested_opening <= MAX_OPENING
        np.testing.assert_array_equal(theirs.sweep_openings, PAPER_OPENINGS)
        assert theirs.quality >= mine.quality
        if theirs.requested_opening <= MAX_OPENING:
            assert theirs.quality == mine.quality and theirs.opening == mine.opening
        wider += theirs.requested_opening > MAX_OPENING
    assert wider > 0  # the paper's sweep did choose wider openings here


@pytest.mark.parametrize("bad", [0.01, 0.5, float("nan"), "wide"])
def test_a_sweep_outside_the_hand_is_refused(bad):
    with pytest.raises(InputError, match="max opening"):
        sweep_up_to(bad)


def test_planners_share_the_hand_tables_without_changing_plans():
    """The hand's tables (and the closing series built so far) are shared by every planner of a
    configuration: a planner built after others on another scene plans exactly as the first
    planner of a fresh process did, and the shared arrays cannot be written."""
    from rockgrasp_drake.robot.planning import stepped_reference

    rng = np.random.default_rng(21)
    cloud, other = clutter_cloud(rng), clutter_cloud(rng, rocks=12)
    grasps = random_grasps(rng, cloud, 12, 0.3)
    stepped_reference._hand_tables.cache_clear()
    first = [HandClosingPlanner(PerceivedScene(cloud)).plan(g) for g in grasps]
    for g in random_grasps(rng, other, 12, 0.3):
        HandClosingPlanner(PerceivedScene(other)).plan(g)
    later = HandClosingPlanner(PerceivedScene(cloud))
    assert later._series is HandClosingPlanner(PerceivedScene(other))._series
    for fresh, plan in zip(first, (later.plan(g) for g in grasps), strict=True):
        assert_same_plan(plan, fresh)
    with pytest.raises(ValueError, match="read-only"):
        later._q_prox[0] = 1.0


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


def _rotation(rng, vertical: bool) -> np.ndarray:
    """A random rotation, or one about z only (W's x and y then do not change along z)."""
    if vertical:
        t = rng.uniform(0, 2 * np.pi)
        return np.array([[np.cos(t), -np.sin(t), 0.0], [np.sin(t), np.cos(t), 0.0], [0, 0, 1]])
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _sat_axes(G: np.ndarray) -> np.ndarray:
    """Reference: the 15 unit SAT axes (rows, in the boxes' frame) of a part with axes G
    (columns, in the boxes' frame) against axis-aligned boxes; near-parallel pairs dropped."""
    e = np.eye(3)
    cross = [np.cross(e[i], G[:, j]) for i in range(3) for j in range(3)]
    cross = [c / np.linalg.norm(c) for c in cross if np.linalg.norm(c) > sat.AXIS_EPS]
    return np.array([*e, *G.T, *cross])


@pytest.mark.parametrize("vertical", [False, True])
def test_box_bands_are_the_intervals_at_both_radii(vertical):
    """The one-pass bands equal the intervals at ``radius ± tol`` on the 15 axes (to rounding),
    including axes the motion does not change (a vertical motion: all or nothing) and offsets
    within ``tol`` of contact on them."""
    rng = np.random.default_rng(4)
    tol = 1e-3
    W = _rotation(rng, vertical)  # the boxes' axes (rows) in the part frame F
    n, M, pairs = 12, 40, 3000
    center = rng.normal(0, 0.05, (n, 3))
    axis = np.stack([_rotation(rng, bool(k % 3 == 0)) for k in range(n)])  # some parallel edges
    half = rng.uniform(0.005, 0.05, (n, 3))
    centers_W = rng.normal(0, 0.05, (M, 3))
    half_B = rng.uniform(0.005, 0.05, (M, 3))
    part, box = rng.integers(0, n, pairs), rng.integers(0, M, pairs)
    if vertical:  # boxes whose offset along W's x (still) is within tol of contact
        edge = np.flatnonzero(rng.random(pairs) < 0.2)
        extra = []
        for q in edge:
            p, m = part[q], box[q]
            radius = np.abs((W @ axis[p])[0]) @ half[p] + half_B[m, 0]
            x = (W @ center[p])[0] + (radius + rng.uniform(-tol, tol)) * rng.choice([-1, 1])
            extra.append([x, *centers_W[m, 1:]])
        centers_W = np.vstack([centers_W, extra])
        half_B = np.vstack([half_B, half_B[box[edge]]])
        box[edge] = M + np.arange(edge.size)
    got = sat.box_bands(center, axis, half, part, box, centers_W, half_B, W, tol)
    ref = {1: np.empty((2, pairs)), -1: np.empty((2, pairs))}
    for q in range(pairs):
        p, m = part[q], box[q]
        g = W @ axis[p]
        L = _sat_axes(g)
        proj = L @ (centers_W[m] - W @ center[p])
        rate = L @ W[:, 2]
        radius = np.abs(L @ g) @ half[p] + np.abs(L) @ half_B[m]
        for sign in (1, -1):
            lo, hi = _intervals(proj[:, None], rate[:, None], radius[:, None] + sign * tol)
            ref[sign][:, q] = lo[0], hi[0]
    _assert_same_intervals((got[0], got[1]), (ref[1][0], ref[1][1]))
    _assert_same_intervals((got[2], got[3]), (ref[-1][0], ref[-1][1]))


def test_first_contacts_walks_each_query_to_its_first_sure_contact():
    """Per query: the first index (pairs in index order) whose sure band holds the offset, and
    as ties the pairs before it whose may band does (and whose W-axis bound holds it), as by
    testing every pair of the query."""
    rng = np.random.default_rng(8)
    tol = 0.01
    W = _rotation(rng, False)
    n, M, pairs, n_q = 10, 30, 600, 40
    center = rng.normal(0, 0.04, (n, 3))
    axis = np.stack([_rotation(rng, False) for _ in range(n)])
    half = rng.uniform(0.005, 0.03, (n, 3))
    centers_W = rng.normal(0, 0.04, (M, 3))
    half_B = rng.uniform(0.005, 0.03, (M, 3))
    part, box = rng.integers(0, n, pairs), rng.integers(0, M, pairs)
    index = np.sort(rng.integers(0, 50, pairs))
    bands = sat.box_bands(center, axis, half, part, box, centers_W, half_B, W, tol)
    w_lo = np.where(rng.random(pairs) < 0.9, bands[0] - 0.01, np.inf)  # some never candidates
    w_hi = bands[1] + 0.01
    first = rng.integers(0, pairs, n_q)
    end = np.minimum(first + rng.integers(0, 200, n_q), pairs)
    q_s = rng.normal(0, 0.05, n_q)
    none = 10**9
    k_sure, tie_q, tie_k, tie_t = sat.first_contacts(
        (center, axis, half),
        (part, box, index, w_lo, w_hi),
        (first, end),
        q_s,
        centers_W,
        half_B,
        W,
        tol,
        none,
    )
    ref_ties = []
    for q in range(n_q):
        t = np.arange(first[q], end[q])
        s = q_s[q]
        t = t[(w_lo[t] <= s) & (s <= w_hi[t])]
        sure = t[(bands[2, t] <= s) & (s <= bands[3, t])]
        k = index[sure].min() if sure.size else none
        assert k_sure[q] == k
        may = (bands[0, t] <= s) & (s <= bands[1, t]) & (index[t] < k)
        ref_ties += [(q, index[u], u) for u in t[may]]
    np.testing.assert_array_equal(np.array([tie_q, tie_k, tie_t]).T.reshape(-1, 3), ref_ties)
    assert len(ref_ties) > 10 and 10 < (k_sure < none).sum() < n_q


def _w_axis_reference(W, center, axis, half, centers_W, half_B, margin) -> tuple:
    """Reference: (parts, boxes) intervals of ``s`` on the boxes' 3 axes, radii + margin."""
    proj = centers_W.T[:, None, :] - (W @ center.T)[:, :, None]  # (3, n, M)
    rad = np.einsum("nij,nj->in", np.abs(W @ axis), half)
    radius = rad[:, :, None] + half_B.T[:, None, :] + margin
    lo, hi = _intervals(
        proj.reshape(3, -1), np.repeat(W[:, 2:3], proj[0].size, axis=1), radius.reshape(3, -1)
    )
    return lo.reshape(proj.shape[1:]), hi.reshape(proj.shape[1:])


@pytest.mark.parametrize("vertical", [False, True])
def test_broad_phase_pairs_are_the_w_axis_intervals(vertical):
    """The approach's and the closing's pair searches keep exactly the (part, column) pairs
    whose interval on the columns' own axes is non-empty and meets the part's offsets, with
    that interval; the closing's also drops the boxes of a chunk that misses a column."""
    rng = np.random.default_rng(6)
    W = _rotation(rng, vertical)
    n, M, margin = 30, 60, 1e-3
    center = rng.normal(0, 0.08, (n, 3))
    axis = np.stack([_rotation(rng, False) for _ in range(n)])
    half = rng.uniform(0.005, 0.03, (n, 3))
    centers_W = rng.normal(0, 0.08, (M, 3))
    half_B = rng.uniform(0.005, 0.03, (M, 3))
    s_lo, s_hi = rng.uniform(-0.2, 0.0, n), rng.uniform(0.0, 0.2, n)
    lo, hi = _w_axis_reference(W, center, axis, half, centers_W, half_B, margin)
    ok = (lo <= hi) & (lo <= s_hi[:, None]) & (hi >= s_lo[:, None])
    # The approach: one group holding every column, footprints that always overlap.
    wide = np.full((n, 2), np.inf)
    ids, spans = sat.approach_pairs(
        (center, axis, half, np.zeros(n, np.int64), -wide, wide, s_lo, s_hi),
        np.array([0, M]),
        np.arange(M),
        np.zeros((M, 2)),
        np.zeros((M, 2)),
        centers_W,
        half_B,
        W,
        margin,
    )
    np.testing.assert_array_equal(ids, np.nonzero(ok))
    np.testing.assert_allclose(spans, [lo[ok], hi[ok]], rtol=1e-12, atol=1e-12)
    # The closing: a chunk around all boxes (near the even columns), and one far away.
    big = (np.zeros((1, 3)), np.eye(3)[None], np.full((1, 3), 1.0))
    far = (np.full((1, 3), 100.0), np.eye(3)[None], np.full((1, 3), 1.0))
    chunks = tuple(np.concatenate(v) for v in zip(big, far, strict=True))
    chunks += (np.array([0, 0]), np.array([n, n]), np.array([0, 0]))
    chunks += (np.full(2, -np.inf), np.full(2, np.inf))
    even = np.arange(0, M, 2)
    ids, spans = sat.chunk_pairs(
        chunks,
        (center, axis, half, s_lo, s_hi),
        np.array([0, even.size]),
        even,
        centers_W,
        half_B,
        W,
        margin,
    )
    ok[:, 1::2] = False
    order = np.lexsort((np.nonzero(ok)[0], np.nonzero(ok)[1]))  # by column, then box
    np.testing.assert_array_equal(ids, np.array(np.nonzero(ok))[:, order])
    np.testing.assert_allclose(spans, [lo[ok][order], hi[ok][order]], rtol=1e-12, atol=1e-12)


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
