"""Many clearing episodes for an experiment: run in parallel, each result written as it ends.

Each episode is a :class:`EpisodeCell` keyed by a name. Its summary is written atomically to
``<out>/episodes/<key>.json`` when it finishes (beside it ``<key>.states.npz``, the states its
decisions faced, :func:`decision_states`, from which decision trials start), so a rerun of the
same command skips the cells already done (an interrupted experiment resumes) and an
experiment's tables can always be rebuilt from those files. A stored summary of the same cell
made with other parameters (another ``--max-actions``, a changed scenario or example set) is
refused, naming the folder to remove to start afresh, rather than overwritten or mixed in. Cells
run on an :mod:`~rockgrasp_drake.core.pools` work pool (local processes or Ray), each with its
own Drake diagram; the results do not depend on what ran them (every random draw comes from the
cell's seed).

An episode that ended on a physics fault is data: its summary (``end_reason`` ``physics_fault``,
the faulted action a failure) is stored and counted like any other. A user's selector plugin
that fails (:class:`~rockgrasp_drake.core.errors.SelectorFault`) is not: no summary is stored
for its cell, it is not retried, and the experiment stops at once with its one-line error.
"""

from __future__ import annotations

import copy
import hashlib
import io
import json
import multiprocessing
import os
import signal
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from rockgrasp_drake.core.errors import InputError, SelectorFault
from rockgrasp_drake.core.outputs import atomic_write_bytes, atomic_write_text, refuse_other_run
from rockgrasp_drake.core.pools import ItemFailure, LocalPool, incomplete
from rockgrasp_drake.core.progress import print_progress
from rockgrasp_drake.description.scenario import Scenario, scenario_from_yaml, scenario_yaml
from rockgrasp_drake.experiments.stored_items import scenario_digest
from rockgrasp_drake.robot.selection import SelectorConfig


@dataclass(frozen=True)
class EpisodeCell:
    """One clearing episode of an experiment: what it runs on, how it chooses, how long.

    ``scenario`` is the whole scenario as Drake's typed YAML
    (:func:`~rockgrasp_drake.description.scenario.scenario_yaml`: the file, its named child and
    its override text merged, the physics applied, the pile's seed set), so whatever a user
    sets with ``--scenario``, ``--scenario-name``, ``--scenario-text`` or ``--physics`` reaches
    the worker process as it is, and a new scenario setting needs no field here. ``config`` is
    the :class:`~rockgrasp_drake.robot.selection.SelectorConfig` the episode chooses with, whole
    (its selector travels as a name, resolved in the worker)."""

    key: str
    scenario: str
    config: SelectorConfig
    max_actions: int
    examples_path: str | None
    record: bool = False

    @classmethod
    def of(
        cls,
        key: str,
        scenario: Scenario,
        seed: int,
        config: SelectorConfig,
        max_actions: int,
        examples_path: str | Path | None,
        record: bool = False,
    ) -> EpisodeCell:
        """The cell of ``scenario`` with its pile's seed set to ``seed``."""
        seeded = copy.deepcopy(scenario)
        seeded.seed = int(seed)
        return cls(
            key=key,
            scenario=scenario_yaml(seeded),
            config=config,
            max_actions=int(max_actions),
            examples_path=None if examples_path is None else str(examples_path),
            record=record,
        )


_detectors: dict = {}


def run_cell(cell: EpisodeCell, out_dir: Path) -> dict | SelectorFault:
    """Run one cell's episode (in this process) and write its summary; returns it. A user's
    selector plugin that fails is returned, not raised, and nothing is written: a pool
    retries what raises (a plugin's fault would fail the same way again) and reports it as a
    failed item, where :func:`run_cells` is to stop with it (it pickles, for worker
    processes)."""
    from rockgrasp_drake.jobs.episode import run_episode
    from rockgrasp_drake.robot.detector import GraspDetector

    scenario = scenario_from_yaml(cell.scenario, f"cell {cell.key}'s scenario")
    config = cell.config
    detector = None
    if config.selector_class().uses_detector:
        if cell.examples_path not in _detectors:
            _detectors[cell.examples_path] = GraspDetector.from_file(Path(cell.examples_path))
        detector = _detectors[cell.examples_path]
    rrd = out_dir / "recordings" / f"{cell.key}.rrd" if cell.record else None
    faced: list = []
    try:
        summary = run_episode(
            scenario,
            detector,
            config,
            max_actions=cell.max_actions,
            rrd_path=rrd,
            progress=lambda _: None,
            decision_states=faced,
        )
    except SelectorFault as fault:
        return fault
    except KeyboardInterrupt as stop:
        if multiprocessing.parent_process() is not None:
            # A worker process asked to stop (its pool is being shut down: Ctrl-C, SIGTERM, or
            # another cell's plugin fault) ends here. Caught by the pool's worker loop, the
            # interrupt would leave it idle in the pool, which its parent then waits for at exit.
            os._exit(128 + int(getattr(stop, "signum", signal.SIGINT)))
        raise
    summary["cell"] = asdict(cell)
    summary["parameters"] = cell_parameters(cell)
    _write_states(states_path(result_path(out_dir, cell)), faced)
    atomic_write_text(result_path(out_dir, cell), json.dumps(summary, indent=1))
    return summary


