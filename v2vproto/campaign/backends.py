"""Where cells run: a local process pool, or a Dask distributed cluster.

Both backends take an iterable of :class:`~.spec.Cell` and a picklable,
module-level function ``fn(cell) -> row`` (in practice
:func:`.tasks.execute`, which turns a task's failure into an error row rather
than an exception) and yield ``(cell, row)`` pairs *as the runs finish*, so
the caller can append each row to the results table at once.

- :class:`LocalBackend` is a :class:`concurrent.futures.ProcessPoolExecutor`
  with ``workers`` processes (default: the machine's cores).  Its workers
  ignore SIGINT; on Ctrl-C the caller's ``KeyboardInterrupt`` cancels queued
  cells and stops the workers, leaving every finished row in the table.
- :class:`DaskBackend` submits to a ``distributed`` scheduler given by its
  address (``tcp://host:8786``) or an existing ``distributed.Client``; the
  workers need ``v2vproto`` importable.  No scheduling of our own: Dask does it.

If ``fn`` itself raises (it should not), the exception propagates to the
caller when that cell's result is collected.
"""

from __future__ import annotations

import os
import signal
import uuid
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol

from .spec import Cell

__all__ = ["Backend", "BackendError", "DaskBackend", "LocalBackend", "default_workers"]

Row = dict[str, Any]
CellFn = Callable[[Cell], Row]


class BackendError(Exception):
    """A backend cannot start (bad worker count, unreachable scheduler, ...)."""


class Backend(Protocol):
    name: str

    def run(self, fn: CellFn, cells: Iterable[Cell]) -> Iterator[tuple[Cell, Row]]: ...

    def close(self) -> None: ...


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _ignore_sigint() -> None:
    # The parent handles Ctrl-C; workers must not print tracebacks for it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalBackend:
    """A local process pool of ``workers`` processes."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None and workers < 1:
            raise BackendError(f"--workers must be at least 1, got {workers}")
        self.workers = workers or default_workers()
        self._pool: ProcessPoolExecutor | None = None

    def describe(self) -> str:
        return f"local process pool, {self.workers} worker{'s' if self.workers != 1 else ''}"

    def run(self, fn: CellFn, cells: Iterable[Cell]) -> Iterator[tuple[Cell, Row]]:
        pending_cells = list(cells)
        if not pending_cells:
            return
        self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_ignore_sigint)
        # Keep the queue short (2 per worker) so Ctrl-C has little to cancel
        # and memory stays flat on a long campaign.
        it = iter(pending_cells)
        running: dict[Future[Row], Cell] = {}
        limit = 2 * self.workers

        def fill() -> None:
            assert self._pool is not None
            while len(running) < limit:
                cell = next(it, None)
                if cell is None:
                    return
                running[self._pool.submit(fn, cell)] = cell

        finished = False
        try:
            fill()
            while running:
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    cell = running.pop(fut)
                    yield cell, fut.result()
                fill()
            finished = True
        finally:
            if finished:
                pool, self._pool = self._pool, None
                if pool is not None:
                    pool.shutdown(wait=True)
            else:
                self.close()

    def close(self) -> None:
        """Cancel queued cells and stop the runs in flight (their rows were
        never written, so a resumed campaign runs them again)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # ProcessPoolExecutor has no public way to stop running work;
        # _processes (pid -> Process) has been there since Python 3.2 and is
        # read before shutdown() clears it.
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
        for proc in procs:
            proc.join(timeout=5)


class DaskBackend:
    """Dask distributed: cells become futures on the scheduler's workers."""

    name = "dask"

    def __init__(self, scheduler: Any, *, timeout: float = 10.0) -> None:
        """``scheduler`` is an address (``tcp://host:port``) or a ``distributed.Client``."""
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - the campaign extra is missing
            raise BackendError("the Dask backend needs 'distributed' (pip install 'v2vproto[campaign]')") from None
        if isinstance(scheduler, Client):
            self.client = scheduler
            self._owns = False
        else:
            try:
                self.client = Client(str(scheduler), timeout=timeout, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                raise BackendError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
            self._owns = True
        self._futures: list[Any] = []

    def describe(self) -> str:
        info = self.client.scheduler_info()
        workers = info.get("workers", {})
        threads = sum(w.get("nthreads", 0) for w in workers.values())
        return f"dask scheduler {info.get('address', '?')}, {len(workers)} workers, {threads} threads"

    def run(self, fn: CellFn, cells: Iterable[Cell]) -> Iterator[tuple[Cell, Row]]:
        from distributed import as_completed

        cells = list(cells)
        if not cells:
            return
        # pure=False: a cell is cheap to describe and must really run, even
        # if an identical one ran on this client before.
        run_id = uuid.uuid4().hex[:8]
        keys = [f"v2v-cell-{_safe(c.key)}-{run_id}" for c in cells]
        futures = self.client.map(fn, cells, pure=False, key=keys)
        self._futures = futures
        by_key = {f.key: c for f, c in zip(futures, cells)}
        try:
            # the client is not the default one (set_as_default=False): name
            # its loop, or as_completed() looks for a default client and fails
            for fut in as_completed(futures, loop=self.client.loop):
                cell = by_key[fut.key]
                row = fut.result()
                fut.release()
                yield cell, row
        finally:
            pending = [f for f in self._futures if not f.done()]
            if pending:
                self.client.cancel(pending)
            self._futures = []

    def close(self) -> None:
        if self._owns:
            self.client.close()


def _safe(key: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-._" else "_" for ch in key)
