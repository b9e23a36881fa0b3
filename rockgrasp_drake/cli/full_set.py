"""``rockgrasp experiment all``: every experiment of the paper and of the product into one
folder, then ``rockgrasp report`` on it.

Each part of the set (the registry's, :func:`rockgrasp_drake.cli.registry.full_set`) runs as
its own command would (``rockgrasp experiment <name> …``) into ``DIR/<folder>``, with the
work pool's options given here: the experiments of episodes and trials resume where they stopped,
and each part can be rerun alone. The questions of a budget are answered by decision trials on
the same settled states (in evaluations, in model seconds, against the planner's cost, and on an
object family the detector never saw, ``diagrams/stone_pile.yaml``), checked against Figure 6's
episodes; the report gathers them beside the paper's tables, in the registry's order.
"""

from __future__ import annotations

import argparse
import sys

from rockgrasp_drake.cli.inputs import check_output_folder
from rockgrasp_drake.cli.options import add_json, add_no_record, add_out, add_pool_options
from rockgrasp_drake.cli.registry import full_set, report_order
from rockgrasp_drake.core.errors import IncompleteWorkError, one_line

#: What the set costs, as last measured (the report gives each part's wall time).
FULL_SET_TIME = "About 5.5 hours on 2 cores, most of it the decision trials and Figure 6."


def add_full_set(which) -> None:
    p = which.add_parser(
        "all",
        help="every experiment into one folder, then the report",
        description="Run the full set of experiments, each into OUT/<name> as its own command "
        "would (Table 1, Figures 4, 5 and 6, the decision trials on 200 settled states in "
        "evaluations, in model seconds and against the planner's cost, set beside Figure 6's "
        "episodes, Greedy ES and Grid at the paper's planner cost on 420 states (their paired "
        "difference within about +- 0.05), a smaller set of trials on river stones, slabs "
        "and blocks the detector never saw, the planner-physics agreement), then write "
        "OUT/report.md and report.html. The experiments of episodes and trials resume, so a "
        "rerun continues where the last stopped. "
        f"{FULL_SET_TIME} --executor ray --address auto spreads the work over a "
        "cluster.",
    )
    add_out(p, "the folder of the whole set")
    p.add_argument(
        "--only",
        choices=[part.folder for _, part in full_set()],
        nargs="+",
        default=None,
        metavar="NAME",
        help="run only these parts of the set: " + ", ".join(p.folder for _, p in full_set()),
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print the commands the set would run, one a line, and run nothing",
    )
    add_pool_options(p, "work items of each experiment")
    add_no_record(p, "experiment")
    add_json(p)
    p.set_defaults(func=_cmd_all)


def full_set_commands(args: argparse.Namespace) -> list[tuple[str, list[str]]]:
    """Each part's folder name and its ``rockgrasp`` arguments, in the order they run."""
    shared = ["--workers", str(args.workers), "--executor", args.executor]
    if args.address is not None:
        shared += ["--address", args.address]
    commands = []
    for experiment, part in full_set():
        if args.only is not None and part.folder not in args.only:
            continue
        argv = [a.replace("{out}", str(args.out)) for a in part.args]
        command = ["experiment", experiment.name, *argv, "--out", str(args.out / part.folder)]
        command += shared
        if args.no_record and experiment.records:
            command.append("--no-record")
        commands.append((part.folder, command))
    return commands


def _cmd_all(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.cli import make_parser
    from rockgrasp_drake.experiments.full_report import write_full_report

    check_output_folder(args.out, "report.md")
    commands = full_set_commands(args)
    if args.dry_run:
        for _, command in commands:
            print("rockgrasp " + " ".join(command))
        return {"commands": len(commands)}
    parser = make_parser()
    parts = [parser.parse_args(command) for _, command in commands]  # every one checked first
    incomplete = []
    for i, ((name, command), part) in enumerate(zip(commands, parts, strict=True), 1):
        print(f"[{i}/{len(parts)}] rockgrasp {' '.join(command)}", file=sys.stderr)
        try:
            part.func(part)
        except IncompleteWorkError as err:  # the others still run; a rerun retries this one
            print(f"  {name}: {one_line(str(err))}", file=sys.stderr)
            incomplete.append(name)
    md, html = write_full_report(args.out, order=report_order())
    if incomplete:
        raise IncompleteWorkError(
            f"{', '.join(incomplete)} did not finish every work item (rerun the same command to "
            f"retry them); the report of what finished is {md}"
        )
    return {"parts": len(parts), "report": str(md), "html": str(html)}


__all__ = ["FULL_SET_TIME", "add_full_set", "full_set_commands"]
