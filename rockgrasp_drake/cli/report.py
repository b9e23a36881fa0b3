"""``rockgrasp report DIR``: every experiment under DIR in one Markdown and HTML page
(:mod:`rockgrasp_drake.experiments.full_report`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rockgrasp_drake.cli.options import add_json


def add_report(sub) -> None:
    p = sub.add_parser(
        "report",
        help="gather every experiment under a folder into one Markdown and HTML page",
        description="Find every experiment's results under DIR (its Markdown tables, PNG plots, "
        "recordings and run.json) and write one page: a table of the runs (command, when, wall "
        "time, commit, machine), then each experiment's settings and versions, its tables with "
        "the paper's beside them, its plots and links to its recordings. Writes DIR/report.md "
        "and DIR/report.html unless --out names another .md file.",
    )
    p.add_argument("dir", type=Path, metavar="DIR", help="a folder of experiment results")
    p.add_argument(
        "--out", type=Path, default=None, help="the report's Markdown file (default DIR/report.md)"
    )
    add_json(p)
    p.set_defaults(func=_cmd_report)


def _cmd_report(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.cli.registry import report_order
    from rockgrasp_drake.experiments.full_report import write_full_report

    md, html = write_full_report(args.dir, args.out, order=report_order())
    return {"report": str(md), "html": str(html)}
