"""Any input -> :class:`FrameRecord` items: the one record type of frame I/O.

:class:`FrameSource` opens an input (a path, or ``-`` for standard input),
detects its format (:func:`~.formats.detect_format`, or forced) and streams
it through that format's one reader:

* pcap / pcapng -- :mod:`.pcap` (records), :mod:`.link` (down to the WSM
  data), :mod:`.comments` (the trace-in-pcapng comments);
* MCAP -- :mod:`.mcap` (a v2vproto trace, version 1 or 2);
* hex -- one frame per line, read in bounded pieces;
* raw -- the whole input is one frame (at most :data:`MAX_RAW_FRAME`).

It yields :class:`FrameRecord` items (one per record, in file order,
constant memory) and, last, at most one :class:`SourceEnd` when the input
stopped early (truncated or corrupt).  It never raises for a frame: a
record it cannot unwrap is a FrameRecord with ``error`` set.  Whatever an
input declares, reading it costs at most :data:`MEMORY_BUDGET` of memory
and time linear in its size [DEC-040].
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from .comments import read_comments
from .errors import CaptureError, CaptureTruncated, FrameError
from .formats import FORMATS, detect_format, hex_line
from .metadata import GroundTruth, ground_truth
from .pcap import CaptureReader, RawRecord, unwrap_record

__all__ = [
    "MAX_HEX_LINE",
    "MAX_RAW_FRAME",
    "MEMORY_BUDGET",
    "FrameRecord",
    "FrameSource",
    "SourceEnd",
    "SourceError",
    "SourceFrame",
]

#: What reading any one input may cost in memory, whatever it declares [DEC-040].
MEMORY_BUDGET = 256 << 20
#: A raw input is one frame; anything larger cannot be one.
MAX_RAW_FRAME = 1 << 20
#: The longest hex line read: two digits per octet of the largest raw frame,
#: with room for separators; a longer line is that frame's error [DEC-043].
MAX_HEX_LINE = 4 * MAX_RAW_FRAME
_DETECT_WINDOW = 1 << 16
_READ = 1 << 20


class SourceError(Exception):
    """The input cannot be read at all (one line for the user)."""

    def __init__(self, message: str, rule: str = "DEC-001") -> None:
        super().__init__(f"{message} [{rule}]")
        self.rule = rule


@dataclass(slots=True)
class FrameRecord:
    """One frame of an input, before decoding: what every reader yields."""

    index: int  # 0-based: record number in a capture, frame number in hex/raw/MCAP
    data: bytes | None  # the WSM data (IEEE 1609.2 Data) or a bare V2vPdu; None when unreadable
    rx_ns: int | None = None  # receive time, Unix ns (capture timestamp, MCAP log_time)
    tx_ns: int | None = None  # transmit time, Unix ns, where the input records it
    receiver: int | None = None
    label: dict[str, Any] | None = None  # ground truth a trace or its export carries
    link: dict[str, Any] | None = None  # encapsulation, src, dst, psid, radio
    error: dict[str, Any] | None = None  # {"stage", "path", "reason", "rule"} when unreadable
    not_wsmp: bool = False  # a capture record that is simply not WSMP (ARP, other UDP port)
    # the record as stored (captures): what --annotate writes back
    raw: bytes | None = None
    linktype: int | None = None
    comments: tuple[str, ...] = ()
    interface: str | None = None
    metadata: dict[str, Any] | None = None  # trace metadata this record carried (an export's first packet)


#: The name ``v2vproto.decoding`` has always used.
SourceFrame = FrameRecord


@dataclass(frozen=True, slots=True)
class SourceEnd:
    """The input ended early: ``kind`` is ``"truncated"`` or ``"corrupt"``."""

    kind: str
    message: str
    rule: str
    records: int


def _hex_lines(fh: IO[bytes]) -> Iterator[tuple[int, bytes | None, int]]:
    """(line number, the line or None when longer than MAX_HEX_LINE, its
    length) of a text stream, read in pieces: memory is one line of at most
    MAX_HEX_LINE octets, whatever the file [DEC-043]."""
    lineno = 0
    parts: list[bytes] = []
    held = 0
    too_long = False
    while True:
        piece = fh.read(_READ)
        if not piece:
            break
        start = 0
        while True:
            nl = piece.find(b"\n", start)
            if nl < 0:
                rest = piece[start:]
                held += len(rest)
                if held > MAX_HEX_LINE:
                    too_long, parts = True, []
                elif not too_long:
                    parts.append(rest)
                break
            seg = piece[start:nl]
            held += len(seg)
            lineno += 1
            if too_long or held > MAX_HEX_LINE:
                yield lineno, None, held
            else:
                parts.append(seg)
                yield lineno, b"".join(parts), held
            parts, held, too_long = [], 0, False
            start = nl + 1
    if held or parts:
        lineno += 1
        yield lineno, (None if too_long or held > MAX_HEX_LINE else b"".join(parts)), held


class FrameSource:
    """Frames of one input (a path, or ``-`` for standard input).

    ``format`` is forced or detected; ``metadata`` is the v2vproto trace
    metadata when the input carries it (an MCAP trace: at once; a pcapng from
    ``v2v trace export``: after its first frame); ``truth`` the trace's
    ground-truth link counts (MCAP only); ``warnings`` what the reader
    skipped (bad chunks), in order.  ``progress()`` is (octets read, total
    octets) for a progress bar.
    """

    def __init__(self, path: str, fmt: str | None = None, *, keep_raw: bool = False) -> None:
        self.name = path
        self._tmp: str | None = None
        if fmt is not None and fmt not in FORMATS:
            raise SourceError(f"unknown format {fmt!r} (one of {', '.join(FORMATS)})")
        if path == "-":
            self.path = self._spool_stdin()
        else:
            p = Path(path)
            if p.is_dir():
                raise SourceError(f"{path}: is a directory, expected a file")
            if not p.exists():
                raise SourceError(f"{path}: no such file")
            self.path = str(p)
        try:
            self._fh: IO[bytes] = open(self.path, "rb")
        except OSError as exc:
            raise SourceError(f"{path}: cannot read ({exc.strerror})") from None
        self.size = os.fstat(self._fh.fileno()).st_size
        head = self._fh.read(_DETECT_WINDOW)
        self._fh.seek(0)
        self.format = fmt or detect_format(head)
        self.detected = fmt is None
        self.keep_raw = keep_raw
        self.metadata: dict[str, Any] | None = None
        self.truth: dict[str, Any] | None = None
        self.warnings: list[str] = []
        self.records = 0
        if self.format == "mcap":
            self._open_mcap()

    # -- plumbing --------------------------------------------------------------

    def _spool_stdin(self) -> str:
        """Standard input into a temporary file, chunk by chunk (constant memory;
        the capture readers need to seek)."""
        fd, name = tempfile.mkstemp(prefix="v2v-decode-", suffix=".stdin")
        self._tmp = name
        with os.fdopen(fd, "wb") as out:
            shutil.copyfileobj(sys.stdin.buffer, out, 1 << 20)
        return name

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()
        if self._tmp is not None:
            try:
                os.unlink(self._tmp)
            except OSError:
                pass
            self._tmp = None

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def progress(self) -> tuple[int, int]:
        try:
            pos = self._fh.tell() if not self._fh.closed else self.size
        except (OSError, ValueError):
            pos = self.size
        return min(pos, self.size), self.size

    def same_file(self, other: str) -> bool:
        """Whether ``other`` names this input (for --annotate's refusal)."""
        if self.name == "-":
            return False
        try:
            return os.path.samefile(self.path, other)
        except OSError:
            return Path(self.path).resolve() == Path(other).resolve()

    @property
    def ground_truth(self) -> GroundTruth | None:
        return ground_truth(self.truth)

    # -- iteration -------------------------------------------------------------

    def __iter__(self) -> Iterator[FrameRecord | SourceEnd]:
        if self.format in ("pcap", "pcapng"):
            return self._capture()
        if self.format == "mcap":
            return self._mcap()
        if self.format == "hex":
            return self._hex()
        return self._raw()

    def _raw(self) -> Iterator[FrameRecord | SourceEnd]:
        if self.size == 0:
            raise SourceError("input is empty")
        if self.size > MAX_RAW_FRAME:
            raise SourceError(f"{self.name}: {self.size} octets is too large for one raw frame (is it a capture? try --format)", "DEC-040")
        data = self._fh.read(MAX_RAW_FRAME + 1)
        self.records = 1
        yield FrameRecord(0, data)

    def _hex(self) -> Iterator[FrameRecord | SourceEnd]:
        index = 0
        for lineno, line, length in _hex_lines(self._fh):
            if line is None:
                reason = f"line {lineno}: {length} octets is longer than any frame's hex ({MAX_HEX_LINE} at most)"
                frame = FrameRecord(index, None, error={"stage": "input", "path": "", "reason": reason, "rule": "DEC-043"})
            else:
                try:
                    data = hex_line(line, lineno)
                except ValueError as exc:
                    frame = FrameRecord(index, None, error={"stage": "input", "path": "", "reason": str(exc), "rule": "ENC-002"})
                else:
                    if data is None:
                        continue
                    frame = FrameRecord(index, data)
            self.records += 1
            yield frame
            index += 1

    def _capture(self) -> Iterator[FrameRecord | SourceEnd]:
        try:
            reader = CaptureReader(self._fh)
        except CaptureTruncated as exc:
            yield SourceEnd("truncated", exc.message, exc.rule, 0)
            return
        except CaptureError as exc:
            raise SourceError(exc.message, exc.rule) from None
        for item in reader:
            if isinstance(item, RawRecord):
                self.records += 1
                got = unwrap_record(item)
                if isinstance(got, FrameError):
                    sf = self._frame_error(got)
                else:
                    m = got.meta
                    sf = FrameRecord(
                        m.index,
                        m.data,
                        rx_ns=m.timestamp_ns,
                        link={
                            "encapsulation": m.encapsulation,
                            "src": m.src,
                            "dst": m.dst,
                            "psid": m.psid,
                            **({"radio": m.radio} if m.radio else {}),
                        },
                        comments=m.comments,
                        interface=m.interface,
                    )
                    self._read_comments(sf)
                if self.keep_raw:
                    sf.raw, sf.linktype = item.data, item.linktype
                    sf.comments, sf.interface = item.comments, item.interface
            elif isinstance(item, FrameError):
                self.records += 1
                sf = self._frame_error(item)
            else:  # CaptureTruncated / CaptureCorrupt: always last
                kind = "truncated" if isinstance(item, CaptureTruncated) else "corrupt"
                yield SourceEnd(kind, item.message, item.rule, getattr(item, "records", self.records))
                return
            yield sf

    @staticmethod
    def _frame_error(item: FrameError) -> FrameRecord:
        return FrameRecord(
            item.index,
            None,
            rx_ns=item.timestamp_ns or None,
            error={"stage": "link", "path": "", "reason": item.detail, "rule": item.rule, "offset": item.offset},
            not_wsmp=item.not_wsmp,
        )

    def _read_comments(self, sf: FrameRecord) -> None:
        """The ``v2v trace export`` comments: the trace metadata (first packet)
        and each packet's label, receiver and transmit time [TRC-071]."""
        if not sf.comments:
            return
        got = read_comments(sf.comments, strict=False)
        if got.label_json is not None:
            sf.label = got.label_json
            sf.receiver = got.receiver
            sf.tx_ns = got.tx_ns
        if got.metadata is not None:
            sf.metadata = got.metadata
            if self.metadata is None:
                self.metadata = got.metadata

    # -- MCAP traces -----------------------------------------------------------

    def _open_mcap(self) -> None:
        from .mcap import TraceError, read_metadata

        try:
            self.metadata, self.truth, _stats = read_metadata(self.path)
        except TraceError as exc:
            raise SourceError(f"{self.name}: {exc.args[0]}", exc.rule) from None

    def _mcap(self) -> Iterator[FrameRecord | SourceEnd]:
        from .mcap import TraceError, TraceTruncated, _with_distance, scan_trace

        index = 0
        try:
            for rid, seq, rx, tx, frame, label, dist in scan_trace(self.path, warn=self.warnings.append):
                lab = None if label is None else json.loads(_with_distance(label, dist).to_json(seq))
                self.records += 1
                yield FrameRecord(index, frame, rx_ns=rx, tx_ns=tx, receiver=rid, label=lab)
                index += 1
        except TraceTruncated as exc:
            yield SourceEnd("truncated", f"{self.name}: {exc.args[0]}", exc.rule, index)
        except TraceError as exc:
            yield SourceEnd("corrupt", f"{self.name}: {exc.args[0]} (after {index} frame(s))", exc.rule, index)
