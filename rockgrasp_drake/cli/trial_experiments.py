"""The experiments of grasp trials, each grasp executed in physics from a saved settled pile:
``rockgrasp experiment agreement`` (does the planner's quality predict the physics?),
``decisions`` (every method and budget on the same states) and ``physics`` (is a faster physics
the same?)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rockgrasp_drake.cli.inputs import (
    check_output_folder,
    detector,
    examples_path,
    load_scenario_arg,
    scenario_arg,
    work_pool,
)
from rockgrasp_drake.cli.options import (
    add_examples,
    add_json,
    add_max_opening,
    add_no_record,
    add_out,
    add_piles,
    add_pool_options,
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


def add_agreement(which) -> None:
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
    add_pool_options(ag, "blocks of trials")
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
            work_pool=work_pool(args),
            record=not args.no_record,
            max_opening=args.max_opening,
            deciles=None if args.deciles is None else tuple(args.deciles),
        )


def add_decisions(which) -> None:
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
    de.add_argument(
        "--states-from",
        type=Path,
        default=None,
        metavar="DIR",
        help="a Figure 6 folder: decide on a seeded sample of the states its episodes faced "
        "before each action (each with its episode's scenario), not on fresh drops",
    )
    de.add_argument(
        "--trial-start",
        choices=["home", "pregrasp"],
        default="home",
        help="where each execution's arm starts: home (as in an episode, the default) or the "
        "pre-grasp pose (the transit skipped; bench trial compares the two)",
    )
    add_examples(de)
    add_pool_options(de, "states")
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
    from rockgrasp_drake.robot.selection import MAX_BUDGET_EVALS, SelectorConfig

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
            states_from=args.states_from,
            trial_start=args.trial_start,
            work_pool=work_pool(args),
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


def add_physics(which) -> None:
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
    add_pool_options(ph, "blocks of trials")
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
            work_pool=work_pool(args),
        )
