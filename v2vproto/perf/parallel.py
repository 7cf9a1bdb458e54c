"""Replaying traces on all cores.

A trace's receivers are independent reference stations, and traces are
independent of each other, so a replay splits into jobs -- (trace, receiver
partition k of n) -- that run in worker processes
(:class:`concurrent.futures.ProcessPoolExecutor`) and whose
:class:`~v2vproto.traces.replay.ReplayResult` objects merge into exactly the
serial result: every field is a sum or a histogram, the per-(receiver,
sender) sequence and information-age state never crosses a partition, and
the trace-level counts go to partition 0.  Results are merged in job order,
so the floating-point sums are the same on every run.

A worker of a receiver partition still reads the whole trace, but passes
over the other partitions' messages without decoding them (it decompresses
their chunks and reads each message's header: well under a microsecond a
frame, against about 100 µs a frame of station work), so sharing a trace
costs little.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

__all__ = ["default_workers", "replay_parallel"]


def default_workers() -> int:
    """The cores this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def _jobs(paths: Sequence[str], workers: int) -> list[tuple[str, int, int]]:
    from ..traces import read_metadata

    jobs: list[tuple[str, int, int]] = []
    per_trace = max(1, -(-workers // max(1, len(paths))))  # ceil
    for path in paths:
        meta, _, _ = read_metadata(path)
        n = max(1, min(per_trace, len(meta.get("receivers", [])) or 1))
        jobs.extend((str(path), k, n) for k in range(n))
    return jobs


def _one(job: tuple[str, int, int], authenticate: bool, deadline_ms: int, verify_memo: bool = True) -> tuple[Any, float]:
    """One job: (its ReplayResult, the CPU seconds it took)."""
    import time

    from ..traces.replay import replay_trace

    path, k, n = job
    t0 = time.process_time()
    result = replay_trace(path, authenticate=authenticate, deadline_ms=deadline_ms, partition=(k, n), verify_memo=verify_memo)
    return result, time.process_time() - t0


def replay_parallel(
    paths: Sequence[str | os.PathLike[str]],
    *,
    workers: int | None = None,
    authenticate: bool = True,
    deadline_ms: int = 250,
    cpu_seconds: list[float] | None = None,
    verify_memo: bool = True,
) -> Any:
    """Replay ``paths`` over ``workers`` processes (default: all cores) and
    return the merged :class:`~v2vproto.traces.replay.ReplayResult`.
    ``cpu_seconds``, when given, receives each job's CPU time, in job order.
    ``verify_memo``: the stations of each job share signature results
    (verify once per transmission within a job; identical verdicts)."""
    from ..traces.replay import ReplayResult

    paths = [str(p) for p in paths]
    if not paths:
        raise ValueError("no traces to replay")
    workers = default_workers() if not workers else int(workers)
    jobs = _jobs(paths, workers)
    total = ReplayResult(authenticate=authenticate, deadline_ms=deadline_ms)
    if workers == 1 or len(jobs) == 1:
        results = [_one(job, authenticate, deadline_ms, verify_memo) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as ex:
            futures = [ex.submit(_one, job, authenticate, deadline_ms, verify_memo) for job in jobs]
            results = [f.result() for f in futures]
    for r, cpu in results:
        total.merge(r)
        if cpu_seconds is not None:
            cpu_seconds.append(cpu)
    return total


# -- the conformance runner ------------------------------------------------------------


def run_cases_parallel(
    cases: Sequence[Any],
    make_iut: Any,
    *,
    workers: int | None = None,
    **kwargs: Any,
) -> Any:
    """:func:`conformance.runner.run_cases` over ``workers`` IUT instances.

    Cases are independent (each begins with ``reset`` and ``configure``), so
    the case list is dealt round-robin into ``workers`` shards; each shard
    runs on its own IUT made by ``make_iut()`` (a separate adapter process,
    so the IUTs use all cores) from a thread of this process, and the shard
    results merge back into one run with the results in the original case
    order.  ``kwargs`` go to ``run_cases`` (``on_result`` is called from the
    worker threads)."""
    from concurrent.futures import ThreadPoolExecutor

    from conformance.runner import run_cases

    workers = default_workers() if not workers else int(workers)
    workers = max(1, min(workers, len(cases)))
    if workers == 1:
        return run_cases(cases, make_iut(), **kwargs)
    shards = [list(cases[k::workers]) for k in range(workers)]
    iuts = [make_iut() for _ in shards]
    with ThreadPoolExecutor(max_workers=workers) as ex:
        futures = [ex.submit(run_cases, shard, iut, **kwargs) for shard, iut in zip(shards, iuts)]
        runs = [f.result() for f in futures]
    order = {case.id: i for i, case in enumerate(cases)}
    run = runs[0]
    for other in runs[1:]:
        run.merge(other)
    run.results.sort(key=lambda r: order.get(r.case_id, len(order)))
    return run
