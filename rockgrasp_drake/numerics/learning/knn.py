"""k-nearest-neighbour regression of grasp quality [paper, *Learning the grasp quality*].

The paper predicts the quality of a random grasp as the mean quality of the ``k`` evaluated grasps
whose collision surfaces are nearest under ``Σ_(x,y) (S_i(x, y) − S_j(x, y))²`` (a squared
Euclidean distance on the feature vectors), answered in batches with a cover tree. Here:

* **Exact brute force** (default): float32 BLAS, ``‖q − x‖² = ‖q‖² − 2 q·x + ‖x‖²`` on features
  centred by the training mean (centring leaves distances unchanged and shrinks the norms, so the
  float32 cancellation error is smaller). Queries go in chunks, dealt out to one thread per core
  (each with a single-threaded BLAS and its own product buffer), the training rows in blocks.
  The k smallest of each row are found exactly by a compiled insertion scan
  (:func:`k_smallest`). Ties are resolved by the smaller training index. The search's time is
  the distance products (BLAS) plus the selection; ``rockgrasp bench knn`` reports both.
  The returned squared distances of the k neighbours are recomputed directly as ``Σ (q − x)²``.
* **PCA + re-rank** (``reduce_dim=r``): features projected on the top ``r`` principal axes (the
  SVD of a seeded sample of the training rows, via ``eigh`` of its Gram matrix). For each query,
  ``k' = candidate_factor · k`` candidates are found exactly in the reduced space and re-ranked
  by the full distance. An orthogonal projection never lengthens a vector, so if the k-th
  re-ranked full distance is no larger than the (k'+1)-th reduced distance, no other training
  point can be nearer: the answer is certified exact. With ``certify=True`` (default) the
  uncertified queries are answered by the exact brute force, so answers **equal the exact
  ones** (up to float32 rounding at near-ties); with ``certify=False`` the re-ranked candidates
  are returned as they are (approximate). With ``r = F`` the projection is a rotation and the
  answers equal the exact ones.

On real collision surfaces the reduction does not pay: 16 principal axes hold 86 % of the
variance and 64 hold 94 %, so the certificate rarely holds (2–20 % of queries at r = 32–64,
k' = 40–80), and at 32,000 examples every measured setting was slower than exact brute force
(r = 64, k' = 80 approximate: 0.45 s, 99.8 % identical neighbour sets). Exact search is the
default; ``python -m rockgrasp_drake.benchmarks.knn_indexes`` compares the indexes.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

from rockgrasp_drake.core.cores import compute_threads, single_threaded_blas
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import as_matrix, positive_int

#: Bytes allowed for one chunk's query × training distance buffer (each search thread has one).
#: Smaller chunks stay in cache: on one thread, 2,000 queries × 32,000 examples × 18 features
#: took 0.14 s at 16 MiB against 0.18 s at 64 MiB (Intel); on two threads (AMD, medians of 5,
#: side by side) 0.083-0.093 s at 4 MiB each, 0.086-0.105 s at 8 MiB, 0.101-0.103 s at 16 MiB,
#: 0.121-0.136 s at 3 MiB. The chunk's size does not depend on the number of threads, so
#: neither do the answers.
DEFAULT_MEMORY_BYTES = 4 * 2**20
#: Training rows per block of the exact search (the default 32,000-example set is one block).
EXAMPLE_BLOCK = 32_768
#: Training rows used for the PCA's SVD.
DEFAULT_PCA_SAMPLE = 20_000
_EPS32 = float(np.finfo(np.float32).eps)


@numba.njit(cache=True, nogil=True)
def _k_smallest_rows(d, shift, k, vals, cols, col0):  # pragma: no cover - compiled
    """Merge each row of ``d + shift`` (``shift`` (n,) added to every row, in ``d``'s dtype)
    into the running k smallest ``vals``/``cols`` (q, k, ascending); column j of ``d`` is column
    ``col0 + j`` of the whole matrix. Adding ``shift`` here saves the search a separate pass
    over its product buffer (≈ 10 ms of the 2,000 × 32,000 search).

    One pass per row over the columns in order: a value strictly below the current k-th is
    inserted after every kept value ≤ it, so among equal values the lower column stays first
    (also across calls, when the blocks of columns come in order).
    Serial, without the GIL: the search runs it in one thread per core, each on its own chunks of
    queries with a single-threaded BLAS (:meth:`KnnRegressor._exact`). A ``prange`` version
    between multi-threaded BLAS products lost more to the BLAS threads still spinning than it
    gained (138 against 77 ms for the whole 2,000 × 32,000 search, quiet 2-core machine)."""
    q, n = d.shape
    for r in range(q):
        row = d[r]
        v = vals[r]
        c = cols[r]
        worst = v[k - 1]
        for j in range(n):
            x = row[j] + shift[j]
            if x < worst:
                i = k - 1
                while i > 0 and v[i - 1] > x:
                    v[i] = v[i - 1]
                    c[i] = c[i - 1]
                    i -= 1
                v[i] = x
                c[i] = col0 + j
                worst = v[k - 1]


def k_smallest(d: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Exact k smallest values per row of ``d`` (q, n) and their columns, ascending; ties → lower
    column first. Needs ``1 ≤ k ≤ n`` and finite values.

    A compiled insertion scan (:func:`_k_smallest_rows`): after the first few columns almost
    every value fails the one comparison with the current k-th, so a row costs about n
    comparisons. Measured in the search (16 MiB chunks of BLAS products, then this), 2,000 real
    collision surfaces against 32,000, k = 10, quiet 2-core machine, side by side: 77 ms for the
    whole search against 131 ms with the grouped-minima selection it replaced (the same
    neighbours), 57 ms once the examples' norms were added inside the scan;
    ``np.argpartition`` was slower than both.
    """
    d = np.ascontiguousarray(d)
    q = d.shape[0]
    vals = np.full((q, k), np.inf, dtype=d.dtype)
    cols = np.full((q, k), -1, dtype=np.int64)
    _k_smallest_rows(d, np.zeros(d.shape[1], dtype=d.dtype), k, vals, cols, 0)
    return vals, cols


class KnnRegressor:
    """k-NN regression on collision surfaces [paper, *Learning the grasp quality*].

    ``fit(features, labels)`` then ``predict(queries, k)`` or ``kneighbors(queries, k)``.
    ``reduce_dim`` switches on PCA + exact re-rank (see the module docstring). The exact search
    runs on ``threads`` threads (default: the process's share of the cores,
    :func:`rockgrasp_drake.core.cores.compute_threads`; 1: one thread and BLAS's own threads); the
    answers do not depend on it.
    """

    def __init__(
        self,
        *,
        reduce_dim: int | None = None,
        candidate_factor: int = 4,
        certify: bool = True,
        pca_sample: int = DEFAULT_PCA_SAMPLE,
        seed: int = 0,
        memory_bytes: int = DEFAULT_MEMORY_BYTES,
        threads: int | None = None,
    ) -> None:
        self.reduce_dim = None if reduce_dim is None else positive_int(reduce_dim, "reduce_dim")
        self.candidate_factor = positive_int(candidate_factor, "candidate_factor")
        self.certify = bool(certify)
        self.pca_sample = positive_int(pca_sample, "pca_sample")
        self.seed = int(seed)
        self.memory_bytes = positive_int(memory_bytes, "memory_bytes")
        self.threads = threads
        self._x: np.ndarray | None = None
        #: Fraction of the last ``kneighbors`` queries certified exact by PCA + re-rank.
        self.last_certified_fraction: float = 1.0

    @property
    def threads(self) -> int:
        """Threads of the exact search (default: :func:`rockgrasp_drake.core.cores.compute_threads`,
        looked up at each search)."""
        return compute_threads() if self._threads is None else self._threads

    @threads.setter
    def threads(self, threads: int | None) -> None:
        self._threads = None if threads is None else positive_int(threads, "threads")

    # ------------------------------------------------------------------ fitting
    def fit(self, features, labels) -> KnnRegressor:
        """Store the training set (N, F) float32 and its labels (N,); build the PCA if asked."""
        x = as_matrix(features, "features", dtype=np.float32)
        try:
            y = np.asarray(labels, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise InputError("labels", "an (N,) array of floats") from err
        if y.shape != (x.shape[0],):
            raise InputError("labels", f"shape ({x.shape[0]},) to match features, got {y.shape}")
        if x.shape[0] == 0:
            raise InputError("features", "at least one training example")
        if not np.all(np.isfinite(y)):
            raise InputError("labels", "finite values (no NaN/inf)")
        n, f = x.shape
        self._mean = x.mean(axis=0, dtype=np.float64).astype(np.float32)
        self._x = np.ascontiguousarray(x - self._mean)
        self._x_norm2 = np.einsum("nf,nf->n", self._x, self._x, dtype=np.float64).astype(np.float32)
        self._y = y.copy()
        if self.reduce_dim is not None:
            if self.reduce_dim > f:
                raise InputError(
                    "reduce_dim", f"at most the feature count {f}, got {self.reduce_dim}"
                )
            rng = np.random.default_rng(self.seed)
            m = min(n, self.pca_sample)
            rows = np.sort(rng.choice(n, size=m, replace=False)) if m < n else np.arange(n)
            # Right singular vectors of the centred sample = eigenvectors of its F × F Gram
            # matrix; eigh on that is ~10× faster here than numpy's SVD of the tall sample.
            sample = self._x[rows].astype(np.float64)
            _, evecs = np.linalg.eigh(sample.T @ sample)
            vt = evecs[:, ::-1].T[: min(m, f)]  # descending variance
            basis = np.zeros((f, self.reduce_dim))
            r_avail = min(self.reduce_dim, vt.shape[0])
            basis[:, :r_avail] = vt[:r_avail].T
            if r_avail < self.reduce_dim:  # fewer sample rows than r: complete the basis
                q, _ = np.linalg.qr(np.concatenate([basis[:, :r_avail], np.eye(f)], axis=1))
                basis = q[:, : self.reduce_dim]
            self._basis = basis.astype(np.float32)
            self._z = np.ascontiguousarray(self._x @ self._basis)
            self._z_norm2 = np.einsum("nf,nf->n", self._z, self._z, dtype=np.float64).astype(
                np.float32
            )
        return self

    @property
    def n_examples(self) -> int:
        return 0 if self._x is None else int(self._x.shape[0])

    # ------------------------------------------------------------------ queries
    def _check(self, queries, k) -> tuple[np.ndarray, int]:
        if self._x is None:
            raise InputError("KnnRegressor", "fit() before querying")
        q = as_matrix(queries, "queries", self._x.shape[1], dtype=np.float32)
        k = positive_int(k, "k")
        if k > self._x.shape[0]:
            raise InputError("k", f"at most the {self._x.shape[0]} training examples, got {k}")
        return np.ascontiguousarray(q - self._mean), k

    def _rows_per_chunk(self, n: int) -> int:
        return int(max(1, min(1024, self.memory_bytes // (4 * n))))

    def _exact(self, qc: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Exact brute force on centred queries; (dist2, idx) ascending, ties → lower index.

        The training rows go in blocks of at most :data:`EXAMPLE_BLOCK`, each block's products
        merged into the running k smallest of every query (:func:`_k_smallest_rows`), so a
        chunk of queries stays large however big the index is: with one block of 320,000
        rows a 16 MiB buffer held 13 queries, and the 23 MB training matrix was streamed from
        memory 154 times for 2,000 queries.

        With ``threads`` > 1 the chunks of queries are dealt out to that many threads, each with
        its own buffer and a single-threaded BLAS
        (:func:`~rockgrasp_drake.core.cores.single_threaded_blas`), so the products and the scans of
        different chunks run at once. Every chunk is the same computation as in one thread, so
        the answers are the same bit for bit."""
        x, xn = self._x, self._x_norm2
        n = x.shape[0]
        width = min(n, EXAMPLE_BLOCK)
        rows = self._rows_per_chunk(width)
        idx = np.empty((len(qc), k), dtype=np.int64)
        vals = np.empty((len(qc), k), dtype=np.float32)
        starts = range(0, len(qc), rows)

        def search(chunk_starts: range) -> None:
            buf = np.empty(min(rows, len(qc)) * width, dtype=np.float32)
            for q0 in chunk_starts:
                q = -2.0 * qc[q0 : q0 + rows]
                v, c = vals[q0 : q0 + len(q)], idx[q0 : q0 + len(q)]
                v.fill(np.inf)
                c.fill(-1)
                for c0 in range(0, n, width):
                    xb = x[c0 : c0 + width]
                    d = buf[: len(q) * len(xb)].reshape(len(q), len(xb))
                    # ‖q‖² is constant along a row, so ranking only needs −2 q·x + ‖x‖².
                    np.matmul(q, xb.T, out=d)
                    _k_smallest_rows(d, xn[c0 : c0 + width], k, v, c, c0)

        threads = min(self.threads, len(starts))
        if threads <= 1:
            search(starts)
        else:
            with single_threaded_blas(), ThreadPoolExecutor(threads) as pool:
                # Interleaved chunks: the last, shorter chunk does not leave a thread idle long.
                list(pool.map(search, [starts[i::threads] for i in range(threads)]))
        return self._rerank_direct(qc, idx)

    def _rerank_direct(self, qc: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Direct Σ (q − x)² for the given neighbours, sorted by (distance, index)."""
        dist = np.empty(idx.shape, dtype=np.float32)
        step = max(1, self.memory_bytes // (4 * idx.shape[1] * self._x.shape[1]))
        for q0 in range(0, len(qc), step):
            diff = self._x[idx[q0 : q0 + step]] - qc[q0 : q0 + step, None, :]
            dist[q0 : q0 + step] = np.einsum("qkf,qkf->qk", diff, diff)
        order = np.lexsort((idx, dist), axis=1)
        return np.take_along_axis(dist, order, 1), np.take_along_axis(idx, order, 1)

    def _reduced(self, qc: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """PCA candidates re-ranked by the full distance, with the exactness certificate."""
        z, zn = self._z, self._z_norm2
        n = z.shape[0]
        kc = min(n, max(k, self.candidate_factor * k))
        qz = qc @ self._basis
        qzn = np.einsum("qf,qf->q", qz, qz, dtype=np.float64)
        rows = self._rows_per_chunk(n)
        cand = np.empty((len(qc), kc), dtype=np.int64)
        bound = np.full(len(qc), np.inf)
        buf = np.empty((min(rows, max(1, len(qc))), n), dtype=np.float32)
        for q0 in range(0, len(qc), rows):
            q = qz[q0 : q0 + rows]
            d = buf[: len(q)]
            np.matmul(-2.0 * q, z.T, out=d)
            d += zn
            if kc < n:
                vals, cols = k_smallest(d, kc + 1)
                cand[q0 : q0 + len(q)] = cols[:, :kc]
                # (kc+1)-th smallest reduced distance, minus a float32 rounding allowance.
                slack = 8 * _EPS32 * (qzn[q0 : q0 + len(q)] + float(zn.max()))
                bound[q0 : q0 + len(q)] = vals[:, kc] + qzn[q0 : q0 + len(q)] - slack
            else:
                _, cand[q0 : q0 + len(q)] = k_smallest(d, kc)
        dist, idx = self._rerank_direct(qc, cand)
        dist, idx = dist[:, :k], idx[:, :k]
        certified = dist[:, -1] <= bound
        self.last_certified_fraction = float(certified.mean()) if len(qc) else 1.0
        if self.certify and not certified.all():
            bad = np.flatnonzero(~certified)
            dist[bad], idx[bad] = self._exact(qc[bad], k)
        return dist, idx

    def kneighbors(self, queries, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The k nearest training examples of each query: (dist2 (Q, k) float32, idx (Q, k))."""
        qc, k = self._check(queries, k)
        if len(qc) == 0:
            return np.empty((0, k), np.float32), np.empty((0, k), np.int64)
        if self.reduce_dim is None:
            self.last_certified_fraction = 1.0
            return self._exact(qc, k)
        return self._reduced(qc, k)

    def predict(self, queries, k: int) -> np.ndarray:
        """Predicted qualities (Q,): the mean label of each query's k nearest examples."""
        _, idx = self.kneighbors(queries, k)
        return self._y[idx].mean(axis=1) if idx.size else np.empty(0)


__all__ = ["KnnRegressor", "k_smallest"]
