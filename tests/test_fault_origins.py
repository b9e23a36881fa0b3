"""Faults named by their origin (issue #34): an exception inside a system's update is that
system's error (a user's selector plugin with its file and class, the executor, the logger), and
only Drake's own failure to step is a physics fault.

The plugins here are real files run by the real CLI; the only things injected are the faults
themselves (a plugin's bug, a failing physics step at the runner's ``advance`` seam, a bug put
into the executor or the logger)."""

from __future__ import annotations

import argparse
import json
import os
import pickle
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import rock_pile_file
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from test_cli import run_cli
from test_episode import ScriptedSelector, _one_rock_scenario

import rockgrasp_drake.jobs.episode as episode_module
import rockgrasp_drake.robot.selectors as selectors_module
from rockgrasp_drake import REPO_ROOT
from rockgrasp_drake.cli.outcome import EXIT_PHYSICS_FAULT, EXIT_PLUGIN_FAULT, run_command
from rockgrasp_drake.core.errors import FaultGuard, SelectorFault, SystemFault
from rockgrasp_drake.core.pools import LocalPool
from rockgrasp_drake.core.recording import check_recording, read_text_log
from rockgrasp_drake.experiments.episodes import EpisodeCell, result_path, run_cells
from rockgrasp_drake.jobs.episode import run_episode
from rockgrasp_drake.numerics.grasp import Grasp, GraspBatch, rotations_about
from rockgrasp_drake.numerics.optimization.budget import Budget, run_optimizer
from rockgrasp_drake.robot.choice import NoCandidate
from rockgrasp_drake.robot.selection import SelectorConfig
from rockgrasp_drake.robot.selectors import (
    CandidateProblem,
    Selector,
    plugin_run,
    plugin_time_limit,
)
from rockgrasp_drake.systems.grasp_executor import GraspExecutor
from rockgrasp_drake.systems.rerun_logger import RerunLogger

#: The recording's entity that holds the fault as the episode's last event.
FAULT_ENTITY = "log/executor"

# ----------------------------------------------------------------------------------------------
# What crosses Drake's AdvanceTo
# ----------------------------------------------------------------------------------------------


class _Raising(LeafSystem):
    """Raises ``error`` from its periodic update once simulated time passes 0.02 s; with
    ``guard``, the update runs under it (as the episode's systems' do)."""

    def __init__(self, error: Exception, guard: FaultGuard | None = None) -> None:
        super().__init__()
        self._error = error
        self.DeclareAbstractState(AbstractValue.Make(0))
        update = self._update if guard is None else guard.wrap(self._update)
        self.DeclarePeriodicUnrestrictedUpdateEvent(0.01, 0.0, update)

    def _update(self, context, state) -> None:
        if context.get_time() > 0.02:
            raise self._error


def _advance(system: LeafSystem) -> None:
    builder = DiagramBuilder()
    builder.AddSystem(system)
    Simulator(builder.Build()).AdvanceTo(0.1)


@pytest.mark.parametrize("error", [KeyError("k"), RuntimeError("r"), ValueError("v")])
def test_a_python_exception_crosses_advance_to_as_it_is(error: Exception) -> None:
    """pybind11 carries the very exception object across Drake's C++ loop, type and all, so the
    runner can tell a system's error from Drake's own RuntimeError."""
    with pytest.raises(type(error)) as raised:
        _advance(_Raising(error))
    assert raised.value is error


def test_a_guarded_update_raises_a_system_fault_naming_its_origin() -> None:
    guard = FaultGuard("the test system")
    error = RuntimeError("a bug, not the physics")
    with pytest.raises(SystemFault) as raised:
        _advance(_Raising(error, guard))
    fault = raised.value
    assert not isinstance(fault, RuntimeError)  # the runner's physics-fault clause misses it
    assert fault.__cause__ is error and guard.fault is fault
    assert str(fault) == "the test system: RuntimeError: a bug, not the physics"


