"""Grasp-choosing methods by name: one registry for the built-ins and the user's own.

A selector is a :class:`Selector` subclass. Each frame, the GraspSelector builds the paper's
candidate list (the hand rotations around the k-NN's best starting points, candidate 0 being
the k-NN's best grasp) and hands it to the selector as a :class:`CandidateProblem`; the
selector is then an anytime optimizer over it (the interface of
:class:`~rockgrasp_drake.optimization.optimizers.Optimizer`, which the built-ins use too):

* ``propose() -> int``: the next candidate to give the planner (one not yet evaluated);
* ``observe(index, value)``: the planner's quality for it;
* ``best() -> (index, value)``: the grasp to execute if the budget ended now;
* ``done()``: nothing left to propose; ``diagnostics()``: a dict for the recording.

The loop (:func:`~rockgrasp_drake.optimization.budget.run_optimizer`) stops it when the
budget (planner evaluations or seconds) is spent. :class:`Selector` keeps the evaluated values
and the best one, so a new method need only write ``propose``; ``examples/my_selector.py`` is
one in under 60 lines.

A selector is named, wherever a name is taken (``rockgrasp clear --selector``, the
experiments' ``--selector``, :class:`~rockgrasp_drake.selection.SelectorConfig`), by

* a built-in name: ``ges``, ``mces``, ``grid``, ``random``, ``knn``, ``facets``;
* an installed entry point of the group ``rockgrasp.selectors`` (``name = "pkg.mod:Class"``
  in the installing package's ``[project.entry-points."rockgrasp.selectors"]``);
* ``package.module:Class`` (importable, the current directory included) or
  ``path/to/file.py:Class``.

Names travel as strings, so experiments' worker processes (spawned, fresh interpreters)
resolve the same class themselves.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import ClassVar

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.grasp import GraspBatch
from rockgrasp_drake.optimization import grasp_kernel
from rockgrasp_drake.optimization.optimizers import (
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
    "CandidateProblem",
    "Selector",
    "candidate_parameters",
    "selector_class",
    "selector_names",
]

#: Installed packages register selectors under this entry-point group.
ENTRY_POINT_GROUP = "rockgrasp.selectors"
#: GP length scale over the contact point when candidates come from several starts [m].
CONTACT_LENGTH_SCALE = 0.02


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


class Selector:
    """Base of every selector: an anytime optimizer over ``problem.candidates``.

    Subclass it and write :meth:`propose`; :meth:`observe`, :meth:`best`, :meth:`done` and
    :meth:`diagnostics` keep the evaluated values (``self.values``, NaN where not evaluated,
    ``self.evaluated``) and the best so far. Class attributes: ``budgeted`` False for a
    method that calls no planner (it needs no budget); ``uses_detector`` False for one that
    needs no k-NN examples. :meth:`for_problem` builds the optimizer of one frame: the class
    itself, unless it overrides that (as the built-ins do, to return the optimizers of
    :mod:`rockgrasp_drake.optimization.optimizers`).
    """

    name: ClassVar[str] = "selector"
    budgeted: ClassVar[bool] = True
    uses_detector: ClassVar[bool] = True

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
    choose among the k-NN's candidates, so :func:`~rockgrasp_drake.selection.select_grasp`
    runs :func:`~rockgrasp_drake.selection.select_facet_grasp` for it instead."""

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
        "naming a rockgrasp_drake.selectors.Selector subclass"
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
            f"a subclass of rockgrasp_drake.selectors.Selector, not {obj!r}",
        )
    return obj
