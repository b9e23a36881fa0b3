"""The registry of experiments: the one list that ``rockgrasp experiment`` (its commands),
``rockgrasp experiment all`` (the full set's parts) and ``rockgrasp report`` (the order of its
sections) all read.

An :class:`Experiment` is a command name, the function that adds its parser (with its options and
its ``func``), whether it writes recordings (then it takes ``--no-record``), and its parts in the
full set: each a folder under the set's ``--out`` and the arguments after the experiment's name.
A new experiment is one entry here, or, for a user's own (a test's toy experiment),
:func:`register_experiment` before the parser is made::

    register_experiment(Experiment("toy", add_toy, full_set=(Part("toy"),)))
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass

from rockgrasp_drake.cli.clearing import add_budget_sweep, add_fig4, add_fig6
from rockgrasp_drake.cli.planner_experiments import add_fig5, add_knn_params, add_table1
from rockgrasp_drake.cli.trial_experiments import add_agreement, add_decisions, add_physics
from rockgrasp_drake.core.paths import DIAGRAMS_DIR


@dataclass(frozen=True)
class Part:
    """One part of ``rockgrasp experiment all``: the experiment run into ``DIR/folder`` with
    ``args`` after its name (``{out}`` in them is ``DIR``); ``--out``, the work pool's options and
    ``--no-record`` are the set's."""

    folder: str
    args: tuple[str, ...] = ()


@dataclass(frozen=True)
class Experiment:
    """``rockgrasp experiment NAME``: ``add(subparsers)`` adds its parser, named ``name``, with
    its ``func`` set. ``records``: it writes recordings unless given ``--no-record``.
    ``full_set``: its parts in ``rockgrasp experiment all`` (none: not in the set)."""

    name: str
    add: Callable[[argparse._SubParsersAction], None]
    records: bool = False
    full_set: tuple[Part, ...] = ()

    @property
    def report_name(self) -> str:
        """Its name as the report knows it (from its run record's command)."""
        return self.name.replace("-", "_")


#: The stones' questions: Greedy ES, Grid and the k-NN at Figure 6's 8 and 40 evaluations, on
#: 66 states (six of each pile size), on river stones, slabs and blocks the detector never saw.
_STONES = Part(
    "decisions_stones",
    (
        "--scenario", str(DIAGRAMS_DIR / "stone_pile.yaml"), "--states", "66",
        "--selector", "ges", "--selector", "grid", "--selector", "knn",
        "--budgets", "8", "40", "--budgets-s", "none", "--curve-costs", "none",
    ),
)  # fmt: skip

#: The paper's two methods at its planner cost (0.1 s a call) at 1 s and 5 s, on enough states
#: for their paired difference to be known within ± 0.05 (its per-state spread is about 0.47:
#: ± 0.053 at 340 states). Only the pair the claims compare is asked, and the first 200 states'
#: proposals and outcomes are read from the full trials' memo, so most of it is new states'
#: physics (about 15 s of one core a state).
_PAPER_COST = Part(
    "decisions_paper_cost",
    (
        "--states", "420", "--selector", "ges", "--selector", "grid",
        "--budgets", "none", "--budgets-s", "1", "5", "--curve-costs", "none",
        "--memo-dir", "{out}/decisions/memo",
    ),
)  # fmt: skip

#: Figure 6's two methods at its budgets on the states its own episodes faced before each action
#: (a seeded sample, every method's episodes pooled), set beside those episodes: the states whose
#: trials predict the episodes' success per action (fresh drops run above it).
_EPISODE_STATES = Part(
    "decisions_from_episodes",
    (
        "--states-from", "{out}/fig6", "--episodes", "{out}/fig6", "--states", "200",
        "--selector", "ges", "--selector", "grid",
        "--budgets", "8", "40", "--budgets-s", "none", "--curve-costs", "none",
    ),
)  # fmt: skip

#: Every experiment, in the order of the report's sections and of the full set's parts. The
#: questions of a budget are answered by decision trials (every method on the same 200 states,
#: in evaluations set beside Figure 6's episodes, in model seconds at the paper's planner cost
#: and against the planner's cost; Figure 6's methods on the states its episodes faced; Greedy
#: ES and Grid at the paper's cost on 420; then on the stones), not by budget sweeps of episodes.
_EXPERIMENTS: list[Experiment] = [
    Experiment("table1", add_table1, full_set=(Part("table1"),)),
    Experiment("fig4", add_fig4, records=True, full_set=(Part("fig4"),)),
    Experiment("fig5", add_fig5, full_set=(Part("fig5"),)),
    Experiment("fig6", add_fig6, records=True, full_set=(Part("fig6"),)),
    Experiment("budget-sweep", add_budget_sweep, records=True),
    Experiment(
        "decisions",
        add_decisions,
        full_set=(
            Part("decisions", ("--episodes", "{out}/fig6")),
            _EPISODE_STATES,
            _PAPER_COST,
            _STONES,
        ),
    ),
    Experiment("agreement", add_agreement, records=True, full_set=(Part("agreement"),)),
    Experiment("physics", add_physics),
    Experiment("knn-params", add_knn_params),
]


def experiments() -> tuple[Experiment, ...]:
    """Every registered experiment, in order."""
    return tuple(_EXPERIMENTS)


def register_experiment(experiment: Experiment) -> None:
    """Add ``experiment`` after the others (a user's own; parsers made afterwards have it)."""
    if not isinstance(experiment, Experiment):
        raise TypeError(f"register_experiment: an Experiment was expected, not {experiment!r}")
    taken = {e.name for e in _EXPERIMENTS} | {"all"}
    if experiment.name in taken:
        raise ValueError(
            f"register_experiment: the name {experiment.name!r} is taken; expected a name "
            f"other than {', '.join(sorted(taken))}"
        )
    folders = {p.folder for e in _EXPERIMENTS for p in e.full_set}
    clash = sorted(folders & {p.folder for p in experiment.full_set})
    if clash:
        raise ValueError(f"register_experiment: full-set folder(s) {clash} are taken")
    _EXPERIMENTS.append(experiment)


def report_order() -> tuple[str, ...]:
    """The experiments' names in the order of the report's sections."""
    return tuple(e.report_name for e in _EXPERIMENTS)


def full_set() -> tuple[tuple[Experiment, Part], ...]:
    """The parts of ``rockgrasp experiment all``, in the order they run."""
    return tuple((e, part) for e in _EXPERIMENTS for part in e.full_set)


__all__ = [
    "Experiment",
    "Part",
    "experiments",
    "full_set",
    "register_experiment",
    "report_order",
]
