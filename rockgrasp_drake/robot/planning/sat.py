"""Exact overlap tests between hand boxes and the perceived scene's column boxes, compiled.

Used by the planner's ``method="vectorized"`` (:mod:`.vectorized`) to reproduce the answers of
its time-stepped QueryObject reference (:mod:`.stepped_reference`) without a query per step.

Boxes against boxes by the separating-axis theorem: two boxes are disjoint iff one of 15 axes
(the 3 + 3 face normals and the 9 cross products of edge directions) separates their
projections. All boxes of one set share their axes here (the columns are axis-aligned in W), so
the axes are built per hand part. Along a straight-line motion ``x(s) = x0 + s·a`` each axis gives
the interval of ``s`` on which the projections overlap, and the 15 intersected give the exact
interval of travel over which the two boxes touch (:func:`box_bands`, widened and narrowed by a
tolerance in one pass). The columns' own 3 axes alone give an interval that holds the exact one:
the broad phase's test (:func:`approach_pairs`, :func:`chunk_pairs`), which also forms the pairs.
The palm's motor housing, a cylinder, is tested in :mod:`.housing`.

Near exact contact the reference's floating-point arithmetic (FCL's box–box routine, libccd for
the cylinder) decides, so every test also reports a band: "surely" colliding or free beyond
``tol`` of contact, else ambiguous, and the planner asks the QueryObject about ambiguous steps.
Rounding in these tests is far below ``tol`` (and the broad phase's margin), so it cannot turn a
grid step from one side of a band edge to the other in a way that changes an answer.

The tests are numba kernels (plain loops, no fast-math, compiled on first use and cached on disk
by ``cache=True``): a planner query meets a few thousand pairs, where numpy's per-call cost over
many small arrays would dominate.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rockgrasp_drake.robot.planning.compiled import first_step

__all__ = [
    "approach_pairs",
    "approach_round",
    "approach_select",
    "box_bands",
    "chunk_pairs",
    "closing_pairs",
    "first_contacts",
]

#: Cross-product axes shorter than this (near-parallel edges) are dropped: for exactly parallel
#: edges the face normals already decide, and a normalised near-zero axis is numerically noise.
AXIS_EPS = 1e-6
#: An axis whose component along the motion is below this does not change with ``s``.
_STILL = 1e-12


@numba.njit(cache=True)
def _part_axes(G, half_G, W, L, inv_rate, rad) -> None:  # pragma: no cover - compiled
    """One part's 15 SAT axes against boxes with the shared axes ``W`` (rows), in the boxes'
    frame: unit axes ``L`` (15, 3), the reciprocals ``inv_rate`` of their components along F's
    z (0: below 1e-12, the offset does not change; NaN: dropped, never separates) and the
    part's projection radii ``rad``. ``G``: the part's axes as columns."""
    g = np.empty((3, 3))  # g[i, j]: component i of part axis j, in the boxes' frame
    for i in range(3):
        for j in range(3):
            g[i, j] = W[i, 0] * G[0, j] + W[i, 1] * G[1, j] + W[i, 2] * G[2, j]
    L[:] = 0.0
    for i in range(3):
        L[i, i] = 1.0
        for c in range(3):
            L[3 + i, c] = g[c, i]
    for i in range(3):  # e_i × g_j: components (i+1, i+2) = (−g_{i+2}, g_{i+1}) cyclically
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            L[6 + 3 * i + j, i1] = -g[i2, j]
            L[6 + 3 * i + j, i2] = g[i1, j]
    for a in range(15):
        if a >= 6:
            norm = math.sqrt(L[a, 0] * L[a, 0] + L[a, 1] * L[a, 1] + L[a, 2] * L[a, 2])
            if not norm > AXIS_EPS:
                inv_rate[a] = np.nan
                continue
            for c in range(3):
                L[a, c] /= norm
        r = 0.0
        for j in range(3):
            r += abs(L[a, 0] * g[0, j] + L[a, 1] * g[1, j] + L[a, 2] * g[2, j]) * half_G[j]
        rad[a] = r
        rate = L[a, 0] * W[0, 2] + L[a, 1] * W[1, 2] + L[a, 2] * W[2, 2]
        inv_rate[a] = 0.0 if abs(rate) < _STILL else 1.0 / rate


@numba.njit(cache=True)
def _axes_table(n: int) -> tuple:  # pragma: no cover - compiled
    """Room for :func:`_part_axes` of ``n`` parts, none built yet."""
    return np.empty((n, 15, 3)), np.empty((n, 15)), np.empty((n, 15)), np.zeros(n, np.bool_)


@numba.njit(cache=True)
def _pair_bands(p, m, parts, centers_W, half_B, W, tol, table, out) -> None:  # pragma: no cover
    """:func:`box_bands` of part ``p`` and box ``m`` into ``out`` (4,); ``table``:
    :func:`_axes_table`, filled for ``p`` on first use."""
    center, axis, half = parts
    L, inv_rate, rad, done = table
    if not done[p]:
        _part_axes(axis[p], half[p], W, L[p], inv_rate[p], rad[p])
        done[p] = True
    # The box centre minus the part centre, in the boxes' frame.
    c0, c1, c2 = center[p, 0], center[p, 1], center[p, 2]
    d0 = centers_W[m, 0] - (W[0, 0] * c0 + W[0, 1] * c1 + W[0, 2] * c2)
    d1 = centers_W[m, 1] - (W[1, 0] * c0 + W[1, 1] * c1 + W[1, 2] * c2)
    d2 = centers_W[m, 2] - (W[2, 0] * c0 + W[2, 1] * c1 + W[2, 2] * c2)
    may_lo, may_hi, sure_lo, sure_hi = -np.inf, np.inf, -np.inf, np.inf
    for a in range(15):
        inv = inv_rate[p, a]
        if math.isnan(inv):
            continue
        lx, ly, lz = L[p, a, 0], L[p, a, 1], L[p, a, 2]
        proj = lx * d0 + ly * d1 + lz * d2
        radius = rad[p, a] + (
            abs(lx) * half_B[m, 0] + abs(ly) * half_B[m, 1] + abs(lz) * half_B[m, 2]
        )
        if inv == 0.0:
            gap = abs(proj) - radius
            if gap > tol:
                may_lo, may_hi = np.inf, -np.inf
            if gap > -tol:
                sure_lo, sure_hi = np.inf, -np.inf
            continue
        ainv = abs(inv)
        c = proj * inv
        w = radius * ainv
        t = tol * ainv
        may_lo = max(may_lo, c - w - t)
        sure_lo = max(sure_lo, c - w + t)
        may_hi = min(may_hi, c + w + t)
        sure_hi = min(sure_hi, c + w - t)
    out[0], out[1], out[2], out[3] = may_lo, may_hi, sure_lo, sure_hi


@numba.njit(cache=True)
def box_bands(center, axis, half, part, box, centers_W, half_B, W, tol):  # pragma: no cover
    """Exact intervals of travel ``s`` over which parts touch boxes, widened and narrowed by
    ``tol``: (4, pairs) rows ``may_lo, may_hi, sure_lo, sure_hi`` (empty: ``lo > hi``).

    Parts: centres ``center`` (n, 3), axes ``axis`` (n, 3, 3) (as columns) and half-sizes
    ``half`` (n, 3) in a frame F whose z is the direction of motion, at ``s = 0``; the boxes
    share the axes ``W`` (rows, in F), with centres ``centers_W`` relative to F's origin in
    their own frame and half-sizes ``half_B``; pair ``q`` is (``part[q]``, ``box[q]``). Along
    each of the 15 axes the projections overlap for ``|proj − s·rate| ≤ radius ± tol``, i.e.
    ``s ∈ proj/rate ∓ (radius ± tol)/|rate|``; an axis with ``|rate| < 1e-12`` is all or
    nothing, by the offset at rest. The axes are built once per part that a pair uses.
    """
    out = np.empty((4, part.size))
    table = _axes_table(center.shape[0])
    for q in range(part.size):
        _pair_bands(
            part[q], box[q], (center, axis, half), centers_W, half_B, W, tol, table, out[:, q]
        )
    return out


@numba.njit(cache=True)
def first_contacts(
    parts, pairs, blocks, q_s, centers_W, half_B, W, tol, none
):  # pragma: no cover - compiled
    """Per query, the first grid index at which one of its pairs surely touches, and the pairs
    that may touch before it (the ties the caller decides).

    ``parts`` = (centres, axes, half-sizes) as :func:`box_bands` takes them; ``pairs`` = (part,
    box, grid index, W-axis lo, hi) per pair, ``blocks`` = (first, end) per query: the query's
    pairs ``first … end − 1``, in grid index order; ``q_s`` its offset. Only a pair whose
    W-axis interval (which holds the exact one) holds ``q_s`` can touch, and its exact bands
    (:func:`box_bands`) are computed once, when a query first meets it. Returns the first sure
    index per query (``none`` if no pair touches), and the ties (query, index, pair) in query
    then pair order: the pairs whose may band holds the offset at an index before that.
    """
    part, box, index, w_lo, w_hi = pairs
    first, end = blocks
    n_q = q_s.size
    k_sure = np.full(n_q, none)
    table = _axes_table(parts[0].shape[0])
    bands = np.empty((4, part.size))
    known = np.zeros(part.size, np.bool_)
    tie_q = np.empty(0, np.int64)
    tie_k = np.empty(0, np.int64)
    tie_t = np.empty(0, np.int64)
    n_tie = 0
    for q in range(n_q):
        s = q_s[q]
        n_before = n_tie
        for t in range(first[q], end[q]):
            if index[t] >= k_sure[q]:
                break
            if not (w_lo[t] <= s <= w_hi[t]):
                continue
            if not known[t]:
                _pair_bands(part[t], box[t], parts, centers_W, half_B, W, tol, table, bands[:, t])
                known[t] = True
            if bands[2, t] <= s <= bands[3, t]:
                k_sure[q] = index[t]
            elif bands[0, t] <= s <= bands[1, t]:
                if n_tie == tie_q.size:
                    tie_q, tie_k, tie_t = _grown(tie_q), _grown(tie_k), _grown(tie_t)
                tie_q[n_tie], tie_k[n_tie], tie_t[n_tie] = q, index[t], t
                n_tie += 1
        # Ties at the sure hit's index or later cannot change the answer.
        while n_tie > n_before and tie_k[n_tie - 1] >= k_sure[q]:
            n_tie -= 1
    return k_sure, tie_q[:n_tie], tie_k[:n_tie], tie_t[:n_tie]


@numba.njit(cache=True)
def approach_select(
    r, pairs, openings, k_sure, grid, round1, none, rounds
) -> None:  # pragma: no cover - compiled
    """Mark the (part, column) pairs of the approach's round ``r`` (``rounds[t] = r``).

    ``pairs`` = (bound lo, opening) per pair (opening −1: shared by all; a pair's bound holds
    its exact band); ``openings`` = (s0, kmax (floats), s_end); ``grid`` = (palm step,
    travel_past). Round 1: the pairs whose bound starts within ``round1`` of their opening's
    lowest bound (at least its ``s0``); round 2: the pairs not in round 1 that start before
    their opening's cap, the offset of its first sure step ``k_sure`` so far (else of its last
    step). A shared pair takes the largest over openings.
    """  # pragma: no cover - compiled
    lo, own = pairs
    s0, kmax, s_end = openings
    step, travel_past = grid
    n_open, n = s0.size, lo.size
    bound = np.empty(n_open)
    if r == 1:
        bound[:] = np.inf
        shared_lo = np.inf
        for t in range(n):
            if own[t] < 0:
                shared_lo = min(shared_lo, lo[t])
            else:
                bound[own[t]] = min(bound[own[t]], lo[t])
        for i in range(n_open):
            bound[i] = max(min(bound[i], shared_lo), s0[i]) + round1
    else:
        for i in range(n_open):
            if k_sure[i] < none:
                bound[i] = min(s0[i] + min(float(k_sure[i]), kmax[i]) * step, travel_past)
            else:
                bound[i] = s_end[i]
            bound[i] += 1e-12
    # (max(b) + w is max(b + w): rounding is monotonic.)
    bound_shared = bound.max()
    for t in range(n):
        if rounds[t] == 0 and lo[t] <= (bound_shared if own[t] < 0 else bound[own[t]]):
            rounds[t] = r


@numba.njit(cache=True)
def approach_round(
    r, parts, pairs, bands, rounds, openings, scene, grid, none, k_may, k_sure
):  # pragma: no cover - compiled
    """Lower each opening's first steps that may (``k_may``) and surely (``k_sure``) collide
    with the pairs of round ``r`` (:func:`approach_select`).

    ``parts`` = (centres, axes, half-sizes) of the hand boxes as :func:`box_bands` takes them;
    ``pairs`` = (part, column, opening) per pair (part ``< 0``: the housing; opening −1: shared
    by all); ``bands`` (4, pairs) rows may lo, hi, sure lo, hi: filled in for the round's
    housing pairs, and here for its box pairs (:func:`box_bands`); ``openings`` = (s0, kmax
    (floats)); ``scene`` = (centres, half-sizes, axes of the columns, tie tolerance); ``grid``
    = (palm step, travel_past). A step is :func:`.compiled.first_step`'s.
    """
    part, col, own = pairs
    s0, kmax = openings
    centers_W, half_B, W, tol = scene
    step, travel_past = grid
    table = _axes_table(parts[0].shape[0])
    for t in range(part.size):
        if rounds[t] != r:
            continue
        if part[t] >= 0:
            _pair_bands(part[t], col[t], parts, centers_W, half_B, W, tol, table, bands[:, t])
        first, end = (0, s0.size) if own[t] < 0 else (own[t], own[t] + 1)
        for i in range(first, end):
            k = first_step(bands[0, t], bands[1, t], s0[i], kmax[i], step, travel_past, none)
            k_may[i] = min(k_may[i], k)
            k = first_step(bands[2, t], bands[3, t], s0[i], kmax[i], step, travel_past, none)
            k_sure[i] = min(k_sure[i], k)


@numba.njit(cache=True)
def _grown(buf):  # pragma: no cover - compiled
    """A copy of the 1-D ``buf`` with twice (at least 16) its room."""
    grown = np.empty(max(16, 2 * buf.size), dtype=buf.dtype)
    grown[: buf.size] = buf
    return grown


@numba.njit(cache=True)
def _w_pose(center, axis, half, W, wc, rw) -> None:  # pragma: no cover - compiled
    """A part's centre ``wc`` and projection radii ``rw`` on the boxes' axes ``W``."""
    for i in range(3):
        wc[i] = W[i, 0] * center[0] + W[i, 1] * center[1] + W[i, 2] * center[2]
        r = 0.0
        for j in range(3):
            r += abs(W[i, 0] * axis[0, j] + W[i, 1] * axis[1, j] + W[i, 2] * axis[2, j]) * half[j]
        rw[i] = r


@numba.njit(cache=True)
def _w_interval(wc, rw, c_W, h_B, inv, margin):  # pragma: no cover - compiled
    """The interval of ``s`` over which a part (``_w_pose``) overlaps a box (centre ``c_W``,
    half-sizes ``h_B``) on the box's own axes, each radius grown by ``margin``; ``inv``: the
    reciprocals of the motion's components along those axes (:func:`_inverse_rates`)."""
    lo, hi = -np.inf, np.inf
    for i in range(3):
        proj = c_W[i] - wc[i]
        radius = rw[i] + h_B[i] + margin
        if inv[i] == 0.0:  # the offset on this axis does not change
            if abs(proj) > radius:
                return np.inf, -np.inf
        elif inv[i] > 0.0:
            lo = max(lo, (proj - radius) * inv[i])
            hi = min(hi, (proj + radius) * inv[i])
        else:
            lo = max(lo, (proj + radius) * inv[i])
            hi = min(hi, (proj - radius) * inv[i])
    return lo, hi


