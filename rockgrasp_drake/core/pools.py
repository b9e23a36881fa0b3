"""Running independent work items — a pile to collect, an episode, an experiment cell — on this
machine's cores or on a Ray cluster, with bounded retries.

An item is ``(key, args)``; ``fn(*args)`` must be a module-level function (it is sent to another
process) that writes its own result atomically and returns a small summary. The pool yields
``(key, summary)`` as items finish, or ``(key, ItemFailure)`` for an item that failed ``retries
+ 1`` times (the others still run). Whatever ran an item, its result is the same: every random
draw comes from the item's seed and key.

* :class:`LocalPool` — ``workers`` processes (fresh interpreters, ``spawn``); a worker that
  dies (killed, out of memory) only costs its item an attempt, and a worker whose parent dies
  (even by SIGKILL, which no handler sees) ends itself within a second (a few, if it is still
  starting up) instead of running on as an orphan on every core (:class:`_ParentBoundProcess`).
* :class:`RayPool` — the same items as Ray tasks on ``address`` (a running cluster) or on a
  local one started for the job (``pip install 'rockgrasp-drake[ray]'``).

Each worker's BLAS, numba kernels and k-NN search use its share of the cores (a Ray task: the one
CPU Ray reserves for it), not every core (:mod:`rockgrasp_drake.core.cores`, which also says
why that changes no result).
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import multiprocessing
import multiprocessing.context
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rockgrasp_drake.core.cores import limit_compute_threads, share_of_cores
from rockgrasp_drake.core.errors import IncompleteWorkError, InputError
from rockgrasp_drake.core.outputs import atomic_write_text, refuse_other_run

POOLS = ("local", "ray")
#: CPUs a Ray task reserves (Ray's default), and so the threads its kernels use.
RAY_TASK_CPUS = 1
#: How often a local worker checks that its parent is still alive (the portable fallback).
PARENT_POLL_SECONDS = 0.5
#: The exit code of a worker that ended itself because its parent had died.
ORPHAN_EXIT_CODE = 128 + signal.SIGKILL
#: prctl(2)'s option that sends the calling process a signal when its parent dies.
_PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class ItemFailure:
    """An item that kept failing: its last error (one line) and how often it was tried."""

    key: str
    error: str
    attempts: int


def _one_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__


def _call(fn: Callable, args: tuple, threads: int | None = None):
    try:
        if threads is not None:
            limit_compute_threads(threads)
        return fn(*args)
    except Exception as err:  # sent back as text: exceptions of Drake objects do not pickle
        raise RuntimeError(_one_line(err) + "\n" + traceback.format_exc(limit=3)) from None


def _kill_on_parent_death() -> bool:
    """Ask Linux to SIGKILL this process when its parent dies (``prctl(PR_SET_PDEATHSIG)``);
    False where that is not available (not Linux, no libc). SIGKILL, not SIGTERM: a worker has
    no handler to run, its item's result is written atomically, and SIGKILL cannot be delayed by
    a compiled call (Drake, numba) that holds the GIL."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent_pid: int, pdeathsig: bool) -> None:
    """End this worker process when ``parent_pid``, the process that started it, dies.

    Two guards. On Linux, with ``pdeathsig`` (the worker was started from its parent's main
    thread), the kernel kills it the moment the parent dies: a SIGKILL of the parent runs no
    handler of its own, so nothing else would. ``PR_SET_PDEATHSIG`` fires when the *thread* that
    started the child ends, not the process, so a worker started from another thread (which may
    end while the parent works on) relies on the second guard only: a daemon thread that ends
    the worker with :func:`os._exit` once ``os.getppid()`` is no longer ``parent_pid`` (an
    orphan is adopted by init or a subreaper), checked every :data:`PARENT_POLL_SECONDS`. That
    one needs the GIL, which a long compiled call may hold for a while. A parent that died
    before the first guard was set is caught by the check right after it."""
    if pdeathsig:
        _kill_on_parent_death()
    if os.getppid() != parent_pid:  # died already, before prctl took effect
        os._exit(ORPHAN_EXIT_CODE)

    def poll() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_SECONDS)
        os._exit(ORPHAN_EXIT_CODE)

    threading.Thread(target=poll, name="rockgrasp-parent-watch", daemon=True).start()


class _ParentBoundProcess(multiprocessing.context.SpawnProcess):
    """A spawned worker process that ends itself when its parent dies (:func:`_watch_parent`).

    The guard is decided per process, where it starts: :class:`ProcessPoolExecutor` starts
    workers from whichever thread calls ``submit`` and may start replacements from its
    management thread, and only a worker started from the parent's main thread (which lives as
    long as the parent) can use ``PR_SET_PDEATHSIG``. The guards are set where the worker's
    ``run`` begins, after it has imported its parent's main module (for the CLI, the whole
    command line: 2-4 s); a worker whose parent dies before then ends as soon as it gets there."""

    def start(self) -> None:
        self._watched_parent = os.getpid()
        self._pdeathsig = threading.current_thread() is threading.main_thread()
        super().start()

    def run(self) -> None:  # in the worker, before the pool's initializer
        _watch_parent(self._watched_parent, self._pdeathsig)
        super().run()


