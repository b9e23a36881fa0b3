"""``rockgrasp experiment ...``: the paper's tables and figures, and the checks behind them.

Each experiment writes Markdown and CSV tables (the paper's numbers beside ours), PNG plots and a
recording into ``--out``, which is checked and locked before any work starts. The clearing
experiments (episodes on seeded piles) are in :mod:`rockgrasp_drake.cli.clearing`.
"""

from __future__ import annotations

import argparse
import functools
import time
from pathlib import Path

from rockgrasp_drake.cli.clearing import add_clearing_experiments
from rockgrasp_drake.cli.full_set import add_full_set
from rockgrasp_drake.cli.inputs import (
    check_output_folder,
    detector,
    examples_path,
    executor,
    load_scenario_arg,
    scenario_arg,
)
from rockgrasp_drake.cli.options import (
    Parser,
    add_examples,
    add_executor_options,
    add_grasps,
    add_json,
    add_max_opening,
    add_no_record,
    add_out,
    add_piles,
    add_scenario,
    add_seed,
    add_selectors_argument,
    add_starts_argument,
    budget_seconds,
    int_in,
    planner_cost,
)
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import OutputLock
from rockgrasp_drake.core.provenance import source_commit, write_run_record


def add_experiment(sub) -> None:
    p = sub.add_parser(
        "experiment",
        help="regenerate one of the paper's tables or figures",
        description="Each experiment writes Markdown and CSV tables (the paper's numbers "
        "beside ours), PNG plots and a recording into --out.",
    )
    which = p.add_subparsers(dest="experiment", required=True, parser_class=Parser)
    _add_table1(which)
    _add_fig5(which)
    _add_agreement(which)
    _add_decisions(which)
    _add_physics(which)
    add_clearing_experiments(which)
    _add_knn_params(which)
    for name, parser in which.choices.items():
        parser.set_defaults(func=_recorded(name, parser.get_default("func")))
    add_full_set(which)  # added last, not recorded itself: each of its parts writes its record


def _recorded(name: str, func):
    """Experiment ``name``'s command ``func``, writing its run record (``run.json``: settings,
    versions, machine, commit, :mod:`rockgrasp_drake.core.provenance`) into ``--out`` once it
    has finished, for ``rockgrasp report``."""

    @functools.wraps(func)
    def run(args: argparse.Namespace) -> dict:
        started, source = time.time(), source_commit()
        result = func(args)
        options = {
            k: v for k, v in vars(args).items() if k not in ("func", "command", "experiment")
        }
        write_run_record(
            args.out,
            f"rockgrasp experiment {name}",
            options,
            started=started,
            finished=time.time(),
            source=source,
        )
        return result

    return run


def _add_table1(which) -> None:
    t1 = which.add_parser(
        "table1",
        help="k-NN vs planner on unseen piles (Table 1, Figure 5b/c)",
        description="On piles never used for training: planner time for 2,000 grasps, k-NN "
        "time (features included), std of the planner's values, RMSE and the rate of overlap "
        "of the top 5 %; quality maps as PNG and in a recording.",
    )
    add_scenario(t1)
    add_piles(t1, 5, help="unseen piles (5)")
    add_grasps(t1, 2000, help="grasps per pile (2000)")
    add_seed(t1)
    add_examples(t1)
    t1.add_argument("--k", type=int_in(1, 1000), default=None, help="neighbours (default 10)")
    add_executor_options(t1, "piles")
    add_out(t1)
    add_json(t1)
    t1.set_defaults(func=_cmd_table1)


