"""``rockgrasp experiment fig4 | fig6 | budget-sweep``: clearing episodes on seeded piles, in
worker processes, resumable; every option they share is checked before the first episode
starts."""

from __future__ import annotations

import argparse
from pathlib import Path

from rockgrasp_drake.cli.inputs import (
    check_output_folder,
    examples_path,
    scenario_arg,
    work_pool,
)
from rockgrasp_drake.cli.options import (
    add_budget_clock,
    add_episode_options,
    add_max_opening,
    add_selectors_argument,
    add_starts_argument,
    budget_seconds,
    int_in,
)
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import OutputLock
from rockgrasp_drake.experiments.clearing import (
    FIG6_PILES,
    SWEEP_ACTIONS,
    SWEEP_EVALS,
    SWEEP_PILES,
    SWEEP_SECONDS,
)
from rockgrasp_drake.robot.selection import MAX_BUDGET_EVALS, MAX_BUDGET_S


def add_fig4(which) -> None:
    f4 = which.add_parser(
        "fig4",
        help="the planner alone on facet grasps, piles of regular objects (Figure 4)",
        description="Clear piles of 10 regular objects with the geometric planner on facet "
        "grasps (no learning): objects, actions, failures and success per pile and in total, "
        "the paper's beside. Episodes resume when rerun.",
    )
    add_episode_options(f4, piles=5, max_actions=20, examples=False)
    f4.set_defaults(func=_cmd_fig4)


def add_fig6(which) -> None:
    f6 = which.add_parser(
        "fig6",
        help="rock clearing, Grid vs Greedy ES, short and long budgets (Figure 6)",
        description="Clear rock piles with Grid search and Greedy ES under a short and a long "
        "budget: success mean +- std over piles, the paper's beside, a bar plot. Budgets "
        "as matched planner evaluations (8 / 40, default) or the paper's 1 s / 5 s.",
    )
    add_episode_options(f6, piles=FIG6_PILES, max_actions=40)
    add_starts_argument(f6)
    add_selectors_argument(f6, "compare", "grid and ges")
    f6.add_argument(
        "--budget-mode",
        choices=["evals", "time"],
        default="evals",
        help="evals: 8 / 40 planner evaluations (deterministic); time: 1 s / 5 s",
    )
    add_budget_clock(f6)
    add_max_opening(f6)
    f6.set_defaults(func=_cmd_fig6)


def add_budget_sweep(which) -> None:
    sweep = which.add_parser(
        "budget-sweep",
        help="success rate vs budget (evaluations or seconds) for every selector, with 95%% "
        "intervals",
        description="Episodes on seeded rock piles for ges, grid, mces, random (each at every "
        "--budgets value) and knn: success rate over the first --max-actions actions, 95 % "
        "Wilson intervals, a plot. Budgets as planner evaluations (default) or as seconds "
        "from the depth image to the choice (--budget-mode time). The defaults (25 piles, 8 "
        "actions, 5 budgets) give 200 actions a point, each interval within +- 0.07: 525 "
        "episodes, about 6 hours on 2 cores; --executor ray spreads them over a cluster.",
    )
    add_episode_options(sweep, piles=SWEEP_PILES, max_actions=SWEEP_ACTIONS)
    add_starts_argument(sweep)
    add_selectors_argument(sweep, "sweep", "ges, grid, mces, random, knn")
    sweep.add_argument(
        "--budget-mode",
        choices=["evals", "time"],
        default="evals",
        help="evals: --budgets are planner evaluations (deterministic); time: seconds, "
        "selection overhead included",
    )
    sweep.add_argument(
        "--budgets",
        type=_sweep_budget,
        nargs="+",
        default=None,
        metavar="BUDGET",
        help=f"evaluation counts ({' '.join(map(str, SWEEP_EVALS))}), or with --budget-mode "
        f"time seconds such as 0.25 or 500ms ({' '.join(f'{b:g}' for b in SWEEP_SECONDS)})",
    )
    add_budget_clock(sweep)
    add_max_opening(sweep)
    sweep.set_defaults(func=_cmd_budget_sweep)


