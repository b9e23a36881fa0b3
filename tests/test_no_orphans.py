"""No orphans (issue #34, fault class 3): when the process running a :class:`LocalPool` dies
by any signal, SIGKILL included, its worker processes and multiprocessing's resource tracker end
within seconds instead of running on, adopted by init, on every core.

Every test starts a real parent process in a session of its own, kills it, then watches the
session's processes (by ``/proc``, where a zombie counts as gone); a ``finally`` kills whatever
survived, so a failing test leaves nothing behind either."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from rockgrasp_drake.core.pools import ORPHAN_EXIT_CODE, ItemFailure, LocalPool

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="watches processes through /proc"
)

#: How long the workers may outlive their parent (the issue: "within a few seconds").
GRACE_SECONDS = 5.0
#: A worker killed while it still starts up ends when its start-up reaches the guard: after
#: importing its parent's main module, ``rockgrasp_drake.cli`` for the CLI (2-4 s on 2 cores).
STARTUP_GRACE_SECONDS = 15.0

#: A parent that runs 4 long items on 2 workers, from its main thread or from another thread
#: (whose workers cannot use PR_SET_PDEATHSIG and rely on the polling guard). Each item writes
#: its worker's pid first, then spins in Python for 5 minutes.
PARENT = textwrap.dedent(
    """
    import os
    import sys
    import threading
    import time
    from pathlib import Path

    from rockgrasp_drake.core.pools import LocalPool


    def spin(folder: str, key: str) -> str:
        Path(folder, f"{key}.tmp").write_text(str(os.getpid()))
        os.replace(Path(folder, f"{key}.tmp"), Path(folder, f"{key}.pid"))
        end = time.monotonic() + 300
        while time.monotonic() < end:
            pass
        return key


    def main(folder: str) -> None:
        items = [(str(k), (folder, str(k))) for k in range(4)]
        for _ in LocalPool(2, retries=0).run(spin, items):
            pass


    if __name__ == "__main__":
        folder, where = sys.argv[1], sys.argv[2]
        if where == "thread":
            worker = threading.Thread(target=main, args=(folder,))
            worker.start()
            worker.join()
        else:
            main(folder)
    """
)


def _stat_fields(pid: int) -> list[str] | None:
    """``/proc/<pid>/stat`` after the command name (state first), or None if it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return text.rsplit(")", 1)[1].split()


def _alive(pid: int) -> bool:
    """Whether ``pid`` still runs: gone, a zombie (dead, not yet reaped) or dying counts as not."""
    fields = _stat_fields(pid)
    return fields is not None and fields[0] not in ("Z", "X", "x")


def _in_session(session: int) -> list[int]:
    """The live processes of ``session`` (the workers and the resource tracker keep their
    parent's session when they are adopted)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            fields = _stat_fields(int(entry.name))
            # after the name: state, ppid, pgrp, session
            if fields and int(fields[3]) == session and fields[0] not in ("Z", "X", "x"):
                pids.append(int(entry.name))
    return pids


def _pool_workers(pid: int) -> list[int]:
    """The live multiprocessing workers whose parent is ``pid``."""
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            fields = _stat_fields(int(entry.name))
            if fields and int(fields[1]) == pid and fields[0] not in ("Z", "X", "x"):
                try:
                    command = (entry / "cmdline").read_bytes()
                except OSError:
                    continue
                if b"spawn_main" in command:
                    kids.append(int(entry.name))
    return kids


def _gone_within(pids, seconds: float) -> tuple[list[int], float]:
    """Wait up to ``seconds`` for every pid to end: (the survivors, the seconds waited)."""
    start = time.monotonic()
    while True:
        alive = [pid for pid in pids if _alive(pid)]
        waited = time.monotonic() - start
        if not alive or waited > seconds:
            return alive, waited
        time.sleep(0.05)


def _kill_session(session: int) -> None:
    """SIGKILL every survivor of ``session`` (its group and any process that left it)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(session, signal.SIGKILL)
    for pid in _in_session(session):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, signal.SIGKILL)


def _wait_for(condition, seconds: float, proc: subprocess.Popen, what: str, log: Path) -> None:
    """Poll ``condition()`` until true; fail naming ``what`` (and the end of the parent's stderr
    ``log``) if the parent exits or time runs out."""
    deadline = time.monotonic() + seconds
    while not condition():
        tail = log.read_text(errors="replace")[-2000:]
        assert proc.poll() is None, f"the parent exited ({proc.returncode}) before {what}: {tail}"
        assert time.monotonic() < deadline, f"no {what} after {seconds:.0f} s: {tail}"
        time.sleep(0.1)


