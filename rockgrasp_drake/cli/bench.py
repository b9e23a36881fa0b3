"""``rockgrasp bench ...``: the speed of a component, its reference measured in the same run
(the benchmarks are in :mod:`rockgrasp_drake.benchmarks`)."""

from __future__ import annotations

import argparse
import json

from rockgrasp_drake.cli.inputs import check_output_folder, detector, scenario_arg
from rockgrasp_drake.cli.options import (
    add_examples,
    add_grasps,
    add_json,
    add_out,
    add_scenario,
    add_seed,
    int_in,
)
from rockgrasp_drake.core.outputs import OutputLock, atomic_write_text

BENCHMARKS = (
    "all", "planner", "knn", "knn-scaled", "optimizer", "episode", "robot", "driver", "trial",
    "executors",
)  # fmt: skip


def add_bench(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="measure the speed of a component (medians, with its reference beside it)",
        description="Benchmarks on fixed seeds; with --json the last stdout line is the JSON.",
    )
    p.add_argument(
        "which",
        choices=list(BENCHMARKS),
        help="what to measure (all: every benchmark, also written as Markdown with --out)",
    )
    add_out(p, "all: write bench.json and bench.md here", required=False)
    add_grasps(p, None, help="grasps (planner: 200, knn: 2000)")
    add_examples(p, help="knn: examples .npz (default: the built-in set)")
    add_seed(p, help="pile seed (0)")
    add_scenario(
        p,
        help="scenario YAML (default diagrams/rock_pile.yaml); episode: its physics beside the "
        "reference physics",
        physics=False,
    )
    p.add_argument(
        "--repeats",
        type=int_in(1, 20),
        default=3,
        help="episode: runs of each physics, in turn; medians are reported (3)",
    )
    add_json(p)
    p.set_defaults(func=_cmd_bench)


def _cmd_bench(args: argparse.Namespace) -> dict:
    if args.which == "optimizer":  # pure numerics: no scenario, no Drake
        from rockgrasp_drake.benchmarks.optimizer import bench_optimizer

        return bench_optimizer(seed=args.seed)
    scenario = scenario_arg(args)
    if args.which == "all":
        return _bench_all(args, scenario)
    if args.which == "episode":
        from rockgrasp_drake.benchmarks.episode import bench_episode

        return bench_episode(
            scenario, detector(args.examples), seed=args.seed, repeats=args.repeats
        )
    if args.which == "robot":
        from rockgrasp_drake.benchmarks.robot import bench_robot

        return bench_robot(scenario, seed=args.seed)
    if args.which == "driver":
        from rockgrasp_drake.benchmarks.driver import bench_driver

        return bench_driver(scenario, detector(args.examples), seed=args.seed)
    if args.which == "trial":
        from rockgrasp_drake.benchmarks.trial_start import bench_trial_start

        return bench_trial_start(scenario, detector(args.examples), seed=args.seed)
    if args.which == "executors":
        from rockgrasp_drake.benchmarks.pools import bench_executors

        return bench_executors(scenario, grasps=args.grasps or 200, seed=args.seed)
    if args.which == "planner":
        from rockgrasp_drake.benchmarks.planner import bench_planner

        return bench_planner(scenario, grasps=args.grasps or 200, seed=args.seed)
    from rockgrasp_drake.benchmarks.knn import bench_knn, bench_knn_scaled

    run = bench_knn_scaled if args.which == "knn-scaled" else bench_knn
    return run(scenario, detector(args.examples), grasps=args.grasps or 2000, seed=args.seed)


def _bench_all(args: argparse.Namespace, scenario) -> dict:
    """``bench all``: every benchmark; with ``--out``, also written as bench.json and bench.md."""
    from rockgrasp_drake.benchmarks.summary import bench_all, markdown_summary

    if args.out is None:
        return bench_all(scenario, detector(args.examples), seed=args.seed)
    check_output_folder(args.out, "bench.json", "bench.md")
    knn = detector(args.examples)
    with OutputLock(args.out, "--out"):
        result = bench_all(scenario, knn, seed=args.seed)
        atomic_write_text(args.out / "bench.json", json.dumps(result, indent=1))
        atomic_write_text(args.out / "bench.md", markdown_summary(result))
    return result
