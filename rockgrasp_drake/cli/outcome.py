"""How every command ends: its exit code, its one line on stderr, its results on stdout.

Exit codes: 0 done; 1 some work items failed (rerun to retry them) or an internal error (one
line; ``ROCKGRASP_TRACEBACK=1`` prints the traceback); 2 bad input (one line naming it);
128 + n stopped by signal n (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP). The results are ``key:
value`` lines, or with ``--json`` one JSON object as the last line of stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import traceback

from rockgrasp_drake.core.errors import IncompleteWorkError, InputError, Interrupted, one_line


def _terminate(signum: int, frame) -> None:
    """SIGTERM (a scheduler, ``timeout``) and SIGHUP (the terminal closed) are handled like
    Ctrl-C: the run cleans up (a valid recording, no temporary files, locks released) and exits
    with 128 + the signal's number."""
    raise Interrupted(signum)


def run_command(args: argparse.Namespace) -> int:
    """Run the parsed command ``args.func(args)``, print its results and return the exit code;
    every failure is one line on stderr that starts with the command's name."""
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
        print_result(result, as_json=getattr(args, "json", False))
    return 0


def print_result(result: dict, as_json: bool) -> None:
    """``result`` as one JSON line, or as one ``key: value`` line per entry."""
    if as_json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
