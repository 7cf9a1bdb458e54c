"""The results table: one CSV row per run, appended as each run finishes.

The table is tidy (one row per run, one column per parameter or metric) and
is its own checkpoint [CMP-003]:

- every row is written with one ``write`` call, flushed and ``fsync``-ed, so
  an interrupted campaign loses at most the runs still in flight;
- on reopening, a last line without its newline (a run cut off mid-write) is
  detected and dropped, and the cell keys of the complete rows are the runs
  already done, which a resumed campaign skips;
- a replay row's cell key carries the fingerprint of the link model's values
  it ran with; a row whose key differs from a cell's only there is *stale*
  (the profile was recalibrated since, or another toolkit version wrote it):
  it stays in the file, its cell runs again, and :meth:`Resume.stale` counts
  them so the caller can say so [CMP-006];
- each row carries the fingerprint of the campaign spec that produced it;
  reopening a file written under a different spec is refused unless the
  caller chooses to keep its matching rows (``force``) or start over
  (``new``) [CMP-004].

:func:`read_results` reads a table back with its columns typed.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from .calibration import current_link_fingerprint
from .spec import LINK_TASKS, key_link_fingerprint, run_key

__all__ = [
    "PARAM_COLUMNS",
    "ResultsError",
    "ResultsFile",
    "Resume",
    "Stale",
    "format_value",
    "read_results",
    "row_columns",
    "stale_link",
]

#: Columns every row starts with: the cell key, the spec fingerprint, the
#: outcome, and the cell's grid coordinates.
PARAM_COLUMNS = (
    "cell",
    "spec",
    "status",
    "task",
    "scenario",
    "density",
    "impairment",
    "fault",
    "auth",
    "seed",
    "duration",
    "aircraft",
    "link",
)
#: Columns every row ends with.
TAIL_COLUMNS = ("elapsed_s", "error")

_TEXT = {"cell", "spec", "status", "task", "scenario", "impairment", "fault", "link", "error"}
_INT = {"seed", "aircraft"}
_BOOL = {"auth"}


class ResultsError(Exception):
    """A results file cannot be used as asked; the message says why and what to do."""


def row_columns(metric_columns: Sequence[str]) -> list[str]:
    """The full header for a task with these metric columns."""
    clash = set(metric_columns) & (set(PARAM_COLUMNS) | set(TAIL_COLUMNS))
    if clash:
        raise ValueError(f"metric columns clash with the fixed columns: {sorted(clash)}")
    return [*PARAM_COLUMNS, *metric_columns, *TAIL_COLUMNS]


def format_value(value: Any) -> str:
    """One cell of the CSV: booleans as true/false, floats in full precision,
    None as empty, text on one line."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if value != value:
            return "nan"
        return repr(value)
    text = str(value)
    return " ".join(text.split()) if ("\n" in text or "\r" in text) else text


def parse_value(column: str, text: str) -> Any:
    """The typed value of one CSV cell (the inverse of :func:`format_value`)."""
    if column in _TEXT:
        return text
    if text == "":
        return None
    if column in _BOOL:
        if text in ("true", "false"):
            return text == "true"
        raise ValueError(f"column {column}: expected true or false, got {text!r}")
    if column in _INT:
        return int(text)
    return float(text)


@dataclass
class Stale:
    """Rows of a table that ran with other values of their link profile than
    this campaign's cells have [CMP-006]."""

    #: cells of the campaign that run again because their only rows are stale
    cells: int = 0
    #: the stale rows (they stay in the file)
    rows: int = 0
    #: of them, rows whose key has no link fingerprint (an older toolkit)
    unfingerprinted: int = 0
    #: the cells, as keys
    keys: set[str] = field(default_factory=set)

    def __bool__(self) -> bool:
        return self.rows > 0


