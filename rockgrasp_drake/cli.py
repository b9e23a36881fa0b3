"""The command line: ``rockgrasp <command> --help`` for each.

Every command refuses bad input with exit code 2 and one line on stderr that names the input and
what was expected; with ``--json`` the last line of stdout is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import traceback
from collections.abc import Callable
from pathlib import Path

from rockgrasp_drake import snapshot
from rockgrasp_drake.core.errors import IncompleteWorkError, InputError, Interrupted, one_line
from rockgrasp_drake.core.outputs import OutputLock, atomic_write_text, check_output
from rockgrasp_drake.core.paths import LOGS_DIR
from rockgrasp_drake.description.scenario import MAX_PILE_OBJECTS, MAX_SEED
from rockgrasp_drake.selection import MAX_BUDGET_EVALS, MAX_BUDGET_S


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line naming the argument (exit code 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"{self.prog}: {one_line(message)} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def _int_in(low: int, high: int, why: str = "") -> Callable[[str], int]:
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


_seed = _int_in(0, MAX_SEED)
_workers = _int_in(1, 64)
_piles = _int_in(1, 1000)
_grasps = _int_in(1, 20_000, "the planner labels each: 20,000 take about a minute")
_max_actions = _int_in(1, 1000)


def check_writable_output(path: Path, what: str = "--rrd") -> Path:
    """Fail early (before a long job) when ``path`` may not be written; nothing is created
    (the policy of :func:`rockgrasp_drake.core.outputs.check_output`)."""
    return check_output(path, what)


def check_output_folder(folder: Path, *names: str) -> Path:
    """Fail early when ``--out`` folder, or one of the files ``names`` a job writes into it,
    may not be written; nothing is created."""
    check_output(folder, "--out", directory=True)
    for name in names:
        check_output(folder / name, "--out")
    return folder


def _add_scene(sub) -> None:
    p = sub.add_parser(
        "scene",
        help="settle a pile in the station, take one ToF frame, write a recording",
        description="Build the station from a scenario, drop the pile's objects and simulate "
        "until they are at rest, render one noisy SR4000 depth frame and write a Rerun "
        "recording (bodies, depth image, point cloud, camera).",
    )
    _add_pile_arguments(p)
    p.add_argument(
        "--rrd",
        type=Path,
        default=None,
        help="recording to write (default logs/<scenario>_seed<seed>.rrd)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object of results as the last line of stdout",
    )
    p.set_defaults(func=_cmd_scene)


def _scenario_from_args(args: argparse.Namespace):
    """The scenario of ``--scenario``, with ``--seed``, ``--objects``, ``--object-scale`` and
    ``--count`` applied (:func:`rockgrasp_drake.api.scenario_with`), the flags checked here so
    that a refusal names them."""
    from rockgrasp_drake.api import scenario_with
    from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario

    scenario = load_scenario(args.scenario or default_scenario_path())
    if args.objects is not None and not args.objects.is_dir():
        raise InputError(
            f"--objects {args.objects}", "an existing folder of mesh or URDF/SDF files"
        )
    if args.count is not None and args.objects is not None:
        raise InputError("--count", "no --count with --objects (the folder sets the count)")
    if args.object_scale is not None and args.objects is None and scenario.pile.kind != "meshes":
        raise InputError("--object-scale", "--objects DIR or a scenario of kind meshes")
    return scenario_with(
        scenario,
        seed=args.seed,
        objects=args.objects,
        object_scale=args.object_scale,
        count=args.count,
    )


def _cmd_scene(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.api import run_scene

    scenario = _scenario_from_args(args)
    rrd = args.rrd or LOGS_DIR / f"{scenario.name}_seed{scenario.seed}.rrd"
    check_writable_output(rrd)
    return run_scene(scenario, rrd=rrd).to_dict()


def _budget_seconds(text: str) -> float:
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


def _add_pile_arguments(p) -> None:
    p.add_argument(
        "--scenario",
        type=Path,
        default=None,
        help="scenario YAML (default diagrams/rock_pile.yaml)",
    )
    p.add_argument(
        "--seed",
        type=_seed,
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
        type=_int_in(1, MAX_PILE_OBJECTS, "the tray holds about a dozen; settling grows with it"),
        default=None,
        help="number of generated objects (default: the scenario's)",
    )


def _object_scale(text: str) -> float:
    from rockgrasp_drake.station.mesh_import import parse_scale

    try:
        return parse_scale(text)
    except InputError as err:
        raise argparse.ArgumentTypeError(err.expected) from None


def _selector_spec(text: str) -> str:
    """A selector name, checked now (its module imported) so a bad one costs no episode."""
    from rockgrasp_drake.selectors import selector_class

    try:
        selector_class(text)
    except InputError as err:
        raise argparse.ArgumentTypeError(f"{text!r}: {err.expected}") from None
    return text


_SELECTOR_HELP = (
    "ges (Greedy Entropy Search), mces, grid, random, knn, facets (the planner on every facet, "
    "no learning, no budget), an installed rockgrasp.selectors entry point, "
    "package.module:Class or path/to/file.py:Class (a rockgrasp_drake.selectors.Selector; "
    "examples/my_selector.py is one)"
)


def _add_selector_arguments(p) -> None:
    p.add_argument(
        "--selector",
        type=_selector_spec,
        default="ges",
        metavar="SELECTOR",
        help=f"how a grasp is chosen: {_SELECTOR_HELP}",
    )
    budget = p.add_mutually_exclusive_group()
    budget.add_argument(
        "--budget",
        type=_budget_seconds,
        default=None,
        metavar="TIME",
        help="wall-clock budget per choice, e.g. 1s (the paper's 1 s / 5 s); machine-dependent",
    )
    budget.add_argument(
        "--budget-evals",
        type=_int_in(1, MAX_BUDGET_EVALS),
        default=None,
        metavar="N",
        help="planner evaluations per choice (default 8, the paper's 1 s regime; deterministic)",
    )
    _add_starts_argument(p)
    p.add_argument(
        "--examples",
        type=Path,
        default=None,
        help="k-NN examples .npz (default: the built-in set, built on first use)",
    )


def _add_starts_argument(p) -> None:
    from rockgrasp_drake.selection import DEFAULT_STARTS, MAX_CANDIDATES

    p.add_argument(
        "--starts",
        type=_int_in(
            1,
            MAX_CANDIDATES // 100,
            f"100 rotations each, at most {MAX_CANDIDATES} candidates for the GP",
        ),
        default=DEFAULT_STARTS,
        metavar="N",
        help=f"the k-NN's N best grasps, 100 rotations each, are the optimizer's candidates "
        f"({DEFAULT_STARTS}, the paper's ten best points; 1: rotations of the best alone)",
    )


def _add_clear(sub) -> None:
    p = sub.add_parser(
        "clear",
        help="the main job: clear a pile with the two arms, closed loop, and record it",
        description="Drop and settle a pile, then perceive, choose a grasp within the budget, "
        "execute it in physics with the arm that reaches it, judge the outcome and repeat "
        "until the pile area is empty, --max-actions is reached or no candidate is left. "
        "Progress per action on stderr; the recording holds every perception, optimizer step, "
        "arm path and outcome.",
    )
    _add_pile_arguments(p)
    _add_selector_arguments(p)
    p.add_argument("--max-actions", type=_max_actions, default=40, help="action budget (40)")
    p.add_argument(
        "--rrd",
        type=Path,
        default=None,
        help="recording (default logs/<scenario>_clear_seed<seed>.rrd)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object of results as the last line of stdout",
    )
    p.set_defaults(func=_cmd_clear)


def _cmd_clear(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.api import run_episode

    scenario = _scenario_from_args(args)
    rrd = args.rrd or LOGS_DIR / f"{scenario.name}_clear_seed{scenario.seed}.rrd"
    check_writable_output(rrd)
    if args.examples is not None and not args.examples.is_file():
        raise InputError(f"--examples {args.examples}", "an existing .npz written by collect")
    return run_episode(
        scenario,
        selector=args.selector,
        budget_s=args.budget,
        budget_evals=args.budget_evals,
        starts=args.starts,
        max_actions=args.max_actions,
        examples=args.examples,
        rrd=rrd,
    ).to_dict()


def _add_diagram(sub) -> None:
    p = sub.add_parser(
        "diagram",
        help="write the episode diagram's wiring (Graphviz source, SVG and PNG)",
        description="Build the clearing-episode Diagram (station, GraspSelector, "
        "GraspExecutor, logger) and write its GetGraphvizString() to DIR/episode.dot and its "
        "pictures DIR/episode.svg and DIR/episode.png (drawn by the graphviz-pure package; no "
        "system Graphviz needed).",
    )
    p.add_argument(
        "--scenario",
        type=Path,
        default=None,
        help="scenario YAML (default diagrams/rock_pile.yaml)",
    )
    p.add_argument("--out", type=Path, default=Path("diagrams"), help="output folder (diagrams/)")
    p.add_argument("--json", action="store_true", help="print one JSON object of results")
    p.set_defaults(func=_cmd_diagram)


def _cmd_diagram(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.episode import write_diagram

    check_output_folder(args.out, "episode.dot", "episode.svg")
    scenario = _load_scenario_arg(args.scenario)
    with OutputLock(args.out, "--out"):
        return write_diagram(scenario, args.out)


def _add_view(sub) -> None:
    p = sub.add_parser(
        "view",
        help="open the Rerun viewer on a recording",
        description="Open a recording in the Rerun viewer (the native viewer needs a display; "
        "--web serves the web viewer instead).",
    )
    p.add_argument("path", type=Path, help="a .rrd recording")
    p.add_argument("--web", action="store_true", help="serve the web viewer instead")
    p.set_defaults(func=_cmd_view)


def _cmd_view(args: argparse.Namespace) -> None:
    from rockgrasp_drake.core.recording import check_recording

    check_recording(args.path)  # refused here, not inside the viewer
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    command = [rerun] if rerun else [sys.executable, "-m", "rerun"]
    if args.web:
        command.append("--web-viewer")
    env = dict(os.environ)
    env.setdefault("RERUN_ANALYTICS", "0")
    raise SystemExit(subprocess.call([*command, str(args.path)], env=env))


def _load_scenario_arg(path: Path | None):
    from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario

    return load_scenario(path or default_scenario_path())


def _add_collect(sub) -> None:
    p = sub.add_parser(
        "collect",
        help="collect labelled grasp examples for the k-NN detector",
        description="Settle random piles of natural and man-made objects, sample random grasps "
        "on each noisy ToF cloud, label them with the planner (opening optimised) and write "
        "features, labels, grasps and pile ids to one .npz. Resumes an interrupted run.",
    )
    p.add_argument("--scenario", type=Path, default=None, help="scenario YAML (station, camera)")
    p.add_argument("--piles", type=_piles, default=16, help="number of piles (16)")
    p.add_argument("--grasps", type=_grasps, default=2000, help="grasps per pile (2000)")
    p.add_argument("--seed", type=_seed, default=0, help="base seed (0)")
    p.add_argument("--out", type=Path, required=True, help="the .npz to write")
    _add_executor_options(p, "piles")
    p.add_argument("--json", action="store_true", help="print one JSON object of results")
    p.set_defaults(func=_cmd_collect)


def _cmd_collect(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.collect import check_collect_outputs, collect

    check_collect_outputs(args.out)
    return collect(
        _load_scenario_arg(args.scenario),
        args.out,
        piles=args.piles,
        grasps=args.grasps,
        seed=args.seed,
        executor=_executor(args),
    )


def _add_experiment(sub) -> None:
    p = sub.add_parser(
        "experiment",
        help="regenerate one of the paper's tables or figures",
        description="Each experiment writes Markdown and CSV tables (the paper's numbers "
        "beside ours), PNG plots and a recording into --out.",
    )
    which = p.add_subparsers(dest="experiment", required=True, parser_class=_Parser)
    t1 = which.add_parser(
        "table1",
        help="k-NN vs planner on unseen piles (Table 1, Figure 5b/c)",
        description="On piles never used for training: planner time for 2,000 grasps, k-NN "
        "time (features included), std of the planner's values, RMSE and the rate of overlap "
        "of the top 5 %; quality maps as PNG and in a recording.",
    )
    t1.add_argument("--scenario", type=Path, default=None, help="scenario YAML (rock pile)")
    t1.add_argument("--piles", type=_piles, default=5, help="unseen piles (5)")
    t1.add_argument("--grasps", type=_grasps, default=2000, help="grasps per pile (2000)")
    t1.add_argument("--seed", type=_seed, default=0, help="base seed (0)")
    t1.add_argument(
        "--examples",
        type=Path,
        default=None,
        help="k-NN examples .npz (default: the built-in set, built on first use)",
    )
    t1.add_argument("--k", type=_int_in(1, 1000), default=None, help="neighbours (default 10)")
    _add_executor_options(t1, "piles")
    t1.add_argument("--out", type=Path, required=True, help="output folder")
    t1.add_argument("--json", action="store_true", help="print one JSON object of results")
    t1.set_defaults(func=_cmd_table1)
    _add_fig5(which)
    _add_agreement(which)
    _add_clearing_experiments(which)
    kp = which.add_parser(
        "knn-params",
        help="choose the collision-surface cell size and k on held-out piles",
        description="Recompute a collection's features on several grids (from its stored "
        "clouds) and score k by leave-one-pile-out: RMSE and rate of overlap of the top 5 %.",
    )
    kp.add_argument("--examples", type=Path, required=True, help="a collection (.npz)")
    _add_executor_options(kp, "cell sizes")
    kp.add_argument("--out", type=Path, required=True, help="output folder")
    kp.add_argument("--json", action="store_true", help="print one JSON object of results")
    kp.set_defaults(func=_cmd_knn_params)


def _add_executor_options(p, what: str) -> None:
    p.add_argument("--workers", type=_workers, default=1, help=f"{what} run in parallel (1)")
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


def _executor(args: argparse.Namespace):
    from rockgrasp_drake.core.executors import make_executor

    return make_executor(args.executor, workers=args.workers, address=args.address)


def _add_episode_options(p, piles: int, max_actions: int, examples: bool = True) -> None:
    p.add_argument("--scenario", type=Path, default=None, help="scenario YAML")
    p.add_argument("--piles", type=_piles, default=piles, help=f"piles ({piles})")
    p.add_argument("--seed", type=_seed, default=0, help="base seed (0)")
    p.add_argument(
        "--max-actions",
        type=_max_actions,
        default=max_actions,
        help=f"actions per episode at most ({max_actions})",
    )
    _add_executor_options(p, "episodes")
    if examples:
        p.add_argument(
            "--examples",
            type=Path,
            default=None,
            help="k-NN examples .npz (default: the built-in set)",
        )
    p.add_argument("--no-record", action="store_true", help="write no episode recordings")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--json", action="store_true", help="print one JSON object of results")


def _add_clearing_experiments(which) -> None:
    f4 = which.add_parser(
        "fig4",
        help="the planner alone on facet grasps, piles of regular objects (Figure 4)",
        description="Clear piles of 10 regular objects with the geometric planner on facet "
        "grasps (no learning): objects, actions, failures and success per pile and in total, "
        "the paper's beside. Episodes resume when rerun.",
    )
    _add_episode_options(f4, piles=5, max_actions=20, examples=False)
    f4.set_defaults(func=_cmd_fig4)
    f6 = which.add_parser(
        "fig6",
        help="rock clearing, Grid vs Greedy ES, short and long budgets (Figure 6)",
        description="Clear rock piles with Grid search and Greedy ES under a short and a long "
        "budget: success mean +- std over piles, the paper's beside, a bar plot. Budgets "
        "as matched planner evaluations (8 / 40, default) or the paper's 1 s / 5 s.",
    )
    _add_episode_options(f6, piles=5, max_actions=40)
    _add_starts_argument(f6)
    f6.add_argument(
        "--selector",
        type=_selector_spec,
        action="append",
        default=None,
        metavar="SELECTOR",
        help=f"a method to compare, repeatable (default: grid and ges): {_SELECTOR_HELP}",
    )
    f6.add_argument(
        "--budget-mode",
        choices=["evals", "time"],
        default="evals",
        help="evals: 8 / 40 planner evaluations (deterministic); time: 1 s / 5 s",
    )
    f6.set_defaults(func=_cmd_fig6)
    sweep = which.add_parser(
        "budget-sweep",
        help="success rate vs evaluation budget for every selector, with 95%% intervals",
        description="Episodes on seeded rock piles for ges, grid, mces, random (each at every "
        "--budgets value) and knn: success rate over the first --max-actions actions, 95 % "
        "Wilson intervals, a plot.",
    )
    _add_episode_options(sweep, piles=2, max_actions=8)
    _add_starts_argument(sweep)
    sweep.add_argument(
        "--selector",
        type=_selector_spec,
        action="append",
        default=None,
        metavar="SELECTOR",
        help="a method to sweep, repeatable (default: ges, grid, mces, random, knn): "
        + _SELECTOR_HELP,
    )
    sweep.add_argument(
        "--budgets",
        type=_int_in(1, MAX_BUDGET_EVALS),
        nargs="+",
        default=[2, 8, 32],
        help="evaluation budgets (2 8 32)",
    )
    sweep.set_defaults(func=_cmd_budget_sweep)


def _examples_path(examples: Path | None) -> Path:
    from rockgrasp_drake.default_examples import ensure_default_examples

    path = examples or ensure_default_examples()
    _detector(path, None)  # a bad set is refused now, not in every worker
    return path


def _episode_experiment(args: argparse.Namespace, name: str, default_scenario: Path) -> dict:
    """The options every clearing experiment shares, checked before any episode starts."""
    check_output_folder(args.out, f"{name}.md")
    scenario = args.scenario or default_scenario
    _load_scenario_arg(scenario)  # refuse a bad file now, not in a worker
    return {
        "scenario_path": scenario,
        "piles": args.piles,
        "seed": args.seed,
        "max_actions": args.max_actions,
        "executor": _executor(args),
        "record": not args.no_record,
    }


def _cmd_fig4(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.core.paths import DIAGRAMS_DIR
    from rockgrasp_drake.experiments.clearing import run_fig4

    common = _episode_experiment(args, "fig4", DIAGRAMS_DIR / "regular_objects.yaml")
    with OutputLock(args.out, "--out"):
        return run_fig4(args.out, **common)


def _cmd_fig6(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.description.scenario import default_scenario_path
    from rockgrasp_drake.experiments.clearing import FIG6_SELECTORS, run_fig6

    common = _episode_experiment(args, "fig6", default_scenario_path())
    examples = _examples_path(args.examples)
    with OutputLock(args.out, "--out"):
        return run_fig6(
            args.out,
            examples,
            budget_mode=args.budget_mode,
            starts=args.starts,
            selectors=tuple(args.selector or FIG6_SELECTORS),
            **common,
        )


def _cmd_budget_sweep(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.description.scenario import default_scenario_path
    from rockgrasp_drake.experiments.clearing import SWEEP_SELECTORS, run_budget_sweep

    common = _episode_experiment(args, "budget_sweep", default_scenario_path())
    examples = _examples_path(args.examples)
    with OutputLock(args.out, "--out"):
        return run_budget_sweep(
            args.out,
            examples,
            budgets=tuple(args.budgets),
            starts=args.starts,
            selectors=tuple(args.selector or SWEEP_SELECTORS),
            **common,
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
    ag.add_argument("--scenario", type=Path, default=None, help="scenario YAML (rock pile)")
    ag.add_argument("--piles", type=_piles, default=5, help="piles (5)")
    ag.add_argument(
        "--trials",
        type=_int_in(10, POOL, "trials are drawn from the pool"),
        default=200,
        help="trials per pile (200)",
    )
    ag.add_argument("--seed", type=_seed, default=0, help="base seed (0)")
    ag.add_argument(
        "--examples",
        type=Path,
        default=None,
        help="k-NN examples .npz (default: the built-in set)",
    )
    _add_executor_options(ag, "blocks of trials")
    ag.add_argument("--no-record", action="store_true", help="write no example recordings")
    ag.add_argument("--out", type=Path, required=True, help="output folder")
    ag.add_argument("--json", action="store_true", help="print one JSON object of results")
    ag.set_defaults(func=_cmd_agreement)


def _cmd_agreement(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.agreement import run_agreement

    check_output_folder(args.out, "agreement.md")
    scenario = _load_scenario_arg(args.scenario)
    detector = _detector(_examples_path(args.examples), None)
    with OutputLock(args.out, "--out"):
        return run_agreement(
            scenario,
            detector,
            args.out,
            piles=args.piles,
            trials=args.trials,
            seed=args.seed,
            executor=_executor(args),
            record=not args.no_record,
        )


def _add_fig5(which) -> None:
    f5 = which.add_parser(
        "fig5",
        help="anytime optimization: regret and entropy vs evaluations and time (Figure 5d-f)",
        description="For the k-NN's best starting points on unseen piles, the planner's value at "
        "every hand rotation, then Grid, Greedy ES, MC ES and Random run to completion: regret "
        "vs evaluations (5d), entropy of P_max vs evaluations (5e), regret vs time (5f).",
    )
    f5.add_argument("--scenario", type=Path, default=None, help="scenario YAML (rock pile)")
    f5.add_argument("--piles", type=_piles, default=1, help="unseen piles (1)")
    f5.add_argument("--starts", type=_int_in(1, 100), default=10, help="k-NN starting points (10)")
    f5.add_argument("--rotations", type=_int_in(2, 1000), default=100, help="rotations m (100)")
    f5.add_argument("--seed", type=_seed, default=0, help="base seed (0)")
    f5.add_argument(
        "--examples", type=Path, default=None, help="k-NN examples .npz (default: the built-in set)"
    )
    _add_executor_options(f5, "piles")
    f5.add_argument("--out", type=Path, required=True, help="output folder")
    f5.add_argument("--json", action="store_true", help="print one JSON object of results")
    f5.set_defaults(func=_cmd_fig5)


def _cmd_fig5(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.fig5 import run_fig5

    check_output_folder(args.out, "fig5.md")
    scenario = _load_scenario_arg(args.scenario)
    detector = _detector(args.examples, None)
    with OutputLock(args.out, "--out"):
        return run_fig5(
            scenario,
            detector,
            args.out,
            piles=args.piles,
            starts=args.starts,
            rotations=args.rotations,
            seed=args.seed,
            executor=_executor(args),
        )


def _cmd_knn_params(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.knn_params import run_knn_params

    if not args.examples.is_file():
        raise InputError(f"--examples {args.examples}", "an existing .npz written by collect")
    check_output_folder(args.out, "knn_params.md")
    with OutputLock(args.out, "--out"):
        return run_knn_params(args.examples, args.out, executor=_executor(args))


def _detector(examples: Path | None, k: int | None):
    from rockgrasp_drake.default_examples import ensure_default_examples
    from rockgrasp_drake.detector import DEFAULT_K, GraspDetector

    path = examples or ensure_default_examples()
    if not path.is_file():
        raise InputError(f"--examples {path}", "an existing .npz written by rockgrasp collect")
    try:
        return GraspDetector.from_file(path, k=k or DEFAULT_K)
    except InputError as err:
        if err.what.startswith("--examples"):
            raise
        raise InputError(f"--examples {err.what}", err.expected) from None


def _cmd_table1(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.experiments.table1 import run_table1

    check_output_folder(args.out, "table1.md")
    scenario = _load_scenario_arg(args.scenario)
    detector = _detector(args.examples, args.k)
    with OutputLock(args.out, "--out"):
        return run_table1(
            scenario,
            detector,
            args.out,
            piles=args.piles,
            grasps=args.grasps,
            seed=args.seed,
            executor=_executor(args),
        )


def _add_bench(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="measure the speed of a component (medians, with its reference beside it)",
        description="Benchmarks on fixed seeds; with --json the last stdout line is the JSON.",
    )
    p.add_argument(
        "which",
        choices=[
            "all",
            "planner",
            "knn",
            "knn-scaled",
            "optimizer",
            "episode",
            "robot",
            "executors",
        ],
        help="what to measure (all: every benchmark, also written as Markdown with --out)",
    )
    p.add_argument("--out", type=Path, default=None, help="all: write bench.json and bench.md here")
    p.add_argument("--grasps", type=_grasps, default=None, help="grasps (planner: 200, knn: 2000)")
    p.add_argument(
        "--examples", type=Path, default=None, help="knn: examples .npz (default: the built-in set)"
    )
    p.add_argument("--seed", type=_seed, default=0, help="pile seed (0)")
    p.add_argument("--json", action="store_true", help="print one JSON object of results")
    p.set_defaults(func=_cmd_bench)


def _cmd_bench(args: argparse.Namespace) -> dict:
    from rockgrasp_drake import bench

    if args.which == "optimizer":
        from rockgrasp_drake.optimization.benchmark import bench_optimizer

        return bench_optimizer(seed=args.seed)
    scenario = _load_scenario_arg(None)
    if args.which == "all":
        if args.out is None:
            return bench.bench_all(scenario, _detector(args.examples, None), seed=args.seed)
        check_output_folder(args.out, "bench.json", "bench.md")
        detector = _detector(args.examples, None)
        with OutputLock(args.out, "--out"):
            result = bench.bench_all(scenario, detector, seed=args.seed)
            atomic_write_text(args.out / "bench.json", json.dumps(result, indent=1))
            atomic_write_text(args.out / "bench.md", bench.markdown_summary(result))
        return result
    if args.which == "episode":
        return bench.bench_episode(scenario, _detector(args.examples, None), seed=args.seed)
    if args.which == "robot":
        return bench.bench_robot(scenario, seed=args.seed)
    if args.which == "executors":
        return bench.bench_executors(scenario, grasps=args.grasps or 200, seed=args.seed)
    if args.which == "planner":
        return bench.bench_planner(scenario, grasps=args.grasps or 200, seed=args.seed)
    if args.which == "knn-scaled":
        return bench.bench_knn_scaled(
            scenario, _detector(args.examples, None), grasps=args.grasps or 2000, seed=args.seed
        )
    return bench.bench_knn(
        scenario, _detector(args.examples, None), grasps=args.grasps or 2000, seed=args.seed
    )


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rockgrasp",
        description="Autonomous clearing of rock piles in Drake (Boularias, Bagnell, Stentz 2014).",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_clear(sub)
    _add_scene(sub)
    _add_diagram(sub)
    _add_view(sub)
    _add_collect(sub)
    _add_experiment(sub)
    _add_bench(sub)
    snapshot.add_command(sub)
    return parser


def _terminate(signum: int, frame) -> None:
    """SIGTERM (a scheduler, ``timeout``) and SIGHUP (the terminal closed) are handled like
    Ctrl-C: the run cleans up (a valid recording, no temporary files, locks released) and exits
    with 128 + the signal's number."""
    raise Interrupted(signum)


