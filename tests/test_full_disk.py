"""Writers that survive a full disk (issue #34, fault class 2).

On a real, tiny tmpfs (root only; mounted per test): the `scene` command ends within seconds with
one line naming the output and the cause, no traceback, no ``.partial`` left and the previous
file unchanged; an atomic write of a large blob raises :class:`OutputWriteError` and gives the
space back; SIGTERM ends a process whose Rerun flush is stuck on the full disk. Where no tmpfs
can be mounted, those tests skip saying why, and the injected-failure fallbacks below them run
instead (ENOSPC raised by a patched ``os.fsync``; ``RLIMIT_FSIZE`` for Rerun's native writer).
"""

from __future__ import annotations

import errno
import os
import resource
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from rockgrasp_drake.core.errors import OutputWriteError
from rockgrasp_drake.core.outputs import atomic_write, atomic_write_bytes, partial_files

#: The tmpfs size: a scene recording (a few MiB) does not fit.
DISK_SIZE = "2m"
#: How long a process may take to end once its disk is full or it is sent SIGTERM.
EXIT_BOUND_S = 5.0
OLD = b"the previous recording, which must survive\n"
#: The smallest real scene: a 2-rock pile (its recording is still a few MiB).
SCENE_ARGS = ("--seed", "0", "--count", "2", "--rrd")


def _mount_tiny_disk(folder: Path) -> str | None:
    """Mount a tmpfs of :data:`DISK_SIZE` on ``folder``; None, or why it cannot be done."""
    if os.geteuid() != 0:
        return "not root: cannot mount a tmpfs to fill"
    folder.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={DISK_SIZE}", "tmpfs", str(folder)],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0 or os.environ.get("ROCKGRASP_TEST_NO_MOUNT"):
        if done.returncode == 0:
            subprocess.run(["umount", str(folder)], check=False)
        return f"mount -t tmpfs failed: {done.stderr.strip() or 'ROCKGRASP_TEST_NO_MOUNT set'}"
    return None


@pytest.fixture
def tiny_disk(tmp_path: Path) -> Iterator[Path]:
    """A real 2 MiB file system (tmpfs), unmounted afterwards; skips where it cannot be had."""
    folder = tmp_path / "disk"
    why = _mount_tiny_disk(folder)
    if why is not None:
        pytest.skip(f"no real full disk ({why}); the injected-failure fallback runs instead")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


@pytest.fixture
def no_real_disk(tmp_path: Path) -> Path:
    """A plain folder, for the injected-failure fallbacks: they run only where no tmpfs can be
    mounted (a real full disk is the test; an injected error is only its stand-in)."""
    probe = tmp_path / "probe"
    if _mount_tiny_disk(probe) is None:
        subprocess.run(["umount", "-l", str(probe)], check=False)
        pytest.skip("a real tmpfs can be mounted here: the real full-disk tests run instead")
    folder = tmp_path / "out"
    folder.mkdir()
    return folder


def _free_bytes(folder: Path) -> int:
    st = os.statvfs(folder)
    return st.f_bavail * st.f_frsize


def _env() -> dict[str, str]:
    return dict(os.environ, RERUN_ANALYTICS="0", PYTHONUNBUFFERED="1")


def _scene(rrd: Path, **popen) -> subprocess.Popen:
    """``rockgrasp scene`` on a 2-rock pile (the smallest real one), stderr piped."""
    return subprocess.Popen(
        [sys.executable, "-m", "rockgrasp_drake.cli", "scene", *SCENE_ARGS, str(rrd)],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )


def _read_until(proc: subprocess.Popen, marker: str) -> tuple[list[str], float | None]:
    """stderr lines up to and including the first with ``marker`` and when it came (None:
    the process ended first)."""
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if marker in line:
            return lines, time.monotonic()
    return lines, None


def _our_lines(stderr: str, command: str = "rockgrasp scene") -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith(f"{command}:")]


# --- the real thing: a tiny tmpfs -------------------------------------------------------------


