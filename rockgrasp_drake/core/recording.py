"""Rerun recording-stream helpers: open, close atomically, verify and read back ``.rrd`` files.

Every recording in this project is a *non-global* :class:`rerun.RecordingStream` that streams to a
temporary sibling file ``<path>.partial`` and is renamed onto ``path`` only by
:func:`close_recording`. A crash therefore never leaves a half-written ``path`` behind: either the
old file (or nothing) is there, or the complete new one. The output follows the policy of
:mod:`rockgrasp_drake.core.outputs`: only a new path or a writable regular file is accepted, and the
recording holds the output's lock from :func:`open_recording` to :func:`close_recording` (a second
run on the same file is refused; a partial file left by a killed run is removed).

Typical use::

    with recording(Path("logs/run.rrd"), recording_id=recording_id_for_seed(7)) as rec:
        rec.set_time("sim_time", duration=0.0)
        rec.log("world/points", rr.Points3D(points))
    verify_recording(Path("logs/run.rrd"))

When the disk fails (full, an I/O error), Rerun 0.41's file sink only logs the error
("Failed to write log stream to ...: No space left on device") and its writer thread ends. A
flush queued before that never gets its answer: the stream's forwarding thread waits for it
forever, and so would every later ``disconnect``, the stream's destructor and Rerun's exit hook,
all in native code, where no signal handler runs (a run was seen alive 7 minutes later,
ignoring SIGTERM). So :func:`close_recording` and :func:`abandon_recording` never call Rerun's
flush or disconnect on the main thread: a helper thread does, with a bounded timeout, while the
main thread watches Rerun's ``file_writer`` thread (``/proc/self/task``) and the deadline,
waking every 50 ms (signals are honoured). When the writer has died or the deadline passed, the
stream is given up (:func:`_give_up`: never disconnected, its destructor and Rerun's exit hook
disarmed, so the process still exits), its partial file removed, and
:class:`~rockgrasp_drake.core.errors.OutputWriteError` names the output and the cause.

Reading back (Rerun 0.41 has no ``rerun.dataframe``): :func:`entity_paths` lists the entities of a
file, :func:`read_transform_track` returns one entity's ``Transform3D`` translations on a
timeline and :func:`blueprint_views` the views of the blueprint stored in the file, all built on
``rr.chunk.RrdReader(path).stream().to_chunks()``.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import uuid
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import rerun as rr

from rockgrasp_drake.core.errors import InputError, OutputWriteError
from rockgrasp_drake.core.outputs import (
    WRITE_FAILURES,
    OutputLock,
    check_output,
    describe_os_error,
    new_file_mode,
    write_failure,
)

__all__ = [
    "RecordingVerifyError",
    "abandon_recording",
    "blueprint_time_panel",
    "blueprint_views",
    "close_recording",
    "entity_paths",
    "on_close",
    "open_recording",
    "partial_path",
    "raise_if_write_failed",
    "read_transform_track",
    "recording",
    "recording_id_for_seed",
    "rerun_cli",
    "verify_recording",
]

#: Namespace for :func:`recording_id_for_seed` (a fixed random UUID: do not change, or every
#: seeded recording id changes with it).
_RECORDING_NAMESPACE = uuid.UUID("6f1c2a1e-4d8b-4c5e-9a31-3b7f0d2e8c44")

#: How the streams batch logged rows into chunks. Rerun's default flushes every 200 ms of wall
#: time, and each flush makes one chunk per entity that logged a row: a slow simulation wrote a
#: chunk of one or two rows, and its schema, per entity and flush (7,928 chunks for a 3-action
#: episode, 116x the lower bound of ``rerun rrd stats``). Nobody watches the file while it is
#: written, so rows wait until 8 MiB have accumulated (or the stream is flushed or closed).
BATCHER_FLUSH_BYTES = 8 << 20
BATCHER_FLUSH_TICK_S = 3600.0

#: The first bytes of a Rerun 0.41 recording.
RRD_MAGIC = b"RRF2"

#: Where :func:`close_recording` remembers each open stream's partial file and output lock.
_PARTIAL_ATTR = "_rockgrasp_partial_path"
_LOCK_ATTR = "_rockgrasp_output_lock"
#: Where :func:`on_close` keeps the callbacks :func:`close_recording` calls first.
_ON_CLOSE_ATTR = "_rockgrasp_on_close"
#: Where :func:`open_recording` keeps the id of the stream's Rerun ``file_writer`` thread.
_WRITER_ATTR = "_rockgrasp_writer_tid"

#: The name Rerun 0.41 gives the thread of a file sink (``re_log_encoding::rrd::file_sink``).
_WRITER_THREAD_NAME = "file_writer"
#: How long :func:`open_recording` looks for that thread after ``save`` (it names itself once it
#: runs; typically within a millisecond).
_WRITER_FIND_S = 0.5
#: How often the main thread looks at a closing stream (and so how soon a signal is honoured).
_POLL_S = 0.05
#: How long a closing stream's helper may still take once Rerun's flush has answered (the
#: disconnect: the footer is written, the writer thread joined).
_DISCONNECT_S = 10.0
#: Streams given up on a dead or stuck writer, kept referenced so that nothing ever drops them
#: (dropping one joins its wedged forwarding thread: a hang).
_GIVEN_UP: list[rr.RecordingStream] = []


class RecordingVerifyError(RuntimeError):
    """``rerun rrd verify`` rejected a file (or could not be run). ``output`` holds its text."""

    def __init__(self, path: Path, output: str) -> None:
        self.path = path
        self.output = output
        super().__init__(f"{path}: rerun rrd verify failed: {output.strip()[-2000:]}")


def partial_path(path: Path) -> Path:
    """The temporary file a recording for ``path`` is written to until it is closed."""
    path = Path(path)
    return path.with_name(path.name + ".partial")


def recording_id_for_seed(seed: int | str, application_id: str = "rockgrasp") -> str:
    """A recording id that is a pure function of ``(application_id, seed)`` (a UUIDv5 string).

    Pass it as ``recording_id=`` so that runs with the same seed land in the same Rerun recording
    id (the viewer then treats them as one recording; Rerun's row and chunk ids stay time-based,
    so files are never byte-identical).
    """
    return str(uuid.uuid5(_RECORDING_NAMESPACE, f"{application_id}:{seed}"))


def open_recording(
    path: Path,
    application_id: str = "rockgrasp",
    recording_id: str | None = None,
    *,
    wall_clock: bool = True,
) -> rr.RecordingStream:
    """Open a non-global recording stream that saves to ``partial_path(path)``.

    Args:
        path: final ``.rrd`` file; written only by :func:`close_recording`. Parent directories
            are created.
        application_id: Rerun application id.
        recording_id: Rerun recording id; ``None`` draws a fresh random UUIDv4 (Rerun's own
            default would reuse one id for the whole process). Use :func:`recording_id_for_seed`
            for a deterministic id.
        wall_clock: when ``False``, no ``log_time`` (wall-clock) timeline is injected and no
            start-time property is sent, so the logged *values* depend only on what is logged
            (the deterministic option; row/chunk ids remain time-based).

    Raises:
        InputError: ``path`` is not an output :func:`rockgrasp_drake.core.outputs.check_output`
            allows (a directory, a device, a read-only file, a parent that is a file ...), or
            another run is writing it.
    """
    path = check_output(path, "recording")
    partial = partial_path(path)
    lock = OutputLock(path, "recording").acquire()
    try:
        # Probe writability ourselves: Rerun's file sink reports errors only in its log.
        with open(partial, "wb"):
            pass
    except OSError as err:
        with contextlib.suppress(OSError):
            partial.unlink()
        lock.release()
        raise InputError(str(path), f"a writable .rrd file path ({err.strerror or err})") from err

    rec = rr.RecordingStream(
        application_id,
        recording_id=recording_id if recording_id is not None else str(uuid.uuid4()),
        make_default=False,
        make_thread_default=False,
        send_properties=wall_clock,
        batcher_config=rr.ChunkBatcherConfig(
            flush_tick=BATCHER_FLUSH_TICK_S, flush_num_bytes=BATCHER_FLUSH_BYTES
        ),
    )
    if not wall_clock:
        rec.set_log_time_enabled(False)
    before = _threads()
    rec.save(partial)
    setattr(rec, _WRITER_ATTR, _find_writer(before))
    setattr(rec, _PARTIAL_ATTR, partial)
    setattr(rec, _LOCK_ATTR, lock)
    return rec


def _threads() -> dict[int, str]:
    """``{thread id: name}`` of this process's threads (Linux ``/proc``; empty elsewhere)."""
    out: dict[int, str] = {}
    with contextlib.suppress(OSError):
        for tid in os.listdir("/proc/self/task"):
            with contextlib.suppress(OSError), open(f"/proc/self/task/{tid}/comm") as f:
                out[int(tid)] = f.read().strip()
    return out


