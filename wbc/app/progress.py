"""Progress bars (rich) for work that lasts: shown on stderr once the work has taken longer than
a second, and only on a terminal (a log file or a pipe gets nothing)."""

from __future__ import annotations

import sys
import time

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress as RichProgress, TextColumn, TimeRemainingColumn


class Progress:
    """`with Progress("run", total) as tick: ... tick(done)`: a bar for `total` units of work,
    drawn once `after` seconds have passed (transient: it is cleared when the work ends)."""

    def __init__(self, label: str, total: int, after: float = 1.0, console: Console | None = None):
        self.label, self.total, self.after = label, max(int(total), 1), after
        self.console = console or Console(file=sys.stderr)
        self._start = time.monotonic()
        self._bar: RichProgress | None = None
        self._task = None

    def __enter__(self) -> "Progress":
        self._start = time.monotonic()
        return self

    def __call__(self, done: int) -> None:
        if self._bar is None:
            if not self.console.is_terminal or time.monotonic() - self._start < self.after:
                return
            self._bar = RichProgress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                     TimeRemainingColumn(), console=self.console, transient=True)
            self._bar.start()
            self._task = self._bar.add_task(self.label, total=self.total)
        self._bar.update(self._task, completed=min(done, self.total))

    def describe(self, label: str) -> None:
        """A new label (e.g. a count of failures so far), from the next update on."""
        self.label = label
        if self._bar is not None:
            self._bar.update(self._task, description=label)

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.stop()
