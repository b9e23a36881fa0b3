"""The experiments of the planner and the detector, no physics: ``rockgrasp experiment table1``
(the k-NN against the planner, the paper's Table 1), ``fig5`` (anytime optimization, Figure 5)
and ``knn-params`` (the detector's cell size and k on held-out piles)."""

from __future__ import annotations

import argparse

from rockgrasp_drake.cli.inputs import (
    check_output_folder,
    detector,
    scenario_arg,
    work_pool,
)
from rockgrasp_drake.cli.options import (
    add_examples,
    add_grasps,
    add_json,
    add_out,
    add_piles,
    add_pool_options,
    add_scenario,
    add_seed,
    int_in,
)
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import OutputLock


def add_table1(which) -> None:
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
    add_pool_options(t1, "piles")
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
            work_pool=work_pool(args),
        )


def add_fig5(which) -> None:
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
    add_pool_options(f5, "piles")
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
            work_pool=work_pool(args),
        )


def add_knn_params(which) -> None:
    kp = which.add_parser(
        "knn-params",
        help="choose the collision-surface cell size and k on held-out piles",
        description="Recompute a collection's features on several grids (from its stored "
        "clouds) and score k by leave-one-pile-out: RMSE and rate of overlap of the top 5 %.",
    )
    add_examples(kp, help="a collection (.npz)", required=True)
    add_pool_options(kp, "cell sizes")
    add_out(kp)
    add_json(kp)
    kp.set_defaults(func=_cmd_knn_params)


def _cmd_knn_params(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.knn_params import run_knn_params

    if not args.examples.is_file():
        raise InputError(f"--examples {args.examples}", "an existing .npz written by collect")
    check_output_folder(args.out, "knn_params.md")
    with OutputLock(args.out, "--out"):
        return run_knn_params(args.examples, args.out, work_pool=work_pool(args))
