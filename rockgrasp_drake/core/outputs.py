"""Output files: one policy for everything a command writes.

* **What may be written.** An output path is a new path, or an existing *regular* file that is
  not read-only (:func:`check_output`). A directory, a device (``/dev/null``, ``/dev/full``), a
  FIFO or a socket is refused, and so is a link to one: replacing them would destroy something
  that is not ours. The check creates nothing, so a refused run leaves no folder behind.
* **How it is written.** Atomically (:func:`atomic_write`): into a temporary file with a unique
  name beside the output (``.<name>.<random>.partial``), flushed to disk, given the mode of the
  file it replaces, then renamed onto it. A reader sees the old file or the complete new one,
  and two writers never share a temporary file.
* **Who writes it.** One run at a time (:class:`OutputLock`): a run holds an exclusive lock on
  ``.<name>.lock`` beside its output while it works; a second run on the same output is refused
  at once, naming the output, instead of racing the first. The lock file is removed when the run
  ends.
* **When the disk fails.** A write that fails on the file system (full, out of quota, an I/O
  error, read-only: :data:`WRITE_FAILURES`) raises :class:`OutputWriteError`, one line naming
  the output and the cause, after its temporary file is removed (the space is given back) and
  with the file it would have replaced unchanged (:func:`write_failure`).
* **What a killed run leaves.** A run killed without a chance to clean up (SIGKILL, power loss)
  leaves its ``.partial`` files. The next run on the same output, holding the lock, knows they are
  nobody's and removes them (:meth:`OutputLock.acquire`), saying so on stderr.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import BinaryIO

from rockgrasp_drake.core.errors import InputError, OutputWriteError

__all__ = [
    "WRITE_FAILURES",
    "OutputLock",
    "OutputWriteError",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output",
    "claim_outputs",
    "describe_os_error",
    "differences",
    "new_file_mode",
    "partial_files",
    "refuse_other_run",
    "write_failure",
]

#: The errors of a file system that cannot take what is written (not of the program): each
#: becomes an :class:`OutputWriteError`. Other ``OSError``s (a bug, a missing input) pass as
#: they are.
WRITE_FAILURES = frozenset((errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS, errno.EFBIG))
#: What a user can do about each cause, appended to its ``strerror``.
_HINTS = {
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is used up",
    errno.EIO: "the disk reported an I/O error",
    errno.EROFS: "the file system is read-only",
    errno.EFBIG: "the file is larger than the file system allows",
}

_PARTIAL = ".partial"
#: Lock files this process holds (absolute paths): a lock taken again inside is a no-op.
_HELD: set[str] = set()


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a file"


def check_output(path: Path | str, what: str, *, directory: bool = False) -> Path:
    """``path`` as an output the policy allows, or :class:`InputError` naming ``what``.

    Args:
        path: the file (or, with ``directory``, the folder) a command will write.
        what: how the user named it, e.g. ``"--rrd"``; the message reads ``"--rrd PATH: ..."``.
        directory: ``path`` is an output folder (an existing folder is fine, anything else that
            exists is refused).

    Nothing is created: the nearest existing ancestor must be a writable directory, and any
    existing part of the path must be a directory.
    """
    path = Path(path)
    label = f"{what} {path}"
    if str(path) == "" or path.name in ("", ".", ".."):
        raise InputError(label, "a file path with a name")
    try:
        st = path.stat()  # follows links: what would be replaced is the target
    except (FileNotFoundError, NotADirectoryError):  # new, or under a file (refused below)
        st = None
    except OSError as err:
        raise InputError(label, f"a path that can be looked up ({err.strerror})") from None
    if st is not None:
        if directory:
            if not stat.S_ISDIR(st.st_mode):
                raise InputError(label, f"a folder or a new path, not {_kind(st.st_mode)}")
        elif not stat.S_ISREG(st.st_mode):
            raise InputError(label, f"a regular file or a new path, not {_kind(st.st_mode)}")
        elif not st.st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH):
            raise InputError(label, "a file that is not read-only (chmod u+w it, or pick another)")
    ancestor = path.parent if st is None or not directory else path
    while not ancestor.exists():
        if ancestor.is_symlink():
            raise InputError(label, "a folder that is not a dangling link")
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(label, f"a path inside a folder ({ancestor} is a file)")
    try:  # an unnamed file (O_TMPFILE): a real write test that leaves nothing behind
        with tempfile.TemporaryFile(dir=ancestor):
            pass
    except OSError as err:
        raise InputError(
            label, f"a writable location ({ancestor}: {err.strerror or 'not writable'})"
        ) from None
    return path


def new_file_mode(path: Path) -> int:
    """The mode the written file gets: the replaced file's, else 0666 less the umask."""
    with contextlib.suppress(OSError):
        return stat.S_IMODE(path.stat().st_mode)
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def partial_files(path: Path) -> list[Path]:
    """The temporary files :func:`atomic_write` (or a recording) may leave for ``path``."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        return []
    found = list(folder.glob(f".{path.name}.*{_PARTIAL}"))
    recording_partial = path.with_name(path.name + _PARTIAL)  # a recording streams into it
    if recording_partial.exists():
        found.append(recording_partial)
    return sorted(p for p in found if p.is_file() or p.is_symlink())


def describe_os_error(err: OSError) -> str:
    """``err``'s cause as a user reads it: ``"No space left on device (the disk is full)"``."""
    text = err.strerror or str(err) or type(err).__name__
    hint = _HINTS.get(err.errno)
    return f"{text} ({hint})" if hint else text