@dataclass
class Resume:
    """What reopening a results file found."""

    #: rows already in the file, in file order
    rows: list[dict[str, str]] = field(default_factory=list)
    #: a half-written last line was found and removed
    dropped_partial: bool = False
    #: spec fingerprints found in the file other than the current one
    other_specs: set[str] = field(default_factory=set)

    def done(self, *, retry_errors: bool = False) -> set[str]:
        """Cell keys that need no new run."""
        return {
            r["cell"] for r in self.rows if r["status"] == "ok" or (r["status"] == "error" and not retry_errors)
        }

    def stale(self, cells: Iterable[Any]) -> Stale:
        """Of ``cells`` (the campaign's cells not done), those whose only rows
        for the same run ran under other link-model values: rows whose key
        differs from the cell's only in the link fingerprint [CMP-006]."""
        by_run: dict[str, list[str]] = {}
        for r in self.rows:
            by_run.setdefault(run_key(r["cell"]), []).append(r["cell"])
        found = Stale()
        for cell in cells:
            keys = by_run.get(run_key(cell.key), [])
            old = [k for k in keys if k != cell.key]
            if old and cell.key not in keys:  # a current row (an error to retry) is not stale
                found.cells += 1
                found.rows += len(old)
                found.unfingerprinted += sum(key_link_fingerprint(k) is None for k in old)
                found.keys.add(cell.key)
        return found


