"""The report's drawing work (figures, run pages) in worker processes beside the flights.

Matplotlib draws on one core; the runs' PNG and CSV files and the scenario figures are
independent of each other, so a campaign hands them to a pool of worker processes
(:class:`DrawingPool`): the files of each run are drawn as soon as it is stored, while the
next batch flies, and the report's figures in parallel with its linearised failure
reasons. Small campaigns (fewer than :data:`MIN_RUNS` runs) draw in the calling process,
where starting workers would cost more than it saves. ``QUADCTL_DRAW_WORKERS`` sets the
number of workers (``0``: draw in the calling process).

The workers are forked from a ``forkserver`` process that has imported the drawing
modules (:data:`PRELOAD`, about 3 s of CPU, paid once instead of once per worker), never
``fork`` ed from a process that runs JAX; where there is no ``forkserver``, they are
started with ``spawn``. Every task writes its own files and returns their paths, so the
result is the same whichever process drew it. ``spawn`` re-imports the caller's main
module, so a script that passes a pool with workers to
:func:`~quadctl.campaigns.build_report` needs the usual ``if __name__ == "__main__":``
guard (``quadctl campaign`` has it; ``build_report`` without a pool draws in the calling
process).
"""

from __future__ import annotations

import os
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any, Callable

WORKERS_ENV = "QUADCTL_DRAW_WORKERS"
"""Number of drawing worker processes (default: the CPU count, at most 4; ``0``: none)."""

MIN_RUNS = 12
"""Campaigns with fewer runs draw in the calling process."""


def default_workers(runs: int) -> int:
    """Return the worker processes for a campaign of ``runs`` runs (0: draw in this process)."""
    raw = os.environ.get(WORKERS_ENV, "").strip()
    if raw:
        try:
            return max(0, int(raw))
        except ValueError:
            return 0
    return 0 if runs < MIN_RUNS else min(os.cpu_count() or 1, 4)


PRELOAD = (
    "matplotlib.figure",
    "matplotlib.backends.backend_agg",
    "quadctl.campaigns.figures",
    "quadctl.campaigns.runpages",
    "quadctl.sim.plots",
    "quadctl.sim.view3d",
    "quadctl.vehicle",
)
"""Modules the drawing tasks use, imported by the fork server (or by each spawned worker)."""


def _warm_up() -> None:
    """Import what the drawing tasks use (once per worker, while the flights go on)."""
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)


ORPHAN_POLL_S = 0.5
"""How often a worker checks that the campaign process that started it is still alive [s]."""


def _campaign_alive(pid: int) -> bool:
    """Tell whether process ``pid`` runs (a zombie, killed but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by another user: not ours, but alive
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except OSError:  # no /proc (not Linux): os.kill's answer stands
        return True


def exit_with_campaign(pid: int) -> None:
    """Make this worker process exit when process ``pid`` (the campaign) is gone.

    The initializer of every worker pool of a campaign (drawing workers, ``--jobs``
    workers). A campaign killed with SIGKILL runs no clean-up, and its workers would
    otherwise wait on their task queue for ever, holding the fork server and the
    resource tracker alive with them: a daemon thread polls the campaign every
    :data:`ORPHAN_POLL_S` and ends the worker at once (``os._exit``) when it is gone, and
    the fork server and the resource tracker, left without clients, then exit too.
    """
    import threading
    import time

    def watch() -> None:
        while _campaign_alive(pid):
            time.sleep(ORPHAN_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-campaign", daemon=True).start()


def _context() -> Any:
    """Return the multiprocessing context of the workers: a preloaded fork server, or spawn."""
    import multiprocessing as mp

    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(PRELOAD))  # read when the server starts (once a process)
    return ctx


def _stop_fork_server() -> None:
    """Stop the fork server and wait for it (its CPU time then counts as this process's).

    The server outlives the pool otherwise (until this process exits, unwaited), and the
    time of the workers it forked would show in no parent's accounting.
    """
    from multiprocessing import forkserver

    stop = getattr(getattr(forkserver, "_forkserver", None), "_stop", None)
    if stop is not None:  # CPython's own stop (closes the server's socket, waits for it)
        stop()


class DrawingPool:
    """Worker processes that draw report files, or the calling process when there are none.

    Use as a context manager; :meth:`submit` returns a :class:`~concurrent.futures.Future`
    either way (already done when drawn in this process).
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None
        self._pending: list[Future] = []

    def __enter__(self) -> DrawingPool:
        """Start the workers (each imports the drawing modules at once)."""
        if self.workers > 0:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=_context(),
                initializer=exit_with_campaign,
                initargs=(os.getpid(),),
            )
            for _ in range(self.workers):  # start and import now, beside the flights
                self._pool.submit(_warm_up)
        return self

    def __exit__(self, *exc: object) -> None:
        """Wait for the drawing still running (cancel what has not started on an error)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=exc[0] is not None)
            self._pool = None
            _stop_fork_server()

    def pending(self) -> list[Future]:
        """Return the tasks submitted so far that have not finished."""
        return [f for f in self._pending if not f.done()]

    def drain(self) -> None:
        """Wait until every task submitted so far has finished (its errors are not raised)."""
        for f in self._pending:
            f.exception()
        self._pending = []

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        """Run ``fn(*args)`` in a worker (or here); ``fn`` must be a module-level function."""
        if self._pool is not None:
            future = self._pool.submit(fn, *args)
            self._pending = [f for f in self._pending if not f.done()] + [future]
            return future
        done: Future = Future()
        try:
            done.set_result(fn(*args))
        except Exception as exc:  # handed to the caller through the future
            done.set_exception(exc)
        return done
