"""``rockgrasp snapshot RRD --out PNG [--time T]``: a picture of a recording as the viewer shows it.

The picture is the Rerun viewer's own screenshot (``rerun --screenshot-to``) of the recording with
the blueprint stored in it. With ``--time T`` the viewer is given a copy cut at ``sim_time`` = T
(``rerun rrd split``, with the static data merged back): every recording of this project opens
*following* its timeline (``rockgrasp_drake/jobs/blueprints.py``), so the copy opens at T, with
everything logged up to T (the decision at T, the success-rate curve up to T). Data logged on
other timelines only (e.g. the optimizer's per-evaluation points on ``eval``) is not in the copy:
a view on ``sim_time`` does not show it anyway.

The viewer needs a display and a Vulkan driver. It runs on a virtual display, Xvfb, where Xvfb is
installed (no window opens; a server or CI has no other), rendered by Mesa's software Vulkan
(llvmpipe): ``apt-get install xvfb mesa-vulkan-drivers`` (``setup.sh`` installs them with
``ROCKGRASP_SNAPSHOT=1``); else on ``$DISPLAY``. A machine that cannot render gets
:class:`RenderError`: one line, exit code 2.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import OutputLock, atomic_write_bytes, check_output
from rockgrasp_drake.core.recording import check_recording

__all__ = ["RenderError", "add_command", "snapshot"]

#: The timeline ``--time`` cuts on.
TIMELINE = "sim_time"
#: Seconds a screenshot may take (llvmpipe renders a 20-action episode in 1-2 minutes).
TIMEOUT_S = 600.0


class RenderError(InputError):
    """This machine cannot render the viewer (no display and no Xvfb, or the viewer failed):
    the machine is an input of the command, so it is reported like bad input (one line, exit 2)."""


def _check_time(time_s: float | None) -> None:
    if time_s is not None and not (math.isfinite(time_s) and time_s >= 0):
        raise InputError(f"--time {time_s}", "a finite time >= 0 in seconds of sim_time")


def _check_out(out: Path) -> None:
    if out.suffix.lower() != ".png":
        raise InputError(f"--out {out}", "a file name ending in .png")
    check_output(out, "--out")


def _env(home: Path) -> dict[str, str]:
    """The viewer's environment: no analytics, its config and caches in a throw-away ``home``."""
    env = dict(os.environ)
    env.update(
        RERUN_ANALYTICS="0",
        XDG_CONFIG_HOME=str(home),
        XDG_DATA_HOME=str(home),
        XDG_CACHE_HOME=str(home),
        XDG_RUNTIME_DIR=str(home),
    )
    return env


def _rerun(args: list[str], env: dict[str, str], what: str) -> None:
    """Run ``rerun <args>``; a failure is ``what``'s fault (named in the one-line error)."""
    from rockgrasp_drake.core.recording import rerun_cli

    proc = subprocess.run(
        [*rerun_cli(), *args], capture_output=True, text=True, env=env, timeout=TIMEOUT_S
    )
    if proc.returncode != 0:
        detail = (proc.stderr.strip().splitlines() or [f"rerun {args[0]} failed"])[-1]
        raise InputError(what, f"a recording with a {TIMELINE} timeline ({detail.strip()})")


