"""Typed errors for bad user input.

Every check of something a user hands us (a CLI argument, a scenario file, a mesh, a depth image)
raises :class:`InputError` with a message that names the input and says what was expected. The CLI
turns it into one line on stderr and exit code 2; Python callers can catch it.
"""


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
