"""``rockgrasp clear`` and ``rockgrasp scene``: the jobs on one pile, each writing a recording."""

from __future__ import annotations

import argparse
from pathlib import Path

from rockgrasp_drake.cli.inputs import check_writable_output, scenario_from_args
from rockgrasp_drake.cli.options import (
    add_json,
    add_max_actions,
    add_pile_arguments,
    add_selector_arguments,
)
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.paths import LOGS_DIR


def add_clear(sub) -> None:
    p = sub.add_parser(
        "clear",
        help="the main job: clear a pile with the two arms, closed loop, and record it",
        description="Drop and settle a pile, then perceive, choose a grasp within the budget, "
        "execute it in physics with the arm that reaches it, judge the outcome and repeat "
        "until the pile area is empty, --max-actions is reached or no candidate is left. "
        "Progress per action on stderr; the recording holds every perception, optimizer step, "
        "arm path and outcome.",
    )
    add_pile_arguments(p)
    add_selector_arguments(p)
    add_max_actions(p, 40, "action budget (40)")
    p.add_argument(
        "--rrd",
        type=Path,
        default=None,
        help="recording (default logs/<scenario>_clear_seed<seed>.rrd)",
    )
    add_json(p)
    p.set_defaults(func=_cmd_clear)


def _cmd_clear(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.api import run_episode

    scenario = scenario_from_args(args)
    rrd = args.rrd or LOGS_DIR / f"{scenario.name}_clear_seed{scenario.seed}.rrd"
    check_writable_output(rrd)
    if args.examples is not None and not args.examples.is_file():
        raise InputError(f"--examples {args.examples}", "an existing .npz written by collect")
    return run_episode(
        scenario,
        selector=args.selector,
        budget_s=args.budget,
        budget_evals=args.budget_evals,
        budget_clock=args.budget_clock,
        planner_cost=args.planner_cost,
        starts=args.starts,
        max_opening=args.max_opening,
        max_actions=args.max_actions,
        examples=args.examples,
        rrd=rrd,
    ).to_dict()


def add_scene(sub) -> None:
    p = sub.add_parser(
        "scene",
        help="settle a pile in the station, take one ToF frame, write a recording",
        description="Build the station from a scenario, drop the pile's objects and simulate "
        "until they are at rest, render one noisy SR4000 depth frame and write a Rerun "
        "recording (bodies, depth image, point cloud, camera).",
    )
    add_pile_arguments(p)
    p.add_argument(
        "--rrd",
        type=Path,
        default=None,
        help="recording to write (default logs/<scenario>_seed<seed>.rrd)",
    )
    add_json(p)
    p.set_defaults(func=_cmd_scene)


def _cmd_scene(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.api import run_scene

    scenario = scenario_from_args(args)
    rrd = args.rrd or LOGS_DIR / f"{scenario.name}_seed{scenario.seed}.rrd"
    check_writable_output(rrd)
    return run_scene(scenario, rrd=rrd).to_dict()