def _cut(rrd: Path, time_s: float, work: Path, env: dict[str, str]) -> Path:
    """A copy of ``rrd`` holding what was logged at ``sim_time`` <= ``time_s``, its blueprint
    and its static data: ``rerun rrd split`` at the time (which keeps the blueprint but, in
    Rerun 0.41, drops static chunks that hold only a ``Transform3D``, e.g. the welded bodies'
    poses), merged with every static chunk of ``rrd`` (``rerun rrd merge``)."""
    import rerun as rr

    splits = work / "splits"
    splits.mkdir()
    ns = round(time_s * 1e9) + 1  # the first split is [start, T): T itself is included
    args = ["rrd", "split", "-o", str(splits), "--timeline", TIMELINE, "--time", str(ns)]
    _rerun([*args, str(rrd)], env, f"recording {rrd}")
    for path in splits.glob("*.rrd"):
        (entry,) = rr.chunk.RrdReader(path).recordings()
        if entry.recording_id.endswith("-0"):
            break
    else:
        raise InputError(f"--time {time_s}", f"a time at or after the recording's first {TIMELINE}")
    static = work / "static.rrd"
    rr.chunk.RrdReader(rrd).stream().filter(is_static=True).write_rrd(
        static, application_id=entry.application_id, recording_id=entry.recording_id
    )
    cut = work / "cut.rrd"
    _rerun(["rrd", "merge", "-o", str(cut), str(path), str(static)], env, f"recording {rrd}")
    return cut


class _VirtualDisplay:
    """An Xvfb server on a free display number, for the lifetime of a ``with`` block."""

    def __init__(self, xvfb: str, width: int, height: int) -> None:
        self._command = [xvfb, "-displayfd", "1", "-nolisten", "tcp", "-screen", "0"]
        self._command.append(f"{width}x{height}x24")
        self._process: subprocess.Popen | None = None
        self.display = ""

    def __enter__(self) -> _VirtualDisplay:
        self._process = subprocess.Popen(
            self._command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        line = self._process.stdout.readline().strip()  # -displayfd: the number, when ready
        if not line.isdigit():
            self._process.kill()
            error = self._process.communicate()[1].strip().splitlines()
            raise RenderError("Xvfb", f"a virtual display ({(error or ['it exited'])[-1]})")
        self.display = f":{line}"
        return self

    def __exit__(self, *exc) -> None:
        if self._process is not None:
            self._process.terminate()
            try:
                self._process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()


def _screenshot(rrd: Path, out: Path, size: tuple[int, int], env: dict[str, str]) -> None:
    from rockgrasp_drake.core.recording import rerun_cli

    width, height = size
    command = [*rerun_cli(), "--screenshot-to", str(out), "--window-size", f"{width}x{height}"]
    command += ["--port", "auto", "--bind", "127.0.0.1", "--hide-welcome-screen", str(rrd)]
    try:
        proc = subprocess.run(
            command, capture_output=True, text=True, env=env, timeout=TIMEOUT_S, check=False
        )
    except subprocess.TimeoutExpired:
        raise RenderError("rerun viewer", f"a screenshot within {TIMEOUT_S:.0f} s") from None
    if proc.returncode != 0 or not out.is_file():
        lines = [ln for ln in proc.stderr.splitlines() if "ERROR" in ln or "rror:" in ln]
        detail = (lines or proc.stderr.strip().splitlines() or ["no output"])[-1].strip()
        raise RenderError(
            "rerun viewer", f"a screenshot (exit code {proc.returncode}: {detail[-300:]})"
        )


def _check_picture(png: Path) -> None:
    """Refuse a blank picture (one colour): the viewer ran but rendered nothing."""
    import matplotlib.image

    pixels = matplotlib.image.imread(png)
    if pixels.size == 0 or float(np.ptp(pixels[..., :3])) == 0.0:
        raise RenderError("rerun viewer", "a picture, but it rendered a blank one")


def _shrink(png: Path, max_width: int) -> None:
    """Scale ``png`` down to at most ``max_width`` pixels wide, in 256 colours: a picture small
    enough for git (a 1,200-pixel viewer screenshot in 150-300 KB instead of 2 MB)."""
    from PIL import Image

    with Image.open(png) as image:
        small = image.convert("RGB")
        if small.width > max_width:
            height = round(small.height * max_width / small.width)
            small = small.resize((max_width, height), Image.Resampling.LANCZOS)
    small.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(png, optimize=True)


def snapshot(
    rrd: Path,
    out: Path,
    *,
    time_s: float | None = None,
    window_size: tuple[int, int] = (1600, 1000),
    max_width: int | None = None,
) -> dict:
    """Write the viewer's picture of ``rrd`` (at ``sim_time`` = ``time_s``, or at its end) to
    ``out`` (written whole or not at all). ``window_size`` is the viewer's window in logical
    points (the picture has the viewer's pixels per point, 2 on Xvfb); ``max_width`` scales the
    picture down.

    Raises:
        InputError: ``rrd`` is missing, not an .rrd, truncated or has no ``sim_time`` to cut
            at; ``time_s`` is negative or not finite; ``out`` is a directory or not writable.
        RenderError: no display and no Xvfb, or the viewer failed or drew a blank picture.
    """
    rrd, out = Path(rrd), Path(out)
    check_recording(rrd)
    _check_time(time_s)
    _check_out(out)
    xvfb = shutil.which("Xvfb")
    if xvfb is None and not os.environ.get("DISPLAY"):
        raise RenderError(
            "display",
            "a display or Xvfb to render the viewer on (apt-get install xvfb "
            "mesa-vulkan-drivers, or bash setup.sh with ROCKGRASP_SNAPSHOT=1)",
        )
    with tempfile.TemporaryDirectory(prefix="rockgrasp-snapshot-") as tmp:
        work = Path(tmp)
        env = _env(work)
        shown = rrd if time_s is None else _cut(rrd, time_s, work, env)
        partial = work / "snapshot.png"
        if xvfb is None:
            _screenshot(shown, partial, window_size, env)
        else:
            # The pointer starts at the screen's centre: on a screen twice the window's pixels
            # (2 per point) it rests outside the window and hovers over nothing.
            with _VirtualDisplay(xvfb, 4 * window_size[0] + 64, 4 * window_size[1] + 64) as display:
                env["DISPLAY"] = display.display
                env.pop("WAYLAND_DISPLAY", None)
                _screenshot(shown, partial, window_size, env)
        _check_picture(partial)
        if max_width is not None:
            _shrink(partial, max_width)
        with OutputLock(out, "--out"):
            atomic_write_bytes(out, partial.read_bytes())
    return {"rrd": str(rrd), "out": str(out), "time_s": time_s, "bytes": out.stat().st_size}


def _max_width(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of pixels") from None
    if value < 100:
        raise argparse.ArgumentTypeError(f"{value}; expected at least 100 pixels")
    return value


def _window_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}; expected WIDTHxHEIGHT, e.g. 1600x1000"
        ) from None
    if width < 200 or height < 200:
        raise argparse.ArgumentTypeError(f"{text!r}; expected at least 200x200")
    return width, height