def _find_writer(before: dict[int, str]) -> int | None:
    """The id of the ``file_writer`` thread that ``save`` started (one not in ``before``), or
    None where it cannot be told (no ``/proc``): then only the timeouts guard the close."""
    deadline = time.monotonic() + _WRITER_FIND_S
    while True:
        new = [
            tid
            for tid, name in _threads().items()
            if name == _WRITER_THREAD_NAME and tid not in before
        ]
        if len(new) == 1:
            return new[0]
        if len(new) > 1 or time.monotonic() > deadline:  # another sink opened at once: unsure
            return None
        time.sleep(0.002)


def _writer_alive(rec: rr.RecordingStream) -> bool:
    """False once ``rec``'s Rerun file writer thread has ended (it ends on the first write
    that fails, or when the stream is disconnected); True while it runs or cannot be told."""
    tid = getattr(rec, _WRITER_ATTR, None)
    return tid is None or os.path.exists(f"/proc/self/task/{tid}")


def raise_if_write_failed(rec: rr.RecordingStream, path: Path) -> None:
    """Raise :class:`OutputWriteError` (after giving ``rec`` up, its partial file removed) when
    its Rerun file writer has already died, e.g. on a full disk: a job calls it between steps so
    that it stops within seconds instead of simulating on into a dead file. Cheap (a ``stat``)."""
    if not _writer_alive(rec):
        _fail(rec, Path(path), "the Rerun file writer stopped")


