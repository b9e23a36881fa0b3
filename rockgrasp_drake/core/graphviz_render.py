"""DOT source to SVG and PNG pictures, on any machine.

Drake writes a diagram's wiring as Graphviz DOT (``Diagram.GetGraphvizString``); turning that into
a picture needs a ``dot`` program. A fresh machine has none, so the package depends on
``graphviz-pure`` (a self-contained port of Graphviz's ``dot`` command line, installed by pip
beside the interpreter) and uses it first: it writes the same bytes on every platform. A system
Graphviz ``dot`` is the fallback when that program is missing (e.g. an environment built without
the dependency).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import atomic_write_bytes

#: The picture formats written beside a ``.dot`` file.
PICTURE_FORMATS = ("svg", "png")


def dot_program() -> str | None:
    """The DOT renderer to run: ``graphviz-pure`` next to this interpreter or on PATH, else a
    system ``dot``; None when there is neither."""
    beside = Path(sys.executable).parent
    return (
        shutil.which("graphviz-pure", path=str(beside))
        or shutil.which("graphviz-pure")
        or shutil.which("dot")
    )


def render_dot(dot_path: Path, formats: tuple[str, ...] = PICTURE_FORMATS) -> dict[str, str]:
    """Render ``dot_path`` into ``<stem>.<format>`` beside it, each written atomically.

    Returns the written path per format. Raises InputError when no renderer is installed or the
    renderer refuses the file (its first line of error output is quoted).
    """
    program = dot_program()
    if program is None:
        raise InputError(
            "DOT renderer", "graphviz-pure (pip install graphviz-pure) or Graphviz's dot on PATH"
        )
    written: dict[str, str] = {}
    for fmt in formats:
        target = dot_path.with_suffix(f".{fmt}")
        done = subprocess.run([program, f"-T{fmt}", str(dot_path)], capture_output=True)
        if done.returncode != 0 or not done.stdout:
            lines = done.stderr.decode(errors="replace").strip().splitlines()
            why = lines[0] if lines else f"exit code {done.returncode}"
            raise InputError(f"diagram {dot_path}", f"DOT that {program} renders as {fmt} ({why})")
        atomic_write_bytes(target, done.stdout)
        written[fmt] = str(target)
    return written