class _EvaluatesAnUnconnectedPort(LeafSystem):
    """Its guarded update asks Drake for an input nobody connected: Drake's C++ throws."""

    def __init__(self, guard: FaultGuard) -> None:
        super().__init__()
        self._u = self.DeclareVectorInputPort("u", BasicVector(1))
        self.DeclareAbstractState(AbstractValue.Make(0))
        self.DeclarePeriodicUnrestrictedUpdateEvent(0.01, 0.0, guard.wrap(self._update))

    def _update(self, context, state) -> None:
        self._u.Eval(context)


def test_a_runtime_error_from_drakes_cpp_passes_a_guard_as_drakes() -> None:
    """What Drake itself raises inside a system's callback (a render or a SceneGraph query on a
    diverged state) stays Drake's RuntimeError, which the runner reads as a physics fault."""
    guard = FaultGuard("the test system")
    with pytest.raises(RuntimeError, match="InputPort::Eval") as raised:
        _advance(_EvaluatesAnUnconnectedPort(guard))
    assert type(raised.value) is RuntimeError and guard.fault is None


def test_an_interrupt_passes_a_guard_untouched() -> None:
    guard = FaultGuard("the test system")
    with pytest.raises(KeyboardInterrupt), guard:
        raise KeyboardInterrupt
    assert guard.fault is None


def test_faults_pickle_for_worker_processes() -> None:
    fault = SelectorFault("pkg.mod:Mine", "propose() raised KeyError: 'x'", "/a/mod.py", "Mine")
    fault.recording = "/a/x.rrd"
    back = pickle.loads(pickle.dumps(fault))
    assert type(back) is SelectorFault and str(back) == str(fault)
    assert back.recording == "/a/x.rrd" and back.spec == "pkg.mod:Mine"
    assert str(fault).startswith("selector pkg.mod:Mine (in /a/mod.py): propose() raised")
    system = pickle.loads(pickle.dumps(SystemFault("the grasp executor", "KeyError: 'x'")))
    assert str(system) == "the grasp executor: KeyError: 'x'"


# ----------------------------------------------------------------------------------------------
# A user's plugin, guarded (no simulation)
# ----------------------------------------------------------------------------------------------


def _problem(n_starts: int = 2, n_rotations: int = 4) -> CandidateProblem:
    starts = [Grasp((0.0, 0.0, -1.0), 0.0, 0.08, (0.7 + 0.02 * s, 0.0, 0.8)) for s in range(2)]
    candidates = GraspBatch.concat([rotations_about(g, n_rotations) for g in starts[:n_starts]])
    return CandidateProblem(candidates, 0.5, n_starts, n_rotations, np.random.default_rng(0))


class _Proposes(Selector):
    """Proposes ``answer`` (class attribute) once, then anything left."""

    answer: object = 0

    def propose(self):
        if not self.evaluated.any():
            return type(self).answer
        return int(np.flatnonzero(~self.evaluated)[0])


def _run(cls: type[Selector], evaluations: int = 3):
    return run_optimizer(
        cls.for_problem(_problem()), lambda i: 0.1 * i, Budget(evaluations=evaluations)
    )


@pytest.mark.parametrize(
    ("answer", "needle"),
    [
        (float("nan"), "propose() returned nan (float), not a candidate index"),
        (np.array([1, 2]), "not a candidate index"),
        ("3", "'3' (str), not a candidate index"),
        (None, "None (NoneType), not a candidate index"),
        (True, "True (bool), not a candidate index"),
        (99, "propose() returned 99, not a candidate index in [0, 8)"),
        (-1, "not a candidate index in [0, 8)"),
    ],
)
def test_a_plugin_answering_no_candidate_is_its_fault(answer, needle: str) -> None:
    cls = type("Answers", (_Proposes,), {"answer": answer})
    with pytest.raises(SelectorFault) as raised:
        _run(cls)
    assert needle in str(raised.value)
    assert f"{__file__}:Answers" in str(raised.value)  # outside an episode: file and class