def on_close(rec: rr.RecordingStream, callback: Callable[[], None]) -> None:
    """Have :func:`close_recording` call ``callback`` before it flushes ``rec``: a writer that
    keeps data to send it in columns (e.g. the RerunLogger's body poses) sends what it kept."""
    callbacks = getattr(rec, _ON_CLOSE_ATTR, None)
    if callbacks is None:
        callbacks = []
        setattr(rec, _ON_CLOSE_ATTR, callbacks)
    callbacks.append(callback)


def close_recording(rec: rr.RecordingStream, path: Path, timeout_sec: float = 30.0) -> None:
    """Flush and close ``rec``, compact it (:func:`_compact`) and atomically move its partial
    file onto ``path``.

    The :func:`on_close` callbacks run first. Nothing logged to ``rec`` after this reaches any
    file.
    """
    path = Path(path)
    partial = Path(getattr(rec, _PARTIAL_ATTR, None) or partial_path(path))
    published = False
    try:
        for callback in getattr(rec, _ON_CLOSE_ATTR, ()):
            callback()
        failure = _finish_stream(rec, timeout_sec)
        if failure is not None:
            _fail(rec, path, failure)
        if not partial.exists():
            raise InputError(str(partial), "the partial recording file opened by open_recording()")
        _check_complete(partial, path)
        _compact(partial)
        try:
            os.chmod(partial, new_file_mode(path))
            os.replace(partial, path)
        except OSError as err:
            if err.errno in WRITE_FAILURES:
                raise write_failure(path, err) from err
            raise
        published = True
    finally:
        if not published:  # nothing is published: the partial file gives its space back
            partial.unlink(missing_ok=True)
        _release(rec)