@numba.njit(cache=True)
def _inverse_rates(W):  # pragma: no cover - compiled
    """``1 / W[i, 2]`` per axis i (0 where ``|W[i, 2]| < 1e-12``: the motion does not change
    the offset on it)."""
    inv = np.zeros(3)
    for i in range(3):
        if abs(W[i, 2]) >= _STILL:
            inv[i] = 1.0 / W[i, 2]
    return inv


@numba.njit(cache=True)
def chunk_pairs(
    chunks, boxes, near_ptr, near_col, centers_W, half_B, W, margin
):  # pragma: no cover - compiled
    """(box, column) pairs that may touch: (2, pairs) box and column indices, and (2, pairs)
    the pair's interval of ``s`` on the columns' own axes (each radius grown by ``margin``),
    which holds the exact one.

    ``chunks`` = (centres, axes, half-sizes, first box, end, group, s_lo, s_hi): bounding boxes
    of consecutive boxes; ``boxes`` = (centres, axes, half-sizes, s_lo, s_hi). A chunk is
    tested against the columns ``near_col[near_ptr[g]:near_ptr[g + 1]]`` of its group ``g``,
    and where its interval meets its ``[s_lo, s_hi]`` so are its boxes, each within its own.
    Pairs come by chunk, column, box.
    """
    c_center, c_axis, c_half, c_start, c_end, c_group, c_lo, c_hi = chunks
    center, axis, half, lo_s, hi_s = boxes
    wc, rw = np.empty(3), np.empty(3)
    inv = _inverse_rates(W)
    n_chunk = c_center.shape[0]
    cap = 0
    for k in range(n_chunk):
        cap += near_ptr[c_group[k] + 1] - near_ptr[c_group[k]]
    chunk_ids = np.empty((2, cap), dtype=np.int64)
    n = 0
    cap = 0
    for k in range(n_chunk):
        _w_pose(c_center[k], c_axis[k], c_half[k], W, wc, rw)
        g = c_group[k]
        for t in range(near_ptr[g], near_ptr[g + 1]):
            m = near_col[t]
            lo, hi = _w_interval(wc, rw, centers_W[m], half_B[m], inv, margin)
            if lo <= hi and lo <= c_hi[k] and hi >= c_lo[k]:
                chunk_ids[0, n], chunk_ids[1, n] = k, m
                n += 1
                cap += c_end[k] - c_start[k]
    n_box = center.shape[0]
    w_c = np.empty((n_box, 3))
    r_w = np.empty((n_box, 3))
    done = np.zeros(n_box, dtype=np.bool_)
    ids = np.empty((2, cap), dtype=np.int64)
    spans = np.empty((2, cap))
    n_out = 0
    for t in range(n):
        k, m = chunk_ids[0, t], chunk_ids[1, t]
        for b in range(c_start[k], c_end[k]):
            if not done[b]:
                _w_pose(center[b], axis[b], half[b], W, w_c[b], r_w[b])
                done[b] = True
            lo, hi = _w_interval(w_c[b], r_w[b], centers_W[m], half_B[m], inv, margin)
            if lo <= hi and lo <= hi_s[b] and hi >= lo_s[b]:
                ids[0, n_out], ids[1, n_out], spans[0, n_out], spans[1, n_out] = b, m, lo, hi
                n_out += 1
    return ids[:, :n_out], spans[:, :n_out]


