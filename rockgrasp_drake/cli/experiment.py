"""``rockgrasp experiment ...``: the paper's tables and figures, and the checks behind them.

Each experiment writes Markdown and CSV tables (the paper's numbers beside ours), PNG plots and a
recording into ``--out``, which is checked and locked before any work starts. The commands are
those of the registry (:mod:`rockgrasp_drake.cli.registry`), their parsers in
:mod:`.planner_experiments` (no physics), :mod:`.trial_experiments` (grasps executed from saved
piles) and :mod:`.clearing` (episodes on seeded piles); ``all`` is :mod:`.full_set`.
"""

from __future__ import annotations

import argparse
import functools
import time

from rockgrasp_drake.cli.full_set import add_full_set
from rockgrasp_drake.cli.options import Parser
from rockgrasp_drake.cli.registry import experiments
from rockgrasp_drake.core.provenance import source_commit, write_run_record


def add_experiment(sub) -> None:
    """The ``experiment`` command: one subcommand per registered experiment, then ``all``."""
    p = sub.add_parser(
        "experiment",
        help="regenerate one of the paper's tables or figures",
        description="Each experiment writes Markdown and CSV tables (the paper's numbers "
        "beside ours), PNG plots and a recording into --out.",
    )
    which = p.add_subparsers(dest="experiment", required=True, parser_class=Parser)
    for experiment in experiments():
        experiment.add(which)
        parser = which.choices.get(experiment.name)
        if parser is None or parser.get_default("func") is None:
            raise RuntimeError(
                f"experiment {experiment.name!r}: its add function must add a parser of that "
                "name with its func set"
            )
        if experiment.records != ("no_record" in {a.dest for a in parser._actions}):
            raise RuntimeError(
                f"experiment {experiment.name!r}: records={experiment.records} but its parser "
                f"{'lacks' if experiment.records else 'has'} --no-record"
            )
        parser.set_defaults(func=_recorded(experiment.name, parser.get_default("func")))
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
