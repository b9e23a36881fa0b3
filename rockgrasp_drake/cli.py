"""The command line: ``rockgrasp <command> --help`` for each.

Every command refuses bad input with exit code 2 and one line on stderr that names the input and
what was expected; with ``--json`` the last line of stdout is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from rockgrasp_drake import LOGS_DIR
from rockgrasp_drake.errors import InputError


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line naming the argument (exit code 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"{self.prog}: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is negative; expected an integer >= 0")
    return value


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError("0; expected an integer >= 1")
    return value


def check_writable_output(path: Path, what: str = "--rrd") -> Path:
    """Fail early (before a long job) when ``path`` cannot be written; nothing is left behind."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{what} {path}", "a file path, not a directory")
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".write-test-"):
            pass
    except OSError as err:
        raise InputError(f"{what} {path}", f"a writable location ({err.strerror})") from None
    return path


def _add_scene(sub) -> None:
    p = sub.add_parser(
        "scene",
        help="settle a pile in the station, take one ToF frame, write a recording",
        description="Build the station from a scenario, drop the pile's objects and simulate "
        "until they are at rest, render one noisy SR4000 depth frame and write a Rerun "
        "recording (bodies, depth image, point cloud, camera).",
    )
    p.add_argument("--scenario", type=Path, default=None,
                   help="scenario YAML (default diagrams/rock_pile.yaml)")
    p.add_argument("--seed", type=_non_negative_int, default=None,
                   help="seed of the pile and the noise (default: the scenario's)")
    p.add_argument("--objects", type=Path, default=None, metavar="DIR",
                   help="a folder of .obj/.stl meshes in metres to use as the pile's objects")
    p.add_argument("--count", type=_positive_int, default=None,
                   help="number of generated objects (default: the scenario's)")
    p.add_argument("--rrd", type=Path, default=None,
                   help="recording to write (default logs/<scenario>_seed<seed>.rrd)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object of results as the last line of stdout")
    p.set_defaults(func=_cmd_scene)


def _cmd_scene(args: argparse.Namespace) -> dict:
    import dataclasses

    from rockgrasp_drake.scenario import default_scenario_path, load_scenario
    from rockgrasp_drake.scene import run_scene

    scenario = load_scenario(args.scenario or default_scenario_path())
    if args.seed is not None:
        scenario.seed = args.seed
    if args.objects is not None:
        if not args.objects.is_dir():
            raise InputError(f"--objects {args.objects}", "an existing folder of .obj/.stl meshes")
        scenario.pile = dataclasses.replace(
            scenario.pile, kind="meshes", mesh_dir=str(args.objects)
        )
    if args.count is not None:
        if args.objects is not None:
            raise InputError("--count", "no --count with --objects (the folder sets the count)")
        scenario.pile = dataclasses.replace(scenario.pile, count=args.count)
    rrd = args.rrd or LOGS_DIR / f"{scenario.name}_seed{scenario.seed}.rrd"
    check_writable_output(rrd)
    return run_scene(scenario, rrd)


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
    if not args.path.is_file():
        raise InputError(f"recording {args.path}", "an existing .rrd file")
    if args.path.suffix != ".rrd":
        raise InputError(f"recording {args.path}", "a Rerun recording ending in .rrd")
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    command = [rerun] if rerun else [sys.executable, "-m", "rerun"]
    if args.web:
        command.append("--web-viewer")
    env = dict(os.environ)
    env.setdefault("RERUN_ANALYTICS", "0")
    raise SystemExit(subprocess.call([*command, str(args.path)], env=env))


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rockgrasp",
        description="Autonomous clearing of rock piles in Drake (Boularias, Bagnell, Stentz 2014).",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_scene(sub)
    _add_view(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        result = args.func(args)
    except InputError as err:
        print(f"rockgrasp {args.command}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"rockgrasp {args.command}: interrupted", file=sys.stderr)
        return 130
    if result is not None:
        if getattr(args, "json", False):
            print(json.dumps(result))
        else:
            for key, value in result.items():
                print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