@numba.njit(cache=True)
def _near_lists(near) -> tuple:  # pragma: no cover - compiled
    """The columns ``near[f]`` holds, as lists: finger ``f``'s are
    ``near_col[near_ptr[f]:near_ptr[f + 1]]``, in column order."""
    n_f, n_m = near.shape
    near_ptr = np.zeros(n_f + 1, np.int64)
    for f in range(n_f):
        near_ptr[f + 1] = near_ptr[f] + np.count_nonzero(near[f])
    near_col = np.empty(near_ptr[n_f], np.int64)
    for f in range(n_f):
        n = near_ptr[f]
        for m in range(n_m):
            if near[f, m]:
                near_col[n] = m
                n += 1
    return near_ptr, near_col


@numba.njit(cache=True)
def _sorted_pairs(ids, spans, series, index, n_series, stride) -> tuple:  # pragma: no cover
    """The pairs ``ids``/``spans`` (:func:`chunk_pairs`) as (box, column, grid index, W-axis
    lo, hi), sorted by key ``series·stride + index`` of their box, stably (a counting sort), and
    ``below[key]``: the number of pairs with a smaller key."""
    below = np.zeros(n_series * stride + 1, np.int64)
    for t in range(ids.shape[1]):
        b = ids[0, t]
        below[series[b] * stride + index[b] + 1] += 1
    for key in range(1, below.size):
        below[key] += below[key - 1]
    n_pair = ids.shape[1]
    p_box, p_col, p_index = (
        np.empty(n_pair, np.int64),
        np.empty(n_pair, np.int64),
        np.empty(n_pair, np.int64),
    )
    p_lo, p_hi = np.empty(n_pair), np.empty(n_pair)
    slot = below[:-1].copy()
    for t in range(n_pair):
        b = ids[0, t]
        key = series[b] * stride + index[b]
        p = slot[key]
        slot[key] += 1
        p_box[p], p_col[p], p_index[p] = b, ids[1, t], index[b]
        p_lo[p], p_hi[p] = spans[0, t], spans[1, t]
    return (p_box, p_col, p_index, p_lo, p_hi), below


