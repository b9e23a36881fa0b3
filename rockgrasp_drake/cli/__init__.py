"""The command line: ``rockgrasp <command> --help`` for each.

Every command refuses bad input with exit code 2 and one line on stderr that names the input and
what was expected; with ``--json`` the last line of stdout is one JSON object. One module per
command group (:mod:`.pile`: clear, scene; :mod:`.show`: diagram, view; :mod:`.collect`;
:mod:`.experiment` and :mod:`.clearing`; :mod:`.report`; :mod:`.bench`), the options they share
defined once in :mod:`.options`, and how a command ends (exit code, errors, results) in
:mod:`.outcome`.
"""

from __future__ import annotations

import argparse

from rockgrasp_drake.cli.bench import add_bench
from rockgrasp_drake.cli.collect import add_collect
from rockgrasp_drake.cli.experiment import add_experiment
from rockgrasp_drake.cli.inputs import check_output_folder, check_writable_output
from rockgrasp_drake.cli.options import Parser
from rockgrasp_drake.cli.outcome import run_command
from rockgrasp_drake.cli.pile import add_clear, add_scene
from rockgrasp_drake.cli.report import add_report
from rockgrasp_drake.cli.show import add_diagram, add_view
from rockgrasp_drake.jobs import snapshot

__all__ = ["check_output_folder", "check_writable_output", "main", "make_parser"]


def make_parser() -> argparse.ArgumentParser:
    """The ``rockgrasp`` parser with every command, in the order ``--help`` lists them."""
    parser = Parser(
        prog="rockgrasp",
        description="Autonomous clearing of rock piles in Drake (Boularias, Bagnell, Stentz 2014).",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    add_clear(sub)
    add_scene(sub)
    add_diagram(sub)
    add_view(sub)
    add_collect(sub)
    add_experiment(sub)
    add_report(sub)
    add_bench(sub)
    snapshot.add_command(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; the exit code is :func:`rockgrasp_drake.cli.outcome.run_command`'s."""
    return run_command(make_parser().parse_args(argv))
