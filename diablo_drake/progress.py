"""Progress of the long commands, on stderr (never stdout: ``--json`` stays one object).

A bar redrawn in place when the stream is a terminal; otherwise plain lines, one per step
but at most one every ``interval_s`` (the last step always), each saying what is done, how
many of how many and, once a step is done, the time left at the mean rate so far (not for
work in named stages of unequal length)::

    roa: 12/147 steps, leg 0.100 m +tilt 0.300 rad: held (41 s elapsed, ~7 min 40 s left)

Quiet: nothing at all. Library functions take ``progress: Progress | None = None`` (None is
silent) and call :meth:`Progress.update`, :meth:`Progress.advance` or :meth:`Progress.stage`;
the command line makes one with :func:`progress_for`.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import time

BAR_WIDTH = 24
BAR_REDRAW_S = 0.1  # a terminal bar: at most ten redraws a second
LINE_INTERVAL_S = 3.0  # plain lines: at most one every few seconds (the last one always)


class Progress:
    """Work of ``total`` steps (or simulated seconds, ...; None: unknown) under ``label``.

    Nothing shows before ``after_s`` of wall time (e.g. only for runs that take long)."""

    def __init__(self, label: str = "", total: float | None = None, *, unit: str = "",
                 quiet: bool = False, stream=None, bar: bool | None = None,
                 interval_s: float | None = None, after_s: float = 0.0):
        self.label, self.total, self.unit = label, total, unit
        self.quiet = quiet
        self.stream = sys.stderr if stream is None else stream
        self.bar = _is_terminal(self.stream) if bar is None else bar
        self.interval_s = ((BAR_REDRAW_S if self.bar else LINE_INTERVAL_S)
                           if interval_s is None else interval_s)
        self.after_s = after_s
        self.done: float = 0
        #: Work for the estimate of the time left, when steps differ in cost (None: steps).
        self.work_done: float = 0
        self.work_total: float | None = None
        self.status = ""
        self._t0 = time.perf_counter()
        self._t_work = self._t0  # the rate of the steps counts from here (see expect)
        self._expected = False
        self._last = -math.inf  # when the last line / redraw went out
        self._pending = False  # a state not yet shown
        self._drawn = 0  # characters of the bar on screen (0: none)
        self._in_stage = False  # a stage() is running: the next one ends it
        self._staged = False  # work in stages(): the mean rate says nothing of the rest

    # -- what the work calls ------------------------------------------------------------------
    def update(self, done: float | None = None, status: str | None = None, *,
               total: float | None = None, force: bool = False) -> None:
        """``done`` so far (absolute), what was just done or is under way, a new total."""
        if total is not None:
            self.total = total
        if done is not None:
            self.done = done
        if self.total is not None and self.done > self.total:
            self.total = self.done  # a step more than announced: the total was low
        if status is not None:
            self.status = status
        self._pending = True
        self._show(force)

    def advance(self, n: float = 1, status: str | None = None, *,
                work: float | None = None) -> None:
        """``n`` more steps done, costing ``work`` (default ``n``; see :meth:`expect`)."""
        self.work_done += n if work is None else work
        self.update(self.done + n, status)

    def stage(self, name: str) -> None:
        """A named stage starts (one line each); the one before it, if any, is done.
        Stages differ in length: no time left is estimated for them."""
        self._staged = True
        self.update(self.done + (1 if self._in_stage else 0), f"{name} ...", force=True)
        self._in_stage = True

    def finish(self, status: str = "done") -> None:
        """All done: the count at its total (the running stage, if any, ended)."""
        self._in_stage = False
        self.update(self.done if self.total is None else self.total, status, force=True)

    def expect(self, n: float, work: float | None = None) -> None:
        """``n`` more steps will come, if no caller announced the total yet; ``work``: what
        they cost in all, in the unit of :meth:`advance`'s ``work`` (for steps of unequal
        cost, so that the time left is not read off the mean step). The first call starts
        the clock of the rate (what came before, e.g. building a model, is not a step)."""
        if not self._expected and self.done == 0:
            self._t_work, self._expected = time.perf_counter(), True
        if self.total is None:
            self.total = self.done + n
            if work is not None:
                self.work_total = self.work_done + work

    def close(self) -> None:
        """The last state shown (a throttled one too), the bar's line ended."""
        if self._pending:
            self._show(force=True)
        if self._drawn:
            self._write("\n")
            self._drawn = 0

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- numbers ------------------------------------------------------------------------------
    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self._t0

    @property
    def remaining_s(self) -> float | None:
        """At the mean rate so far; None before the first step, without a total, or for
        work in stages."""
        if self.total is None or self.done <= 0 or self._staged:
            return None
        working = time.perf_counter() - self._t_work
        if self.work_total is not None and self.work_done > 0:
            return working * max(self.work_total - self.work_done, 0) / self.work_done
        return working * max(self.total - self.done, 0) / self.done

    def text(self, bar: str = "") -> str:
        """The line: label, [bar,] done/total unit, status, elapsed and time left."""
        count = _num(self.done) + ("" if self.total is None else f"/{_num(self.total)}")
        head = f"{self.label}: {bar}{count}" + (f" {self.unit}" if self.unit else "")
        head += f", {self.status}" if self.status else ""
        times = f"{_duration(self.elapsed_s)} elapsed"
        if self.remaining_s is not None and self.done < self.total:
            times += f", ~{_duration(self.remaining_s)} left"
        return f"{head} ({times})"

    # -- output -------------------------------------------------------------------------------
    def _show(self, force: bool) -> None:
        now = time.perf_counter()
        finished = self.total is not None and self.done >= self.total
        if (self.quiet or now - self._t0 < self.after_s
                or not (force or finished or now - self._last >= self.interval_s)):
            return
        self._last, self._pending = now, False
        if not self.bar:
            self._write(self.text() + "\n")
            return
        bar = ""
        if self.total:
            filled = round(BAR_WIDTH * min(self.done / self.total, 1.0))
            bar = f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] "
        line = self.text(bar)
        line = line[:max(shutil.get_terminal_size((100, 24)).columns - 1, 20)]
        self._write("\r" + line.ljust(self._drawn))
        self._drawn = len(line)

    def _write(self, s: str) -> None:
        try:
            self.stream.write(s)
            self.stream.flush()
        except (OSError, ValueError):  # stderr closed or gone: progress is not worth a crash
            self.quiet = True


def progress_for(label: str, total: float | None = None, *, quiet: bool = False,
                 unit: str = "", after_s: float = 0.0, stream=None) -> Progress:
    """The command line's progress of ``label`` on stderr (``quiet``: none). A context
    manager: leaving it ends the bar's line."""
    return Progress(label, total, unit=unit, quiet=quiet, stream=stream, after_s=after_s)


def silent_if_none(progress: Progress | None) -> Progress:
    """The library's default: no progress asked for, none shown."""
    return Progress(quiet=True) if progress is None else progress


def bisection_steps(width: float, tol: float) -> int:
    """Halvings of ``width`` until it is at most ``tol`` (a bisection's run count)."""
    n = 0
    while width > tol:
        width, n = 0.5 * width, n + 1
    return n


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty()) and os.environ.get("TERM") != "dumb"
    except (AttributeError, ValueError):
        return False


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:.1f}"


def _duration(s: float) -> str:
    s = max(s, 0.0)
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"
