"""Run a campaign: expand the grid, skip the cells already done, run the
rest on a backend, and append each row to the results table as it arrives.

An interrupted campaign (Ctrl-C, a killed process, a lost machine) leaves a
table whose complete rows are kept; running the same campaign again with the
same table runs only the missing cells [CMP-003].  A row that ran with other
values of its link profile (recalibrated since, or written by another toolkit
version) is stale: it stays in the table, its cell runs again, and the
summary counts both [CMP-006].
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .backends import Backend
from .results import ResultsFile, row_columns
from .spec import CampaignSpec, Cell
from .tasks import execute, metric_columns

__all__ = ["CampaignSummary", "run_campaign"]


@dataclass
class CampaignSummary:
    """What one invocation did."""

    results: str
    spec: str
    cells: int
    #: cells skipped because the table already had their row
    skipped: int = 0
    ran: int = 0
    errors: int = 0
    #: cells run again because their rows ran with other link-model values [CMP-006]
    stale: int = 0
    #: those stale rows (kept in the table), and how many of them carry no
    #: link fingerprint at all (written by an older toolkit)
    stale_rows: int = 0
    stale_unfingerprinted: int = 0
    #: a half-written last line was found and dropped
    dropped_partial: bool = False
    #: fingerprints of other specs whose rows the table keeps (--force)
    other_specs: list[str] = field(default_factory=list)
    interrupted: bool = False
    elapsed_s: float = 0.0
    backend: str = ""

    @property
    def remaining(self) -> int:
        return self.cells - self.skipped - self.ran

    def as_dict(self) -> dict[str, Any]:
        return {
            "results": self.results,
            "spec": self.spec,
            "backend": self.backend,
            "cells": self.cells,
            "skipped": self.skipped,
            "ran": self.ran,
            "errors": self.errors,
            "remaining": self.remaining,
            "stale": self.stale,
            "stale_rows": self.stale_rows,
            "stale_unfingerprinted": self.stale_unfingerprinted,
            "dropped_partial": self.dropped_partial,
            "other_specs": self.other_specs,
            "interrupted": self.interrupted,
            "elapsed_s": round(self.elapsed_s, 3),
        }


def run_campaign(
    spec: CampaignSpec,
    results: str | Path,
    backend: Backend,
    *,
    force: bool = False,
    new: bool = False,
    retry_errors: bool = False,
    on_start: Callable[[CampaignSummary], None] | None = None,
    on_row: Callable[[Cell, dict[str, Any]], None] | None = None,
    fn: Callable[[Cell], dict[str, Any]] = execute,
) -> CampaignSummary:
    """Run ``spec`` into the table at ``results`` and return what was done.

    ``on_start`` is called once the table is open and the cells to run are
    known; ``on_row`` after each row is written.  KeyboardInterrupt is
    caught: the summary says ``interrupted`` and the table is resumable.
    ``fn`` is the cell function handed to the backend (module-level, so it
    pickles); it defaults to :func:`.tasks.execute`.
    """
    started = time.monotonic()
    fingerprint = spec.fingerprint()
    columns = row_columns(metric_columns(spec.task))
    table, resume = ResultsFile.open(results, columns, fingerprint, force=force, new=new)
    cells = spec.cells()
    done = resume.done(retry_errors=retry_errors)
    todo = [c for c in cells if c.key not in done]
    stale = resume.stale(todo)
    summary = CampaignSummary(
        results=str(results),
        spec=fingerprint,
        cells=len(cells),
        skipped=len(cells) - len(todo),
        stale=stale.cells,
        stale_rows=stale.rows,
        stale_unfingerprinted=stale.unfingerprinted,
        dropped_partial=resume.dropped_partial,
        other_specs=sorted(resume.other_specs),
        backend=getattr(backend, "describe", lambda: backend.name)(),
    )
    if on_start is not None:
        on_start(summary)
    rows = backend.run(fn, todo)
    try:
        with table:
            for cell, row in rows:
                full = {"cell": cell.key, "spec": fingerprint, **row}
                table.append(full)
                summary.ran += 1
                if full.get("status") != "ok":
                    summary.errors += 1
                if on_row is not None:
                    on_row(cell, full)
    except KeyboardInterrupt:
        summary.interrupted = True
    finally:
        rows.close()  # a backend's generator cancels what is still queued
        summary.elapsed_s = time.monotonic() - started
    return summary