def _finish_stream(rec: rr.RecordingStream, timeout_sec: float) -> str | None:
    """Flush and disconnect ``rec`` without ever waiting on Rerun in the main thread; None when
    done, else why not (the writer died, or the deadline passed).

    A daemon helper thread calls ``flush(timeout_sec)`` then ``disconnect()``; the main thread
    waits in :data:`_POLL_S` slices (a signal's handler runs between them, so SIGINT and
    SIGTERM end the wait at once), and stops waiting when Rerun's file writer thread ended
    before the flush answered (it failed a write: the flush will never answer) or at the
    deadline. A stream left with its helper still running is given up (:func:`_give_up`).
    """
    if any(kept is rec for kept in _GIVEN_UP):
        return "the Rerun file writer stopped"  # given up before: never waited on again
    phase = ["flush"]
    errors: list[BaseException] = []

    def finish() -> None:
        try:
            rec.flush(timeout_sec=timeout_sec)
        except Exception as err:  # "Flush timed out", "File-writer thread shut down prematurely"
            errors.append(err)
            return  # no disconnect: it would wait on the same dead writer, forever
        phase[0] = "disconnect"
        try:
            rec.disconnect()
        except Exception as err:
            errors.append(err)
        phase[0] = "done"

    helper = threading.Thread(target=finish, name="rockgrasp-close-recording", daemon=True)
    deadline = time.monotonic() + timeout_sec + _DISCONNECT_S
    failure: str | None = None
    try:
        helper.start()
        while helper.is_alive():
            helper.join(_POLL_S)
            if not helper.is_alive():
                break
            # In this order: a writer seen dead while the flush is still unanswered failed (a
            # normal end comes only in the disconnect, after the phase has moved on).
            if not _writer_alive(rec) and phase[0] == "flush":
                failure = "the Rerun file writer stopped"
                break
            if time.monotonic() > deadline:
                failure = f"the Rerun file writer did not finish within {timeout_sec:g} s"
                break
    except BaseException:
        _give_up(rec)  # interrupted (SIGINT, SIGTERM) while Rerun may be stuck
        raise
    if failure is None and errors:
        failure = f"the Rerun file writer failed ({_first_line(errors[0])})"
    if failure is not None or helper.is_alive():
        _give_up(rec)
    return failure


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def _give_up(rec: rr.RecordingStream) -> None:
    """Make sure ``rec`` never blocks this process again: its Rerun forwarding thread may wait
    forever on a dead writer, and anything that drops the stream joins that thread (its
    destructor's orphan sweep, Rerun's ``atexit`` shutdown). So the stream is kept referenced,
    its destructor's hooks are made no-ops and Rerun's exit hook is unregistered (the streams
    this project writes are all closed explicitly, so that hook has nothing left to do). The
    process then exits normally; the wedged native threads end with it."""
    if any(kept is rec for kept in _GIVEN_UP):
        return
    _GIVEN_UP.append(rec)
    with contextlib.suppress(Exception):
        # RecordingStream.__del__ calls these cached hooks: the sweep would join the wedged thread
        rec._flush = lambda **_: None
        rec._disconnect_orphaned_recordings = lambda: None
    with contextlib.suppress(Exception):
        rr.unregister_shutdown()


def _write_cause(folder: Path) -> tuple[str, int | None]:
    """Why writing into ``folder`` failed, found out afresh (Rerun's file sink only logs its
    error): no free blocks means the disk is full; else a small written and synced probe file
    shows the error (an I/O error, a read-only file system) or that the disk takes writes."""
    with contextlib.suppress(OSError):
        st = os.statvfs(folder)
        if st.f_bavail == 0 or st.f_favail == 0:
            err = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return describe_os_error(err), errno.ENOSPC
    try:
        with tempfile.TemporaryFile(dir=folder) as probe:
            probe.write(b"\0" * 65536)
            probe.flush()
            os.fsync(probe.fileno())
    except OSError as err:
        return describe_os_error(err), err.errno
    return "", None


def _fail(rec: rr.RecordingStream, path: Path, failure: str) -> None:
    """Give ``rec`` up, remove its partial file, release its lock and raise the
    :class:`OutputWriteError` of ``path``: the cause the file system shows, else ``failure``."""
    partial = Path(getattr(rec, _PARTIAL_ATTR, None) or partial_path(path))
    _give_up(rec)
    cause, code = _write_cause(partial.parent)
    partial.unlink(missing_ok=True)
    _release(rec)
    if not cause:
        cause = f"{failure} (its message is above)"
    raise OutputWriteError(str(path), cause, code)