def write_failure(path: Path | str, err: OSError) -> OutputWriteError:
    """The :class:`OutputWriteError` of ``path`` for the file system's error ``err``."""
    return OutputWriteError(str(path), describe_os_error(err), err.errno)


def atomic_write(path: Path | str, write: Callable[[BinaryIO], None]) -> Path:
    """Write ``path`` atomically: ``write(f)`` fills a unique temporary file beside it, which is
    flushed, given the replaced file's mode and renamed onto ``path`` (folders are created).
    If ``write`` raises, the temporary file is removed and ``path`` is untouched.

    Raises:
        OutputWriteError: the file system failed (:data:`WRITE_FAILURES`: full, out of quota, an
            I/O error ...), whether in ``write``, in the flush, the ``fsync`` (where a delayed
            write's error shows) or the rename; the temporary file is already removed, so the
            space it took is given back, and ``path`` is as it was.
    """
    path = Path(path)
    tmp: str | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        mode = new_file_mode(path)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=_PARTIAL)
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as err:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        failing_disk = isinstance(err, OSError) and err.errno in WRITE_FAILURES
        if failing_disk and not isinstance(err, OutputWriteError):
            raise write_failure(path, err) from err
        raise
    return path


def atomic_write_bytes(path: Path | str, data: bytes) -> Path:
    """:func:`atomic_write` of ``data``."""
    return atomic_write(path, lambda f: f.write(data))


def atomic_write_text(path: Path | str, text: str) -> Path:
    """:func:`atomic_write` of ``text`` in UTF-8."""
    return atomic_write_bytes(path, text.encode("utf-8"))


class OutputLock:
    """An exclusive lock on one output, held by one run at a time (``.<name>.lock`` beside it).

    ``flock`` locks die with their process, so a killed run never leaves a lock that blocks the
    next one; the lock file is removed on release, and :meth:`acquire` checks after locking that
    the file it holds is still the one on disk (another run may have removed it in between), so
    two runs never both hold a lock. Taking a lock this process already holds does nothing (a
    job that runs another on the same output, like the default example set's collection).
    """

    def __init__(self, path: Path | str, what: str, *, wait: bool = False) -> None:
        self.path = Path(path)
        self.what = what
        self.wait = wait
        self.lock_path = self.path.with_name(f".{self.path.name}.lock")
        self._fd: int | None = None
        self._nested = False
        self._made: list[Path] = []

    def acquire(self) -> OutputLock:
        """Take the lock (creating the output's folder), then remove stale partial files.

        Raises:
            InputError: another run holds it (unless ``wait``: then block until it ends).
        """
        key = os.path.abspath(self.lock_path)
        if key in _HELD:  # this process already holds it (a job inside a job): nothing to do
            self._nested = True
            return self
        missing = self.lock_path.parent
        while not missing.exists():
            self._made.append(missing)
            missing = missing.parent
        self.lock_path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as err:
                self._remove_made_folders()
                raise InputError(
                    f"{self.what} {self.path}",
                    f"a writable location ({err.strerror}: {self.lock_path.name})",
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if self.wait else fcntl.LOCK_NB))
            except OSError as err:
                os.close(fd)
                if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                    raise InputError(
                        f"{self.what} {self.path}",
                        "an output no other run is writing (another rockgrasp run holds "
                        f"{self.lock_path.name}; wait for it or choose another path)",
                    ) from None
                raise
            try:
                same = os.fstat(fd).st_ino == os.stat(self.lock_path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the file was removed by its last holder: lock the new one
        self._fd = fd
        _HELD.add(key)
        stale = partial_files(self.path)
        for leftover in stale:
            with contextlib.suppress(OSError):
                leftover.unlink()
        if stale:
            print(
                f"rockgrasp: removed {len(stale)} partial file(s) of {self.path.name} left by an "
                "earlier run that was killed",
                file=sys.stderr,
            )
        return self

    def release(self) -> None:
        """Remove the lock file, let go of the lock, and remove the folders :meth:`acquire`
        created if nothing was written into them."""
        if self._nested:
            self._nested = False
            return
        if self._fd is None:
            return
        _HELD.discard(os.path.abspath(self.lock_path))
        with contextlib.suppress(OSError):
            os.unlink(self.lock_path)
        os.close(self._fd)
        self._fd = None
        self._remove_made_folders()

    def _remove_made_folders(self) -> None:
        for folder in self._made:  # deepest first; only those still empty (a failed run's)
            with contextlib.suppress(OSError):
                folder.rmdir()
        self._made = []

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


@contextlib.contextmanager
def claim_outputs(*outputs: tuple[Path, str]) -> Iterator[None]:
    """Hold :class:`OutputLock` on each ``(path, what)`` for the body (in order, all or none)."""
    with contextlib.ExitStack() as stack:
        for path, what in outputs:
            stack.enter_context(OutputLock(path, what))
        yield


def differences(stored: dict, wanted: dict) -> str:
    """The keys whose values differ between two parameter sets, as ``key a -> b`` text."""
    keys = [k for k in dict.fromkeys([*stored, *wanted]) if stored.get(k) != wanted.get(k)]
    return ", ".join(f"{k} {stored.get(k)!r} -> {wanted.get(k)!r}" for k in keys)


def refuse_other_run(what: str, stored: dict, wanted: dict, start_afresh: Path) -> InputError:
    """The error for resuming a run whose stored parameters differ from this run's."""
    return InputError(
        what,
        f"the parameters of the unfinished run it resumes, which differ "
        f"({differences(stored, wanted)}); rerun with those, or remove {start_afresh} to start "
        "afresh",
    )
