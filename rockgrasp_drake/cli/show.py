"""``rockgrasp diagram`` and ``rockgrasp view``: the episode's wiring, and a recording in the
viewer (``rockgrasp snapshot``, the viewer's screenshot, is registered by
:func:`rockgrasp_drake.jobs.snapshot.add_command`)."""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

from rockgrasp_drake.cli.inputs import check_output_folder, scenario_arg
from rockgrasp_drake.cli.options import add_json, add_out, add_scenario
from rockgrasp_drake.core.outputs import OutputLock


def add_diagram(sub) -> None:
    p = sub.add_parser(
        "diagram",
        help="write the episode diagram's wiring (Graphviz source, SVG and PNG)",
        description="Build the clearing-episode Diagram (station, GraspSelector, "
        "GraspExecutor, logger) and write its GetGraphvizString() to DIR/episode.dot and its "
        "pictures DIR/episode.svg and DIR/episode.png (drawn by the graphviz-pure package; no "
        "system Graphviz needed).",
    )
    add_scenario(p)
    add_out(p, "output folder (diagrams/)", default=Path("diagrams"), required=False)
    add_json(p)
    p.set_defaults(func=_cmd_diagram)


def _cmd_diagram(args: argparse.Namespace) -> dict:
    from rockgrasp_drake.jobs.episode import write_diagram

    check_output_folder(args.out, "episode.dot", "episode.svg")
    scenario = scenario_arg(args)
    with OutputLock(args.out, "--out"):
        return write_diagram(scenario, args.out)


def add_view(sub) -> None:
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
