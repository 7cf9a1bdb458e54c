"""Shared pieces of the ``v2v`` command line: consoles, exit codes, input and
output helpers, and the one error type commands raise to stop cleanly.

Pretty output goes to stdout through :data:`out`, diagnostics to stderr
through :data:`err`; machine-readable output (``--json``) is written with
:func:`emit_json` so it is never wrapped or coloured.
"""

from __future__ import annotations

import contextlib
import enum
import json
import os
import sys
import tempfile
from pathlib import Path
from collections.abc import Iterator
from typing import Any, BinaryIO

from rich.console import Console

__all__ = [
    "CliError",
    "check_output",
    "progress_bar",
    "ExitCode",
    "emit_json",
    "err",
    "input_path",
    "open_output",
    "out",
    "read_input",
    "write_output",
]

out = Console(highlight=False, soft_wrap=True)
err = Console(stderr=True, highlight=False, soft_wrap=True)


class ExitCode(enum.IntEnum):
    OK = 0
    #: the command ran and found a failure (a frame rejected, a case failed)
    FAILURE = 1
    #: bad input or usage: the command could not do what was asked
    USAGE = 2
    #: interrupted by the user (Ctrl-C)
    INTERRUPTED = 130
    #: stopped by SIGTERM
    TERMINATED = 143


class CliError(Exception):
    """Stop the command with one readable line on stderr and an exit code."""

    def __init__(self, message: str, code: ExitCode = ExitCode.USAGE) -> None:
        super().__init__(message)
        self.code = code


def progress_bar(*columns: Any, **kwargs: Any) -> Any:
    """A rich progress bar drawn on stderr (:data:`err`) and cleared at the end.

    It never captures standard output or standard error: rich's default of
    redirecting them into the live display would send a command's JSON or
    table to the terminal's stderr, not to where the user piped stdout.
    Commands draw it only when stderr is a terminal.
    """
    from rich.progress import Progress

    kwargs.setdefault("console", err)
    kwargs.setdefault("transient", True)
    return Progress(*columns, redirect_stdout=False, redirect_stderr=False, **kwargs)


def read_input(path: str) -> bytes:
    """Bytes of a file, or of standard input when ``path`` is ``-``."""
    if path == "-":
        return sys.stdin.buffer.read()
    p = Path(path)
    if p.is_dir():
        raise CliError(f"{path}: is a directory, expected a file")
    try:
        return p.read_bytes()
    except FileNotFoundError:
        raise CliError(f"{path}: no such file") from None
    except OSError as exc:
        raise CliError(f"{path}: cannot read ({exc.strerror})") from None


#: The most of standard input a command spools to a temporary file (octets):
#: the file formats that need seeking (MCAP, pcapng) are read from a file.
STDIN_SPOOL_LIMIT = 16 << 30


@contextlib.contextmanager
def input_path(path: str, what: str = "input") -> Iterator[str]:
    """A path to read ``path`` from: itself, or for ``-`` a temporary file
    holding standard input, copied in 1 MiB chunks (constant memory, at
    most :data:`STDIN_SPOOL_LIMIT` octets) and removed afterwards."""
    if path != "-":
        yield path
        return
    fd, name = tempfile.mkstemp(prefix="v2v-stdin-", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as fh:
            total = 0
            while True:
                chunk = sys.stdin.buffer.read(1 << 20)
                if not chunk:
                    break
                total += len(chunk)
                if total > STDIN_SPOOL_LIMIT:
                    raise CliError(f"-: standard input is longer than {STDIN_SPOOL_LIMIT:,} octets; give the {what} as a file")
                fh.write(chunk)
        if total == 0:
            raise CliError(f"-: standard input is empty (expected the {what})")
        yield name
    finally:
        try:
            os.unlink(name)
        except OSError:
            pass


def open_output(path: str, *, force: bool) -> BinaryIO:
    """Open ``path`` for binary writing (``-`` is stdout); never overwrite
    an existing file unless ``force`` is given."""
    if path == "-":
        return sys.stdout.buffer
    p = Path(path)
    if p.exists() and not force:
        raise CliError(f"{path}: already exists (use --force to overwrite)")
    try:
        return p.open("wb")
    except OSError as exc:
        raise CliError(f"{path}: cannot write ({exc.strerror})") from None


def check_output(path: str, *, force: bool) -> None:
    """Refuse, before any work, an output file that exists (without
    ``force``) or whose directory is missing."""
    if path == "-":
        return
    p = Path(path)
    if p.exists() and not force:
        raise CliError(f"{path}: already exists (use --force to overwrite)")
    if p.is_dir():
        raise CliError(f"{path}: is a directory")
    if not (p.parent if str(p.parent) else Path(".")).is_dir():
        raise CliError(f"{path}: cannot write (no such directory {p.parent})")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_output(path: str, data: bytes, *, force: bool) -> None:
    """Write ``data`` to ``path`` (``-`` is stdout), refusing to overwrite.

    A file is written whole or not at all: into a temporary file beside it,
    flushed to disk, then renamed over ``path``; an interruption or a crash
    leaves the old file (or none), never a partial or empty one.  The file
    gets the mode an ordinary ``open()`` would give (0666 less the umask).
    """
    if path == "-":
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
        return
    p = Path(path)
    if p.exists() and not force:
        raise CliError(f"{path}: already exists (use --force to overwrite)")
    if p.is_dir():
        raise CliError(f"{path}: is a directory")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".part", dir=str(p.parent) if str(p.parent) else ".")
    except OSError as exc:
        raise CliError(f"{path}: cannot write ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, p)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise CliError(f"{path}: cannot write ({exc.strerror})") from None
        raise


def emit_json(obj: Any) -> None:
    """One compact JSON document on its own line on stdout."""
    sys.stdout.write(json.dumps(obj, separators=(",", ":"), sort_keys=False) + "\n")
    sys.stdout.flush()