def _cmd_table1(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.table1 import run_table1

    check_output_folder(args.out, "table1.md")
    scenario = scenario_arg(args)
    knn = detector(args.examples, args.k)
    with OutputLock(args.out, "--out"):
        return run_table1(
            scenario,
            knn,
            args.out,
            piles=args.piles,
            grasps=args.grasps,
            seed=args.seed,
            executor=executor(args),
        )


def _add_fig5(which) -> None:
    f5 = which.add_parser(
        "fig5",
        help="anytime optimization: regret and entropy vs evaluations and time (Figure 5d-f)",
        description="For the k-NN's best starting points on unseen piles, the planner's value at "
        "every hand rotation, then Grid, Greedy ES, MC ES and Random run to completion: regret "
        "vs evaluations (5d), entropy of P_max vs evaluations (5e), regret vs time (5f).",
    )
    add_scenario(f5)
    add_piles(f5, 1, help="unseen piles (1)")
    f5.add_argument("--starts", type=int_in(1, 100), default=10, help="k-NN starting points (10)")
    f5.add_argument("--rotations", type=int_in(2, 1000), default=100, help="rotations m (100)")
    add_seed(f5)
    add_examples(f5)
    add_executor_options(f5, "piles")
    add_out(f5)
    add_json(f5)
    f5.set_defaults(func=_cmd_fig5)


def _cmd_fig5(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.fig5 import run_fig5

    check_output_folder(args.out, "fig5.md")
    scenario = scenario_arg(args)
    knn = detector(args.examples)
    with OutputLock(args.out, "--out"):
        return run_fig5(
            scenario,
            knn,
            args.out,
            piles=args.piles,
            starts=args.starts,
            rotations=args.rotations,
            seed=args.seed,
            executor=executor(args),
        )


def _add_agreement(which) -> None:
    from rockgrasp_drake.experiments.agreement import POOL

    ag = which.add_parser(
        "agreement",
        help="does the planner's quality predict the physics? grasp trials on settled piles",
        description="On each seeded pile, settled once: grasps stratified over the deciles of "
        f"planned quality (among {POOL} random ones), each executed in physics from the saved "
        "state and judged. ROC AUC of the planner's objectives and of the k-NN against "
        "physical success (bootstrap 95 % intervals), success per decile, outcome classes, "
        "a recording of one trial of each. Blocks of trials resume when rerun.",
    )
    add_scenario(ag)
    add_piles(ag, 5)
    ag.add_argument(
        "--trials",
        type=int_in(10, POOL, "trials are drawn from the pool"),
        default=200,
        help="trials per pile (200)",
    )
    add_seed(ag)
    add_max_opening(ag)
    ag.add_argument(
        "--deciles",
        type=int_in(1, 10),
        nargs="+",
        metavar="D",
        help="draw the trials only from these deciles of planned quality, 1 the lowest, 10 the "
        "top (default: all ten alike); --deciles 10: how often the grasps a selector would "
        "choose hold",
    )
    add_examples(ag)
    add_executor_options(ag, "blocks of trials")
    add_no_record(ag, "example")
    add_out(ag)
    add_json(ag)
    ag.set_defaults(func=_cmd_agreement)


def _cmd_agreement(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.agreement import run_agreement

    check_output_folder(args.out, "agreement.md")
    scenario = scenario_arg(args)
    knn = detector(examples_path(args.examples, args.max_opening))
    with OutputLock(args.out, "--out"):
        return run_agreement(
            scenario,
            knn,
            args.out,
            piles=args.piles,
            trials=args.trials,
            seed=args.seed,
            executor=executor(args),
            record=not args.no_record,
            max_opening=args.max_opening,
            deciles=None if args.deciles is None else tuple(args.deciles),
        )


def _add_decisions(which) -> None:
    from rockgrasp_drake.experiments.decisions import (
        BUDGETS,
        CURVE_BUDGETS_S,
        MAX_OBJECTS,
        METHODS,
        MODEL_BUDGETS_S,
        STATES,
    )

    de = which.add_parser(
        "decisions",
        help="every method and budget choosing from the same settled states, paired, in "
        "evaluations, in model seconds and against the planner's cost (decision trials)",
        description=f"Settled piles of 1 to {MAX_OBJECTS} rocks, each seen once: every method "
        "at every budget chooses from the same depth frame with the same random draws, and its "
        "grasp is executed in physics from the saved state. Three questions on the same "
        "states: the methods at --budgets planner evaluations (decisions.md), at --budgets-s "
        "seconds on the model clock at --planner-cost a call (decisions_model.md), and Greedy "
        "ES - Grid and MC ES - Greedy ES at "
        f"{' and '.join(f'{b:g} s' for b in CURVE_BUDGETS_S)} against --curve-costs "
        "(planner_cost.md). A plan, an optimizer's proposals or a grasp's outcome that two "
        "choices share is computed once. Success per method and budget (95 % Wilson), paired "
        "differences (bootstrap over states, McNemar's exact test), plots. States resume when "
        "rerun.",
    )
    add_scenario(de)
    de.add_argument(
        "--states",
        type=int_in(1, 100_000),
        default=STATES,
        help=f"settled states to decide on ({STATES})",
    )
    add_selectors_argument(de, "compare", ", ".join(METHODS))
    de.add_argument(
        "--budgets",
        nargs="+",
        default=None,
        metavar="N",
        help=f"evaluation budgets ({' '.join(map(str, BUDGETS))}), or none",
    )
    de.add_argument(
        "--budgets-s",
        nargs="+",
        default=None,
        metavar="S",
        help="budgets in model seconds such as 0.5 or 500ms "
        f"({' '.join(f'{b:g}' for b in MODEL_BUDGETS_S)}), or none",
    )
    de.add_argument(
        "--planner-cost",
        type=planner_cost,
        default="paper",
        metavar="S",
        help="what the model clock charges a planner call for --budgets-s: paper (0.1 s, the "
        "default), own (this planner's median) or a time such as 10ms",
    )
    de.add_argument(
        "--curve-costs",
        nargs="+",
        default=None,
        metavar="S",
        help="the planner costs of the curve: own 0.01 paper 1s (the default), or none",
    )
    add_starts_argument(de)
    add_seed(de)
    add_max_opening(de)
    de.add_argument(
        "--no-memo",
        action="store_true",
        help="plan and execute every choice afresh (the memo's check: the same results)",
    )
    de.add_argument(
        "--memo-dir",
        type=Path,
        default=None,
        metavar="DIR",
        help="where each state's proposals and grasp outcomes are kept (default OUT/memo): "
        "another run on the same states (other budgets, another cost) reuses them",
    )
    de.add_argument(
        "--episodes",
        type=Path,
        default=None,
        metavar="DIR",
        help="a Figure 6 folder: set each method and evaluation budget it ran beside its "
        "episodes' success per action (decisions_vs_episodes.md)",
    )
    add_examples(de)
    add_executor_options(de, "states")
    add_out(de)
    add_json(de)
    de.set_defaults(func=_cmd_decisions)


def _values(option: str, given: list[str] | None, default: tuple, parse) -> tuple:
    """A list option of the decision trials: its default, none (empty) or parsed values."""
    if given is None:
        return default
    if [g.lower() for g in given] == ["none"]:
        return ()
    values = []
    for text in given:
        try:
            values.append(parse(text))
        except argparse.ArgumentTypeError as err:
            raise InputError(f"{option} {text}", str(err)) from None
    return tuple(dict.fromkeys(values))


def _cmd_decisions(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.decisions import (
        BUDGETS,
        CURVE_COSTS,
        METHODS,
        MODEL_BUDGETS_S,
        Questions,
        run_decisions,
    )
    from rockgrasp_drake.selection import MAX_BUDGET_EVALS, SelectorConfig

    check_output_folder(args.out, "decisions.md")
    scenario = scenario_arg(args)
    questions = Questions(
        methods=tuple(args.selector or METHODS),
        budgets=_values("--budgets", args.budgets, BUDGETS, int_in(1, MAX_BUDGET_EVALS)),
        budgets_s=_values("--budgets-s", args.budgets_s, MODEL_BUDGETS_S, budget_seconds),
        planner_cost_s=args.planner_cost,
        curve_costs=_values("--curve-costs", args.curve_costs, CURVE_COSTS, planner_cost),
    )
    config = SelectorConfig(
        budget_s=None, budget_evals=1, n_starts=args.starts, max_opening=args.max_opening
    )
    knn = detector(examples_path(args.examples, args.max_opening))
    with OutputLock(args.out, "--out"):
        result = run_decisions(
            scenario,
            knn,
            args.out,
            questions=questions,
            states=args.states,
            config=config,
            seed=args.seed,
            memo=not args.no_memo,
            memo_dir=args.memo_dir,
            episodes=args.episodes,
            executor=executor(args),
        )
    if args.json:
        return result
    return {k: v for k, v in result.items() if k in ("cost", "out")}


def _time_step_ms(text: str) -> str:
    """``--time-steps``: a candidate time step in ms, in the range a scenario accepts."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of milliseconds") from None
    if not 0.1 <= value <= 20.0:
        raise argparse.ArgumentTypeError(f"{text!r}; expected a time step in [0.1, 20] ms")
    return f"{value:g} ms"


def _add_physics(which) -> None:
    ph = which.add_parser(
        "physics",
        help="is a faster physics the same? the same grasps under the reference and candidates",
        description="On each seeded pile, settled once under the reference physics (SAP, 2 ms): "
        "grasps stratified over the planner's quality, each executed from that same state "
        "under the reference and under each candidate (the scenario's own physics, or its "
        "time step replaced by --time-steps). Per candidate: outcome agreement with the "
        "reference (Wilson 95 %), both success rates, the median wall time of a trial beside "
        "the reference's. Blocks of trials resume when rerun.",
    )
    add_scenario(
        ph,
        help="scenario YAML whose physics is the candidate (default diagrams/rock_pile.yaml)",
        physics=False,
    )
    add_piles(ph, 5)
    ph.add_argument("--trials", type=int_in(10, 1000), default=40, help="trials per pile (40)")
    ph.add_argument(
        "--time-steps",
        type=_time_step_ms,
        nargs="+",
        metavar="MS",
        default=None,
        help="candidates: the scenario with its time step set to each of these [ms] (default: "
        "the scenario's own physics)",
    )
    ph.add_argument(
        "--candidates",
        type=Path,
        nargs="+",
        metavar="FILE",
        default=None,
        help="more candidates: the physics of these scenario files (plant_config, "
        "pile.collision_vertices, pile.wake_gap) on the same piles",
    )
    ph.add_argument(
        "--floor",
        action="store_true",
        help="also the reference itself with its step 5 %% longer: how often grasps on the "
        "edge of holding turn out otherwise under a change that is no other physics, the "
        "floor of every candidate's agreement",
    )
    add_seed(ph)
    add_examples(ph)
    add_executor_options(ph, "blocks of trials")
    add_out(ph)
    add_json(ph)
    ph.set_defaults(func=_cmd_physics)


def _cmd_physics(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.physics import SCENARIO, floor_candidate, run_physics

    check_output_folder(args.out, "physics.md")
    scenario = scenario_arg(args)
    for path in args.candidates or ():
        load_scenario_arg(path)  # refuse a bad file now, not in a worker
    candidates = [*(args.time_steps or ()), *(str(p.resolve()) for p in args.candidates or ())]
    candidates = [*(candidates or (SCENARIO,)), *((floor_candidate(),) if args.floor else ())]
    knn = detector(examples_path(args.examples))
    with OutputLock(args.out, "--out"):
        return run_physics(
            scenario,
            knn,
            args.out,
            candidates=tuple(candidates),
            piles=args.piles,
            trials=args.trials,
            seed=args.seed,
            executor=executor(args),
        )


def _add_knn_params(which) -> None:
    kp = which.add_parser(
        "knn-params",
        help="choose the collision-surface cell size and k on held-out piles",
        description="Recompute a collection's features on several grids (from its stored "
        "clouds) and score k by leave-one-pile-out: RMSE and rate of overlap of the top 5 %.",
    )
    add_examples(kp, help="a collection (.npz)", required=True)
    add_executor_options(kp, "cell sizes")
    add_out(kp)
    add_json(kp)
    kp.set_defaults(func=_cmd_knn_params)


def _cmd_knn_params(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.knn_params import run_knn_params

    if not args.examples.is_file():
        raise InputError(f"--examples {args.examples}", "an existing .npz written by collect")
    check_output_folder(args.out, "knn_params.md")
    with OutputLock(args.out, "--out"):
        return run_knn_params(args.examples, args.out, executor=executor(args))