def test_a_numpy_integer_is_a_candidate_and_the_loop_runs_as_before() -> None:
    cls = type("Numpy", (_Proposes,), {"answer": np.int64(3)})
    run = _run(cls)
    assert [s.index for s in run.trace] == [3, 0, 1]
    assert run.best_index == 3


def test_a_plugin_proposing_an_evaluated_candidate_is_its_fault() -> None:
    class Again(Selector):
        def propose(self) -> int:
            return 0

    with pytest.raises(SelectorFault, match="returned candidate 0, which is already evaluated"):
        _run(Again)


def test_a_plugin_whose_best_or_done_is_wrong_is_its_fault() -> None:
    class NanBest(_Proposes):
        def best(self):
            return 1, float("nan")

    class ArrayDone(_Proposes):
        def done(self):
            return self.evaluated

    with pytest.raises(SelectorFault, match=r"best\(\)'s value for candidate 1 returned nan"):
        _run(NanBest)
    with pytest.raises(SelectorFault, match=r"done\(\) returned array"):
        _run(ArrayDone)


def test_a_plugin_that_raises_is_named_with_its_line() -> None:
    class Raises(Selector):
        def propose(self) -> int:
            return {}["nothing"]

    with pytest.raises(SelectorFault) as raised:
        _run(Raises)
    text = str(raised.value)
    assert "propose() raised KeyError: 'nothing' at test_fault_origins.py:" in text
    assert isinstance(raised.value.__cause__, KeyError)


def test_the_builtins_are_not_guarded() -> None:
    from rockgrasp_drake.robot.selectors import BUILTIN_SELECTORS, GuardedOptimizer

    for cls in BUILTIN_SELECTORS.values():
        if cls.budgeted:
            assert not isinstance(cls.for_problem(_problem()), GuardedOptimizer)


def test_a_plugin_that_overruns_its_budget_by_far_is_stopped(monkeypatch) -> None:
    """The watchdog stops a call that would run past the limit (here made short: the real one
    is 10 x the budget + 5 s), naming the call and the budget."""
    monkeypatch.setattr(selectors_module, "OVERRUN_GRACE_S", 0.3)

    class Sleeps(Selector):
        def propose(self) -> int:
            time.sleep(60)
            return 0

    assert plugin_time_limit(0.05) == pytest.approx(0.8)
    start = time.perf_counter()
    with plugin_run("mine.py:Sleeps", 0.05), pytest.raises(SelectorFault) as raised:
        _run(Sleeps)
    assert time.perf_counter() - start < 5.0
    text = str(raised.value)
    assert text.startswith("selector mine.py:Sleeps: overran its time budget by far")
    assert "stopped in propose()" in text and "0.05 s" in text


def test_the_time_limit_is_documented_by_its_numbers() -> None:
    assert plugin_time_limit(1.0) == 15.0  # 10 x the budget + 5 s
    assert plugin_time_limit(None) == selectors_module.UNTIMED_LIMIT_S


# ----------------------------------------------------------------------------------------------
# The CLI's exit codes
# ----------------------------------------------------------------------------------------------


def _command(result=None, raises: BaseException | None = None) -> argparse.Namespace:
    def func(args):
        if raises is not None:
            raise raises
        return result

    return argparse.Namespace(command="clear", func=func, json=False)


def test_the_exit_codes_of_faults(capsys) -> None:
    summary = {"robot_end_reason": "physics_fault", "end_reason": "physics_fault"}
    summary["end_detail"] = "SAP did not converge"
    assert run_command(_command(summary)) == EXIT_PHYSICS_FAULT == 4
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "rockgrasp clear: the episode ended on a physics fault: SAP did not converge "
        "(its results so far are printed)"
    ]
    assert run_command(_command({"robot_end_reason": "max_actions"})) == 0
    fault = SelectorFault("x.py:Mine", "propose() raised KeyError: 'k'")
    assert run_command(_command(raises=fault)) == EXIT_PLUGIN_FAULT == 3
    assert (
        capsys.readouterr().err
        == "rockgrasp clear: selector x.py:Mine: propose() raised KeyError: 'k'\n"
    )
    assert run_command(_command(raises=SystemFault("the grasp executor", "KeyError: 'k'"))) == 1
    err = capsys.readouterr().err
    assert err.startswith("rockgrasp clear: internal error in the grasp executor, please report")


