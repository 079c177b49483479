"""Campaign progress on stderr, drawn with rich (a live bar, or plain lines), phase by phase.

Two phases, each with its own count:

- **flying** (:meth:`Progress.flying`, then :meth:`~Progress.start_group` /
  :meth:`~Progress.finish_group` per group of runs flown in one call). A group whose rollout
  is new to this process is compiled in the same call that flies it (the compilation and
  the flight are one call: the export and compilation caches sit inside it), so its phase
  reads "compiling + flying group k/n", and its time is left out of the estimate. The time
  left is the remaining runs of warm groups (rollout already compiled here) at the measured
  seconds per run of the warm groups flown so far; groups still to compile are counted
  apart, with the seconds the compiled groups took so far, never folded into "~N s left".
- **drawing the report** (:meth:`Progress.drawing`): figures and run pages drawn of total.

On a terminal: a live bar per phase. Not on a terminal (a log file, a pipe): plain lines
saying the same (a line when a group that compiles starts, one per finished group, and
the drawing count at its start, at most every :data:`DRAW_LINE_S` seconds, and at its end),
never a carriage return.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any, Callable

DRAW_LINE_S = 5.0
"""Least time between two drawing lines off a terminal [s]."""


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


class Progress:
    """Campaign progress on stderr (or ``stream``), timed by ``clock`` [s]."""

    def __init__(self, stream: Any = None, clock: Callable[[], float] = time.perf_counter) -> None:
        from rich.console import Console

        self.console = Console(file=stream if stream is not None else sys.stderr, highlight=False)
        self.clock = clock
        self.bar: Any = None
        self.task: Any = None
        self._groups: list[tuple[int, bool]] = []  # (runs, compiles) of each group
        self._k = 0  # groups started
        self._finished: set[int] = set()  # indices of the finished groups
        self.total = self.done = 0
        self.warm_time, self.warm_runs = 0.0, 0  # measured on warm groups only [s], [runs]
        self.compile_time, self.compiled = 0.0, 0  # groups that compiled: time [s], count
        self.group_start = self.t0 = clock()
        self._draw_t0 = self._draw_line = self.t0

    # ------------------------------------------------------------ shared

    def _line(self, text: str) -> None:
        self.console.print(text, markup=False, soft_wrap=True, highlight=False)

    def _start_bar(self, description: str, total: int, completed: int) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress as Bar,
            TextColumn,
            TimeElapsedColumn,
        )

        self.close()
        self.bar = Bar(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[unit]}"),
            TimeElapsedColumn(),
            TextColumn("{task.fields[left]}"),
            console=self.console,
        )
        self.task = self.bar.add_task(
            description, total=total, completed=completed, unit="", left=""
        )
        self.bar.start()

    def close(self) -> None:
        """Stop the live bar (a no-op off a terminal)."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None

    # ------------------------------------------------------------ flying

    def flying(self, groups: Sequence[tuple[int, bool]], already: int = 0) -> None:
        """Start the flying phase: each group's (runs, compiles first), ``already`` runs stored."""
        self._groups = [(int(n), bool(c)) for n, c in groups]
        self._k = 0
        self._finished = set()
        self.done = already
        self.total = already + sum(n for n, _ in self._groups)
        self.t0 = self.group_start = self.clock()
        if self.console.is_terminal:
            self._start_bar("flying", self.total, self.done)
            self.bar.update(self.task, unit="runs", left=self.left())

    def phase(self) -> str:
        """Return what the current group does: "compiling + flying group k/n" or "flying ..."."""
        if not self._k:
            return "flying"
        what = "compiling + flying" if self._groups[self._k - 1][1] else "flying"
        return f"{what} group {self._k}/{len(self._groups)}"

    def left(self) -> str:
        """Return the time left: warm runs at the warm rate, groups to compile counted apart."""
        if self.done >= self.total:
            return f"done in {self.clock() - self.t0:.0f} s"
        pending = [g for i, g in enumerate(self._groups) if i not in self._finished]
        warm_runs = sum(n for n, c in pending if not c)
        to_compile = sum(1 for _, c in pending if c)
        parts = []
        if to_compile:
            so_far = (
                f" (so far {self.compile_time / self.compiled:.0f} s each)" if self.compiled else ""
            )
            parts.append(f"{_plural(to_compile, 'group')} to compile{so_far}")
        if warm_runs and self.warm_runs:
            eta = warm_runs * self.warm_time / self.warm_runs
            parts.append(f"~{eta:.0f} s left" if not to_compile else f"~{eta:.0f} s of warm flying")
        elif warm_runs:
            parts.append(f"warm flying of {_plural(warm_runs, 'run')} not timed yet")
        return " + ".join(parts)

    def start_group(self, n_runs: int, compiling: bool, from_last: bool = False) -> None:
        """Announce the next group (``n_runs`` runs; ``compiling`` if its rollout is new here).

        ``from_last``: time the group from the previous group's end, not from now (groups
        flown by worker processes, announced only when they come back).
        """
        if not from_last:
            self.group_start = self.clock()
        if self._k >= len(self._groups):  # a group the plan did not announce
            self._groups.append((n_runs, compiling))
            self.total += n_runs
        else:
            self._groups[self._k] = (n_runs, compiling)
        self._k += 1
        if self.bar is not None:
            self.bar.update(self.task, description=self.phase(), left=self.left())
        elif compiling:
            self._line(f"{self.phase()} ({_plural(n_runs, 'run')}): {self.left()}")

    def finish_group(self, n_runs: int) -> None:
        """Count ``n_runs`` more finished runs and redraw (or print one line)."""
        now = self.clock()
        took, self.group_start = now - self.group_start, now
        compiling = bool(self._k) and self._groups[self._k - 1][1]
        if compiling:
            self.compile_time += took
            self.compiled += 1
        else:
            self.warm_time += took
            self.warm_runs += n_runs
        self.done += n_runs
        if self._k:  # the finished group leaves the pending ones
            self._finished.add(self._k - 1)
        if self.bar is not None:
            self.bar.update(self.task, completed=self.done, left=self.left())
        else:
            self._line(
                f"{self.phase()} took {took:.0f} s: {self.done}/{self.total} runs, "
                f"{now - self.t0:.0f} s elapsed, {self.left()}"
            )

    # ------------------------------------------------------------ drawing

    def drawing(self, done: int, total: int) -> None:
        """Show the drawing of the report: ``done`` of ``total`` figures and pages."""
        now = self.clock()
        if done == 0:
            self._draw_t0 = now
            if self.console.is_terminal:
                self._start_bar("drawing the report", total, 0)
                self.bar.update(self.task, unit="figures and pages")
        if self.bar is not None:
            self.bar.update(self.task, completed=done, total=total)
            return
        if done == 0 or done >= total or now - self._draw_line >= DRAW_LINE_S:
            self._draw_line = now
            tail = f", {now - self._draw_t0:.0f} s" if done else ""
            self._line(f"drawing the report: {done}/{total} figures and pages{tail}")
