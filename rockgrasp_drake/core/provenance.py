"""Where a result came from: the command and its settings, the versions, the machine, the commit.

Every experiment writes ``run.json`` beside its tables when it finishes (:func:`write_run_record`),
so a report (:mod:`rockgrasp_drake.experiments.full_report`) can say, under each table, how it was
made, and a reader can tell two runs' numbers apart by machine and commit rather than by memory.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from rockgrasp_drake.core.outputs import atomic_write_text

#: The file an experiment's run record is written to, in its ``--out``.
RUN_RECORD = "run.json"

#: The distributions whose versions a result depends on.
PACKAGES = ("rockgrasp-drake", "drake", "numpy", "scipy", "numba", "open3d", "rerun-sdk")

_REPO = Path(__file__).resolve().parents[2]


def package_versions() -> dict[str, str | None]:
    """Each of :data:`PACKAGES`' installed version (None when it is not installed)."""
    found: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = None
    return found


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    """The host: name, OS, CPU model, logical CPUs this process may use, memory [GiB]."""
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (ValueError, OSError, AttributeError):
        memory = None
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "host": platform.node(),
        "os": platform.platform(),
        "cpu": _cpu_model(),
        "cpus": cpus,
        "memory_gib": None if memory is None else round(memory, 1),
    }


def source_commit() -> dict | None:
    """The git commit of the checkout this package runs from and whether it had local changes
    (None when it is not a git checkout, e.g. an installed wheel)."""
    if not (_REPO / ".git").exists():
        return None
    try:
        commit = subprocess.run(
            ["git", "-C", str(_REPO), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(_REPO), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "local_changes": bool(dirty)}


def _plain(value):
    """``value`` as JSON can hold it (paths and tuples as strings and lists)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)


def write_run_record(
    out_dir: Path | str,
    command: str,
    options: dict,
    *,
    started: float,
    finished: float,
    source: dict | None = None,
) -> Path:
    """``<out_dir>/run.json``: ``command`` (e.g. ``rockgrasp experiment fig6``), its ``options``,
    the start and end (Unix times) and wall time, versions, machine and the commit ``source``
    (:func:`source_commit`, read when the run started: the checkout may change while it runs;
    read now if not given); atomic. A run that resumed the same command's work in ``out_dir``
    also counts what ran before: ``invocations`` and ``wall_s_all``, the wall time of them all
    (``wall_s`` is this invocation's, a few seconds when everything was kept)."""
    wall = round(finished - started, 1)
    before = _previous_record(Path(out_dir), command)
    record = {
        "command": command,
        "options": _plain(options),
        "started": datetime.datetime.fromtimestamp(started, datetime.UTC).isoformat(
            timespec="seconds"
        ),
        "finished": datetime.datetime.fromtimestamp(finished, datetime.UTC).isoformat(
            timespec="seconds"
        ),
        "wall_s": wall,
        "invocations": int(before.get("invocations", 1)) + 1 if before else 1,
        "wall_s_all": round(float(before.get("wall_s_all", before.get("wall_s", 0.0))) + wall, 1)
        if before
        else wall,
        "versions": package_versions(),
        "machine": machine(),
        "source": source_commit() if source is None else source,
    }
    return atomic_write_text(Path(out_dir) / RUN_RECORD, json.dumps(record, indent=1) + "\n")


def _previous_record(out_dir: Path, command: str) -> dict:
    """The run record already in ``out_dir`` if it is ``command``'s (a resumed run), else {}."""
    try:
        record = json.loads((out_dir / RUN_RECORD).read_text())
    except (OSError, ValueError):
        return {}
    return record if isinstance(record, dict) and record.get("command") == command else {}
