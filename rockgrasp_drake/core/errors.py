"""Typed errors: bad user input, and faults named by their origin.

Every check of something a user hands us (a CLI argument, a scenario file, a mesh, a depth image)
raises :class:`InputError` with a message that names the input and says what was expected. The CLI
turns it into one line on stderr and exit code 2; Python callers can catch it.

An exception that escapes one of an episode's systems while Drake simulates is that system's
:class:`SystemFault`, named by its origin (:class:`FaultGuard` wraps the systems' callbacks); a
user's selector plugin that fails is a :class:`SelectorFault` naming its file and class. Only
Drake's own failure to step (SAP not converging, a non-finite state) is a physics fault.
"""

import functools
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def one_line(text: str) -> str:
    """``text`` with every control or line-breaking character (``\\n``, ``\\x1e``, ``\\u2028``
    ...) written as an escape, so a message that quotes user input stays one line."""
    return "".join(
        c if c.isprintable() or c == " " else c.encode("unicode_escape").decode("ascii")
        for c in text
    )


class InputError(ValueError):
    """Bad user input. ``str(err)`` is one line: "<input>: <what was expected>" (user text in
    it, such as a path, has its line breaks escaped)."""

    def __init__(self, what: str, expected: str) -> None:
        self.what = one_line(str(what))
        self.expected = one_line(str(expected))
        super().__init__(f"{self.what}: {self.expected}")