class ResultsFile:
    """An open results table, appending one row per finished run."""

    def __init__(self, path: Path, columns: Sequence[str], fh: IO[str]) -> None:
        self.path = path
        self.columns = list(columns)
        self._fh = fh

    @classmethod
    def open(
        cls,
        path: str | Path,
        columns: Sequence[str],
        fingerprint: str,
        *,
        force: bool = False,
        new: bool = False,
    ) -> tuple[ResultsFile, Resume]:
        """Open (creating, resuming or restarting) the table at ``path``.

        ``force`` keeps the rows of a file written under another spec (only
        rows whose cell key is in this campaign's grid count as done, and a
        key names every parameter of its run); ``new`` discards them.
        """
        p = Path(path)
        resume = Resume()
        if p.is_dir():
            raise ResultsError(f"{p}: is a directory, expected a results file")
        fh = cls._open(p)  # locked before anything is read or cut
        try:
            cls._resume(p, fh, columns, fingerprint, resume, force=force, new=new)
        except BaseException:
            fh.close()
            raise
        return cls(p, columns, fh), resume

    @staticmethod
    def _resume(
        p: Path,
        fh: IO[str],
        columns: Sequence[str],
        fingerprint: str,
        resume: Resume,
        *,
        force: bool,
        new: bool,
    ) -> None:
        raw = b"" if new else p.read_bytes()
        cut = raw.rfind(b"\n") + 1
        lines = raw[:cut].decode("utf-8", errors="replace").splitlines(keepends=True)
        if not lines:
            # A new file, --new, or only a partial header: start with the header.
            os.ftruncate(fh.fileno(), 0)
            fh.write(_line(columns))
            _sync(fh)
            return
        header = next(csv.reader([lines[0]]))
        if header != list(columns):
            raise ResultsError(
                f"{p}: its columns are not this campaign's ({_diff(header, columns)}); "
                "use --new to start it over, or write to another file with -o"
            )
        for n, fields in enumerate(csv.reader(lines[1:]), start=2):
            if len(fields) != len(columns):
                raise ResultsError(
                    f"{p}: line {n} has {len(fields)} fields, expected {len(columns)}; "
                    "the file is damaged (use --new to start it over)"
                )
            resume.rows.append(dict(zip(columns, fields)))
        specs = [r["spec"] for r in resume.rows]
        resume.other_specs = set(specs) - {fingerprint}
        if specs and specs[-1] != fingerprint and not force:
            raise ResultsError(
                f"{p}: was written by a different campaign spec (fingerprint {specs[-1]}, this spec is "
                f"{fingerprint}); use --force to keep its rows and go on under this spec, "
                "--new to start it over, or another file with -o"
            )
        if cut < len(raw):
            resume.dropped_partial = True
            os.ftruncate(fh.fileno(), cut)

    @staticmethod
    def _open(p: Path) -> IO[str]:
        try:
            fh = p.open("a", encoding="utf-8", newline="")
        except OSError as exc:
            raise ResultsError(f"{p}: cannot write ({exc.strerror})") from None
        try:
            import fcntl

            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # pragma: no cover - not POSIX
            pass
        except OSError:
            fh.close()
            raise ResultsError(f"{p}: in use by another running campaign") from None
        return fh

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row (missing columns empty, unknown ones refused) and
        make it durable before returning."""
        unknown = set(row) - set(self.columns)
        if unknown:
            raise ValueError(f"row has columns the table does not: {sorted(unknown)}")
        self._fh.write(_line(format_value(row.get(c)) for c in self.columns))
        _sync(self._fh)

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> ResultsFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _line(values: Iterable[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(list(values))
    return buf.getvalue()


def _sync(fh: IO[str]) -> None:
    fh.flush()
    try:
        os.fsync(fh.fileno())
    except OSError:  # pragma: no cover - e.g. a pipe
        pass


def _diff(have: Sequence[str], want: Sequence[str]) -> str:
    missing = [c for c in want if c not in have]
    extra = [c for c in have if c not in want]
    parts = []
    if missing:
        parts.append("missing " + ", ".join(missing))
    if extra:
        parts.append("unexpected " + ", ".join(extra))
    return "; ".join(parts) or "same columns in another order"


def read_results(path: str | Path, *, dedupe: bool = True) -> tuple[list[str], list[dict[str, Any]]]:
    """Read a results table: its header and its rows with typed values.

    A half-written last line is ignored.  With ``dedupe`` one row of each run
    is kept: rows of the same :func:`~.spec.run_key` are the same run (a cell
    re-run with ``--retry-errors`` appears twice, and so does one re-run
    because its row ran with other link-profile values).  The last row made
    with this toolkit's values of its link profile wins, or else the last row
    (so the rows kept are those a resumed campaign counts as done) [CMP-006].
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ResultsError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise ResultsError(f"{p}: is a directory, expected a results file") from None
    except OSError as exc:
        raise ResultsError(f"{p}: cannot read ({exc.strerror})") from None
    cut = raw.rfind(b"\n") + 1
    try:
        text = raw[:cut].decode("utf-8")
    except UnicodeDecodeError:
        raise ResultsError(f"{p}: not a results table (not UTF-8 text)") from None
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if not header or not set(PARAM_COLUMNS) <= set(header):
        raise ResultsError(f"{p}: not a campaign results table (its header lacks {', '.join(PARAM_COLUMNS)})")
    rows: list[dict[str, Any]] = []
    for n, fields in enumerate(reader, start=2):
        if len(fields) != len(header):
            raise ResultsError(f"{p}: line {n} has {len(fields)} fields, expected {len(header)}")
        try:
            rows.append({c: parse_value(c, v) for c, v in zip(header, fields)})
        except ValueError as exc:
            raise ResultsError(f"{p}: line {n}: {exc}") from None
    if dedupe:
        rows = _latest(rows)
    return header, rows


def _latest(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per run, in the order of the rows kept (see :func:`read_results`)."""
    last: dict[str, tuple[bool, int, dict[str, Any]]] = {}
    cache: dict[tuple[str, str], str | None] = {}
    for n, r in enumerate(rows):
        run = run_key(r["cell"])
        current = not stale_link(r, cache)
        kept = last.get(run)
        if kept is None or current or not kept[0]:
            last[run] = (current, n, r)
    return [r for _, _, r in sorted(last.values(), key=lambda v: v[1])]


def stale_link(row: Mapping[str, Any], cache: dict[tuple[str, str], str | None] | None = None) -> bool:
    """Whether a row of a task that runs the link model (replay, congestion,
    context) ran with other link-model values than its profile
    and impairment class have in this toolkit (or carries no fingerprint, or
    names a profile unknown here) [CMP-006].  ``cache`` keeps the current
    fingerprints over the rows of one table."""
    if row.get("task") not in LINK_TASKS:
        return False
    which = (str(row.get("link")), str(row.get("impairment")))
    if cache is None:
        cache = {}
    if which not in cache:
        cache[which] = current_link_fingerprint(*which)
    here = cache[which]
    return here is None or key_link_fingerprint(str(row["cell"])) != here