@pytest.mark.parametrize(
    ("signum", "where"),
    [(signal.SIGKILL, "main"), (signal.SIGTERM, "main"), (signal.SIGKILL, "thread")],
    ids=["SIGKILL", "SIGTERM", "SIGKILL-pool-in-thread"],
)
@pytest.mark.slow
def test_workers_end_when_their_parent_is_killed(tmp_path, signum, where):
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    log = tmp_path / "stderr.txt"
    with log.open("wb") as stderr:
        proc = subprocess.Popen(
            [sys.executable, str(script), str(tmp_path), where],
            stdout=subprocess.DEVNULL,
            stderr=stderr,
            start_new_session=True,
        )
    try:
        pid_files = [tmp_path / "0.pid", tmp_path / "1.pid"]
        _wait_for(lambda: all(p.exists() for p in pid_files), 120, proc, "worker pids", log)
        workers = [int(p.read_text()) for p in pid_files]
        helpers = [pid for pid in _in_session(proc.pid) if pid != proc.pid]
        assert set(workers) <= set(helpers) and all(_alive(pid) for pid in workers)
        os.kill(proc.pid, signum)
        start = time.monotonic()
        proc.wait(timeout=30)
        survivors, waited = _gone_within(workers, GRACE_SECONDS)
        assert not survivors, f"workers {survivors} outlived their parent by {waited:.1f} s"
        print(
            f"\n{signal.Signals(signum).name} ({where}): workers gone "
            f"{time.monotonic() - start:.2f} s after the kill"
        )
        # The resource tracker (and anything else the parent started) ends with them.
        left, _ = _gone_within(helpers, GRACE_SECONDS)
        assert not left, f"{left} of the parent's session outlived it"
    finally:
        _kill_session(proc.pid)
        proc.wait(timeout=30)


def sleep_then(seconds: float, value: int) -> int:
    time.sleep(seconds)
    return value


@pytest.mark.slow
def test_workers_started_from_a_thread_that_ends_keep_working():
    """PR_SET_PDEATHSIG fires when the *thread* that started a worker ends: a pool started from
    a thread that ends while the parent works on must not lose its workers."""
    results = LocalPool(2, retries=0).run(sleep_then, [("a", (0.5, 1)), ("b", (6.0, 2))])
    first = []
    starter = threading.Thread(target=lambda: first.append(next(results)))
    starter.start()
    starter.join()  # the thread that started both workers has ended; "b" still runs
    rest = list(results)
    assert first == [("a", 1)]
    assert rest == [("b", 2)], [r for r in rest if isinstance(r[1], ItemFailure)]


def test_a_worker_whose_parent_died_before_its_guard_was_set_ends_at_once():
    """The race: a parent that dies before the worker's prctl runs is caught by the check
    right after it (here: a "parent" pid that is not this process's parent)."""
    code = (
        "import os, time\n"
        "from rockgrasp_drake.core.pools import _watch_parent\n"
        "_watch_parent(os.getppid() + 1 if os.getppid() > 1 else 2, True)\n"
        "time.sleep(60)\n"
    )
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], timeout=60, capture_output=True)
    assert done.returncode == ORPHAN_EXIT_CODE, done.stderr.decode()[-2000:]
    assert time.monotonic() - start < 30


def _cli(cache: Path, cwd: Path, log: Path) -> subprocess.Popen:
    """``rockgrasp clear --seed 0`` building the default example set into ``cache`` (its
    recording into ``cwd``/logs, its stderr into ``log``)."""
    exe = Path(sys.executable).with_name("rockgrasp")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rockgrasp_drake.cli"]
    env = dict(os.environ, ROCKGRASP_CACHE=str(cache), RERUN_ANALYTICS="0")
    with log.open("wb") as stderr:
        return subprocess.Popen(
            [*cmd, "clear", "--seed", "0"],
            cwd=cwd,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=stderr,
            start_new_session=True,
        )


