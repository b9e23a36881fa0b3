"""How every command ends: its exit code, its one line on stderr, its results on stdout.

Exit codes:

- 0 done (an episode ended by the robot's own stopping rule: the pile cleared or seen empty,
  the action budget spent, no candidate left, an action stuck);
- 1 some work items failed (rerun to retry them) or an internal error (one line, naming the
  system it came from when it came from one of an episode's systems);
- 2 bad input (one line naming it);
- 3 a user's selector plugin failed (one line naming its file and class and what it did wrong:
  raised, answered with no valid candidate, overran its time budget by far); the recording made
  up to then is kept, valid, and named;
- 4 the episode ended on a physics fault (Drake's solver failed to step): its results are
  printed as usual, and one line on stderr says so;
- 128 + n stopped by signal n (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP).

``ROCKGRASP_TRACEBACK=1`` prints the traceback of an internal error or a plugin's failure. The
results are ``key: value`` lines, or with ``--json`` one JSON object as the last line of stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import traceback

from rockgrasp_drake.core.errors import (
    IncompleteWorkError,
    InputError,
    Interrupted,
    OutputWriteError,
    SelectorFault,
    SystemFault,
    one_line,
)

#: Exit code of a user's selector plugin's failure.
EXIT_PLUGIN_FAULT = 3
#: Exit code of an episode that ended on a physics fault.
EXIT_PHYSICS_FAULT = 4
#: An episode's ``robot_end_reason`` values that are errors, not the robot's stopping rule.
FAULT_END_REASONS = ("physics_fault",)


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
    except (InputError, OutputWriteError) as err:  # bad input; an output the disk cannot take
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
    except SelectorFault as err:  # the user's own code: named, with where it failed
        if os.environ.get("ROCKGRASP_TRACEBACK"):
            traceback.print_exc()
        kept = f"; the recording so far: {err.recording}" if err.recording else ""
        print(f"{command}: {err}{kept}", file=sys.stderr)
        return EXIT_PLUGIN_FAULT
    except SystemFault as err:  # a bug of one of an episode's systems, named by its origin
        if os.environ.get("ROCKGRASP_TRACEBACK"):
            traceback.print_exc()
        kept = f"; the recording so far: {err.recording}" if err.recording else ""
        print(
            f"{command}: internal error in {err.origin}, please report it: {err.detail}{kept} "
            "(ROCKGRASP_TRACEBACK=1 shows where)",
            file=sys.stderr,
        )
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
    return _episode_exit(command, result)


def _episode_exit(command: str, result: object) -> int:
    """0, or :data:`EXIT_PHYSICS_FAULT` with one line on stderr when ``result`` is an episode's
    summary that ended on an error (:data:`FAULT_END_REASONS`) rather than by the robot's own
    stopping rule. The robot's reason counts (``robot_end_reason``): the referee's ``cleared``
    after a fault is not trusted."""
    if not isinstance(result, dict) or result.get("robot_end_reason") not in FAULT_END_REASONS:
        return 0
    detail = result.get("end_detail")
    print(
        f"{command}: the episode ended on a {result['robot_end_reason'].replace('_', ' ')}"
        + (f": {one_line(str(detail))}" if detail else "")
        + " (its results so far are printed)",
        file=sys.stderr,
    )
    return EXIT_PHYSICS_FAULT


def print_result(result: dict, as_json: bool) -> None:
    """``result`` as one JSON line, or as one ``key: value`` line per entry."""
    if as_json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