@pytest.mark.slow
def test_scene_on_a_full_disk_ends_at_once_with_one_line(tiny_disk: Path) -> None:
    """A scene whose recording does not fit: exit != 0 within seconds of the disk filling, one
    line naming the path and the cause, no traceback, no partial file, the old file intact."""
    rrd = tiny_disk / "x.rrd"
    rrd.write_bytes(OLD)
    start = time.monotonic()
    proc = _scene(rrd)
    before, full_at = _read_until(proc, "No space left")
    rest = proc.stderr.read()
    code = proc.wait(timeout=300)
    ended = time.monotonic()
    stderr = "".join(before) + rest
    assert full_at is not None, stderr[-3000:]
    assert code == 2, stderr[-3000:]
    assert ended - full_at < EXIT_BOUND_S, f"{ended - full_at:.1f} s after the disk filled"
    assert ended - start < 120
    ours = _our_lines(stderr)
    assert ours == [
        f"rockgrasp scene: cannot write {rrd}: No space left on device (the disk is full); "
        "nothing was kept"
    ], stderr[-3000:]
    assert "Traceback" not in stderr and "internal error" not in stderr
    assert sorted(p.name for p in tiny_disk.iterdir()) == ["x.rrd"]  # no partial, no lock
    assert rrd.read_bytes() == OLD
    assert _free_bytes(tiny_disk) > 1_900_000  # the space is given back


@pytest.mark.slow
def test_clear_on_a_full_disk_stops_within_seconds(tiny_disk: Path, small_examples: Path) -> None:
    """An episode whose recording does not fit stops at the next step after the disk filled,
    not at the episode's end: exit 2, one line naming the path and the cause, nothing left."""
    rrd = tiny_disk / "clear.rrd"
    filler = tiny_disk / "filler"  # leaves 64 KiB: less than the first actions' recording
    filler.write_bytes(b"\0" * (_free_bytes(tiny_disk) - 64 * 1024))
    free = _free_bytes(tiny_disk)
    args = ["clear", "--seed", "3", "--count", "6", "--max-actions", "8"]
    args += ["--examples", str(small_examples), "--rrd", str(rrd)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "rockgrasp_drake.cli", *args],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    before, full_at = _read_until(proc, "No space left")
    rest = proc.stderr.read()
    code = proc.wait(timeout=600)
    ended = time.monotonic()
    stderr = "".join(before) + rest
    assert full_at is not None, stderr[-3000:]
    assert code == 2, stderr[-3000:]
    assert ended - full_at < EXIT_BOUND_S, f"{ended - full_at:.1f} s after the disk filled"
    ours = _our_lines(stderr, "rockgrasp clear")
    assert len(ours) == 1 and f"cannot write {rrd}" in ours[0], stderr[-3000:]
    assert "No space left on device" in ours[0]
    assert "Traceback" not in stderr and "internal error" not in stderr
    assert list(tiny_disk.iterdir()) == [filler]
    assert _free_bytes(tiny_disk) >= free  # the space is given back


def test_atomic_write_of_a_large_blob_on_a_full_disk(tiny_disk: Path) -> None:
    """More than the disk holds: OutputWriteError naming the path and ENOSPC, nothing left."""
    target = tiny_disk / "examples.npz"
    target.write_bytes(OLD)
    free = _free_bytes(tiny_disk)
    with pytest.raises(OutputWriteError) as caught:
        atomic_write_bytes(target, os.urandom(4 << 20))
    err = caught.value
    assert err.errno == errno.ENOSPC and isinstance(err, OSError)
    assert str(err) == (
        f"cannot write {target}: No space left on device (the disk is full); nothing was kept"
    )
    assert target.read_bytes() == OLD
    assert partial_files(target) == []
    assert sorted(p.name for p in tiny_disk.iterdir()) == ["examples.npz"]
    assert _free_bytes(tiny_disk) == free


def test_atomic_write_through_a_writer_on_a_full_disk(tiny_disk: Path) -> None:
    """The same for a writer callback (how example sets are saved: ``np.savez`` into it)."""
    import numpy as np

    target = tiny_disk / "set.npz"
    with pytest.raises(OutputWriteError, match="No space left on device"):
        atomic_write(target, lambda f: np.savez(f, x=np.random.rand(600_000)))
    assert not target.exists() and partial_files(target) == []


