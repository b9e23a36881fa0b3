"""Grasp-choosing methods by name: one registry for the built-ins and the user's own.

A selector is a :class:`Selector` subclass. Each frame, the GraspSelector builds the paper's
candidate list (the hand rotations around the k-NN's best starting points, candidate 0 being
the k-NN's best grasp) and hands it to the selector as a :class:`CandidateProblem`; the
selector is then an anytime optimizer over it (the interface of
:class:`~rockgrasp_drake.numerics.optimization.optimizers.Optimizer`, which the built-ins use too):

* ``propose() -> int``: the next candidate to give the planner (one not yet evaluated);
* ``observe(index, value)``: the planner's quality for it;
* ``best() -> (index, value)``: the grasp to execute if the budget ended now;
* ``done()``: nothing left to propose; ``diagnostics()``: a dict for the recording.

The loop (:func:`~rockgrasp_drake.numerics.optimization.budget.run_optimizer`) stops it when the
budget (planner evaluations or seconds) is spent. :class:`Selector` keeps the evaluated values
and the best one, so a new method need only write ``propose``; ``examples/my_selector.py`` is
one in under 60 lines.

A selector is named, wherever a name is taken (``rockgrasp clear --selector``, the
experiments' ``--selector``, :class:`~rockgrasp_drake.robot.selection.SelectorConfig`), by

* a built-in name: ``ges``, ``mces``, ``grid``, ``random``, ``knn``, ``facets``;
* an installed entry point of the group ``rockgrasp.selectors`` (``name = "pkg.mod:Class"``
  in the installing package's ``[project.entry-points."rockgrasp.selectors"]``);
* ``package.module:Class`` (importable, the current directory included) or
  ``path/to/file.py:Class``.

Names travel as strings, so experiments' worker processes (spawned, fresh interpreters)
resolve the same class themselves.

A selector defined outside this package is a user's plugin, and its every answer is checked
(:class:`GuardedOptimizer`): an exception from its code, an answer that is not a candidate (a
``propose()`` that is not an index in range, or one already evaluated; a ``best()`` that is not
an ``(index, finite value)`` pair; a ``done()`` that is not a bool; ``diagnostics()`` that are not
a dict of the right shapes) or a choice on which it spends far more than its time budget
(:func:`plugin_time_limit`) stops it with a :class:`~rockgrasp_drake.core.errors.SelectorFault`
naming its file and class and what went wrong, never a silent fault blamed on the product.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import math
import operator
import os
import reprlib
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import ClassVar

import numpy as np

from rockgrasp_drake.core.errors import InputError, SelectorFault, exception_line
from rockgrasp_drake.numerics.grasp import GraspBatch
from rockgrasp_drake.numerics.optimization import grasp_kernel
from rockgrasp_drake.numerics.optimization.optimizers import (
    GreedyEntropySearch,
    GridSearch,
    KnnOnly,
    MonteCarloEntropySearch,
    Optimizer,
    RandomSearch,
)

__all__ = [
    "BUILTIN_SELECTORS",
    "ENTRY_POINT_GROUP",
    "OVERRUN_FACTOR",
    "OVERRUN_GRACE_S",
    "UNTIMED_LIMIT_S",
    "CandidateProblem",
    "GuardedOptimizer",
    "Selector",
    "candidate_parameters",
    "is_plugin",
    "plugin_run",
    "plugin_time_limit",
    "selector_class",
    "selector_names",
]

#: Installed packages register selectors under this entry-point group.
ENTRY_POINT_GROUP = "rockgrasp.selectors"
#: GP length scale over the contact point when candidates come from several starts [m].
CONTACT_LENGTH_SCALE = 0.02
#: A user's selector may spend at most ``OVERRUN_FACTOR`` times the time budget plus
#: ``OVERRUN_GRACE_S`` seconds of its own time (in its methods; the planner's evaluations are the
#: product's and do not count) on one choice, on the wall clock whatever ``--budget-clock`` says
#: (a hang sleeps as well as it computes). The built-ins stop within a small margin of the
#: budget (:mod:`rockgrasp_drake.numerics.optimization.budget`); ten times it plus a few seconds is
#: no slow method but a runaway one (a ``sleep``, an endless loop).
OVERRUN_FACTOR = 10.0
OVERRUN_GRACE_S = 5.0
#: Without a time budget (planner evaluations only) there is no budget to overrun; a plugin is
#: stopped only past this much of its own time [s] on one choice (the built-ins spend well under
#: a second on 40 evaluations of 1,000 candidates).
UNTIMED_LIMIT_S = 300.0


def candidate_parameters(candidates: GraspBatch) -> np.ndarray:
    """GP inputs of candidates: ``[θ, c_x, c_y, c_z]`` (the kernel is periodic in θ)."""
    return np.column_stack([candidates.rotation, candidates.contact])


@dataclass(frozen=True)
class CandidateProblem:
    """One frame's choice: the candidates, what the k-NN predicts, and a seeded generator.

    ``candidates[s * n_rotations + r]`` is rotation ``r`` (of ``n_rotations`` over [0, 2π))
    about the k-NN's ``s``-th best grasp; candidate 0 is the k-NN's best grasp, predicted to
    be worth ``start_value``. ``rng`` is the episode's generator (draw from it only: the same
    seed then gives the same episode). ``n_samples``: Monte Carlo samples for methods that
    sample a model (the ES methods).
    """

    candidates: GraspBatch
    start_value: float
    n_starts: int
    n_rotations: int
    rng: np.random.Generator
    n_samples: int = 1000

    @property
    def m(self) -> int:
        """The number of candidates."""
        return len(self.candidates)

    def parameters(self) -> np.ndarray:
        """(m, 4) ``[θ, c_x, c_y, c_z]`` per candidate: rotation and contact point [m]."""
        return candidate_parameters(self.candidates)


def is_plugin(cls: type) -> bool:
    """Whether the selector class ``cls`` is a user's plugin: defined outside this package."""
    return cls.__module__.split(".")[0] != __name__.split(".")[0]