def add_command(sub) -> None:
    """Register ``rockgrasp snapshot`` on the CLI's subparsers."""
    p = sub.add_parser(
        "snapshot",
        help="a picture of a recording at a time, as the viewer shows it (PNG)",
        description="Open a recording in the Rerun viewer with its own blueprint and save the "
        "viewer's screenshot. With --time T the viewer shows the recording as it was at "
        "sim_time T (the decision at T, the curves up to T). The viewer runs on a virtual "
        "display, Xvfb, where it is installed (apt-get install xvfb mesa-vulkan-drivers), "
        "else on $DISPLAY.",
    )
    p.add_argument("rrd", type=Path, help="a .rrd recording")
    p.add_argument("--out", type=Path, required=True, help="the picture to write (.png)")
    p.add_argument(
        "--time", type=float, default=None, help="sim_time in seconds (default: the end)"
    )
    p.add_argument(
        "--window-size",
        type=_window_size,
        default=(1600, 1000),
        help="the viewer's window in points (1600x1000)",
    )
    p.add_argument(
        "--max-width",
        type=_max_width,
        default=None,
        metavar="PX",
        help="scale the picture down to at most PX pixels wide, in 256 colours (e.g. 1200 for "
        "a README)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object of results")
    p.set_defaults(
        func=lambda args: snapshot(
            args.rrd,
            args.out,
            time_s=args.time,
            window_size=args.window_size,
            max_width=args.max_width,
        )
    )