class IncompleteWorkError(RuntimeError):
    """Some work items of a job kept failing after retries; the others finished and are kept,
    so rerunning the same command retries only the failed ones. ``str(err)`` is one line."""


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal: Ctrl-C (SIGINT), a polite kill (SIGTERM, e.g. from a job
    scheduler or ``timeout``) or a closed terminal (SIGHUP). It is a :class:`KeyboardInterrupt`,
    so everything that cleans up after Ctrl-C cleans up after these too; ``signum`` gives the
    exit code 128 + signum."""

    def __init__(self, signum: int) -> None:
        import signal

        self.signum = signum
        self.signal_name = signal.Signals(signum).name
        super().__init__(self.signal_name)


def exception_line(err: BaseException) -> str:
    """``err`` in one line: ``"<type>: <first line of its message>"`` (the type alone when the
    message is empty), line breaks escaped."""
    text = str(err).strip()
    first = one_line(text.splitlines()[0]) if text else ""
    return f"{type(err).__name__}: {first}" if first else type(err).__name__


class SystemFault(Exception):  # noqa: N818 (a fault of a system, not an error of the caller)
    """An exception escaped one of an episode's systems while the simulation ran: an error of
    that system, not of the physics. ``origin`` names the system ("the grasp executor", "the
    Rerun logger", a user's selector with its file and class), ``detail`` says what went wrong;
    the original exception, when there is one, is ``__cause__``. ``str(err)`` is one line,
    "<origin>: <detail>".

    Deliberately not a :class:`RuntimeError`: the episode runner reads a RuntimeError out of
    Drake's ``AdvanceTo`` as the solver failing to step (a physics fault), and this is not one.
    ``recording`` is the recording written up to the fault (closed, valid), once the episode has
    closed it. It pickles (experiments send it back from worker processes)."""

    def __init__(self, origin: str, detail: str) -> None:
        self.origin = one_line(str(origin))
        self.detail = one_line(str(detail))
        self.recording: str | None = None
        super().__init__(f"{self.origin}: {self.detail}")

    def __reduce__(self):
        return (type(self), (self.origin, self.detail), {"recording": self.recording})


class SelectorFault(SystemFault):
    """A user's selector plugin (:mod:`rockgrasp_drake.robot.selectors`) failed inside an episode:
    it raised, answered with something that is not a candidate (a wrong type, out of range, NaN) or
    overran its time budget by far. ``spec`` is the plugin as the user named it
    (``file.py:Class``, ``package.module:Class`` or an entry point); ``origin`` adds its class and
    file where ``spec`` does not name them, so the one line points at the user's code. The CLI
    ends with exit code 3 (:mod:`rockgrasp_drake.cli.outcome`)."""

    def __init__(
        self, spec: str, detail: str, file: str | None = None, class_name: str | None = None
    ) -> None:
        self.spec = spec
        self.file = file
        self.class_name = class_name
        module, _, attribute = spec.rpartition(":")
        extra = []
        if class_name and attribute.rpartition(".")[2] != class_name:
            extra.append(f"class {class_name}")
        if file and not module.endswith(".py"):
            extra.append(f"in {file}")
        super().__init__(f"selector {spec}" + (f" ({' '.join(extra)})" if extra else ""), detail)

    def __reduce__(self):
        return (
            type(self),
            (self.spec, self.detail, self.file, self.class_name),
            {"recording": self.recording},
        )


def raised_by_compiled_code(err: BaseException) -> bool:
    """Whether ``err`` is a plain :class:`RuntimeError` that compiled code raised (Drake's C++,
    whose ``std::runtime_error`` and ``std::logic_error`` pybind11 turns into exactly that type)
    rather than a Python ``raise``: the innermost frame of its traceback stopped at a call, not
    at a raise statement. Subclasses (``RecursionError``, ``NotImplementedError``) are Python's
    own."""
    import dis

    tb = err.__traceback__
    if type(err) is not RuntimeError or tb is None:
        return False
    while tb.tb_next is not None:
        tb = tb.tb_next
    for instruction in dis.get_instructions(tb.tb_frame.f_code):
        if instruction.offset == tb.tb_lasti:
            return "CALL" in instruction.opname
    return False


class FaultGuard:
    """``with guard: ...`` around a system's callback (an event handler, an output's calc):
    an exception that escapes it is re-raised as a :class:`SystemFault` of ``origin``, the
    original kept as ``__cause__``. Three kinds pass as they are: a SystemFault (e.g. a user's
    plugin's, raised deeper); an interrupt (``KeyboardInterrupt``); and a RuntimeError that
    Drake's C++ raised inside the callback (:func:`raised_by_compiled_code`: e.g. the camera's
    render or a SceneGraph query meeting the non-finite state of a diverged step), which is the
    physics' failure, not the system's.

    The first fault is also kept in :attr:`fault`, so a runner can still name the system if the
    exception reached it changed (pybind11 keeps a Python exception's type across Drake's C++
    ``AdvanceTo``, as ``tests/test_fault_origins.py`` checks, but a C++ layer could rethrow it
    as a RuntimeError)."""

    def __init__(self, origin: str) -> None:
        self.origin = origin
        self.fault: SystemFault | None = None

    def __enter__(self) -> "FaultGuard":
        return self

    def __exit__(self, kind, err, tb) -> bool:
        if err is None or not isinstance(err, Exception) or raised_by_compiled_code(err):
            return False
        if isinstance(err, SystemFault):
            fault = err
        else:
            fault = SystemFault(self.origin, exception_line(err))
        if self.fault is None:
            self.fault = fault
        if fault is err:
            return False
        raise fault from err

    def wrap(self, callback: Callable[..., T]) -> Callable[..., T]:
        """``callback`` with its body run under this guard (for ``Declare...Event`` and output
        ports' calcs)."""

        @functools.wraps(callback)
        def guarded(*args, **kwargs) -> T:
            with self:
                return callback(*args, **kwargs)

        return guarded


class OutputWriteError(OSError):
    """An output could not be written: the disk is full, reported an I/O error, is read-only.
    Nothing was published: the temporary file is removed and a file
    that was at ``path`` before is unchanged. ``str(err)`` is one line, "cannot write <path>:
    <cause>; nothing was kept"; ``errno`` is the cause's (``errno.ENOSPC``, ``errno.EIO`` ...)
    when it is known, else None. An :class:`OSError`, so a caller that handles a failing disk
    handles this too; the CLI prints it as one line and exits non-zero."""

    def __init__(self, path: str, cause: str, errno: int | None = None) -> None:
        self.path = one_line(str(path))
        self.cause = one_line(str(cause))
        super().__init__(f"cannot write {self.path}: {self.cause}; nothing was kept")
        self.errno = errno
        self.filename = str(path)

    def __str__(self) -> str:
        return str(self.args[0])

    def __reduce__(self):
        return (type(self), (self.path, self.cause, self.errno))