class _ParentBoundSpawnContext(multiprocessing.context.SpawnContext):
    """The ``spawn`` context whose processes are :class:`_ParentBoundProcess`."""

    Process = _ParentBoundProcess


class LocalPool:
    """Items on ``workers`` local processes (inline when ``workers`` is 1)."""

    def __init__(self, workers: int = 1, retries: int = 1) -> None:
        if workers < 1:
            raise InputError(f"workers {workers}", "at least 1")
        self.workers = workers
        self.retries = retries

    def run(self, fn: Callable, items: list[tuple[str, tuple]]) -> Iterator[tuple[str, object]]:
        if self.workers == 1:
            for key, args in items:
                for attempt in range(1, self.retries + 2):
                    try:
                        yield key, fn(*args)
                        break
                    except Exception as err:
                        if attempt == self.retries + 1:
                            yield key, ItemFailure(key, _one_line(err), attempt)
            return
        yield from self._run_pool(fn, items)

    def _run_pool(self, fn, items):
        attempts = {key: 0 for key, _ in items}
        args_of = dict(items)
        pending = [key for key, _ in items]
        context = _ParentBoundSpawnContext()
        while pending:
            broken = False
            with _stopped_on_interrupt(
                ProcessPoolExecutor(
                    max_workers=self.workers,
                    mp_context=context,
                    initializer=limit_compute_threads,
                    initargs=(share_of_cores(self.workers),),
                )
            ) as pool:
                futures = {}
                for key in pending:
                    attempts[key] += 1
                    futures[pool.submit(_call, fn, args_of[key])] = key
                pending = []
                remaining = set(futures)
                while remaining:
                    done, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                    for future in done:
                        key = futures[future]
                        try:
                            yield key, future.result()
                        except BrokenProcessPool:  # a worker died: the pool is gone
                            broken = True
                            pending.append(key)
                        except Exception as err:
                            if attempts[key] <= self.retries:
                                pending.append(key)
                            else:
                                yield key, ItemFailure(key, str(err).splitlines()[0], attempts[key])
                    if broken:
                        pending += [futures[f] for f in remaining]
                        break
            for key in list(pending):
                if attempts[key] > self.retries:
                    pending.remove(key)
                    yield key, ItemFailure(key, "a worker process died", attempts[key])


@contextlib.contextmanager
def _stopped_on_interrupt(pool: ProcessPoolExecutor) -> Iterator[ProcessPoolExecutor]:
    """The pool, shut down as usual when its block ends; but when the block is left by an
    interrupt (Ctrl-C, SIGTERM) or an error, its workers are terminated at once instead of
    being waited for (an item can take minutes), and items not started are cancelled."""
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        _end_children()
        raise
    pool.shutdown(wait=True)


#: How long a terminated worker may take to end before it is killed [s].
TERMINATE_GRACE_S = 5.0


def _end_children() -> None:
    """SIGTERM to every child process, then SIGKILL to any still alive after
    :data:`TERMINATE_GRACE_S`: a worker that catches SIGTERM (an episode turns it into an
    interrupt between steps) and is then held up must not keep its parent from exiting, which
    joins its children at exit (once seen: a fig6 whose plugin failed printed its line and then
    waited on a worker for ten minutes)."""
    children = multiprocessing.active_children()
    for child in children:
        child.terminate()
    deadline = time.monotonic() + TERMINATE_GRACE_S
    for child in children:
        child.join(max(0.0, deadline - time.monotonic()))
        if child.is_alive():
            child.kill()
            child.join(1.0)


class RayPool:
    """Items as Ray tasks: on the cluster at ``address``, or a local one of ``workers`` CPUs."""

    def __init__(self, address: str | None = None, workers: int = 1, retries: int = 1) -> None:
        try:
            import ray
        except ImportError:
            raise InputError(
                "--executor ray", "Ray installed (pip install 'rockgrasp-drake[ray]')"
            ) from None
        self._ray = ray
        self.retries = retries
        if not ray.is_initialized():
            if address:
                ray.init(address=address, log_to_driver=False)
            else:  # a new local cluster, even when one started by `ray start` is running
                ray.init(
                    address="local",
                    num_cpus=workers,
                    include_dashboard=False,
                    log_to_driver=False,
                )

    def run(self, fn: Callable, items: list[tuple[str, tuple]]) -> Iterator[tuple[str, object]]:
        ray = self._ray
        remote = ray.remote(
            num_cpus=RAY_TASK_CPUS, max_retries=self.retries, retry_exceptions=True
        )(_call)
        refs = {remote.remote(fn, args, RAY_TASK_CPUS): key for key, args in items}
        remaining = list(refs)
        while remaining:
            done, remaining = ray.wait(remaining, num_returns=1)
            key = refs[done[0]]
            try:
                yield key, ray.get(done[0])
            except Exception as err:
                cause = getattr(err, "cause", None) or err
                yield key, ItemFailure(key, str(cause).splitlines()[0], self.retries + 1)