def _kill_parent_while_building(
    proc: subprocess.Popen, log: Path, parts_ready, grace: float = GRACE_SECONDS
) -> float:
    """Once the build's 2 workers run and ``parts_ready()`` holds, SIGKILL the parent alone (not
    its group: its children are orphaned, as by the OOM killer or ``kill -9 <pid>``) and check
    that nothing of its session survives it by ``grace`` seconds; returns the seconds its
    workers took to end."""
    _wait_for(lambda: len(_pool_workers(proc.pid)) >= 2, 180, proc, "2 workers", log)
    _wait_for(parts_ready, 300, proc, "the wanted piles", log)
    session = [pid for pid in _in_session(proc.pid) if pid != proc.pid]
    assert len(session) >= 3  # the 2 workers and the resource tracker
    os.kill(proc.pid, signal.SIGKILL)
    start = time.monotonic()
    proc.wait(timeout=30)
    survivors, waited = _gone_within(session, grace)
    assert not survivors, f"{survivors} outlived `rockgrasp clear` by {waited:.1f} s"
    assert not _in_session(proc.pid)
    return time.monotonic() - start


def _build_target(log: Path) -> str:
    """The example set file a ``clear`` run's stderr ``log`` says it is building."""
    for line in log.read_text(errors="replace").splitlines():
        if line.startswith("building the default k-NN examples") and " into " in line:
            return line.split(" into ", 1)[1].split(";", 1)[0]
    raise AssertionError(f"no build line in {log}")


@pytest.mark.slow
@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core builds the set inline")
def test_rockgrasp_clear_killed_while_building_its_examples_leaves_no_process(tmp_path):
    """A real ``rockgrasp clear`` SIGKILLed while its workers build the default example set;
    then a second run resumes the build (the first's pile is kept) and is killed the same way."""
    cache = tmp_path / "cache"
    logs = [tmp_path / "first.txt", tmp_path / "second.txt"]
    procs = []

    def piles_done() -> list[Path]:
        return [p for p in cache.glob("*.parts/pile_*.npz") if not p.name.endswith("cloud.npz")]

    try:
        procs.append(_cli(cache, tmp_path, logs[0]))
        seconds = _kill_parent_while_building(procs[-1], logs[0], lambda: bool(piles_done()))
        print(f"\nclear (first run): workers gone {seconds:.2f} s after the SIGKILL")
        kept = {p.name: p.read_bytes() for p in piles_done()}
        # The next run resumes (the output lock died with the first run): it keeps the piles
        # collected and starts its own workers on the rest; it is killed while they start up.
        procs.append(_cli(cache, tmp_path, logs[1]))
        seconds = _kill_parent_while_building(
            procs[-1], logs[1], lambda: True, STARTUP_GRACE_SECONDS
        )
        print(f"clear (resumed run): workers gone {seconds:.2f} s after the SIGKILL")
        first, second = (_build_target(log) for log in logs)
        assert first == second, "the label sources changed between the two runs (edited meanwhile)"
        assert "already collected" in logs[1].read_text(errors="replace")
        assert {p.name: p.read_bytes() for p in piles_done() if p.name in kept} == kept
    finally:
        for proc in procs:
            _kill_session(proc.pid)
            proc.wait(timeout=30)


def test_a_signal_an_episode_did_not_raise_is_sent_again_after_it() -> None:
    """A SIGTERM that reaches a worker during an episode which then ends by a fault (a plugin's,
    before the loop's next check) is not swallowed: it is sent again once the episode's handler
    is gone, so the worker ends instead of going back to its pool (once seen: a fig6 whose
    plugin failed waited on such a worker at exit). Here SIGHUP stands for it."""
    import signal

    from rockgrasp_drake.jobs.episode import _interrupt_between_steps

    seen = []
    previous = signal.signal(signal.SIGHUP, lambda signum, frame: seen.append(signum))
    try:
        with pytest.raises(ValueError, match="the plugin's fault"), _interrupt_between_steps():
            os.kill(os.getpid(), signal.SIGHUP)
            assert seen == []  # held by the episode's flag, not delivered yet
            raise ValueError("the plugin's fault")
        assert seen == [signal.SIGHUP]
        with _interrupt_between_steps() as interrupted:  # raised by the loop: not sent again
            os.kill(os.getpid(), signal.SIGHUP)
            assert interrupted() == signal.SIGHUP
        assert seen == [signal.SIGHUP]
    finally:
        signal.signal(signal.SIGHUP, previous)
