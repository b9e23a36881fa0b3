"""``rockgrasp collect``: labelled grasp examples for the k-NN detector [paper, *Learning the
grasp quality*]."""

from __future__ import annotations

import argparse

from rockgrasp_drake.cli.inputs import scenario_arg, work_pool
from rockgrasp_drake.cli.options import (
    add_grasps,
    add_json,
    add_max_opening,
    add_out,
    add_piles,
    add_pool_options,
    add_scenario,
    add_seed,
)


def add_collect(sub) -> None:
    p = sub.add_parser(
        "collect",
        help="collect labelled grasp examples for the k-NN detector",
        description="Settle random piles of natural and man-made objects, sample random grasps "
        "on each noisy ToF cloud, label them with the planner (opening optimised) and write "
        "features, labels, grasps and pile ids to one .npz. Resumes an interrupted run.",
    )
    add_scenario(p, help="scenario YAML (station, camera)")
    add_piles(p, 16, help="number of piles (16)")
    add_grasps(p, 2000, help="grasps per pile (2000)")
    add_seed(p)
    add_out(p, "the .npz to write")
    add_pool_options(p, "piles")
    add_max_opening(p, examples=False)
    add_json(p)
    p.set_defaults(func=_cmd_collect)


def _cmd_collect(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.jobs.collect import check_collect_outputs, collect

    check_collect_outputs(args.out)
    return collect(
        scenario_arg(args),
        args.out,
        piles=args.piles,
        grasps=args.grasps,
        seed=args.seed,
        work_pool=work_pool(args),
        max_opening=args.max_opening,
    )