# ----------------------------------------------------------------------------------------------
# In an episode (in this process)
# ----------------------------------------------------------------------------------------------


def _nothing_to_grasp_episode(rrd: Path | None = None, **kwargs) -> dict:
    """One rock, and a scripted selector that serves nothing: the episode's cheapest run."""
    return run_episode(
        _one_rock_scenario(),
        None,
        SelectorConfig(budget_s=None, budget_evals=1),
        max_actions=1,
        rrd_path=rrd,
        progress=lambda _: None,
        selector=ScriptedSelector([NoCandidate("scripted: nothing to grasp")]),
        **kwargs,
    )


@pytest.mark.slow
def test_drake_failing_to_step_is_still_a_physics_fault(monkeypatch) -> None:
    def failing(simulator, t):  # the injected fault: Drake's own RuntimeError out of AdvanceTo
        raise RuntimeError("injected: the SAP solver failed to converge")

    monkeypatch.setattr(episode_module, "advance", failing)
    summary = _nothing_to_grasp_episode()
    assert summary["robot_end_reason"] == "physics_fault"
    assert summary["end_detail"] == "injected: the SAP solver failed to converge"


@pytest.mark.slow
def test_a_fault_a_system_recorded_is_not_taken_for_the_physics(monkeypatch, tmp_path) -> None:
    """Were a system's exception to reach the runner changed into a RuntimeError, the fault its
    guard recorded still names it."""
    recorded = SystemFault("the grasp executor", "KeyError: 'lost on the way'")

    def failing(simulator, t):
        executor = next(
            s for s in simulator.get_system().GetSystems() if isinstance(s, GraspExecutor)
        )
        executor._guard.fault = recorded
        raise RuntimeError("what the C++ layer made of it")

    monkeypatch.setattr(episode_module, "advance", failing)
    with pytest.raises(SystemFault) as raised:
        _nothing_to_grasp_episode(tmp_path / "x.rrd")
    assert raised.value is recorded
    assert raised.value.recording == str(tmp_path / "x.rrd")
    check_recording(tmp_path / "x.rrd")


@pytest.mark.slow
def test_a_bug_in_the_executor_is_the_executors_fault(monkeypatch, tmp_path) -> None:
    def broken(self, context, st):
        raise KeyError("a bug put into the executor")

    monkeypatch.setattr(GraspExecutor, "_request", broken)
    rrd = tmp_path / "executor.rrd"
    with pytest.raises(SystemFault) as raised:
        _nothing_to_grasp_episode(rrd)
    assert str(raised.value) == "the grasp executor: KeyError: 'a bug put into the executor'"
    assert isinstance(raised.value.__cause__, KeyError)
    check_recording(rrd)
    assert "the grasp executor" in read_text_log(rrd, FAULT_ENTITY)[-1]


def test_a_runtime_error_in_the_logger_is_the_loggers_fault(monkeypatch, tmp_path) -> None:
    """A RuntimeError from a system (here the logger's publish) was a "physics fault" before."""
    real = RerunLogger._on_publish_bodies

    def broken(self, context):
        if context.get_time() > 0.5:
            raise RuntimeError("a bug put into the logger")
        real(self, context)

    monkeypatch.setattr(RerunLogger, "_on_publish_bodies", broken)
    rrd = tmp_path / "logger.rrd"
    with pytest.raises(SystemFault) as raised:
        _nothing_to_grasp_episode(rrd)
    assert str(raised.value) == "the Rerun logger: RuntimeError: a bug put into the logger"
    check_recording(rrd)


# ----------------------------------------------------------------------------------------------
# A user's plugin file, run by the real CLI
# ----------------------------------------------------------------------------------------------