def result_path(out_dir: Path, cell: EpisodeCell) -> Path:
    return Path(out_dir) / "episodes" / f"{cell.key}.json"


def states_path(summary_path: Path) -> Path:
    """Where the states an episode's decisions faced are kept, beside its summary."""
    return summary_path.with_suffix(".states.npz")


def _write_states(path: Path, faced: list) -> None:
    """Keep ``faced`` (``(action, X_WB)`` pairs) atomically at ``path``: written before the
    summary, which marks the cell done, so a kept summary always has its states."""
    buffer = io.BytesIO()
    n_objects = faced[0][1].shape[0] if faced else 0
    np.savez_compressed(
        buffer,
        action=np.array([a for a, _ in faced], dtype=np.int64),
        X_WB=np.array([x for _, x in faced]).reshape(len(faced), n_objects, 4, 4),
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, buffer.getvalue())


def decision_states(summary_path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """The states kept beside the episode summary at ``summary_path``: the action numbers and
    the objects' poses ``X_WB`` (actions, objects, 4, 4) as each began; None if the episode
    kept none (run before they were kept)."""
    path = states_path(Path(summary_path))
    try:
        with np.load(path) as kept:
            return kept["action"], kept["X_WB"]
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError) as err:
        raise InputError(f"episode states {path}", f"a readable .states.npz: {err}") from None


def _file_digest(path: str | None) -> str | None:
    """A digest of a cell's example set: a file changed between two runs of an experiment is
    another run."""
    if path is None:
        return None
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()[:16]


def cell_parameters(cell: EpisodeCell) -> dict:
    """What a cell's episode depends on: its scenario (by digest), its selector's whole
    configuration, its length and its example set's contents (not whether it is recorded)."""
    return {
        "key": cell.key,
        "scenario_digest": scenario_digest(cell.scenario),
        **asdict(cell.config),  # field by field, so that a refusal names the one that differs
        "max_actions": cell.max_actions,
        "examples_path": cell.examples_path,
        "examples_digest": _file_digest(cell.examples_path),
    }


def _stored_summary(out_dir: Path, cell: EpisodeCell) -> dict | None:
    """The summary a former run of the same cell wrote, None if there is none (or it is torn);
    one with other parameters is refused, not silently replaced."""
    path = result_path(out_dir, cell)
    if not path.is_file():
        return None
    try:
        stored = json.loads(path.read_text())
    except ValueError:
        return None
    if not isinstance(stored, dict) or "cell" not in stored:
        return None
    wanted = cell_parameters(cell)
    if stored.get("parameters") != wanted:
        raise refuse_other_run(
            f"--out {out_dir}", stored.get("parameters") or {}, wanted, path.parent
        )
    return stored


def run_cells(
    cells: list[EpisodeCell],
    out_dir: Path,
    *,
    work_pool=None,
    progress: Callable[[str], None] = print_progress,
) -> dict[str, dict]:
    """Every cell's summary by key: read from ``out_dir`` when done before, else run on the
    ``work_pool`` (default: this process). Progress: one line per finished cell. Raises
    :class:`~rockgrasp_drake.core.errors.IncompleteWorkError` after the rest finished if some cells
    kept failing, and a cell's :class:`~rockgrasp_drake.core.errors.SelectorFault` at once (the
    cells still running are stopped)."""
    out_dir = Path(out_dir)
    work_pool = work_pool or LocalPool(1)
    results: dict[str, dict] = {}
    todo = []
    for cell in cells:
        stored = _stored_summary(out_dir, cell)
        if stored is None:
            todo.append(cell)
        else:
            results[cell.key] = stored
    if len(results):
        progress(f"  {len(results)} of {len(cells)} episodes already done in {out_dir}")
    failures = []
    finished = work_pool.run(run_cell, [(c.key, (c, out_dir)) for c in todo])
    try:
        _gather(finished, results, failures, len(cells), progress)
    finally:
        close = getattr(finished, "close", None)
        if close is not None:  # after a plugin's fault: the workers still running are stopped
            close()
    if failures:
        raise incomplete(failures, "episode")
    return {cell.key: results[cell.key] for cell in cells}


def _gather(finished, results: dict, failures: list, total: int, progress) -> None:
    """The finished cells into ``results`` (failed ones into ``failures``), each reported; a
    user's plugin's fault is raised as soon as it arrives."""
    for key, summary in finished:
        if isinstance(summary, SelectorFault):
            raise summary
        if isinstance(summary, ItemFailure):
            failures.append(summary)
            progress(f"  {key}: failed ({summary.error})")
            continue
        results[key] = summary
        progress(
            f"  [{len(results)}/{total}] {key}: {summary['successes']}/{summary['actions']} "
            f"successful actions, {summary['cleared']}/{summary['objects']} cleared "
            f"({summary['end_reason']}), {summary['total_wall_s']:.0f} s"
        )