@numba.njit(cache=True)
def closing_pairs(
    boxes, chunks, near, queries, centers_W, half_B, W, margin
):  # pragma: no cover - compiled
    """The finger closing's (box, column) pairs that may touch, in :func:`first_contacts`'
    order: ((box, column, grid index, W-axis lo, hi) per pair, (first, end) per query).

    ``boxes`` = (centres, axes, half-sizes, finger, series, grid index) per box; ``chunks`` =
    (first box, end, middle box, axes, half-sizes) per bounding box of consecutive boxes of one
    series; ``near`` (fingers, M): the columns each finger may reach; ``queries`` = (series,
    palm offset, first grid index). A series' boxes are paired by :func:`chunk_pairs` (the
    middle box's centre and finger standing for its chunk's) for the offsets between the
    smallest and largest of its queries', and the pairs sorted by (series, index)
    (:func:`_sorted_pairs`): a query's pairs are then those from its series' first index on.
    """
    center, axis, half, finger, series, index = boxes
    start, end, mid, A, c_half = chunks
    q_series, q_s, q_start = queries
    n_series = max(series.max(), q_series.max()) + 1
    s_lo = np.full(n_series, np.inf)
    s_hi = np.full(n_series, -np.inf)
    for q in range(q_series.size):
        g = q_series[q]
        s_lo[g] = min(s_lo[g], q_s[q])
        s_hi[g] = max(s_hi[g], q_s[q])
    near_ptr, near_col = _near_lists(near)
    n_chunk = start.size
    c_center = np.empty((n_chunk, 3))
    c_group = np.empty(n_chunk, np.int64)
    c_lo, c_hi = np.empty(n_chunk), np.empty(n_chunk)
    for k in range(n_chunk):
        c_center[k] = center[mid[k]]
        c_group[k] = finger[mid[k]]
        c_lo[k], c_hi[k] = s_lo[series[start[k]]], s_hi[series[start[k]]]
    b_lo, b_hi = np.empty(series.size), np.empty(series.size)
    for b in range(series.size):
        b_lo[b], b_hi[b] = s_lo[series[b]], s_hi[series[b]]
    ids, spans = chunk_pairs(
        (c_center, A, c_half, start, end, c_group, c_lo, c_hi),
        (center, axis, half, b_lo, b_hi),
        near_ptr,
        near_col,
        centers_W,
        half_B,
        W,
        margin,
    )
    stride = max(index.max(), q_start.max()) + 1
    pairs, below = _sorted_pairs(ids, spans, series, index, n_series, stride)
    first = np.empty(q_series.size, np.int64)
    last = np.empty(q_series.size, np.int64)
    for q in range(q_series.size):
        first[q] = below[q_series[q] * stride + q_start[q]]
        last[q] = below[(q_series[q] + 1) * stride]
    return pairs, (first, last)


