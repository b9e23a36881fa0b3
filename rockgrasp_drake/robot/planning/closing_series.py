"""The vectorised closing's finger boxes, series by series, and their broad-phase chunks.

A *series* is the sequence of one finger's link boxes along its closing grid, in P at palm
offset 0 [paper, *Planning*: the fingers close step by step]: the coupled phase (one series per
finger: every link box at every proximal grid index from the sweep's smallest start on) or the
distal phase about a held proximal index (the held proximal boxes, then the distal boxes at
every distal index). A *run* is a contiguous block of one link box's poses at consecutive grid
indices; the broad phase bounds runs piecewise, up to ``_CHUNK`` poses at a time
(:func:`chunks`). The boxes depend on the hand and the grids alone, so :class:`ClosingSeries`
keeps the coupled series of the last start index and builds each distal series once.
"""

from __future__ import annotations

import numpy as np

from rockgrasp_drake.robot.planning import compiled
from rockgrasp_drake.robot.planning.bh8_model import N_FINGERS

__all__ = ["ClosingSeries", "chunks"]

#: The broad phase of the finger closing bounds this many consecutive grid poses of a link at once.
_CHUNK = 16


def chunks(boxes: tuple) -> tuple:
    """The broad phase's bounding boxes of up to ``_CHUNK`` consecutive boxes of each run of
    ``boxes`` (as :meth:`.VectorizedPlanner._contact_steps` takes them): (first box, end, middle
    box, axes (the middle box's), half-sizes grown to hold the chunk's boxes). They depend on the
    hand alone."""
    center, axis, half, _, _, _, run = boxes
    n = center.shape[0]
    new_run = np.r_[True, run[1:] != run[:-1]]
    offset = np.arange(n) - np.flatnonzero(new_run)[np.cumsum(new_run) - 1]
    start = np.flatnonzero(offset % _CHUNK == 0)
    end = np.r_[start[1:], n]
    mid = (start + end - 1) // 2
    chunk = np.repeat(np.arange(start.size), end - start)
    A = axis[mid]
    rel = np.einsum("nki,nk->ni", A[chunk], center - center[mid][chunk])
    ext = np.abs(rel) + np.einsum(
        "nij,nj->ni", np.abs(np.einsum("nki,nkj->nij", A[chunk], axis)), half
    )
    return start, end, mid, A, np.maximum.reduceat(ext, start, axis=0)


class _SeriesTable:
    """Box series laid end to end in growing arrays, for :func:`.compiled.gather_series`.

    A series is (centres, axes, half-sizes, indices, runs) per box and (first box, end, middle
    box, axes, half-sizes) per chunk (:func:`chunks`, box numbers within the series);
    :meth:`add` stores one and returns its slot (first box, boxes, first chunk, chunks). Room
    doubles as needed, so storing is amortised constant time.
    """

    def __init__(self) -> None:
        self.boxes: list | None = None  # centres, axes, half-sizes, indices, runs
        self.chunks: list | None = None  # first box, end, middle box, axes, half-sizes
        self.n_box = 0
        self.n_chunk = 0

    @staticmethod
    def _put(arrays: list | None, values: tuple, at: int) -> list:
        """``values`` written at row ``at`` of ``arrays`` (made, or grown, as needed)."""
        n = at + values[0].shape[0]
        if arrays is None:
            arrays = [np.empty((max(n, 64), *v.shape[1:]), v.dtype) for v in values]
        elif n > arrays[0].shape[0]:
            grown = []
            for a in arrays:
                b = np.empty((max(n, 2 * a.shape[0]), *a.shape[1:]), a.dtype)
                b[:at] = a[:at]
                grown.append(b)
            arrays = grown
        for a, v in zip(arrays, values, strict=True):
            a[at:n] = v
        return arrays

    def add(self, series: tuple) -> tuple:
        """Store ``series`` (the five box arrays, then the five chunk arrays); its slot."""
        boxes, chunks = series[:5], series[5:]
        slot = (self.n_box, boxes[0].shape[0], self.n_chunk, chunks[0].shape[0])
        self.boxes = self._put(self.boxes, boxes, self.n_box)
        self.chunks = self._put(self.chunks, chunks, self.n_chunk)
        self.n_box += slot[1]
        self.n_chunk += slot[3]
        return slot


