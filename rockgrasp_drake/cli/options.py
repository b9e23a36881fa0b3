"""The options several commands share, each defined once and added by a function.

A value is checked when it is parsed (an argparse type), so a bad one is refused in one line that
names the option (exit code 2) before any work starts; what one command says differently of a
shared option (its default, what ``--out`` holds) is an argument of the function that adds it.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from rockgrasp_drake.core.errors import InputError, one_line
from rockgrasp_drake.description.scenario import MAX_PILE_OBJECTS, MAX_SEED
from rockgrasp_drake.robot.planning.plans import (
    MAX_OPENING,
    MIN_OPENING,
    PAPER_MAX_OPENING,
    sweep_up_to,
)
from rockgrasp_drake.robot.selection import MAX_BUDGET_EVALS, MAX_BUDGET_S


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line naming the argument (exit code 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"{self.prog}: {one_line(message)} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def int_in(low: int, high: int, why: str = "") -> Callable[[str], int]:
    """An argparse type: an integer in [low, high]; ``why`` explains the upper bound."""

    def parse(text: str) -> int:
        try:
            value = int(text.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not low <= value <= high:
            reason = f" ({why})" if why else ""
            raise argparse.ArgumentTypeError(
                f"{value}; expected an integer in [{low}, {high}]{reason}"
            )
        return value

    parse.__name__ = "integer"
    return parse


seed_type = int_in(0, MAX_SEED)
piles_type = int_in(1, 1000)
grasps_type = int_in(1, 20_000, "the planner labels each: 20,000 take about a minute")
max_actions_type = int_in(1, 1000)
_workers_type = int_in(1, 64)


def budget_seconds(text: str) -> float:
    """``1s``, ``0.5`` or ``500ms`` → seconds (> 0)."""
    raw = text.strip().lower()
    scale = 1.0
    if raw.endswith("ms"):
        raw, scale = raw[:-2], 1e-3
    elif raw.endswith("s"):
        raw = raw[:-1]
    try:
        value = float(raw) * scale
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a time such as 1s or 500ms") from None
    if not 0 < value <= MAX_BUDGET_S:
        raise argparse.ArgumentTypeError(
            f"{text!r}; expected a positive time such as 1s, at most {MAX_BUDGET_S:g} s"
        )
    return value


def max_opening_type(text: str) -> float:
    """``--max-opening``: the sweep's widest opening in m, one :func:`sweep_up_to` accepts."""
    try:
        value = float(text.strip())
        sweep_up_to(value)
    except (ValueError, InputError):
        raise argparse.ArgumentTypeError(
            f"{text!r}; expected a fingertip opening in m in [{MIN_OPENING:g}, 0.3]"
        ) from None
    return value


def add_max_opening(p, examples: bool = True) -> None:
    """``--max-opening``: the planner's widest fingertip opening (its sweep's last); for a job
    with ``examples``, the default k-NN examples are those labelled with the same sweep."""
    same = (
        "; without --examples, the default examples labelled with the same sweep (built on "
        "first use)"
    )
    p.add_argument(
        "--max-opening",
        type=max_opening_type,
        default=MAX_OPENING,
        metavar="M",
        help=f"the planner's widest fingertip opening in m ({MAX_OPENING:g}; the paper's: "
        f"{PAPER_MAX_OPENING:g}), swept from {MIN_OPENING:g} in 0.5 cm steps"
        + (same if examples else ""),
    )


def _object_scale(text: str) -> float:
    from rockgrasp_drake.station.mesh_import import parse_scale

    try:
        return parse_scale(text)
    except InputError as err:
        raise argparse.ArgumentTypeError(err.expected) from None


def selector_spec(text: str) -> str:
    """A selector name, checked now (its module imported) so a bad one costs no episode."""
    from rockgrasp_drake.robot.selectors import selector_class

    try:
        selector_class(text)
    except InputError as err:
        raise argparse.ArgumentTypeError(f"{text!r}: {err.expected}") from None
    return text


SELECTOR_HELP = (
    "ges (Greedy Entropy Search), mces, grid, random, knn, facets (the planner on every facet, "
    "no learning, no budget), an installed rockgrasp.selectors entry point, "
    "package.module:Class or path/to/file.py:Class (a rockgrasp_drake.robot.selectors.Selector; "
    "examples/my_selector.py is one)"
)