class Selector:
    """Base of every selector: an anytime optimizer over ``problem.candidates``.

    Subclass it and write :meth:`propose`; :meth:`observe`, :meth:`best`, :meth:`done` and
    :meth:`diagnostics` keep the evaluated values (``self.values``, NaN where not evaluated,
    ``self.evaluated``) and the best so far. Class attributes: ``budgeted`` False for a
    method that calls no planner (it needs no budget); ``uses_detector`` False for one that
    needs no k-NN examples. :meth:`for_problem` builds the optimizer of one frame: the class
    itself, unless it overrides that (as the built-ins do, to return the optimizers of
    :mod:`rockgrasp_drake.numerics.optimization.optimizers`).
    """

    name: ClassVar[str] = "selector"
    budgeted: ClassVar[bool] = True
    uses_detector: ClassVar[bool] = True

    def __init_subclass__(cls, **kwargs) -> None:
        """A subclass that is a user's plugin (:func:`is_plugin`) gets its :meth:`for_problem`
        guarded: the optimizer it builds is a :class:`GuardedOptimizer`, so whatever the
        plugin does wrong is a :class:`~rockgrasp_drake.core.errors.SelectorFault` naming it.
        Done here, once per class, so the class a name resolves to stays the user's own."""
        super().__init_subclass__(**kwargs)
        if not is_plugin(cls):
            return
        own = cls.__dict__.get("for_problem")
        if own is None and getattr(cls.for_problem, "_rockgrasp_guarded", False):
            return  # inherited from a guarded plugin class, whose guard names ``cls`` too
        impl = next(
            base.__dict__["for_problem"] for base in cls.__mro__ if "for_problem" in base.__dict__
        )
        cls.for_problem = _guarded_for_problem(impl, overridden=own is not None)

    def __init__(self, problem: CandidateProblem) -> None:
        self.problem = problem
        self.evaluated = np.zeros(problem.m, dtype=bool)
        self.values = np.full(problem.m, np.nan)
        self._best: tuple[int, float] | None = None

    @classmethod
    def for_problem(cls, problem: CandidateProblem) -> Optimizer:
        """The optimizer that spends this frame's budget (default: an instance of ``cls``)."""
        return cls(problem)

    def propose(self) -> int:
        """Index of the next candidate to evaluate (one not yet evaluated)."""
        raise NotImplementedError(f"{type(self).__name__}.propose")

    def observe(self, index: int, value: float) -> None:
        """Record the planner's ``value`` for candidate ``index``."""
        if self.evaluated[index]:
            raise InputError("index", f"a candidate not yet evaluated, {index} already is")
        self.evaluated[index] = True
        self.values[index] = value
        if self._best is None or value > self._best[1]:
            self._best = (int(index), float(value))

    def best(self) -> tuple[int, float]:
        """The best evaluated ``(index, value)``; before any, the k-NN's best grasp."""
        return self._best if self._best is not None else (0, self.problem.start_value)

    def done(self) -> bool:
        """True when every candidate has been evaluated."""
        return bool(self.evaluated.all())

    def diagnostics(self) -> dict:
        """What the recording logs after each step (override to add arrays)."""
        return {"n_evaluated": int(self.evaluated.sum())}


