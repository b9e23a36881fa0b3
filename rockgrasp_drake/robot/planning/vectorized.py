"""The grasp planner's vectorised method: the stepped reference's answers from exact geometry.

``method="vectorized"`` (the planner's default) gives the same plans as the time-stepped
reference (:mod:`.stepped_reference`) on the same grids, bit for bit, from exact box geometry,
for all openings of a sweep at once [paper, *Planning*]. Its per-grasp work runs in numba
kernels (the pair searches, separating-axis tests and the approach's rounds in :mod:`.sat`, the
arithmetic around them in :mod:`.compiled`: the numpy code's element-wise operations in its
order, so the same floats); numpy keeps the matrix products, whose BLAS rounding a loop would
not reproduce. Both methods start at the same ``s0`` and share the quality routine.

* *Approach.* Along the line ``s ↦ X_WH·T(0, 0, s)`` every (hand box, nearby column) pair
  overlaps on an exact interval of ``s`` (separating axes, each linear in ``s``); the motor
  housing (a cylinder about ``a``) likewise from the column's lowest and highest points over its
  disk (:mod:`.housing`). The first colliding step of an opening is the first grid point
  ``s0 + k·palm_step`` inside any interval of its parts (palm, and the fingers at that opening's
  start angles); only columns whose footprint across ``a`` overlaps a part's are paired with it.
  A pair's interval on W's axes alone (cheap, and containing the exact one) bounds where it can
  start, so the exact test runs on the pairs that can start near an opening's lowest bound, then
  on those that can start before the first sure contact so found (every later pair is
  irrelevant).
* *Closing.* The finger boxes at every grid angle are tabulated once in P (coupled phase; distal
  alone, in the proximal link's frame). Every (finger box at a grid index, nearby column) pair
  touches on an exact interval of palm offsets ``s``, computed once per grasp and shared by all
  openings: an opening's finger stops before the first index past its start whose interval holds
  its palm stop, as in the stepped search. The distal phase does the same about each distinct
  held proximal index. A broad phase (W-axis intervals of bounding boxes of consecutive grid
  poses, then of the boxes; the coupled phase's bounding boxes, like the approach's hand parts,
  depend only on the sweep's start indices and are kept from the last grasp; a distal series'
  boxes and bounds, on the hand alone, are built once per planner) leaves few pairs. Matching
  sorts them by (series, index): a query's candidates are a contiguous suffix of its series'
  block, walked in index order up to its first sure contact; the 15-axis test runs on a pair
  when a query whose offset lies in its W-axis bound first reaches it.
* *Quality.* ``h`` is evaluated in H on tabulated sample points with element-wise operations, by
  one routine for both methods and all openings at once, so the floats agree exactly.
* *Ties.* The reference decides exact contact in its own floating point (FCL counts touching
  boxes as colliding). A pose within ``_BOX_TOL`` (boxes) or ``_HOUSING_TOL`` (housing, libccd) of
  contact is ambiguous, and only ambiguous steps are put to a QueryObject, with the stepped
  method's own query; so the answers are the reference's, exact contact included. At such a step
  no pair surely collides (that step would be a sure hit) and every surely free pair is free in
  FCL too (the premise of deciding the other steps without a query), so the step's answer is
  decided by its tie pairs alone, each tested by FCL exactly as in the full SceneGraph (same
  shapes and poses, hand registered first, columns anchored). The query therefore runs in a
  *tie graph* (:class:`.HandGraph`): the hand, and only the columns of the ties met so far,
  registered through its context as ties need them (any further column is a surely free one,
  which cannot change an answer), never the scene's thousands.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform

from rockgrasp_drake.robot.planning import compiled, sat
from rockgrasp_drake.robot.planning.bh8_model import N_FINGERS, finger_sweep
from rockgrasp_drake.robot.planning.closing_series import ClosingSeries
from rockgrasp_drake.robot.planning.hand_graph import HandGraph
from rockgrasp_drake.robot.planning.housing import disk_column_z_range
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene
from rockgrasp_drake.robot.planning.plans import PlannerConfig, Sweep
from rockgrasp_drake.robot.planning.stepped_reference import SteppedReference

__all__ = ["VectorizedPlanner"]

#: Box–box poses within this gap [m] of contact are left to the QueryObject (FCL's box–box test is
#: analytic, good to ~1e-15 m at these sizes).
_BOX_TOL = 1e-9
#: The same for the cylindrical motor housing, which FCL tests with libccd (tolerance ~1e-6 m).
_HOUSING_TOL = 1e-5
#: The approach's first exact round tests, per opening, the pairs whose W-axis bound starts within
#: this palm offset [m] of the opening's lowest bound (a few palm steps: the bound is near tight).
_ROUND1 = 0.003
#: "No colliding step": larger than any grid index.
_NONE = np.iinfo(np.int64).max // 4


def _posed_boxes(pairs: list, X: np.ndarray) -> tuple:
    """Box shapes ``(shape, X_LG)`` posed by link poses X (K, 4, 4): centres (K, n, 3), axes
    (K, n, 3, 3) and half-sizes (n, 3)."""
    X_G = np.stack([X @ X_LG for _, X_LG in pairs], axis=1)  # (K, n, 4, 4)
    half = np.array([[s.width(), s.depth(), s.height()] for s, _ in pairs]) / 2
    return X_G[..., :3, 3], X_G[..., :3, :3], half


class VectorizedPlanner(SteppedReference):
    """The stepped reference extended by the vectorised method (:meth:`_simulate_vectorized`).

    Its ties are the reference's own queries (:meth:`_palm_step_collides`,
    :meth:`_colliding_fingers`), put to the tie graph, built on the first tie; the box tables
    are built with the planner, the hand parts of the last sweep's start indices are kept.
    """

    def __init__(self, scene: PerceivedScene, config: PlannerConfig | None = None) -> None:
        super().__init__(scene, config)
        self._tie_graph: HandGraph | None = None  # the hand, and the columns of the ties so far
        self._last_k0: tuple = (None, None)  # the last sweep's openings and start indices
        self._last_parts: tuple = (None, None)  # the last approach's start indices and parts

    def _build_hand_tables(self) -> None:
        """The reference's hand tables, the box tables and the closing's series (which
        depend on the hand alone, so the series built for one scene serve every other)."""
        super()._build_hand_tables()
        self._build_box_tables()
        self._series = ClosingSeries(
            self._coupled_arrays,
            self._distal_arrays,
            self._X_PL_stack,
            self._j_start,
            self._q_prox.size - 1,
            self._q_dist.size - 1,
        )

    def _build_box_tables(self) -> None:
        """The vectorised method's hand geometry, as boxes in P (centre, axes, half-sizes).

        Palm boxes and the motor housing (a cylinder about P's z); per finger, its link boxes at
        every proximal grid angle with the distal coupled (``_coupled_arrays``: centres (F, K,
        n, 3), axes (F, K, n, 3, 3), half-sizes (F, n, 3), proximal boxes first), the distal
        boxes at every distal grid angle in the proximal link's frame (``_distal_arrays``), and
        the region that holds the finger at any angles (``_sweep_arrays``:
        :func:`.bh8_model.finger_sweep`).
        """
        hand = self.hand
        palm_box = [(s, X) for s, X in hand.palm_shapes if isinstance(s, Box)]
        housing = [(s, X) for s, X in hand.palm_shapes if not isinstance(s, Box)]
        center, axes, half = _posed_boxes(palm_box, np.eye(4)[None])
        self._palm_boxes = (center[0], axes[0], half)
        self._housing = []
        for shape, X in housing:
            if not np.allclose(np.abs(X[:3, 2]), [0.0, 0.0, 1.0], atol=1e-12):
                raise NotImplementedError("cylinders must be aligned with the approach")
            self._housing.append((X[:3, 3], shape.radius(), shape.length() / 2))
        # Per housing: centre height, half-length and the margin of its height bound.
        self._housing_z = np.array(
            [(c[2], half_len, 2 * _HOUSING_TOL) for c, _, half_len in self._housing]
        ).reshape(-1, 3)
        coupled, distal_L = [], []
        for f in range(N_FINGERS):
            cp, ap, hp = _posed_boxes(hand.proximal_shapes[f], self._X_PL_np[f])
            cd, ad, hd = _posed_boxes(hand.distal_shapes[f], self._X_PDc_np[f])
            center = np.concatenate([cp, cd], axis=1)
            axes = np.concatenate([ap, ad], axis=1)
            coupled.append((center, axes, np.concatenate([hp, hd])))
            distal_L.append(_posed_boxes(hand.distal_shapes[f], hand.distal[f].poses(self._q_dist)))
        # The same tables stacked over fingers (all fingers have the same shapes and samples).
        sweep = [finger_sweep(hand, f) for f in range(N_FINGERS)]
        self._sweep_arrays = tuple(np.array(v) for v in zip(*sweep, strict=True))
        self._coupled_arrays = tuple(np.stack(v) for v in zip(*coupled, strict=True))
        self._distal_arrays = tuple(np.stack(v) for v in zip(*distal_L, strict=True))

    def _tie_graph_with(self, columns: np.ndarray) -> HandGraph:
        """The vectorised method's tie graph (the hand alone when built, on first use) with the
        columns ``columns`` registered, besides those registered for earlier ties."""
        if self._tie_graph is None:
            self._tie_graph = HandGraph(self.hand, self.scene, all_columns=False)
        self._tie_graph.add_columns(columns)
        return self._tie_graph

    # -------------------------------------------------------------------- approach --

    def _approach_parts(self, kk: np.ndarray) -> tuple:
        """The approach's hand parts for start indices ``kk``: box centres, axes and half-sizes
        in P (= H's orientation; the palm's, then by finger, link box, opening), each box's
        opening (−1: the palm's) and group (palm; each link over all openings), its footprint
        across ``a`` (lo, hi), and the groups' then housings' footprints, and the number of
        links. The same every grasp of a sweep, so the last ones are kept."""
        key = tuple(kk.tolist())
        if self._last_parts[0] != key:
            n_open = kk.size
            pc, pa, ph = self._palm_boxes
            fc, fa, fh = self._coupled_arrays
            n_links = N_FINGERS * fh.shape[1]
            n_palm = len(pc)
            center = np.concatenate([pc, fc[:, kk].transpose(0, 2, 1, 3).reshape(-1, 3)])
            axis = np.concatenate([pa, fa[:, kk].transpose(0, 2, 1, 3, 4).reshape(-1, 3, 3)])
            half = np.concatenate([ph, np.repeat(fh.reshape(-1, 3), n_open, axis=0)])
            owner = np.concatenate([np.full(n_palm, -1), np.tile(np.arange(n_open), n_links)])
            group = np.concatenate(
                [np.zeros(n_palm, np.int64), 1 + np.repeat(np.arange(n_links), n_open)]
            )
            reach = np.einsum("nij,nj->ni", np.abs(axis[:, :2, :]), half)
            part_lo, part_hi = center[:, :2] - reach, center[:, :2] + reach
            starts = np.r_[0, n_palm + n_open * np.arange(n_links)]
            g_lo = [np.minimum.reduceat(part_lo, starts)]
            g_hi = [np.maximum.reduceat(part_hi, starts)]
            for c, r, _ in self._housing:
                g_lo.append((c[:2] - r)[None])
                g_hi.append((c[:2] + r)[None])
            parts = (center, axis, half, owner, group, part_lo, part_hi)
            parts += (np.concatenate(g_lo), np.concatenate(g_hi), n_links)
            self._last_parts = (key, parts)
        return self._last_parts[1]

    def _approach_vectorized(self, X_WH: RigidTransform, k0s: list[int], scene_H: tuple) -> tuple:
        """The stepped approach's (s, blocked) for every start index in ``k0s`` at once, as
        arrays over openings.

        Parts: the palm's boxes and the motor housing (shared by all openings) and each finger
        link at every opening's start angles, paired with nearby columns
        (:meth:`_approach_pairs`). Each pair's exact interval of palm offsets in contact,
        widened and narrowed by the tie tolerance, gives the first step that may / surely
        collides; steps between the two that lie in a pair's "may" interval are put to the
        QueryObject (:meth:`_approach_ties`).

        Most pairs cannot be an opening's first contact, so the exact test runs in two rounds
        behind a cheap bound: the pair's interval on W's axes alone (the columns' faces; for the
        housing, the column's height range), which contains the exact one. Round 1 tests, per
        opening, the pairs whose bound starts within ``_ROUND1`` of the opening's lowest bound;
        the first sure contact found caps the stop, and round 2 tests only the remaining pairs
        whose bound starts before the cap (a pair starting later cannot change the answer).
        """
        cfg = self.config
        _, _, W, centers_W = scene_H
        n_open = len(k0s)
        kk = np.asarray(k0s, dtype=np.int64)
        s0 = self._start_travels(scene_H, kk)
        kmax = np.maximum(np.ceil((cfg.travel_past - s0) / cfg.palm_step - 1e-9), 0.0)
        s_end = np.minimum(s0 + kmax * cfg.palm_step, cfg.travel_past)
        boxes, (part, col, lo, own) = self._approach_pairs(kk, s0, s_end, scene_H)
        bands = np.empty((4, part.size))  # may lo, hi, sure lo, hi
        rounds = np.zeros(part.size, np.int8)  # the round that tested a pair (0: none)
        k_may = np.full(n_open, _NONE)
        k_sure = np.full(n_open, _NONE)
        grid = (cfg.palm_step, cfg.travel_past)
        for r in (1, 2):
            sat.approach_select(
                r, (lo, own), (s0, kmax, s_end), k_sure, grid, _ROUND1, _NONE, rounds
            )
            self._housing_bands(scene_H, part, col, rounds == r, bands)
            sat.approach_round(
                r,
                boxes,
                (part, col, own),
                bands,
                rounds,
                (s0, kmax),
                (centers_W, self._scene_half, W, _BOX_TOL),
                grid,
                _NONE,
                k_may,
                k_sure,
            )
        k_hit = self._approach_ties(X_WH, k0s, (s0, kmax), k_may, k_sure, (bands, rounds, own, col))
        return compiled.approach_stops(s0, kmax, k_hit, cfg.palm_step, cfg.travel_past, _NONE)

    def _approach_pairs(self, kk: np.ndarray, s0, s_end, scene_H: tuple) -> tuple:
        """The approach's hand boxes (centres, axes, half-sizes: :meth:`_approach_parts` for
        start indices ``kk``) and its (part, column) pairs: part (``−1 − h`` for housing h),
        column, W-axis bound's lower end and opening (−1: shared by all) per pair.

        A part is paired with the columns whose footprint across ``a`` overlaps its own (two
        levels: a bounding rectangle per link over all openings first) and whose bound (W's
        axes only for boxes; the column's z range in H for housings) meets the offsets its
        openings travel (``s0`` … ``s_end``; the palm's: all).
        """
        _, centers_H, W, centers_W = scene_H
        center, axis, half, owner, group, part_lo, part_hi, g_lo, g_hi, n_links = (
            self._approach_parts(kk)
        )
        # The columns' bounding boxes in H, grown by a margin (rounding is then immaterial).
        margin = 1e-6
        extent = self._scene_half @ np.abs(W)
        box_lo, box_hi, g_ptr, m_of = compiled.footprint_groups(
            centers_H, extent, g_lo, g_hi, margin
        )
        s_a = np.where(owner < 0, s0.min(), s0[owner]) - 1e-12
        s_b = np.where(owner < 0, s_end.max(), s_end[owner]) + 1e-12
        ids, spans = sat.approach_pairs(
            (center, axis, half, group, part_lo, part_hi, s_a, s_b),
            g_ptr,
            m_of,
            box_lo,
            box_hi,
            centers_W,
            self._scene_half,
            W,
            2 * _BOX_TOL,
        )
        pairs = compiled.approach_pair_list(
            ids,
            spans,
            owner,
            (g_ptr, m_of, n_links + 1),
            self._housing_z,
            centers_H,
            extent,
            (s0.min() - 1e-12, s_end.max() + 1e-12),
        )
        return (center, axis, half), pairs

    def _approach_ties(self, X_WH, k0s, openings: tuple, k_may, k_sure, tested: tuple):
        """The first colliding step per opening: ``k_sure``, or an earlier step, from
        ``k_may`` on, that lies in the may band of one of the pairs the rounds tested and at
        which the stepped method's query, in the tie graph with those pairs' columns, finds a
        collision (asked in step order). ``openings`` = (s0, kmax); ``tested`` = (bands,
        rounds, opening, column) of the approach's pairs."""
        cfg = self.config
        s0, kmax = openings
        bands, rounds, own, col = tested
        k_hit = k_sure.copy()
        near = np.flatnonzero(k_may < k_sure)
        if near.size:  # the tested pairs' may bands (and owners, columns)
            tested = np.concatenate([np.flatnonzero(rounds == 1), np.flatnonzero(rounds == 2)])
            t_lo, t_hi, t_own, t_col = bands[0, tested], bands[1, tested], own[tested], col[tested]
        for i in near:  # near-contact steps: ask the QueryObject
            s0_i, kmax_i = float(s0[i]), int(kmax[i])
            ks = np.arange(k_may[i], min(int(k_hit[i]), kmax_i + 1))
            s_k = np.minimum(s0_i + ks * cfg.palm_step, cfg.travel_past)
            mine = (t_own < 0) | (t_own == i)
            ties = (s_k[:, None] >= t_lo[mine] - 1e-12) & (s_k[:, None] <= t_hi[mine] + 1e-12)
            cols = t_col[mine]
            for r in np.flatnonzero(ties.any(axis=1)):  # in order, with the step's tie columns
                graph = self._tie_graph_with(cols[ties[r]])
                if self._palm_step_collides(graph, X_WH, s0_i, int(ks[r]), k0s[i]):
                    k_hit[i] = ks[r]
                    break
        return k_hit

    def _housing_bands(self, scene_H, part, col, sel, bands: np.ndarray) -> None:
        """The exact contact intervals of palm offsets of the housing's (part ``−1 − h``,
        column) pairs among those ``sel``, widened and narrowed by the tie tolerance, into their
        columns of ``bands`` (rows may lo, hi, sure lo, hi)."""
        _, centers_H, W, _ = scene_H
        for h, (c, r, half_len) in enumerate(self._housing):
            here = np.flatnonzero(sel & (part == -1 - h))
            if here.size == 0:
                continue
            m = col[here]
            rel = centers_H[m] - [c[0], c[1], 0.0]
            signs = (1.0, -1.0)  # may, sure
            z_lo, z_hi = disk_column_z_range(
                rel, self._scene_half[m], W, [r + sign * _HOUSING_TOL for sign in signs]
            )
            for k, sign in enumerate(signs):
                bands[2 * k, here] = z_lo[k] - c[2] - half_len - sign * _HOUSING_TOL
                bands[2 * k + 1, here] = z_hi[k] - c[2] + half_len + sign * _HOUSING_TOL

    # --------------------------------------------------------------------- closing --

    def _near_columns(self, centers_H: np.ndarray, W: np.ndarray, s_lo: float, s_hi: float):
        """(3, M) whether column m is within reach of finger f, at any joint angles, for some
        palm offset in ``[s_lo, s_hi]``: the finger's sweep sphere about its proximal joint (and
        its slab along the joint axis) at the middle offset, grown by half the range
        (:func:`.compiled.near_columns`)."""
        mid, grow = (s_lo + s_hi) / 2, (s_hi - s_lo) / 2
        return compiled.near_columns(centers_H, W, self._scene_half, self._sweep_arrays, mid, grow)

    def _contact_steps(
        self, scene_H, near, boxes: tuple, chunks: tuple, queries: tuple, collides
    ) -> np.ndarray:
        """First grid index each query's finger collides at, along one series of finger poses.

        ``boxes`` = (centres (n, 3), axes (n, 3, 3), half-sizes (n, 3) in P at ``s = 0``, finger
        (n,), series (n,), index (n,), run (n,)): box b stands on grid index ``index[b]`` of its
        series (a series is a finger's coupled closing, or its distal closing about a held
        proximal link); a run is a contiguous block of boxes of one link of one series at
        consecutive indices (the broad phase bounds runs piecewise, by ``chunks``:
        :func:`.closing_series.chunks` of ``boxes``).
        ``queries`` = (series (Q,), palm offset s (Q,), first index (Q,)). Returns per query the
        first index ≥ its first index at which any box of its series touches a column ``near``
        its finger (``_NONE`` if none), with the palm at ``s``.

        Each (box, column) pair's exact interval of palm offsets in contact is shared by every
        query of the series. :func:`.sat.closing_pairs` prunes pairs first, by a test exact on
        W's axes (the columns' faces) for a box moving along ``a`` (the interval of offsets over
        which its extent along each W axis overlaps the column's), applied to the bounding boxes
        ``chunks`` of consecutive boxes of a run, then to the boxes of the chunks that pass, with
        the columns ``near`` the box's finger; it sorts them by (series, index), and
        :func:`.sat.first_contacts` walks each query's pairs in index order up to its first
        sure contact, computing a pair's exact interval when a query whose offset lies in its
        W-axis bound first meets it. Within the tie tolerance the answer is ``collides(q,
        index, columns)`` (the stepped method's query, in the tie graph with ``columns``: those
        of the query's tie pairs at that index), asked in index order.
        """
        _, _, W, centers_W = scene_H
        center, axis, half, finger, series, index, _ = boxes
        q_series, q_s, _ = queries
        out = np.full(q_series.size, _NONE)
        if center.shape[0] == 0 or q_series.size == 0:
            return out
        pairs, blocks = sat.closing_pairs(
            (center, axis, half, finger, series, index),
            chunks,
            near,
            queries,
            centers_W,
            self._scene_half,
            W,
            2 * _BOX_TOL,
        )
        col = pairs[1]
        out, tie_q, tie_k, tie_t = sat.first_contacts(
            (center, axis, half),
            pairs,
            blocks,
            q_s,
            centers_W,
            self._scene_half,
            W,
            _BOX_TOL,
            _NONE,
        )
        for q in np.unique(tie_q):  # near-contact steps: ask the QueryObject, in order
            mine = tie_q == q
            ks, cols = tie_k[mine], col[tie_t[mine]]
            for k in np.unique(ks):
                if collides(int(q), int(k), cols[ks == k]):
                    out[q] = k
                    break
        return out

    def _close_vectorized(self, X_WH, stops: np.ndarray, k0: np.ndarray, scene_H) -> tuple:
        """The stepped closing of every opening (palm offsets ``stops``, start indices ``k0``):
        per opening and finger, (final proximal index, distal free index, distal start index,
        contact), each (n, 3).

        The coupled phase tests each finger's boxes at every grid index past the smallest start
        (one series per finger); the distal phase, the distal boxes at every distal index about
        each distinct held proximal index (one series per finger and index), with the held
        proximal link standing at the first distal index. (Its pose is the same at every distal
        index: a tie of it is decided there, by the first query, so the later ones need only the
        distal link's tie columns.)
        """
        n_open = stops.size
        n_prox = self._q_prox.size - 1
        n_dist = self._q_dist.size - 1
        _, centers_H, W, _ = scene_H
        near = self._near_columns(centers_H, W, float(stops.min()), float(stops.max()))
        fingers = np.arange(N_FINGERS)

        def X_WP(i: int) -> RigidTransform:
            return X_WH @ RigidTransform([0.0, 0.0, float(stops[i])])

        # Coupled phase: query q = 3·i + f.
        boxes, chunks = self._series.coupled(int(k0.min()) + 1)
        q_f = np.tile(fingers, n_open)
        q_i = np.repeat(np.arange(n_open), N_FINGERS)

        def collides0(q: int, k: int, columns: np.ndarray) -> bool:
            f, i = int(q_f[q]), int(q_i[q])
            X = X_WP(i)
            graph = self._tie_graph_with(columns)
            poses = graph.poses()
            poses.set_value(graph.palm, X)
            poses.set_value(graph.prox[f], X @ self._X_PL[f][k])
            poses.set_value(graph.dist[f], X @ self._X_PDc[f][k])
            return f in self._colliding_fingers(graph)

        queries = (q_f, stops[q_i], k0[q_i] + 1)
        hit = self._contact_steps(scene_H, near, boxes, chunks, queries, collides0)
        k_prox, contact, j_start, (u_f, u_k), (a_i, a_f, q_series) = compiled.distal_queries(
            hit, self._j_start, n_prox, n_dist, _NONE
        )
        free = j_start.copy()
        if a_i.size:
            active = (a_i, a_f)
            boxes, chunks = self._series.distal(u_f, u_k)

            def collides1(q: int, j: int, columns: np.ndarray) -> bool:
                f, i = int(a_f[q]), int(a_i[q])
                X = X_WP(i)
                X_WL = X @ self._X_PL[f][int(k_prox[i, f])]
                graph = self._tie_graph_with(columns)
                poses = graph.poses()
                poses.set_value(graph.palm, X)
                poses.set_value(graph.prox[f], X_WL)
                poses.set_value(graph.dist[f], X_WL @ self._X_LD[f][j])
                return f in self._colliding_fingers(graph)

            queries = (q_series, stops[a_i], j_start[active] + 1)
            hit_d = self._contact_steps(scene_H, near, boxes, chunks, queries, collides1)
            free[active] = np.where(hit_d < _NONE, hit_d - 1, n_dist)
            contact[active] |= hit_d < _NONE
        return k_prox, free, j_start, contact

    def _simulate_vectorized(self, grasp, openings) -> Sweep:
        """Every opening of ``openings`` by the vectorised method."""
        ds = np.asarray(openings, dtype=np.float64)
        key = tuple(ds.tolist())
        if self._last_k0[0] != key:  # a sweep is usually the same every grasp: index it once
            k0 = np.array([self.initial_proximal_index(d) for d in key], dtype=np.int64)
            k0.setflags(write=False)
            self._last_k0 = (key, k0)
        k0 = self._last_k0[1]
        X_WH = grasp.X_WH()
        start = self._queries
        scene_H = self._scene_in_H(X_WH)
        s, blocked = self._approach_vectorized(X_WH, list(k0), scene_H)
        k_prox, free, j_start, contact = self._close_vectorized(X_WH, s, k0, scene_H)
        return self._finish(
            X_WH, ds, s, blocked, k0, k_prox, free, j_start, contact, self._queries - start
        )
