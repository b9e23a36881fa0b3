"""An experiment's work items (its piles, its grid sizes ...) run on a work pool and kept.

Each item's result is stored in ``<out>/items`` under the experiment's fingerprint (the
parameters its results depend on, :class:`~rockgrasp_drake.core.pools.ResultStore`), so an
interrupted experiment resumes where it stopped and a folder of another run is refused.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

from rockgrasp_drake.core.pools import LocalPool, ResultStore, gather, run_stored
from rockgrasp_drake.core.progress import Progress

__all__ = ["run_items", "scenario_digest"]


def scenario_digest(scenario_yaml: str) -> str:
    """A short digest of a scenario's YAML, for a fingerprint (another scenario: another run)."""
    return hashlib.sha256(scenario_yaml.encode()).hexdigest()[:16]


def run_items(
    experiment: str,
    work: Callable,
    items: list[tuple[str, tuple]],
    out_dir: Path,
    fingerprint: dict,
    *,
    work_pool=None,
    what: str,
    describe: Callable[[str, object], str],
) -> dict:
    """Every item's result by key: ``work(*args)`` for each ``(key, args)`` of ``items`` not
    stored yet, on ``work_pool`` (default: this process, one item at a time), each reported on a
    progress bar named ``experiment`` (``describe(key, result)``). The store's fingerprint is
    ``{"experiment": experiment, **fingerprint}``; raises
    :class:`~rockgrasp_drake.core.errors.IncompleteWorkError` naming ``what`` items if some
    kept failing."""
    work_pool = work_pool or LocalPool(1)
    store = ResultStore(Path(out_dir) / "items", {"experiment": experiment, **fingerprint})
    with Progress(len(items), experiment) as bar:
        return gather(run_stored(work_pool, work, items, store), bar, what, describe)