PLUGINS = {
    "RaisesRuntime": (
        "def propose(self):\n    raise RuntimeError('my solver blew up')\n",
        "propose() raised RuntimeError: my solver blew up at bad_selectors.py:",
    ),
    "RaisesKey": (
        "def propose(self):\n    return {}['missing']\n",
        "propose() raised KeyError: 'missing' at bad_selectors.py:",
    ),
    "ReturnsNan": (
        "def propose(self):\n    return float('nan')\n",
        "propose() returned nan (float), not a candidate index",
    ),
    "ReturnsNoOptimizer": (
        "@classmethod\ndef for_problem(cls, problem):\n    return 'an optimizer'\n",
        "for_problem() returned 'an optimizer' (str), not an optimizer",
    ),
    "SleepsPastItsBudget": (
        # in __init__: with 0.2 s, perception and the k-NN may leave no time for a propose()
        "def __init__(self, problem):\n    super().__init__(problem)\n    time.sleep(600)\n",
        "overran its time budget by far: more than 7 s of its own time on one choice, "
        "stopped in SleepsPastItsBudget(problem) (its time budget is 0.2 s",
    ),
}


@pytest.fixture(scope="module")
def plugin_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("plugins") / "bad_selectors.py"
    body = ["import time\n", "from rockgrasp_drake.robot.selectors import Selector\n"]
    for name, (method, _) in PLUGINS.items():
        body.append(f"\n\nclass {name}(Selector):\n{textwrap.indent(method, '    ')}")
    path.write_text("".join(body))
    return path


@pytest.fixture(scope="module")
def one_rock(tmp_path_factory) -> Path:
    return rock_pile_file(tmp_path_factory.mktemp("scenario"), 1)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(PLUGINS))
def test_a_failing_plugin_ends_clear_in_one_line_naming_it(
    name: str, plugin_file: Path, small_examples: Path, tmp_path: Path
) -> None:
    spec = f"{plugin_file}:{name}"
    rrd = tmp_path / "x.rrd"
    budget = ["--budget", "0.2"] if name == "SleepsPastItsBudget" else []
    done = run_cli(
        "clear",
        "--seed",
        "0",
        "--count",
        "1",
        "--selector",
        spec,
        *budget,
        "--max-actions",
        "1",
        "--examples",
        str(small_examples),
        "--rrd",
        str(rrd),
        cwd=REPO_ROOT,
    )
    assert done.returncode == EXIT_PLUGIN_FAULT, done.stderr[-3000:]
    named = [line for line in done.stderr.splitlines() if spec in line and "selector" in line]
    faults = [line for line in named if line.startswith("rockgrasp clear: selector")]
    assert len(faults) == 1, done.stderr
    line = faults[0]
    assert PLUGINS[name][1] in line, line
    assert line.endswith(f"; the recording so far: {rrd}")
    assert "internal error" not in done.stderr and "Traceback" not in done.stderr
    assert "physics" not in line
    check_recording(rrd)
    last = read_text_log(rrd, FAULT_ENTITY)[-1]
    assert last.startswith(f"episode stopped by a fault: selector {spec}: ")


# ----------------------------------------------------------------------------------------------
# Experiments: a physics fault is data, a plugin's fault stops them
# ----------------------------------------------------------------------------------------------


def _cell(key: str, one_rock: Path, small_examples: Path, selector: str) -> EpisodeCell:
    from rockgrasp_drake.description.scenario import load_scenario
    from rockgrasp_drake.robot.selection import SelectorConfig

    config = SelectorConfig(selector=selector, budget_s=None, budget_evals=2)
    return EpisodeCell.of(key, load_scenario(one_rock), 0, config, 1, small_examples)


@pytest.mark.slow
def test_an_experiment_stops_at_a_plugins_fault_and_stores_nothing_for_it(
    plugin_file: Path, one_rock: Path, small_examples: Path, tmp_path: Path
) -> None:
    cell = _cell("mine", one_rock, small_examples, f"{plugin_file}:RaisesKey")
    with pytest.raises(SelectorFault, match="propose\\(\\) raised KeyError: 'missing'"):
        run_cells([cell], tmp_path, work_pool=LocalPool(1, retries=1), progress=lambda _: None)
    assert not result_path(tmp_path, cell).exists()