def main(argv: list[str] | None = None) -> int:
    """Run one command. Exit codes: 0 done; 1 some work items failed (rerun to retry them) or
    an internal error (one line; ``ROCKGRASP_TRACEBACK=1`` prints the traceback); 2 bad input
    (one line naming it); 128 + n stopped by signal n (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP)."""
    args = make_parser().parse_args(argv)
    command = " ".join(["rockgrasp", args.command, getattr(args, "experiment", None) or ""])
    command = command.strip()
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(signum, _terminate)
    try:
        result = args.func(args)
    except InputError as err:
        print(f"{command}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        signum = getattr(err, "signum", signal.SIGINT)
        how = "interrupted" if signum == signal.SIGINT else f"stopped by {err.signal_name}"
        print(f"{command}: {how}", file=sys.stderr)
        return 128 + int(signum)
    except IncompleteWorkError as err:
        print(f"{command}: {one_line(str(err))}", file=sys.stderr)
        return 1
    except Exception as err:  # a bug: one line, the traceback on request
        if os.environ.get("ROCKGRASP_TRACEBACK"):
            traceback.print_exc()
        first = one_line(str(err).strip().splitlines()[0]) if str(err).strip() else ""
        print(
            f"{command}: internal error, please report it: {type(err).__name__}: {first} "
            "(ROCKGRASP_TRACEBACK=1 shows where)",
            file=sys.stderr,
        )
        return 1
    if result is not None:
        if getattr(args, "json", False):
            print(json.dumps(result))
        else:
            for key, value in result.items():
                print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