def _check_complete(partial: Path, path: Path) -> None:
    """Raise :class:`OutputWriteError` when the disk filled up as the stream ended: Rerun writes
    the footer last, in the disconnect, and a failure there is only logged. Looked at only when
    the file system has no free blocks left (the footer's read is cheap, but not free)."""
    with contextlib.suppress(OSError):
        st = os.statvfs(partial.parent)
        if st.f_bavail > 0:
            return
    try:
        check_recording(partial, "recording")
    except InputError:
        cause, code = _write_cause(partial.parent)
        raise OutputWriteError(str(path), cause or "the recording was cut short", code) from None


def _compact(partial: Path) -> None:
    """Rewrite ``partial`` with ``rerun rrd optimize``: the batcher still cuts a chunk per
    entity at each flush, so a 20-action episode had 174 effective chunks against a lower bound
    of 79 (2.2x, ``rerun rrd stats``); compacted, 80 against 80, the same entities and values,
    in 0.3 s. Where the CLI fails, the file is kept as it was (it is complete, only larger)."""
    output_name = partial.name.removesuffix(".partial")
    compacted = partial.with_name(f".{output_name}.compact.partial")  # a killed run's: removed
    try:
        with tempfile.TemporaryDirectory(prefix="rerun-cli-") as home, open(compacted, "wb") as out:
            done = subprocess.run(
                [*rerun_cli(), "rrd", "optimize", str(partial)],
                stdout=out,
                stderr=subprocess.DEVNULL,
                env=_cli_env(home),
                timeout=300,
                check=False,
            )
        if done.returncode == 0 and compacted.stat().st_size > 0:
            os.replace(compacted, partial)
    except (OSError, subprocess.TimeoutExpired):
        pass
    finally:
        compacted.unlink(missing_ok=True)


def _release(rec: rr.RecordingStream) -> None:
    lock = getattr(rec, _LOCK_ATTR, None)
    if lock is not None:
        lock.release()


def abandon_recording(
    rec: rr.RecordingStream, timeout_sec: float = 5.0, *, discard: bool = False
) -> Path | None:
    """Close ``rec`` after a failure *without* publishing it; returns the partial file, which
    is kept for post-mortem inspection (until the next run on the same output) or, with
    ``discard``, removed before the output's lock is released.

    Bounded: Rerun is waited for at most about ``timeout_sec`` (:func:`_finish_stream`), and a
    signal ends the wait at once. A partial file whose writer failed (a full disk) is removed
    even without ``discard``: it is cut short, and it holds the space."""
    partial = getattr(rec, _PARTIAL_ATTR, None)
    failed = True
    try:
        failed = _finish_stream(rec, timeout_sec) is not None
    finally:
        if partial is not None and (discard or failed):
            Path(partial).unlink(missing_ok=True)
        _release(rec)
    return Path(partial) if partial is not None and Path(partial).exists() else None


@contextlib.contextmanager
def recording(
    path: Path,
    application_id: str = "rockgrasp",
    recording_id: str | None = None,
    *,
    wall_clock: bool = True,
) -> Iterator[rr.RecordingStream]:
    """Context manager: :func:`open_recording` on entry, :func:`close_recording` on success.

    If the body raises, the stream is closed but not renamed: ``path`` is untouched and the
    ``.rrd.partial`` file stays for post-mortem inspection.
    """
    rec = open_recording(path, application_id, recording_id, wall_clock=wall_clock)
    try:
        yield rec
    except BaseException:
        abandon_recording(rec)
        raise
    close_recording(rec, path)


def rerun_cli() -> list[str]:
    """The `rerun` command of this environment (beside the interpreter, else on PATH)."""
    exe = Path(sys.executable).parent / "rerun"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("rerun")
    if found:
        return [found]
    return [sys.executable, "-m", "rerun"]


