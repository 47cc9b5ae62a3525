"""A progress bar over the points of a sweep: done, running, failed (rich; off when not a tty)."""

from __future__ import annotations

import sys


class SweepProgress:
    """``enabled``: None = on when stderr is a terminal; False = off; True = on."""

    def __init__(self, total: int, *, skipped: int = 0, enabled: bool | None = None, where: str = ""):
        self.total, self.skipped, self.where = total, skipped, where
        self.enabled = sys.stderr.isatty() if enabled is None else bool(enabled)
        self.done = self.failed = 0
        self._bar = None

    def __enter__(self):
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self._bar = Progress(TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[counts]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                                 console=Console(stderr=True), transient=False)
            self._bar.__enter__()
            self._task = self._bar.add_task("sweep", total=self.total, completed=self.skipped,
                                            counts=self._counts(0, 0))
        return self

    def _counts(self, running: int, retried: int) -> str:
        s = f"done {self.done + self.skipped}  running {running}  failed {self.failed}"
        if retried:
            s += f"  rerun {retried}"
        return s

    def update(self, result, *, running: int = 0, retried: int = 0) -> None:
        if result.status == "done":
            self.done += 1
        else:
            self.failed += 1
        if self._bar is not None:
            self._bar.update(self._task, completed=self.skipped + self.done + self.failed,
                             counts=self._counts(running, retried))

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.__exit__(*exc)
