"""One way of reporting progress for every long task (run, reproduce, sweep, animate, the phi
calibration): a rich bar when stderr is a terminal, plain lines otherwise (a log file or CI
reads one line per finished case, or one per quarter of a run's steps), nothing with --quiet.

Progress bars nest: a task started while another is shown becomes a second bar of the same
display (a figure of ``reproduce`` and the runs inside it), or indented lines when not on a
terminal. :func:`echo` prints a line above the bars; the kernel's first call in a process
(compiled, or loaded from Numba's cache) is announced through it with its duration.
"""

from __future__ import annotations

import sys
import time
from typing import Callable

__all__ = ["Progress", "echo", "set_enabled", "watch_kernel"]

#: the shown bars, outermost first; the rich display is shared by all of them
_stack: list["Progress"] = []
_live = {"bar": None}
#: None: decide per stream (bar on a terminal, lines otherwise); False: silent (--quiet)
_setting: dict[str, bool | None] = {"enabled": None}


def set_enabled(enabled: bool | None) -> None:
    """Turn every progress report off (False, the CLI's --quiet) or back to automatic (None)."""
    _setting["enabled"] = enabled


def _stream():
    return sys.stderr


def _is_tty() -> bool:
    s = _stream()
    return bool(getattr(s, "isatty", lambda: False)())


def echo(text: str) -> None:
    """Print a line on stderr, above any bar shown (nothing when progress is off)."""
    if _setting["enabled"] is False:
        return
    bar = _live["bar"]
    if bar is not None:
        bar.console.print(text, markup=False, highlight=False)
    else:
        print(text, file=_stream(), flush=True)


class Progress:
    """Progress of ``total`` units of work named ``label``.

    ``unit``: what is counted ("step", "frame", "point", "figure"); ``lines``: when not on a
    terminal, "each" prints a line per :meth:`advance` (cases), a number ``k`` prints a line at
    each ``1/k`` of the total (steps, frames), 0 none (the caller prints a summary); ``rate``: optional ``rate(done, seconds) -> str``
    shown beside the bar (steps/s and cell-updates/s of a run). ``enabled``: None automatic,
    False silent, True forced (a bar when on a terminal, lines otherwise).
    """

    def __init__(self, label: str, total: int | None, *, unit: str = "", lines: str | int = "each",
                 rate: Callable[[int, float], str] | None = None, enabled: bool | None = None):
        self.label, self.total, self.unit, self.lines, self.rate = label, total, unit, lines, rate
        on = _setting["enabled"] is not False if enabled is None else bool(enabled)
        self.enabled = on
        self.tty = on and _is_tty()
        self.done = 0
        self._task = None
        self._own_live = False
        self._next_mark = 1

    # -- context -------------------------------------------------------------------------
    def __enter__(self):
        self._t0 = time.perf_counter()
        self._compiling = 0.0  # seconds of kernel compilation inside this bar (not stepping)
        if self.tty:
            if _live["bar"] is None:
                from rich.console import Console
                from rich.progress import (BarColumn, MofNCompleteColumn, Progress as RichProgress,
                                           TextColumn, TimeElapsedColumn, TimeRemainingColumn)

                _live["bar"] = RichProgress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                            TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                                            TimeRemainingColumn(), console=Console(file=_stream()),
                                            transient=True)
                _live["bar"].__enter__()
                self._own_live = True
            indent = "  " * len(_stack)
            self._task = _live["bar"].add_task(f"{indent}{self.label}", total=self.total, info="")
        _stack.append(self)
        return self

    def __exit__(self, *exc):
        if _stack and _stack[-1] is self:
            _stack.pop()
        bar = _live["bar"]
        if bar is not None and self._task is not None:
            bar.remove_task(self._task)
        if self._own_live and bar is not None:
            bar.__exit__(*exc)
            _live["bar"] = None

    # -- reporting -----------------------------------------------------------------------
    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self._t0

    def advance(self, n: int = 1, *, done: int | None = None, total: int | None = None, item: str = "",
                info: str = "") -> None:
        """``n`` more units finished (or ``done`` in all, of ``total`` when it was not known at
        the start); ``item`` names the finished case."""
        self.done = self.done + n if done is None else int(done)
        if total is not None:
            self.total = int(total)
        if not self.enabled:
            return
        stepping = max(self.elapsed - self._compiling, 1e-9)
        extra = info or (self.rate(self.done, stepping) if self.rate else "")
        if self.tty:
            _live["bar"].update(self._task, completed=self.done, total=self.total, info=extra)
            return
        total = self.total or 0
        if self.lines == "each":
            show = True
        elif not self.lines:  # the caller prints its own summary
            show = False
        else:
            k = int(self.lines)
            show = total > 0 and self.done * k >= self._next_mark * total
            while total > 0 and self.done * k >= self._next_mark * total:
                self._next_mark += 1
        if show:
            indent = "  " * (len(_stack) - 1)
            of = f"{self.done}/{total}" if total else f"{self.done}"
            unit = f"{self.unit} " if self.unit else ""
            what = f": {item}" if item else ""
            tail = f" ({extra})" if extra else ""
            print(f"{indent}{self.label}: {unit}{of}{what}{tail}; {self.elapsed:.1f} s elapsed",
                  file=_stream(), flush=True)


def watch_kernel() -> None:
    """Announce the compiled kernel's first call in this process: 'compiling ...' before it and
    how long it took after (compiled now, or loaded from Numba's on-disk cache)."""
    from chuteflow.kernels import first_call_hooks

    first_call_hooks[:] = [_kernel_notice]


def _kernel_notice(phase: str, name: str, seconds: float = 0.0, compiled_now: bool = False, *,
                   cached: bool = False) -> None:
    if phase == "start":
        if not cached:
            echo(f"compiling the kernel ({name}) for its first use on this machine: ~20-60 s, "
                 f"cached for later runs")
        return
    for p in _stack:  # rates of the bars shown count the stepping only; 'elapsed' stays wall time
        p._compiling += seconds
    if compiled_now:
        echo(f"kernel {name} compiled in {seconds:.1f} s")
