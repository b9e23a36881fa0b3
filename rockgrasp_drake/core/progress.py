"""Progress on stderr: one line per message for a job's events (:func:`print_progress`), and a
one-line bar for long jobs (collection, experiments, index builds: :class:`Progress`)."""

import sys
import time


def print_progress(message: str) -> None:
    """One progress line on stderr, flushed at once (a job's default ``progress`` callback)."""
    print(message, file=sys.stderr, flush=True)


class Progress:
    """``with Progress(total, "collect") as bar: ... bar.update(1, "pile 3")``.

    Redraws one line in place on a terminal; prints one line per update otherwise (logs, CI).
    The time left is estimated from the items done in this run alone: those ``kept`` from an
    earlier run (a resumed job's) count as done but took no time.
    """

    def __init__(self, total: int, label: str, stream=None, width: int = 28) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.done = 0
        self.kept = 0
        self._start = time.perf_counter()
        self._tty = getattr(self.stream, "isatty", lambda: False)()

    def __enter__(self) -> "Progress":
        self._draw("")
        return self

    def __exit__(self, *exc) -> None:
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()

    def update(self, n: int = 1, note: str = "", kept: bool = False) -> None:
        """``n`` more items done; ``kept``: read back from an earlier run, not worked on."""
        self.done = min(self.total, self.done + n)
        if kept:
            self.kept = min(self.done, self.kept + n)
        self._draw(note)

    def _draw(self, note: str) -> None:
        frac = self.done / self.total
        elapsed = time.perf_counter() - self._start
        worked = self.done - self.kept
        eta = elapsed / worked * (self.total - self.done) if worked > 0 else None
        filled = round(frac * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        line = (
            f"{self.label} [{bar}] {self.done}/{self.total} {elapsed:6.1f} s"
            + (f", ~{eta:.0f} s left" if eta is not None and self.done < self.total else "")
            + (f"  {note}" if note else "")
        )
        if self._tty:
            self.stream.write("\r" + line[:160].ljust(160))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