# --------------------------------------------------------------------------------------------
# A user's plugin, guarded
# --------------------------------------------------------------------------------------------


def plugin_time_limit(budget_s: float | None) -> float:
    """The most of its own time [s] a user's selector may spend on one choice with a time
    budget of ``budget_s`` seconds (None: evaluations only): ``OVERRUN_FACTOR · budget_s +
    OVERRUN_GRACE_S``, else :data:`UNTIMED_LIMIT_S`."""
    if budget_s is None:
        return UNTIMED_LIMIT_S
    return OVERRUN_FACTOR * float(budget_s) + OVERRUN_GRACE_S


@dataclass(frozen=True)
class _PluginRun:
    spec: str
    budget_s: float | None
    limit_s: float


_RUN: ContextVar[_PluginRun | None] = ContextVar("rockgrasp_plugin_run", default=None)


@contextlib.contextmanager
def plugin_run(spec: str, budget_s: float | None) -> Iterator[None]:
    """Within this block, a user's selector's choices are named by ``spec`` (as the user wrote
    it) and bounded by :func:`plugin_time_limit` of ``budget_s``; the GraspSelector opens one
    around each choice. Outside any, a plugin is named by its file and class and has no time
    limit (no budget is known)."""
    token = _RUN.set(_PluginRun(spec, budget_s, plugin_time_limit(budget_s)))
    try:
        yield
    finally:
        _RUN.reset(token)


class _Overrun(BaseException):
    """Raised into a plugin's code by the watchdog's alarm: a BaseException, so that a plugin's
    ``except Exception`` does not swallow it (and the alarm repeats every second if it does)."""


def _shown(value: object) -> str:
    return f"{reprlib.repr(value)} ({type(value).__name__})"


def _source_file(cls: type) -> str | None:
    module = sys.modules.get(cls.__module__)
    file = getattr(module, "__file__", None)
    return None if file is None else str(file)