def _cli_env(home: str) -> dict[str, str]:
    """The environment of a ``rerun`` CLI call: no analytics, its config files in ``home``."""
    env = dict(os.environ)
    env.update(RERUN_ANALYTICS="0", XDG_CONFIG_HOME=home, XDG_DATA_HOME=home, XDG_CACHE_HOME=home)
    return env


def verify_recording(path: Path, timeout_sec: float = 120.0) -> None:
    """Run ``rerun rrd verify path``; raise :class:`RecordingVerifyError` if it fails.

    The CLI writes an analytics config file even with ``RERUN_ANALYTICS=0``, so it runs with
    ``XDG_CONFIG_HOME``/``XDG_DATA_HOME``/``XDG_CACHE_HOME`` pointing at a throw-away directory.

    Raises:
        InputError: ``path`` does not exist.
        RecordingVerifyError: the file does not verify.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "an existing .rrd file")
    with tempfile.TemporaryDirectory(prefix="rerun-cli-") as home:
        env = _cli_env(home)
        try:
            proc = subprocess.run(
                [*rerun_cli(), "rrd", "verify", str(path)],
                capture_output=True,
                text=True,
                env=env,
                timeout=timeout_sec,
                check=False,
            )
        except (OSError, subprocess.TimeoutExpired) as err:
            raise RecordingVerifyError(path, str(err)) from err
    if proc.returncode != 0:
        raise RecordingVerifyError(path, proc.stdout + proc.stderr)


def _chunks(path: Path) -> list:
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "an existing .rrd file")
    return rr.chunk.RrdReader(path).stream().to_chunks()


def entity_paths(path: Path, *, include_internal: bool = False) -> set[str]:
    """The entity paths in the first recording of ``path``, without the leading ``/``.

    Rerun-internal entities (``__properties`` ...) are left out unless ``include_internal``.
    """
    out: set[str] = set()
    for chunk in _chunks(path):
        entity = str(chunk.entity_path).lstrip("/")
        if include_internal or not entity.startswith("__"):
            out.add(entity)
    return out


def read_transform_track(
    path: Path,
    entity_path: str,
    timeline: str = "sim_time",
    component: str = "Transform3D:translation",
) -> tuple[np.ndarray, np.ndarray]:
    """One entity's logged ``Transform3D`` component on ``timeline``, sorted by time.

    Returns ``(times, values)``: ``times`` in seconds (``duration`` timelines) or raw integers
    (``sequence``), shape ``(n,)``; ``values`` shape ``(n, k)`` (k = 3 for translations, 4 for
    ``Transform3D:quaternion`` in xyzw, 9 for ``Transform3D:mat3x3`` column-major). Static rows
    and rows that did not set the component are skipped. Rerun stores these as float32.
    """
    want = "/" + entity_path.strip("/")
    times: list[float] = []
    values: list[np.ndarray] = []
    for chunk in _chunks(path):
        if str(chunk.entity_path) != want or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if timeline not in names or component not in names:
            continue
        time_col = batch.column(timeline)
        raw = time_col.cast("int64").to_numpy(zero_copy_only=False)
        scale = 1e-9 if str(time_col.type).startswith(("duration", "timestamp")) else 1.0
        for t, cell in zip(raw, batch.column(component).to_pylist(), strict=True):
            if cell:  # None or [] when the row did not log this component
                times.append(float(t) * scale)
                values.append(np.asarray(cell[0], dtype=float).ravel())
    if not times:
        return np.zeros(0), np.zeros((0, 0))
    order = np.argsort(np.asarray(times), kind="stable")
    return np.asarray(times)[order], np.stack(values)[order]


def read_text_log(path: Path, entity_path: str, timeline: str = "sim_time") -> list[str]:
    """The ``TextLog`` texts logged to one entity, in time order."""
    want = "/" + entity_path.strip("/")
    rows: list[tuple[int, str]] = []
    for chunk in _chunks(path):
        if str(chunk.entity_path) != want:
            continue
        batch = chunk.to_record_batch()
        if "TextLog:text" not in batch.schema.names:
            continue
        times = (
            batch.column(timeline).cast("int64").to_numpy(zero_copy_only=False)
            if timeline in batch.schema.names
            else np.zeros(batch.num_rows, dtype=np.int64)
        )
        for t, cell in zip(times, batch.column("TextLog:text").to_pylist(), strict=True):
            if cell:
                rows.append((int(t), str(cell[0])))
    return [text for _, text in sorted(rows, key=lambda row: row[0])]


def check_recording(path: Path, what: str = "recording") -> Path:
    """``path`` as a complete Rerun recording, or :class:`InputError` naming it: missing, not a
    regular ``.rrd`` file, not a recording (a text file), or truncated (its footer, the manifest
    Rerun writes last, is missing: ``rerun rrd verify`` alone lets a short cut through)."""
    path = Path(path)
    label = f"{what} {path}"
    if not path.is_file():
        raise InputError(label, "an existing .rrd file")
    if path.suffix != ".rrd":
        raise InputError(label, "a Rerun recording ending in .rrd")
    with open(path, "rb") as f:
        if f.read(len(RRD_MAGIC)) != RRD_MAGIC:
            raise InputError(label, "a Rerun recording (the file does not start like one)")
    try:
        with warnings.catch_warnings():  # a file without a footer warns, then fails below
            warnings.simplefilter("ignore")
            reader = rr.chunk.RrdReader(path)
            if not reader.recordings():
                raise InputError(label, "a .rrd file that holds a recording")
            reader.store()  # reads the footer's manifest: a truncated file has none
    except (OSError, ValueError, RuntimeError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else "unreadable"
        raise InputError(label, f"a complete recording ({first})") from None
    return path


def _blueprint_fields(path: Path) -> dict[str, dict]:
    """``{entity: {component: last value}}`` of the first blueprint stored in ``path``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "an existing .rrd file")
    reader = rr.chunk.RrdReader(path)
    if not reader.blueprints():
        raise InputError(str(path), "a recording with a blueprint")
    fields: dict[str, dict] = {}
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        batch = chunk.to_record_batch()
        values = fields.setdefault(str(chunk.entity_path), {})
        for name in batch.schema.names:
            if ":" not in name:  # the row ids and the timelines
                continue
            cells = [cell for cell in batch.column(name).to_pylist() if cell]
            if cells:
                values[name] = cells[-1][0] if len(cells[-1]) == 1 else cells[-1]
    return fields


