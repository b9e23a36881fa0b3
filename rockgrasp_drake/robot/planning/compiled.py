"""The vectorised planner's per-grasp arithmetic besides the overlap tests, compiled.

In numpy, the vectorised method (:mod:`.vectorized`) would take these steps as a few hundred
calls on small arrays per grasp, where the per-call cost dominates. The kernels here are numba
(plain loops, no fast-math, cached on disk by ``cache=True``) and perform the same element-wise
operations in the same order, so their floats are the numpy code's, bit for bit. They use no
matrix products: numpy hands those to BLAS, whose rounding (fused multiply-adds, summation
order) a loop does not reproduce, so any product stays with the caller. The one exception is
:func:`near_columns`, a conservative filter with a 1e-6 m margin, whose rounding cannot change an
answer (see there).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "approach_pair_list",
    "approach_stops",
    "distal_queries",
    "first_step",
    "footprint_groups",
    "gather_series",
    "near_columns",
    "near_line",
    "start_offsets",
    "sweep_h",
]


@numba.njit(cache=True)
def _h_max(xy2, z_P, s, out) -> float:  # pragma: no cover - compiled
    """``max h`` over points with ``x² + y²`` and ``z`` in P, the palm at offset ``s``:
    ``z / max(‖p‖, 1e-12)`` with ``z = z_P + s``, ``‖p‖² = (x² + y²) + z²``. The values go to
    ``out`` first (a loop without a running maximum, which the compiler vectorises), then
    their maximum."""
    n = z_P.size
    for t in range(n):
        z = z_P[t] + s
        out[t] = z / max(math.sqrt(xy2[t] + z * z), 1e-12)
    best = -np.inf
    for t in range(n):
        best = max(best, out[t])
    return best


@numba.njit(cache=True)
def sweep_h(
    s, k_prox, free, coupled, xy2_PL, z_PL, xy2_PDc, z_PDc, X_PL, samples_LD
):  # pragma: no cover - compiled
    """Per opening and finger, ``max h`` over the samples of its proximal and distal links.

    Opening ``i`` has its palm at ``s[i]``; finger ``f`` its proximal link at grid index
    ``k_prox[i, f]`` (samples tabulated in P as ``x² + y²`` and ``z``: ``xy2_PL[f, k]``,
    ``z_PL[f, k]``), and its distal link coupled (``coupled[i, f]``: tabulated likewise in
    ``*_PDc``) or at distal index ``free[i, f]``, its samples ``samples_LD[f, j]`` (3, N) in the
    proximal link's frame then posed by ``X_PL[f, k]`` (4 × 4). Returns (n, 3).
    """
    n = s.size
    h = np.empty((n, k_prox.shape[1]))
    n_d = samples_LD.shape[3]
    xy2 = np.empty(n_d)
    z_d = np.empty(n_d)
    work = np.empty(max(z_PL.shape[2], n_d))
    for i in range(n):
        for f in range(k_prox.shape[1]):
            k = k_prox[i, f]
            h_p = _h_max(xy2_PL[f, k], z_PL[f, k], s[i], work)
            if coupled[i, f]:
                h_d = _h_max(xy2_PDc[f, k], z_PDc[f, k], s[i], work)
            else:
                X = X_PL[f, k]
                p = samples_LD[f, free[i, f]]
                for t in range(n_d):
                    x = X[0, 0] * p[0, t] + X[0, 1] * p[1, t] + X[0, 2] * p[2, t] + X[0, 3]
                    y = X[1, 0] * p[0, t] + X[1, 1] * p[1, t] + X[1, 2] * p[2, t] + X[1, 3]
                    z_d[t] = X[2, 0] * p[0, t] + X[2, 1] * p[1, t] + X[2, 2] * p[2, t] + X[2, 3]
                    xy2[t] = x * x + y * y
                h_d = _h_max(xy2, z_d, s[i], work)
            h[i, f] = max(h_p, h_d)
    return h


@numba.njit(cache=True)
def first_step(lo, hi, s0, kmax, step, travel_past, none) -> int:  # pragma: no cover - compiled
    """The first palm step ``k ∈ [0, kmax]`` whose offset ``min(s0 + k·step, travel_past)``
    lies in ``[lo, hi]``, else ``none`` (``kmax`` a float)."""
    k = np.ceil((lo - s0) / step)
    k = float(none) if math.isnan(k) or k == np.inf else max(k, 0.0)
    k = min(k, float(none))
    kc = min(k, kmax)
    s = min(s0 + kc * step, travel_past)
    if k <= kmax and s <= hi and lo <= hi:
        return int(kc)
    return none


@numba.njit(cache=True)
def near_line(centers_H, scene_radius, half_B, W, radius) -> tuple:  # pragma: no cover - compiled
    """The columns that can hold the lowest corner of a start index's columns near the
    approach line (H's z axis): their indices and lateral distances ``‖(x, y)‖`` (as
    ``np.linalg.norm``: ``sqrt(x² + y²)``).

    Column m (centre ``centers_H[m]``, half-sizes ``half_B[m]`` along the rows of ``W`` in H)
    is near start index i if its centre lies within ``radius[i]`` plus its own radius
    ``scene_radius[m]`` of the line. Its lowest corner lies at ``z − Σ_j half_j |W[j, 2]|``
    (to rounding, ~1e-17 m), so of the near columns only those within 1e-9 m of the lowest such
    bound are kept: for every start index they include its near column with the lowest corner.
    """
    n_m, n_open = centers_H.shape[0], radius.size
    r_max = radius.max()
    idx = np.empty(n_m, np.int64)
    lateral = np.empty(n_m)
    n = 0
    for m in range(n_m):
        x, y = centers_H[m, 0], centers_H[m, 1]
        d = math.sqrt(x * x + y * y)
        if d <= r_max + scene_radius[m]:  # near for the widest start index
            idx[n], lateral[n] = m, d
            n += 1
    low = np.empty(n)  # the lowest corner's height, to rounding
    for t in range(n):
        m = idx[t]
        low[t] = centers_H[m, 2]
        for j in range(3):
            low[t] -= half_B[m, j] * abs(W[j, 2])
    least = np.full(n_open, np.inf)  # per start index, the least of its near columns' bounds
    for t in range(n):
        for i in range(n_open):
            if lateral[t] <= radius[i] + scene_radius[idx[t]]:
                least[i] = min(least[i], low[t])
    kept = 0
    for t in range(n):
        for i in range(n_open):
            if lateral[t] <= radius[i] + scene_radius[idx[t]] and low[t] <= least[i] + 1e-9:
                idx[kept], lateral[kept] = idx[t], lateral[t]
                kept += 1
                break
    return idx[:kept], lateral[:kept]


@numba.njit(cache=True)
def start_offsets(
    idx, lateral, z, scene_radius, radius, reach, clearance
) -> np.ndarray:  # pragma: no cover - compiled
    """``s0`` per start index ``i``: ``−top − reach[i] − clearance``, where ``top = −min z`` over
    the columns ``idx`` (lateral distances ``lateral``, lowest corner ``z`` in H) within
    ``radius[i]`` plus their own radius of the approach line (0 if there are none)."""
    out = np.empty(radius.size)
    for i in range(radius.size):
        low = np.inf
        for t in range(idx.size):
            if lateral[t] <= radius[i] + scene_radius[idx[t]]:
                low = min(low, z[t])
        top = -low if math.isfinite(low) else 0.0
        out[i] = -top - reach[i] - clearance
    return out


@numba.njit(cache=True)
def footprint_groups(centers_H, extent, g_lo, g_hi, margin) -> tuple:  # pragma: no cover
    """The columns' footprints across H's z (``box_lo``, ``box_hi`` (M, 2): centre ∓ extent,
    ∓ ``margin``) and, per group ``g`` of hand parts with footprint ``g_lo[g]``…``g_hi[g]``, the
    columns whose footprints overlap it: ``m_of[g_ptr[g]:g_ptr[g + 1]]``, in column order."""
    n_m, n_g = centers_H.shape[0], g_lo.shape[0]
    box_lo, box_hi = np.empty((n_m, 2)), np.empty((n_m, 2))
    for m in range(n_m):
        for c in range(2):
            box_lo[m, c] = centers_H[m, c] - extent[m, c] - margin
            box_hi[m, c] = centers_H[m, c] + extent[m, c] + margin
    g_ptr = np.zeros(n_g + 1, np.int64)
    m_of = np.empty(n_g * n_m, np.int64)
    n = 0
    for g in range(n_g):
        for m in range(n_m):
            if (
                box_hi[m, 0] >= g_lo[g, 0]
                and box_lo[m, 0] <= g_hi[g, 0]
                and box_hi[m, 1] >= g_lo[g, 1]
                and box_lo[m, 1] <= g_hi[g, 1]
            ):
                m_of[n] = m
                n += 1
        g_ptr[g + 1] = n
    return box_lo, box_hi, g_ptr, m_of[:n]


@numba.njit(cache=True)
def near_columns(
    centers_H, W, half_B, sweep, mid, grow
) -> np.ndarray:  # pragma: no cover - compiled
    """(fingers, M) whether column m (centre ``centers_H[m]`` in H, axes ``W`` (rows),
    half-sizes ``half_B[m]``) is within reach of finger f, at any joint angles, for a palm
    offset within ``grow`` of ``mid``: inside the finger's sweep sphere (centre ``o[f]`` in P,
    radius ``r[f]``) and its slab along the joint axis ``n[f]`` (half-width ``width[f]``), each
    grown by ``grow`` and a margin of 1e-6 m; ``sweep`` = (o, r, n, width).

    A conservative filter, not a decision: a column it keeps is only paired, and exactly tested,
    later. Its sums are not numpy's (which pairs terms in its own order), so a column lying
    within rounding (~1e-16 m) of the margin's edge may be kept by one and not the other; such
    a column is 1e-6 m out of the finger's reach, its pairs surely free, and the answers
    unchanged.
    """
    o, r, n, width = sweep
    n_f, n_m = o.shape[0], centers_H.shape[0]
    near = np.zeros((n_f, n_m), np.bool_)
    nW = np.empty((n_f, 3))  # |n_f · W_j|: the slab's reach per unit column half-size
    on = np.empty(n_f)
    for f in range(n_f):
        on[f] = o[f, 0] * n[f, 0] + o[f, 1] * n[f, 1] + o[f, 2] * n[f, 2]
        for j in range(3):
            nW[f, j] = abs(n[f, 0] * W[j, 0] + n[f, 1] * W[j, 1] + n[f, 2] * W[j, 2])
    b = np.empty(3)
    for m in range(n_m):
        b[0], b[1], b[2] = centers_H[m, 0], centers_H[m, 1], centers_H[m, 2] - mid
        for f in range(n_f):
            slab = abs(b[0] * n[f, 0] + b[1] * n[f, 1] + b[2] * n[f, 2] - on[f])
            reach = width[f]
            for j in range(3):
                reach += half_B[m, j] * nW[f, j]
            if not slab <= reach + abs(n[f, 2]) * grow + 1e-6:
                continue
            excess2 = 0.0
            for i in range(3):
                d = 0.0
                for k in range(3):
                    d += (o[f, k] - b[k]) * W[i, k]
                e = max(abs(d) - half_B[m, i], 0.0)
                excess2 += e * e
            bound = r[f] + grow + 1e-6
            near[f, m] = excess2 <= bound * bound
    return near


@numba.njit(cache=True)
def gather_series(boxes, chunks, slots, finger, n_run) -> tuple:  # pragma: no cover - compiled
    """Box series stored end to end (``boxes`` = centres, axes, half-sizes, indices, runs;
    ``chunks`` = first box, end, middle box, axes, half-sizes, box numbers within the series),
    the ones at ``slots`` (first box, boxes, first chunk, chunks) laid end to end as series
    ``0 … len(slots) − 1``: ((centres, axes, half-sizes, finger, series, index, run), (first
    box, end, middle box, axes, half-sizes)), with series ``s`` of finger ``finger[s]``, its
    runs numbered from ``n_run · s`` and its chunks' box numbers moved to its boxes."""
    center, axis, half, index, run = boxes
    start, end, mid, c_axis, c_half = chunks
    n_b = 0
    n_c = 0
    for s in range(slots.shape[0]):
        n_b += slots[s, 1]
        n_c += slots[s, 3]
    o_center, o_axis, o_half = np.empty((n_b, 3)), np.empty((n_b, 3, 3)), np.empty((n_b, 3))
    o_finger, o_series = np.empty(n_b, np.int64), np.empty(n_b, np.int64)
    o_index, o_run = np.empty(n_b, np.int64), np.empty(n_b, np.int64)
    o_start, o_end, o_mid = (
        np.empty(n_c, np.int64),
        np.empty(n_c, np.int64),
        np.empty(n_c, np.int64),
    )
    o_c_axis, o_c_half = np.empty((n_c, 3, 3)), np.empty((n_c, 3))
    b = 0
    c = 0
    for s in range(slots.shape[0]):
        b0, nb, c0, nc = slots[s, 0], slots[s, 1], slots[s, 2], slots[s, 3]
        o_center[b : b + nb] = center[b0 : b0 + nb]
        o_axis[b : b + nb] = axis[b0 : b0 + nb]
        o_half[b : b + nb] = half[b0 : b0 + nb]
        o_index[b : b + nb] = index[b0 : b0 + nb]
        for t in range(nb):
            o_finger[b + t] = finger[s]
            o_series[b + t] = s
            o_run[b + t] = run[b0 + t] + n_run * s
        for t in range(nc):
            o_start[c + t] = start[c0 + t] + b
            o_end[c + t] = end[c0 + t] + b
            o_mid[c + t] = mid[c0 + t] + b
        o_c_axis[c : c + nc] = c_axis[c0 : c0 + nc]
        o_c_half[c : c + nc] = c_half[c0 : c0 + nc]
        b += nb
        c += nc
    return (o_center, o_axis, o_half, o_finger, o_series, o_index, o_run), (
        o_start,
        o_end,
        o_mid,
        o_c_axis,
        o_c_half,
    )