class _PluginGuard:
    """Runs a plugin's calls for one choice: turns what goes wrong into a SelectorFault, and
    keeps the time the plugin spent within :func:`plugin_time_limit` (a SIGALRM watchdog stops a
    call that would run past it, where signals can be used: the main thread, no other timer;
    elsewhere the time is checked after each call)."""

    def __init__(self, cls: type, problem: CandidateProblem) -> None:
        run = _RUN.get()
        self.cls = cls
        self.file = _source_file(cls)
        self.spec = (
            run.spec if run is not None else f"{self.file or cls.__module__}:{cls.__qualname__}"
        )
        self.budget_s = None if run is None else run.budget_s
        self.limit_s = None if run is None else run.limit_s
        self.problem = problem
        self.spent = 0.0

    def fault(self, detail: str) -> SelectorFault:
        return SelectorFault(self.spec, detail, file=self.file, class_name=self.cls.__name__)

    def _where(self, err: BaseException) -> str:
        """`` at <file>:<line>``, the last line of the plugin's file in ``err``'s traceback."""
        line, tb = None, err.__traceback__
        while tb is not None:
            if self.file is not None and tb.tb_frame.f_code.co_filename == self.file:
                line = tb.tb_lineno
            tb = tb.tb_next
        return "" if line is None else f" at {Path(self.file).name}:{line}"

    def _overrun(self, what: str) -> SelectorFault:
        budget = (
            f"its time budget is {self.budget_s:g} s, the limit {OVERRUN_FACTOR:g} x the budget "
            f"+ {OVERRUN_GRACE_S:g} s"
            if self.budget_s is not None
            else "it has no time budget (evaluations only), the limit for that"
        )
        return self.fault(
            f"overran its time budget by far: more than {self.limit_s:g} s of its own time on "
            f"one choice, stopped in {what} ({budget})"
        )

    def call(self, what: str, fn: Callable, *args):
        """``fn(*args)``, the plugin's ``what``; what it raises, or an overrun, is its fault."""
        start = time.perf_counter()
        try:
            with self._watchdog():
                result = fn(*args)
        except _Overrun:
            raise self._overrun(what) from None
        except SelectorFault:
            raise
        except Exception as err:
            raise self.fault(f"{what} raised {exception_line(err)}{self._where(err)}") from err
        finally:
            self.spent += time.perf_counter() - start
        if self.limit_s is not None and self.spent > self.limit_s:
            raise self._overrun(what)
        return result

    @contextlib.contextmanager
    def _watchdog(self) -> Iterator[None]:
        if (
            self.limit_s is None
            or threading.current_thread() is not threading.main_thread()
            or signal.getitimer(signal.ITIMER_REAL)[0] > 0  # someone else's timer: keep it
        ):
            yield
            return
        armed = True

        def on_alarm(signum, frame) -> None:
            if armed:
                raise _Overrun()

        previous = signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, max(self.limit_s - self.spent, 1e-3), 1.0)
        try:
            yield
        finally:
            armed = False
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, previous)

    def index(self, value: object, what: str, evaluated: set[int] | None = None) -> int:
        """``value`` as a candidate index (an integer in range, not yet ``evaluated``)."""
        m = self.problem.m
        if isinstance(value, bool | np.bool_):
            raise self.fault(f"{what} returned {_shown(value)}, not a candidate index")
        try:
            index = operator.index(value)
        except TypeError:
            raise self.fault(
                f"{what} returned {_shown(value)}, not a candidate index (an integer in [0, {m}))"
            ) from None
        if not 0 <= index < m:
            raise self.fault(f"{what} returned {index}, not a candidate index in [0, {m})")
        if evaluated is not None and index in evaluated:
            raise self.fault(f"{what} returned candidate {index}, which is already evaluated")
        return index

    def number(self, value: object, what: str) -> float:
        """``value`` as a finite real number."""
        if isinstance(value, bool | np.bool_):
            raise self.fault(f"{what} returned {_shown(value)}, not a number")
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise self.fault(f"{what} returned {_shown(value)}, not a number") from None
        if not math.isfinite(number):
            raise self.fault(f"{what} returned {number}, not a finite number")
        return number


#: Diagnostics the recording reads, with the shape each must have (``m``: one per candidate).
_DIAGNOSTIC_SHAPES = {"mean": "m", "std": "m", "p_max": "m", "entropy": "scalar"}