def blueprint_views(path: Path) -> list[dict]:
    """The views of the (first) blueprint stored in ``path``, as the viewer will read them.

    Each view is ``{"kind": "3D" | "2D" | "TimeSeries" | "TextLog" | ..., "name", "origin",
    "contents": [query expressions], "eye": {"position", "look_target"} or None}``, in the
    order their entities were stored. Raises :class:`InputError` when the file holds no
    blueprint.
    """
    fields = _blueprint_fields(path)
    views = []
    for entity, values in fields.items():
        if "ViewBlueprint:class_identifier" not in values:
            continue
        contents = fields.get(f"{entity}/ViewContents", {}).get("ViewContents:query", [])
        eye = fields.get(f"{entity}/EyeControls3D", {})
        views.append(
            {
                "kind": values["ViewBlueprint:class_identifier"],
                "name": values.get("ViewBlueprint:display_name"),
                "origin": values.get("ViewBlueprint:space_origin"),
                "contents": [contents] if isinstance(contents, str) else list(contents),
                "eye": {
                    "position": eye["EyeControls3D:position"],
                    "look_target": eye["EyeControls3D:look_target"],
                }
                if "EyeControls3D:position" in eye
                else None,
            }
        )
    return views


def blueprint_time_panel(path: Path) -> dict:
    """The time panel of the blueprint stored in ``path``: ``{"timeline", "play_state"}``
    (``"paused"``, ``"playing"``, ``"following"`` or None where the blueprint leaves it to the
    viewer)."""
    import rerun.blueprint.components as rrbc

    panel = _blueprint_fields(path).get("/time_panel", {})
    state = panel.get("TimePanelBlueprint:play_state")
    return {
        "timeline": panel.get("TimePanelBlueprint:timeline"),
        "play_state": None if state is None else rrbc.PlayState(state).name.lower(),
    }
