"""How many threads this process's numerical kernels use: BLAS, numba's parallel kernels and the
k-NN search (:class:`rockgrasp_drake.numerics.learning.knn.KnnRegressor`).

A process alone on the machine uses every core it may run on. One of several worker processes
(:mod:`rockgrasp_drake.core.pools`) gets its share instead, set once when the worker starts by
:func:`limit_compute_threads`, as joblib does for its workers: otherwise 2 workers on 2 cores
would each run a BLAS, a numba and a k-NN thread per core, which take turns, and OpenBLAS's idle
threads spin while they wait for work. (A 4-pile ``collect`` on 2 workers spends little time in
threaded kernels: 29-34 s against 28-37 s before, alternated runs, within the noise.)

The count changes no answer. The k-NN search deals out the same chunks on any number of
threads; numba's kernels split over grasps; BLAS splits a product over its rows and columns, not
inside a sum. Only LAPACK's factorisations round differently on another number of threads (a
1,000 × 1,000 Cholesky factor and a triangular solve with 300 right-hand sides differed by up to
5e-11 and 8e-6 between 1 and 2 threads), so the GP's factorisations run inside
:func:`single_threaded_blas`, as does the k-NN search's BLAS.
"""

from __future__ import annotations

import os
from contextlib import AbstractContextManager
from functools import cache

import numba
from threadpoolctl import ThreadpoolController, threadpool_limits

from rockgrasp_drake.core.validation import positive_int

_threads: int | None = None
#: What BLAS and OpenMP libraries read when they load.
_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity; all of them where it is unknown)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def compute_threads() -> int:
    """The threads this process's kernels use: its share set by :func:`limit_compute_threads`,
    else its usable cores."""
    return usable_cores() if _threads is None else _threads


def limit_compute_threads(threads: int) -> None:
    """Use at most ``threads`` threads in BLAS, numba's parallel kernels and the k-NN search,
    for the rest of this process."""
    global _threads
    threads = positive_int(threads, "threads")
    for name in _THREAD_VARIABLES:  # the libraries not loaded yet (SciPy's own OpenBLAS)
        os.environ[name] = str(threads)
    threadpool_limits(limits=threads)  # the loaded ones (NumPy's OpenBLAS), process-wide
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    _threads = threads


def share_of_cores(workers: int) -> int:
    """Each of ``workers`` processes' share of this machine's usable cores (at least 1)."""
    return max(1, usable_cores() // positive_int(workers, "workers"))


@cache
def _blas_controller() -> ThreadpoolController:
    """The BLAS libraries, found once (scanning the loaded libraries takes milliseconds). SciPy
    brings its own OpenBLAS, which the GP's factorisations use: it is loaded first, so that the
    controller knows it even when the first caller is the k-NN search, which uses NumPy's."""
    import scipy.linalg  # noqa: F401

    return ThreadpoolController()


def single_threaded_blas() -> AbstractContextManager:
    """BLAS on one thread within the block (about 30 µs to enter and leave), its threads back
    afterwards: for calls whose rounding must not depend on the thread count, and for threads of
    our own that each call BLAS (the k-NN search), which would otherwise spread every call over
    all cores and leave BLAS's threads spinning between the calls."""
    return _blas_controller().limit(limits=1, user_api="blas")