def _sweep_budget(text: str) -> int | float:
    """``--budgets``: an evaluation count (an integer) or a time (``0.5``, ``500ms``, ``1s``);
    which one a run wants is checked against ``--budget-mode`` before it starts."""
    try:
        return int_in(1, MAX_BUDGET_EVALS)(text)
    except argparse.ArgumentTypeError as not_a_count:
        if text.strip().lstrip("+-").isdigit():
            raise not_a_count from None
    return budget_seconds(text)


def _episode_runs(args: argparse.Namespace, name: str, default_scenario: Path):
    """What every episode of a clearing experiment shares
    (:class:`~rockgrasp_drake.experiments.clearing.EpisodeRuns`), from the options: the
    scenario in its three layers under ``--physics``, the selector's settings, the piles;
    all checked before any episode starts."""
    from rockgrasp_drake.experiments.clearing import EpisodeRuns
    from rockgrasp_drake.robot.selection import SelectorConfig

    check_output_folder(args.out, f"{name}.md")
    settings = {
        field: getattr(args, option)
        for field, option in (
            ("n_starts", "starts"),
            ("budget_clock", "budget_clock"),
            ("planner_cost_s", "planner_cost"),
            ("max_opening", "max_opening"),
        )
        if hasattr(args, option)
    }
    return EpisodeRuns(
        scenario=scenario_arg(args, default_scenario),
        config=SelectorConfig(**settings),
        piles=args.piles,
        seed=args.seed,
        max_actions=args.max_actions,
        work_pool=work_pool(args),
        record=not args.no_record,
    )


def _cmd_fig4(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.core.paths import DIAGRAMS_DIR
    from rockgrasp_drake.experiments.clearing import run_fig4

    runs = _episode_runs(args, "fig4", DIAGRAMS_DIR / "regular_objects.yaml")
    with OutputLock(args.out, "--out"):
        return run_fig4(args.out, runs)


def _cmd_fig6(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.description.scenario import default_scenario_path
    from rockgrasp_drake.experiments.clearing import FIG6_SELECTORS, run_fig6

    _check_clock(args.budget_mode, args.budget_clock)
    runs = _episode_runs(args, "fig6", default_scenario_path())
    examples = examples_path(args.examples, args.max_opening)
    with OutputLock(args.out, "--out"):
        return run_fig6(
            args.out,
            examples,
            runs,
            budget_mode=args.budget_mode,
            selectors=tuple(args.selector or FIG6_SELECTORS),
        )


def _cmd_budget_sweep(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.description.scenario import default_scenario_path
    from rockgrasp_drake.experiments.clearing import SWEEP_SELECTORS, run_budget_sweep

    budgets = _sweep_budgets(args.budgets, args.budget_mode, args.budget_clock)
    runs = _episode_runs(args, "budget_sweep", default_scenario_path())
    examples = examples_path(args.examples, args.max_opening)
    with OutputLock(args.out, "--out"):
        return run_budget_sweep(
            args.out,
            examples,
            runs,
            budgets=budgets,
            selectors=tuple(args.selector or SWEEP_SELECTORS),
            budget_mode=args.budget_mode,
        )


def _check_clock(mode: str, clock: str) -> None:
    """``--budget-clock`` other than the wall's is for time budgets only."""
    if clock != "wall" and mode != "time":
        raise InputError(
            f"--budget-clock {clock}",
            "--budget-mode time with it (an evaluation budget counts no time)",
        )


def _sweep_budgets(given, mode: str, clock: str) -> tuple:
    """The sweep's budgets for ``mode``: counts for evals, seconds for time (an integer is a
    whole number of seconds there); refused, naming the option, when they do not fit it."""
    _check_clock(mode, clock)
    if given is None:
        return SWEEP_SECONDS if mode == "time" else SWEEP_EVALS
    if mode == "evals":
        times = [b for b in given if not isinstance(b, int)]
        if times:
            raise InputError(
                f"--budgets {times[0]:g} s", "evaluation counts, or --budget-mode time for seconds"
            )
        return tuple(given)
    too_long = [b for b in given if b > MAX_BUDGET_S]
    if too_long:
        raise InputError(f"--budgets {too_long[0]:g}", f"at most {MAX_BUDGET_S:g} seconds")
    return tuple(float(b) for b in given)