@pytest.mark.slow
def test_an_experiment_counts_a_physics_fault_as_an_episodes_outcome(
    monkeypatch, one_rock: Path, small_examples: Path, tmp_path: Path
) -> None:
    def failing(simulator, t):
        raise RuntimeError("injected: the SAP solver failed to converge")

    monkeypatch.setattr(episode_module, "advance", failing)
    cell = _cell("ges", one_rock, small_examples, "ges")
    results = run_cells([cell], tmp_path, work_pool=LocalPool(1), progress=lambda _: None)
    assert results["ges"]["robot_end_reason"] == "physics_fault"
    assert result_path(tmp_path, cell).is_file()


@pytest.mark.slow
def test_fig6_in_worker_processes_stops_at_a_plugins_fault_in_one_line(
    plugin_file: Path, one_rock: Path, small_examples: Path, tmp_path: Path
) -> None:
    """The fault comes back from spawned workers (it pickles), is not retried nor counted, and
    ends the experiment with exit 3 and its one line."""
    spec = f"{plugin_file}:RaisesKey"
    out = tmp_path / "fig6"
    done = run_cli(
        "experiment",
        "fig6",
        "--scenario",
        str(one_rock),
        "--piles",
        "1",
        "--max-actions",
        "1",
        "--selector",
        spec,
        "--examples",
        str(small_examples),
        "--workers",
        "2",
        "--no-record",
        "--out",
        str(out),
        cwd=REPO_ROOT,
    )
    assert done.returncode == EXIT_PLUGIN_FAULT, done.stderr[-3000:]
    faults = [line for line in done.stderr.splitlines() if spec in line]
    assert len(faults) == 1, done.stderr
    assert faults[0].startswith(f"rockgrasp experiment fig6: selector {spec}: propose() raised")
    assert "internal error" not in done.stderr and "Traceback" not in done.stderr
    assert not list((out / "episodes").glob("*.json"))


#: ``rockgrasp clear`` in a fresh interpreter whose physics step fails (the runner's ``advance``
#: seam raises Drake's RuntimeError, as a SAP solve that does not converge does) once the
#: episode's simulated time passes 2 s, after the pile settled; argv follows.
_CLEAR_WITH_FAILING_PHYSICS = """
import sys
import rockgrasp_drake.jobs.episode as episode
from rockgrasp_drake.cli import main

real = episode.advance

def failing(simulator, t):
    if t > 2.0:
        raise RuntimeError("injected: the SAP solver failed to converge")
    real(simulator, t)

episode.advance = failing
raise SystemExit(main(sys.argv[1:]))
"""


@pytest.mark.slow
def test_clear_exits_non_zero_after_a_physics_fault_and_prints_its_results(
    one_rock: Path, small_examples: Path, tmp_path: Path
) -> None:
    rrd = tmp_path / "physics.rrd"
    args = ["clear", "--scenario", str(one_rock), "--max-actions", "2"]
    args += ["--examples", str(small_examples), "--rrd", str(rrd), "--json"]
    done = subprocess.run(
        [sys.executable, "-c", _CLEAR_WITH_FAILING_PHYSICS, *args],
        capture_output=True,
        text=True,
        env=dict(os.environ, RERUN_ANALYTICS="0"),
        cwd=REPO_ROOT,
        timeout=600,
    )
    assert done.returncode == EXIT_PHYSICS_FAULT, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["robot_end_reason"] == "physics_fault"
    assert result["end_detail"] == "injected: the SAP solver failed to converge"
    last = done.stderr.strip().splitlines()[-1]
    assert last == (
        "rockgrasp clear: the episode ended on a physics fault: injected: the SAP solver failed "
        "to converge (its results so far are printed)"
    )
    assert "internal error" not in done.stderr and "Traceback" not in done.stderr
    check_recording(rrd)