def add_scenario(
    p, help: str = "scenario YAML (default diagrams/rock_pile.yaml)", physics: bool = True
) -> None:
    """``--scenario`` (the file), ``--scenario-name`` (a named scenario inside it) and
    ``--scenario-text`` (overrides merged on top), the three layers of Drake's ``hardware_sim``
    (loaded by :func:`.inputs.scenario_arg`), and with ``physics`` ``--physics``: the scenario's
    own physics or a named one of ``diagrams/physics.yaml`` (the reference)."""
    from rockgrasp_drake.description.physics import PHYSICS_NAMES

    p.add_argument("--scenario", type=Path, default=None, help=help)
    p.add_argument(
        "--scenario-name",
        default=None,
        metavar="NAME",
        help="the scenario NAME inside a --scenario file that holds several (a top-level key)",
    )
    p.add_argument(
        "--scenario-text",
        default=None,
        metavar="YAML",
        help="overrides merged into the scenario key by key, e.g. '{pile: {count: 3}}' or "
        "'{plant_config: {time_step: 0.004}}'",
    )
    if physics:
        p.add_argument(
            "--physics",
            choices=PHYSICS_NAMES,
            default="scenario",
            help="scenario: the scenario file's own physics (default); reference: the same run "
            "under the reference physics it is checked against (SAP, 2 ms, full hulls; "
            "BENCHMARKS.md)",
        )


def add_seed(p, default: int | None = 0, help: str = "base seed (0)") -> None:
    """``--seed``: in [0, MAX_SEED]; a job's seeds are drawn from it (``core.seeding``)."""
    p.add_argument("--seed", type=seed_type, default=default, help=help)


def add_piles(p, default: int, help: str | None = None) -> None:
    """``--piles``: how many seeded piles a job runs on."""
    p.add_argument("--piles", type=piles_type, default=default, help=help or f"piles ({default})")


def add_grasps(p, default: int | None, help: str) -> None:
    """``--grasps``: grasps sampled per pile (each one costs a planner call)."""
    p.add_argument("--grasps", type=grasps_type, default=default, help=help)


def add_out(
    p, help: str = "output folder", default: Path | None = None, required: bool = True
) -> None:
    """``--out``: where the job writes (checked by :mod:`.inputs` before the job starts)."""
    p.add_argument("--out", type=Path, required=required, default=default, help=help)


def add_json(p) -> None:
    """``--json``: the results as one JSON object (:func:`.outcome.print_result`)."""
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object of results as the last line of stdout",
    )


def add_examples(
    p,
    help: str = "k-NN examples .npz (default: the built-in set, built on first use)",
    required: bool = False,
) -> None:
    """``--examples``: a k-NN example set written by ``rockgrasp collect``."""
    p.add_argument("--examples", type=Path, default=None, required=required, help=help)


def add_no_record(p, what: str) -> None:
    """``--no-record``: skip the job's ``what`` recordings (they cost time and disk)."""
    p.add_argument("--no-record", action="store_true", help=f"write no {what} recordings")


def add_max_actions(p, default: int, help: str) -> None:
    """``--max-actions``: the action budget of a clearing episode."""
    p.add_argument("--max-actions", type=max_actions_type, default=default, help=help)


def add_pool_options(p, what: str) -> None:
    """``--workers``, ``--executor``, ``--address``: how the job's ``what`` are run."""
    p.add_argument("--workers", type=_workers_type, default=1, help=f"{what} run in parallel (1)")
    p.add_argument(
        "--executor",
        choices=["local", "ray"],
        default="local",
        help="local: --workers processes here; ray: a Ray cluster (pip install "
        "'rockgrasp-drake[ray]')",
    )
    p.add_argument(
        "--address", default=None, help="with --executor ray: the cluster (default: start one)"
    )


def add_pile_arguments(p) -> None:
    """The pile of ``clear`` and ``scene``: a scenario and what of it the flags replace."""
    add_scenario(p)
    add_seed(
        p,
        default=None,
        help="seed of the pile, the noise and the choices (default: the scenario's)",
    )
    p.add_argument(
        "--objects",
        type=Path,
        default=None,
        metavar="DIR",
        help="a folder of .obj/.stl/.ply meshes and URDF/SDF models to use as the pile's "
        "objects (open, self-intersecting or concave meshes too)",
    )
    p.add_argument(
        "--object-scale",
        type=_object_scale,
        default=None,
        metavar="SCALE",
        help="metres per unit of the mesh files: mm, cm, m or a number (default m; a file's "
        "entry in the folder's objects.yaml and a URDF/SDF's own scale take precedence)",
    )
    p.add_argument(
        "--count",
        type=int_in(1, MAX_PILE_OBJECTS, "the tray holds about a dozen; settling grows with it"),
        default=None,
        help="number of generated objects (default: the scenario's)",
    )