class GuardedOptimizer:
    """A user's plugin's optimizer of one frame, every answer checked (module docstring): what
    the anytime loop and the recording ask of it passes through :class:`_PluginGuard`."""

    def __init__(self, inner: object, guard: _PluginGuard) -> None:
        self._inner = inner
        self._guard = guard
        self._evaluated: set[int] = set()

    @property
    def name(self) -> str:
        return getattr(self._inner, "name", type(self._inner).__name__)

    def propose(self) -> int:
        value = self._guard.call("propose()", self._inner.propose)
        return self._guard.index(value, "propose()", self._evaluated)

    def observe(self, index: int, value: float) -> None:
        self._guard.call("observe()", self._inner.observe, index, value)
        self._evaluated.add(int(index))

    def best(self) -> tuple[int, float]:
        result = self._guard.call("best()", self._inner.best)
        if not isinstance(result, tuple | list) or len(result) != 2:
            raise self._guard.fault(f"best() returned {_shown(result)}, not a pair (index, value)")
        index = self._guard.index(result[0], "best()'s index")
        if index == 0 and not math.isfinite(self._guard.problem.start_value):
            return 0, float(result[1])  # the k-NN's own value (not the plugin's) is not finite
        return index, self._guard.number(result[1], f"best()'s value for candidate {index}")

    def done(self) -> bool:
        result = self._guard.call("done()", self._inner.done)
        if not isinstance(result, bool | np.bool_):
            raise self._guard.fault(f"done() returned {_shown(result)}, not True or False")
        return bool(result)

    def diagnostics(self) -> dict:
        result = self._guard.call("diagnostics()", self._inner.diagnostics)
        if not isinstance(result, dict):
            raise self._guard.fault(f"diagnostics() returned {_shown(result)}, not a dict")
        m = self._guard.problem.m
        for key, shape in _DIAGNOSTIC_SHAPES.items():
            value = result.get(key)
            if value is None:
                continue
            if shape == "scalar":
                self._guard.number(value, f"diagnostics()[{key!r}]")
                continue
            try:
                array = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                array = None
            if array is None or array.shape != (m,):
                raise self._guard.fault(
                    f"diagnostics()[{key!r}] is {_shown(value)}, not {m} numbers (one per "
                    "candidate)"
                )
        return result

    def __getattr__(self, name: str):
        """Anything else of the optimizer; ``propose_cost_hint()`` (the loop's guess of the next
        proposal's cost) guarded like the rest."""
        attribute = getattr(self._inner, name)
        if name == "propose_cost_hint" and callable(attribute):
            guard = self._guard

            def propose_cost_hint() -> float:
                seconds = guard.number(guard.call(f"{name}()", attribute), f"{name}()")
                if seconds < 0:
                    raise guard.fault(f"{name}() returned {seconds}, not a time >= 0")
                return seconds

            return propose_cost_hint
        return attribute


def _guarded_for_problem(impl, *, overridden: bool) -> classmethod:
    """``for_problem`` of a user's plugin class: ``impl`` (the one it defines or inherits,
    called as the class would call it) under a :class:`_PluginGuard`, its result wrapped in a
    :class:`GuardedOptimizer` (unless a guarded ``super().for_problem`` already wrapped it)."""

    def for_problem(cls, problem: CandidateProblem):
        guard = _PluginGuard(cls, problem)
        what = "for_problem()" if overridden else f"{cls.__name__}(problem)"
        optimizer = guard.call(what, impl.__get__(None, cls), problem)
        if isinstance(optimizer, GuardedOptimizer):
            return optimizer
        missing = [
            method
            for method in ("propose", "observe", "best", "done", "diagnostics")
            if not callable(getattr(optimizer, method, None))
        ]
        if missing:
            raise guard.fault(
                f"{what} returned {_shown(optimizer)}, not an optimizer (it has no "
                f"{', '.join(missing)})"
            )
        return GuardedOptimizer(optimizer, guard)

    for_problem._rockgrasp_guarded = True  # type: ignore[attr-defined]
    return classmethod(for_problem)


# --------------------------------------------------------------------------------------------
# The built-ins
# --------------------------------------------------------------------------------------------


def _entropy_search(method: type[Optimizer], problem: CandidateProblem) -> Optimizer:
    """An entropy search over all candidates with one GP, started at the k-NN's best grasp."""
    return method(
        problem.parameters(),
        grasp_kernel(other_length_scales=(CONTACT_LENGTH_SCALE,) * 3),
        problem.rng,
        n_samples=problem.n_samples,
        start_index=0,
        start_value=problem.start_value,
    )


class GreedyES(Selector):
    """Greedy Entropy Search (the paper's method) over all candidates with one GP."""

    name = "ges"

    @classmethod
    def for_problem(cls, problem: CandidateProblem) -> Optimizer:
        return _entropy_search(GreedyEntropySearch, problem)


class MonteCarloES(Selector):
    """Hennig & Schuler's Entropy Search as the paper describes it (Monte Carlo fantasies)."""

    name = "mces"

    @classmethod
    def for_problem(cls, problem: CandidateProblem) -> Optimizer:
        return _entropy_search(MonteCarloEntropySearch, problem)


class Grid(Selector):
    """The best start's rotations in order (the paper's baseline)."""

    name = "grid"

    @classmethod
    def for_problem(cls, problem: CandidateProblem) -> Optimizer:
        return GridSearch(problem.m, start_index=0, start_value=problem.start_value)