_STUCK_CLOSE = textwrap.dedent(
    """
    import signal, sys
    import numpy as np, rerun as rr
    from rockgrasp_drake.cli.outcome import _terminate
    from rockgrasp_drake.core import recording

    signal.signal(signal.SIGTERM, _terminate)
    # Hide the writer's death from close_recording, so that its wait is the stuck one the
    # issue saw (the flush queued before the disk filled is never answered) and only SIGTERM
    # can end it; the disk is really full, nothing else is faked.
    recording._writer_alive = lambda rec: True
    path = sys.argv[1]
    rec = recording.open_recording(path)
    for i in range(40):  # 5 MiB of noise: more than the disk holds
        rec.set_time("t", sequence=i)
        rec.log("noise", rr.Tensor(np.random.rand(64, 64, 8).astype(np.float32)))
    print("closing", file=sys.stderr, flush=True)
    try:
        recording.close_recording(rec, path, timeout_sec=600)
    except KeyboardInterrupt as err:
        print(f"stopped by {err.signal_name}", file=sys.stderr, flush=True)
        sys.exit(143)
    print("closed?!", file=sys.stderr, flush=True)
    """
)


@pytest.mark.slow
def test_sigterm_ends_a_process_whose_flush_is_stuck(tiny_disk: Path) -> None:
    """Rerun's flush stuck on the full disk (its writer dead, the flush unanswered): SIGTERM
    still ends the process within seconds, its partial file removed, the old file intact."""
    rrd = tiny_disk / "x.rrd"
    rrd.write_bytes(OLD)
    proc = subprocess.Popen(
        [sys.executable, "-c", _STUCK_CLOSE, str(rrd)],
        env=_env(),
        stderr=subprocess.PIPE,
        text=True,
    )
    lines, _ = _read_until(proc, "closing")
    more, full_at = _read_until(proc, "No space left")
    assert full_at is not None, "".join(lines + more)
    time.sleep(1.0)  # stuck: without SIGTERM this would wait 600 s
    assert proc.poll() is None, "".join(lines + more) + proc.stderr.read()
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    try:
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    took = time.monotonic() - sent
    rest = proc.stderr.read()
    assert took < EXIT_BOUND_S, f"{took:.1f} s after SIGTERM"
    assert code == 143, rest
    assert "stopped by SIGTERM" in rest
    assert sorted(p.name for p in tiny_disk.iterdir()) == ["x.rrd"]
    assert rrd.read_bytes() == OLD


@pytest.mark.slow
def test_sigterm_during_a_scene_on_a_tiny_disk(tiny_disk: Path) -> None:
    """SIGTERM while the pile settles: exit 143 within seconds, no partial file left."""
    rrd = tiny_disk / "x.rrd"
    proc = _scene(rrd)
    lines, at = _read_until(proc, "t = 0.60 s")
    assert at is not None, "".join(lines)
    proc.send_signal(signal.SIGTERM)
    sent = time.monotonic()
    code = proc.wait(timeout=60)
    took = time.monotonic() - sent
    rest = proc.stderr.read()
    assert code == 143, rest
    assert took < EXIT_BOUND_S, f"{took:.1f} s after SIGTERM"
    assert _our_lines(rest) == ["rockgrasp scene: stopped by SIGTERM"], rest
    assert list(tiny_disk.iterdir()) == []


# --- fallbacks: injected failures, only where no tmpfs can be mounted -------------------------


def test_atomic_write_injected_enospc(no_real_disk: Path, monkeypatch) -> None:
    """The fsync (where a full disk shows for buffered writes) fails with ENOSPC."""
    target = no_real_disk / "results.json"
    target.write_bytes(OLD)

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OutputWriteError, match=r"cannot write .*results\.json: No space left"):
        atomic_write_bytes(target, b"{}" * 1000)
    assert target.read_bytes() == OLD and partial_files(target) == []


def _small_files() -> None:
    """In the child: files may not grow past 1 MiB (EFBIG), and SIGXFSZ does not kill it."""
    resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


@pytest.mark.slow
def test_scene_injected_write_limit(no_real_disk: Path) -> None:
    """Rerun's native writer fails (a file size limit stands in for the full disk): the same
    one line and prompt exit, no partial file, the old file intact."""
    rrd = no_real_disk / "x.rrd"
    rrd.write_bytes(OLD)
    proc = _scene(rrd, preexec_fn=_small_files)
    stderr = proc.stderr.read()
    code = proc.wait(timeout=300)
    assert code == 2, stderr[-3000:]
    ours = _our_lines(stderr)
    assert len(ours) == 1 and f"cannot write {rrd}:" in ours[0], stderr[-3000:]
    assert "Traceback" not in stderr
    assert sorted(p.name for p in no_real_disk.iterdir()) == ["x.rrd"]
    assert rrd.read_bytes() == OLD