@numba.njit(cache=True)
def approach_pairs(
    parts, group_ptr, group_col, box_lo, box_hi, centers_W, half_B, W, margin
):  # pragma: no cover - compiled
    """(part, column) pairs of the approach: (2, pairs) part and column indices and (2, pairs)
    their intervals of ``s`` on the columns' own axes (as :func:`chunk_pairs`).

    ``parts`` = (centres, axes, half-sizes, group, footprint lo (n, 2), hi, s_lo, s_hi): part
    ``p`` is paired with the columns ``group_col[group_ptr[g]:group_ptr[g + 1]]`` of its group
    whose footprints across the motion (``box_lo``/``box_hi`` (M, 2)) overlap its own, if the
    interval meets its ``[s_lo, s_hi]``. Pairs come by part, column.
    """
    center, axis, half, group, p_lo, p_hi, lo_s, hi_s = parts
    wc, rw = np.empty(3), np.empty(3)
    inv = _inverse_rates(W)
    cap = 0
    for p in range(center.shape[0]):
        cap += group_ptr[group[p] + 1] - group_ptr[group[p]]
    ids = np.empty((2, cap), dtype=np.int64)
    spans = np.empty((2, cap))
    n = 0
    for p in range(center.shape[0]):
        _w_pose(center[p], axis[p], half[p], W, wc, rw)
        g = group[p]
        for t in range(group_ptr[g], group_ptr[g + 1]):
            m = group_col[t]
            if not (
                box_hi[m, 0] >= p_lo[p, 0]
                and box_lo[m, 0] <= p_hi[p, 0]
                and box_hi[m, 1] >= p_lo[p, 1]
                and box_lo[m, 1] <= p_hi[p, 1]
            ):
                continue
            lo, hi = _w_interval(wc, rw, centers_W[m], half_B[m], inv, margin)
            if lo <= hi and lo <= hi_s[p] and hi >= lo_s[p]:
                ids[0, n], ids[1, n], spans[0, n], spans[1, n] = p, m, lo, hi
                n += 1
    return ids[:, :n], spans[:, :n]