def add_selector_arguments(p) -> None:
    """How ``clear`` chooses a grasp: the selector, its budget, its starts, its examples."""
    p.add_argument(
        "--selector",
        type=selector_spec,
        default="ges",
        metavar="SELECTOR",
        help=f"how a grasp is chosen: {SELECTOR_HELP}",
    )
    budget = p.add_mutually_exclusive_group()
    budget.add_argument(
        "--budget",
        type=budget_seconds,
        default=None,
        metavar="TIME",
        help="time budget per choice, e.g. 1s (the paper's 1 s / 5 s; on the wall clock unless "
        "--budget-clock cpu); machine-dependent",
    )
    budget.add_argument(
        "--budget-evals",
        type=int_in(1, MAX_BUDGET_EVALS),
        default=None,
        metavar="N",
        help="planner evaluations per choice (default 8, the paper's 1 s regime; deterministic)",
    )
    add_budget_clock(p)
    add_starts_argument(p)
    add_max_opening(p)
    add_examples(p)


#: ``--budget-clock`` choices: the keys of :data:`rockgrasp_drake.robot.selection.BUDGET_CLOCKS`.
BUDGET_CLOCK_NAMES = ("wall", "cpu", "model")


def planner_cost(text: str) -> float:
    """``--planner-cost``: ``paper`` (0.1 s), ``own`` (this planner's median) or a time such as
    ``0.1``, ``100ms`` or ``1s``."""
    from rockgrasp_drake.numerics.optimization.model_clock import (
        MAX_PLANNER_S,
        OWN_PLANNER_S,
        PAPER_PLANNER_S,
    )

    named = {"paper": PAPER_PLANNER_S, "own": OWN_PLANNER_S}
    if text.strip().lower() in named:
        return named[text.strip().lower()]
    value = budget_seconds(text)
    if value > MAX_PLANNER_S:
        raise argparse.ArgumentTypeError(f"{text!r}; expected at most {MAX_PLANNER_S:g} s a call")
    return value


def add_budget_clock(p) -> None:
    """``--budget-clock wall|cpu|model`` (what a time budget counts) and ``--planner-cost``
    (what the model clock charges a planner call)."""
    p.add_argument(
        "--budget-clock",
        choices=BUDGET_CLOCK_NAMES,
        default="wall",
        help="what a time budget counts: wall, the robot's clock (the paper's; default); cpu, "
        "this process's CPU time (the same computation whatever else runs on the machine); or "
        "model, seconds charged from a cost model (--planner-cost a planner call, the "
        "optimizers' measured step costs): the same choices on any machine",
    )
    p.add_argument(
        "--planner-cost",
        type=planner_cost,
        default=None,
        metavar="S",
        help="with --budget-clock model: what a planner call costs, e.g. 0.1 or 100ms, paper "
        "(0.1 s, the paper's planner) or own (this planner's median, 1.57 ms; the default)",
    )


def add_selectors_argument(p, verb: str, default: str) -> None:
    """``--selector``, repeatable: the methods an experiment runs (``default`` if none)."""
    p.add_argument(
        "--selector",
        type=selector_spec,
        action="append",
        default=None,
        metavar="SELECTOR",
        help=f"a method to {verb}, repeatable (default: {default}): {SELECTOR_HELP}",
    )


def add_starts_argument(p) -> None:
    """``--starts``: how many of the k-NN's best grasps seed the optimizer's candidates."""
    from rockgrasp_drake.robot.selection import DEFAULT_STARTS, MAX_CANDIDATES

    p.add_argument(
        "--starts",
        type=int_in(
            1,
            MAX_CANDIDATES // 100,
            f"100 rotations each, at most {MAX_CANDIDATES} candidates for the GP",
        ),
        default=DEFAULT_STARTS,
        metavar="N",
        help=f"the k-NN's N best grasps, 100 rotations each, are the optimizer's candidates "
        f"({DEFAULT_STARTS}, the paper's ten best points; 1: rotations of the best alone)",
    )


def add_episode_options(p, piles: int, max_actions: int, examples: bool = True) -> None:
    """The options of every clearing experiment (episodes on seeded piles, resumable)."""
    add_scenario(p, help="scenario YAML")
    add_piles(p, piles)
    add_seed(p)
    add_max_actions(p, max_actions, f"actions per episode at most ({max_actions})")
    add_pool_options(p, "episodes")
    if examples:
        add_examples(p)
    add_no_record(p, "episode")
    add_out(p)
    add_json(p)