class ClosingSeries:
    """The closing's box series of one planner's grids (:meth:`coupled`, :meth:`distal`).

    ``coupled`` = (centres (F, K, n, 3), axes (F, K, n, 3, 3), half-sizes (F, n, 3)): each
    finger's link boxes (proximal first) in P at every proximal grid index, distal coupled;
    ``distal`` = the same for the distal boxes at every distal index, in the proximal link's
    frame; ``X_PL`` (F, K, 4, 4) the proximal link poses; ``j_start`` (K,) the distal index at
    which a held proximal index's distal phase starts; ``n_prox``/``n_dist`` the last indices.
    """

    def __init__(self, coupled, distal, X_PL, j_start, n_prox: int, n_dist: int) -> None:
        self._coupled = coupled
        self._distal = distal
        self._X_PL = X_PL
        self._j_start = j_start
        self._n_prox = n_prox
        self._n_dist = n_dist
        self._last_coupled: tuple = (None, None)  # the last coupled phase's boxes and chunks
        self._table = _SeriesTable()  # the distal series built so far, and each
        self._slots = np.full((N_FINGERS, j_start.size, 4), -1)  # one's slot

    def coupled(self, k_lo: int) -> tuple:
        """The coupled phase's boxes (as :meth:`.VectorizedPlanner._contact_steps` takes them)
        at grid indices ``k_lo`` … end, and their :func:`chunks`: the same every grasp of a
        sweep, so the last ones are kept."""
        if self._last_coupled[0] != k_lo:
            n_prox = self._n_prox
            kc, ac, hc = self._coupled
            fingers = np.arange(N_FINGERS)
            ks = np.arange(k_lo, n_prox + 1)
            n_b = hc.shape[1]
            box_f = np.repeat(fingers, n_b * ks.size)
            boxes = (  # ordered by finger, link box, index: one run per link
                kc[:, k_lo:].transpose(0, 2, 1, 3).reshape(-1, 3),
                ac[:, k_lo:].transpose(0, 2, 1, 3, 4).reshape(-1, 3, 3),
                np.broadcast_to(hc[:, :, None], (N_FINGERS, n_b, ks.size, 3)).reshape(-1, 3),
                box_f,
                box_f,
                np.tile(ks, N_FINGERS * n_b),
                np.repeat(np.arange(N_FINGERS * n_b), ks.size),
            )
            self._last_coupled = (k_lo, (boxes, chunks(boxes)))
        return self._last_coupled[1]

    def _distal_series(self, f: int, k: int) -> tuple:
        """The distal phase's boxes of finger ``f`` about held proximal index ``k`` (held
        proximal boxes, one run each, at the first distal index ``j_start[k] + 1``; then the
        distal boxes at ``j_start[k] + 1 … n_dist`` in P, one run per link box), as (centres,
        axes, half-sizes, indices, runs) and their :func:`chunks` (start, end, middle, axes,
        half-sizes). They depend on the hand alone: :meth:`distal` builds each series once."""
        n_dist = self._n_dist
        kc, ac, hc = self._coupled
        dc, da, dh = self._distal
        n_d = dh.shape[1]
        n_p = hc.shape[1] - n_d
        js = np.arange(int(self._j_start[k]) + 1, n_dist + 1)
        X_PL = self._X_PL[f, k]
        R, t = X_PL[:3, :3], X_PL[:3, 3]
        d_center = np.einsum("ij,nbj->nbi", R, dc[f, js]) + t  # (n_j, n_d, 3)
        d_axis = R @ da[f, js]
        center = np.concatenate([kc[f, k, :n_p], d_center.swapaxes(0, 1).reshape(-1, 3)])
        axis = np.concatenate([ac[f, k, :n_p], d_axis.swapaxes(0, 1).reshape(-1, 3, 3)])
        half = np.concatenate([hc[f, :n_p], np.repeat(dh[f], js.size, axis=0)])
        index = np.concatenate([np.full(n_p, js[0]), np.tile(js, n_d)])
        run = np.concatenate([np.arange(n_p), n_p + np.repeat(np.arange(n_d), js.size)])
        bounds = chunks((center, axis, half, None, None, None, run))
        return (center, axis, half, index, run, *bounds)

    def distal(self, u_f: np.ndarray, u_k: np.ndarray) -> tuple:
        """The distal phase's boxes (as :meth:`.VectorizedPlanner._contact_steps` takes them)
        and :func:`chunks` for the series (finger ``u_f[i]``, held proximal index ``u_k[i]``):
        the :meth:`_distal_series`, each built on first use and kept in a
        :class:`_SeriesTable`, laid end to end by :func:`.compiled.gather_series`."""
        slots = self._slots[u_f, u_k]
        for s in np.flatnonzero(slots[:, 0] < 0):  # not built yet
            f, k = int(u_f[s]), int(u_k[s])
            slots[s] = self._slots[f, k] = self._table.add(self._distal_series(f, k))
        table = self._table
        return compiled.gather_series(
            tuple(table.boxes),
            tuple(table.chunks),
            slots,
            u_f,
            self._coupled[2].shape[1],  # runs per series: one per link box
        )