class Random(Selector):
    """Candidates in a random order, the k-NN's best first."""

    name = "random"

    @classmethod
    def for_problem(cls, problem: CandidateProblem) -> Optimizer:
        return RandomSearch(problem.m, problem.rng, start_index=0, start_value=problem.start_value)


class KnnBest(Selector):
    """The k-NN's best grasp, no planner call."""

    name = "knn"
    budgeted = False

    @classmethod
    def for_problem(cls, problem: CandidateProblem) -> Optimizer:
        return KnnOnly(0, problem.start_value)


class FacetPlanner(Selector):
    """The geometric planner alone on every facet grasp (no learning, no budget): it does not
    choose among the k-NN's candidates, so :func:`~rockgrasp_drake.robot.selection.select_grasp`
    runs :func:`~rockgrasp_drake.robot.selection.select_facet_grasp` for it instead."""

    name = "facets"
    budgeted = False
    uses_detector = False


#: The built-in selectors by name (CLI ``--selector``).
BUILTIN_SELECTORS: dict[str, type[Selector]] = {
    cls.name: cls for cls in (GreedyES, MonteCarloES, Grid, Random, KnnBest, FacetPlanner)
}


def _installed() -> dict[str, object]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def selector_names() -> list[str]:
    """The built-in names, then the installed entry points'."""
    return [*BUILTIN_SELECTORS, *sorted(set(_installed()) - set(BUILTIN_SELECTORS))]


def _expected() -> str:
    return (
        f"one of {', '.join(selector_names())}, package.module:Class or path/to/file.py:Class "
        "naming a rockgrasp_drake.robot.selectors.Selector subclass"
    )


def _import_module(module: str, spec: str):
    """``module`` as a dotted name (the current directory is importable, as for ``python -m``)
    or a ``.py`` file path."""
    what = f"--selector {spec!r}"
    if module.endswith(".py") or os.sep in module or "/" in module:
        path = Path(module).resolve()
        if not path.is_file():
            raise InputError(what, f"an existing Python file; {path} is not one")
        name = f"rockgrasp_user_selector_{abs(hash(str(path)))}"
        if name in sys.modules:
            return sys.modules[name]
        loader_spec = importlib.util.spec_from_file_location(name, path)
        if loader_spec is None or loader_spec.loader is None:
            raise InputError(what, f"a Python file; {path} cannot be loaded")
        loaded = importlib.util.module_from_spec(loader_spec)
        sys.modules[name] = loaded
        try:
            loader_spec.loader.exec_module(loaded)
        except Exception as err:
            del sys.modules[name]
            raise InputError(what, f"a file that imports ({type(err).__name__}: {err})") from None
        return loaded
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.append(os.getcwd())
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        raise InputError(what, f"an importable module; {err.name!r} was not found") from None
    except Exception as err:
        raise InputError(what, f"a module that imports ({type(err).__name__}: {err})") from None


def selector_class(spec: str) -> type[Selector]:
    """The :class:`Selector` class that ``spec`` names (see the module docstring).

    Raises InputError, naming the spec, when the module is not found, the attribute is
    missing or it is not a Selector subclass.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise InputError(f"--selector {spec!r}", _expected())
    spec = spec.strip()
    if spec in BUILTIN_SELECTORS:
        return BUILTIN_SELECTORS[spec]
    installed = _installed()
    if spec in installed:
        try:
            obj = installed[spec].load()  # type: ignore[attr-defined]
        except Exception as err:
            raise InputError(
                f"--selector {spec!r}",
                f"an entry point that loads ({type(err).__name__}: {err})",
            ) from None
    else:
        module, sep, attribute = spec.rpartition(":")
        if not sep or not module or not attribute:
            raise InputError(f"--selector {spec!r}", _expected())
        loaded = _import_module(module, spec)
        if not hasattr(loaded, attribute):
            raise InputError(
                f"--selector {spec!r}", f"a class {attribute!r} in {module}; there is none"
            )
        obj = getattr(loaded, attribute)
    if not (isinstance(obj, type) and issubclass(obj, Selector)):
        raise InputError(
            f"--selector {spec!r}",
            f"a subclass of rockgrasp_drake.robot.selectors.Selector, not {obj!r}",
        )
    return obj