@numba.njit(cache=True)
def approach_pair_list(
    ids, spans, owner, columns, housing, centers_H, extent, s_range
) -> tuple:  # pragma: no cover - compiled
    """The approach's pairs as (part, column, bound lo, opening) arrays: the box pairs ``ids``
    (part, column) with their bounds ``spans[0]``, then per housing ``h`` (part ``−1 − h``) its
    live columns.

    ``owner[p]``: part p's opening (−1: the palm's, shared by all); ``columns`` = (g_ptr, m_of,
    first group): housing h's columns are ``m_of[g_ptr[first + h]:g_ptr[first + h + 1]]``;
    ``housing`` (n_h, 3) rows (centre z, half-length, margin) in P; a column's bound is the
    range ``z ∓ extent`` of its centre's height in H, less the housing's, widened by the
    margin, and it is live if that is not empty and meets ``s_range`` = (lo, hi).
    """
    g_ptr, m_of, first = columns
    n_box = ids.shape[1]
    n = n_box
    for h in range(housing.shape[0]):
        n += g_ptr[first + h + 1] - g_ptr[first + h]
    part, col, own = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64)
    lo = np.empty(n)
    for t in range(n_box):
        part[t], col[t], lo[t], own[t] = ids[0, t], ids[1, t], spans[0, t], owner[ids[0, t]]
    n = n_box
    for h in range(housing.shape[0]):
        c, half_len, margin = housing[h, 0], housing[h, 1], housing[h, 2]
        for t in range(g_ptr[first + h], g_ptr[first + h + 1]):
            m = m_of[t]
            b_lo = centers_H[m, 2] - extent[m, 2] - c - half_len - margin
            b_hi = centers_H[m, 2] + extent[m, 2] - c + half_len + margin
            if b_lo <= b_hi and b_lo <= s_range[1] and b_hi >= s_range[0]:
                part[n], col[n], lo[n], own[n] = -1 - h, m, b_lo, -1
                n += 1
    return part[:n], col[:n], lo[:n], own[:n]


