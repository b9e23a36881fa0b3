"""The output policy (rockgrasp_drake.core.outputs): what may be written, how, by whom, and what a
killed run leaves. Real files, real locks, real child processes."""

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import (
    OutputLock,
    atomic_write,
    atomic_write_text,
    check_output,
    partial_files,
)


def test_check_output_accepts_new_paths_and_writable_files_and_creates_nothing(
    tmp_path: Path,
) -> None:
    new = tmp_path / "a" / "b" / "out.rrd"
    assert check_output(new, "--rrd") == new
    assert not (tmp_path / "a").exists()
    existing = tmp_path / "old.rrd"
    existing.write_text("old")
    assert check_output(existing, "--rrd") == existing
    assert check_output(tmp_path, "--out", directory=True) == tmp_path


@pytest.mark.parametrize(
    ("make", "expected"),
    [
        (lambda p: Path("/dev/null"), "not a device"),
        (lambda p: Path("/dev/full"), "not a device"),
        (lambda p: (os.mkfifo(p / "fifo"), p / "fifo")[1], "not a FIFO"),
        (lambda p: (p / "dir").mkdir() or p / "dir", "not a directory"),
        (lambda p: (os.symlink("/dev/null", p / "link"), p / "link")[1], "not a device"),
        (lambda p: (p / "f").write_text("x") and p / "f" / "out.rrd", "is a file"),
        (lambda p: Path(""), "a file path with a name"),
        (lambda p: Path("/proc/out.rrd"), "a writable location"),
        (lambda p: p / ("n" * 300 + ".rrd"), "File name too long"),
    ],
)
def test_check_output_refuses_what_is_not_ours_to_replace(
    tmp_path: Path, make, expected: str
) -> None:
    path = make(tmp_path)
    before = sorted(tmp_path.iterdir())
    with pytest.raises(InputError, match=expected) as err:
        check_output(path, "--rrd")
    assert str(err.value).startswith(f"--rrd {path}")
    assert sorted(tmp_path.iterdir()) == before
    assert Path("/dev/null").is_char_device()


def test_a_read_only_file_is_refused_not_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "keep.rrd"
    path.write_text("precious")
    path.chmod(0o444)
    with pytest.raises(InputError, match="read-only"):
        check_output(path, "--rrd")
    assert path.read_text() == "precious"
    assert stat.S_IMODE(path.stat().st_mode) == 0o444


def test_an_output_folder_must_be_a_folder(tmp_path: Path) -> None:
    a_file = tmp_path / "results"
    a_file.write_text("x")
    with pytest.raises(InputError, match="a folder or a new path, not a file"):
        check_output(a_file, "--out", directory=True)


def test_atomic_write_keeps_the_mode_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    path = tmp_path / "table.md"
    path.write_text("old")
    path.chmod(0o640)
    atomic_write_text(path, "new")
    assert path.read_text() == "new"
    assert stat.S_IMODE(path.stat().st_mode) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.md"]
    fresh = tmp_path / "sub" / "fresh.md"
    atomic_write_text(fresh, "x")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(fresh.stat().st_mode) == 0o666 & ~umask


def test_a_failed_write_leaves_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "data.npz"
    path.write_bytes(b"old")

    def fail(f) -> None:
        f.write(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(path, fail)
    assert path.read_bytes() == b"old"
    assert partial_files(path) == []


def test_temporary_names_are_unique(tmp_path: Path) -> None:
    """Two writers of one output never share a temporary file (they did: ``.x.tmp``)."""
    path = tmp_path / "x.npz"
    seen = []

    def inner(f) -> None:
        seen.append(f.name)
        atomic_write(path, lambda g: seen.append(g.name) or g.write(b"inner"))
        f.write(b"outer")

    atomic_write(path, inner)
    assert len(set(seen)) == 2
    assert path.read_bytes() == b"outer"


def _hold_lock_in_child(path: Path) -> subprocess.Popen:
    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from rockgrasp_drake.core.outputs import OutputLock; "
            f"OutputLock({str(path)!r}, '--out').acquire(); print('held', flush=True); "
            "sys.stdin.read()",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout.readline().strip() == "held"
    return child


def test_a_second_run_on_one_output_is_refused_and_a_killed_holder_frees_it(
    tmp_path: Path,
) -> None:
    out = tmp_path / "run.rrd"
    child = _hold_lock_in_child(out)
    with pytest.raises(InputError, match=r"another rockgrasp run holds \.run\.rrd\.lock"):
        OutputLock(out, "--rrd").acquire()
    child.kill()  # SIGKILL: no clean-up, but flock locks die with their process
    child.wait(timeout=30)
    assert (tmp_path / ".run.rrd.lock").exists()
    with OutputLock(out, "--rrd"):
        pass
    assert not (tmp_path / ".run.rrd.lock").exists()


def test_a_lock_this_process_holds_is_taken_again_for_free(tmp_path: Path) -> None:
    out = tmp_path / "x.npz"
    with OutputLock(out, "--out"), OutputLock(out, "--out"):
        assert (tmp_path / ".x.npz.lock").exists()
    assert not (tmp_path / ".x.npz.lock").exists()


def test_stale_partial_files_are_removed_by_the_next_run(tmp_path: Path, capsys) -> None:
    out = tmp_path / "episode.rrd"
    stale = [tmp_path / "episode.rrd.partial", tmp_path / ".episode.rrd.k3j2.partial"]
    for path in stale:
        path.write_bytes(b"left by a killed run")
    other = tmp_path / ".other.rrd.k3j2.partial"
    other.write_bytes(b"another output's")
    assert partial_files(out) == sorted(stale)
    with OutputLock(out, "--rrd"):
        assert not any(p.exists() for p in stale)
    assert other.exists()
    assert "removed 2 partial file(s) of episode.rrd" in capsys.readouterr().err


def test_folders_made_for_a_lock_go_again_when_nothing_was_written(tmp_path: Path) -> None:
    deep = tmp_path / "a" / "b" / "out.rrd"
    with OutputLock(deep, "--rrd"):
        assert (tmp_path / "a" / "b").is_dir()
    assert not (tmp_path / "a").exists()
    kept = tmp_path / "c" / "out.rrd"
    with OutputLock(kept, "--rrd"):
        atomic_write_text(kept, "done")
    assert kept.read_text() == "done"