def incomplete(failures: list[ItemFailure], what: str) -> IncompleteWorkError:
    """The error for a job whose ``failures`` kept failing (the rest are kept)."""
    first = failures[0]
    return IncompleteWorkError(
        f"{len(failures)} {what}(s) failed after retries, e.g. {first.key}: {first.error} "
        "(the others are kept; rerun the same command to retry only these)"
    )


def gather(results, bar, what: str, describe: Callable[[str, object], str]) -> dict:
    """Results by key from ``(key, result)`` pairs, each reported on the progress ``bar``
    (``describe(key, result)``); raises :func:`incomplete` after the rest if some failed."""
    done, failures = {}, []
    for key, result in results:
        if isinstance(result, ItemFailure):
            failures.append(result)
            bar.update(1, f"{key}: failed ({result.error})")
        elif isinstance(result, Kept):
            done[key] = result.value
            bar.update(1, describe(key, result.value) + " (kept)", kept=True)
        else:
            done[key] = result
            bar.update(1, describe(key, result))
    if failures:
        raise incomplete(failures, what)
    return done


def make_pool(
    name: str = "local", *, workers: int = 1, address: str | None = None, retries: int = 1
):
    """The work pool called ``name`` (:data:`POOLS`)."""
    if name == "local":
        return LocalPool(workers, retries)
    if name == "ray":
        return RayPool(address, workers, retries)
    raise InputError(f"--executor {name!r}", f"one of {', '.join(POOLS)}")


def _encode(value):
    if isinstance(value, np.ndarray):
        return {"__array__": value.tolist(), "dtype": str(value.dtype), "shape": value.shape}
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot store {type(value).__name__}")


def _decode(obj: dict):
    if "__array__" in obj:
        return np.array(obj["__array__"], dtype=obj["dtype"]).reshape(obj["shape"])
    return obj


class ResultStore:
    """Item results as JSON files in ``directory`` (numpy arrays exactly: float64 reprs round
    trip), written atomically; what is there is not computed again.

    Every file carries the run's ``fingerprint`` (the parameters its results depend on). A stored
    result with another fingerprint belongs to another run: it is refused with
    :class:`InputError` naming ``what`` (the user's ``--out``), not overwritten or mixed in. A
    torn or foreign file is computed again."""

    def __init__(self, directory: Path, fingerprint: dict, what: str | None = None) -> None:
        self.directory = Path(directory)
        self.fingerprint = fingerprint
        self.what = what or f"--out {self.directory.parent}"

    def _path(self, key: str) -> Path:
        return self.directory / (key.replace(" ", "_").replace("/", "_") + ".json")

    def load(self, key: str):
        path = self._path(key)
        if not path.is_file():
            return None
        try:
            stored = json.loads(path.read_text(), object_hook=_decode)
        except ValueError:
            return None  # torn or foreign: computed again
        if not isinstance(stored, dict) or "result" not in stored:
            return None
        if stored.get("fingerprint") != self.fingerprint:
            raise refuse_other_run(
                self.what, stored.get("fingerprint") or {}, self.fingerprint, self.directory
            )
        return stored["result"]

    def save(self, key: str, result) -> None:
        text = json.dumps({"fingerprint": self.fingerprint, "result": result}, default=_encode)
        atomic_write_text(self._path(key), text)


@dataclass(frozen=True)
class Kept:
    """A result :func:`run_stored` read back from its store (it took no time in this run)."""

    value: object


def run_stored(work_pool, fn: Callable, items: list[tuple[str, tuple]], store: ResultStore):
    """Like ``work_pool.run``, but items already in ``store`` are read back (as :class:`Kept`,
    which :func:`gather` unwraps), and each new result is stored as it arrives, so an
    interrupted job resumes. Every stored item is checked before any new one runs (a folder of
    another run is refused at once)."""
    todo, done = [], []
    for key, args in items:
        stored = store.load(key)
        if stored is None:
            todo.append((key, args))
        else:
            done.append((key, Kept(stored)))
    yield from done
    for key, result in work_pool.run(fn, todo):
        if not isinstance(result, ItemFailure):
            store.save(key, result)
        yield key, result