@numba.njit(cache=True)
def approach_stops(s0, kmax, k_hit, step, travel_past, none) -> tuple:  # pragma: no cover
    """Per opening, the palm's stop and whether a collision stopped it, from its first
    colliding step ``k_hit`` (``none``: none): the last free step's offset ``min(s0 + k·step,
    travel_past)`` (``s0`` itself if the first step collides), else the last step's."""
    s = np.empty(s0.size)
    blocked = np.empty(s0.size, np.bool_)
    for i in range(s0.size):
        if k_hit[i] == 0:
            s[i], blocked[i] = s0[i], True
        elif k_hit[i] < none:
            s[i], blocked[i] = min(s0[i] + float(k_hit[i] - 1) * step, travel_past), True
        else:
            s[i], blocked[i] = min(s0[i] + kmax[i] * step, travel_past), False
    return s, blocked


@numba.njit(cache=True)
def distal_queries(hit, j_start_of, n_prox, n_dist, none) -> tuple:  # pragma: no cover - compiled
    """The coupled phase's outcome and the distal phase's queries.

    From the first colliding coupled index ``hit`` (3·n,: opening i, finger f at ``3·i + f``):
    per opening and finger (n, 3) the held proximal index (the last free one, else ``n_prox``),
    whether it was stopped by contact, and its distal start index ``j_start_of[k]``; the distal
    series, one per distinct (finger, held index) of the fingers with ``j_start < n_dist``, in
    the order of the key ``3·k + f`` (as np.unique), as (finger, held index) arrays; and per
    such finger (in row-major order, as np.nonzero) its opening, finger and series.
    """
    n_f = 3
    n = hit.size // n_f
    k_prox = np.empty((n, n_f), np.int64)
    contact = np.empty((n, n_f), np.bool_)
    j_start = np.empty((n, n_f), np.int64)
    used = np.zeros((n_prox + 1) * n_f, np.bool_)  # the keys 3·k + f of active fingers
    n_active = 0
    for i in range(n):
        for f in range(n_f):
            h = hit[n_f * i + f]
            k_prox[i, f] = h - 1 if h < none else n_prox
            contact[i, f] = h < none
            j_start[i, f] = j_start_of[k_prox[i, f]]
            if j_start[i, f] < n_dist:
                used[k_prox[i, f] * n_f + f] = True
                n_active += 1
    series_of_key = np.cumsum(used) - 1
    n_series = series_of_key[-1] + 1
    u_f, u_k = np.empty(n_series, np.int64), np.empty(n_series, np.int64)
    for key in range(used.size):
        if used[key]:
            u_f[series_of_key[key]], u_k[series_of_key[key]] = key % n_f, key // n_f
    a_i = np.empty(n_active, np.int64)
    a_f = np.empty(n_active, np.int64)
    a_series = np.empty(n_active, np.int64)
    t = 0
    for i in range(n):
        for f in range(n_f):
            if j_start[i, f] < n_dist:
                a_i[t], a_f[t], a_series[t] = i, f, series_of_key[k_prox[i, f] * n_f + f]
                t += 1
    return k_prox, contact, j_start, (u_f, u_k), (a_i, a_f, a_series)
