"""Frame sources: a capture, a trace, hex lines or raw bytes -> frames, streaming.

:func:`detect_format` names the format from the first octets [DEC-001]:

==========  =====================================================
``pcap``    magic a1b2c3d4 / d4c3b2a1 (µs) or a1b23c4d / 4d3cb2a1 (ns)
``pcapng``  a Section Header Block, 0a0d0d0a
``mcap``    89 4d 43 41 50 30 0d 0a (an MCAP file: a v2vproto trace)
``hex``     printable text whose first line (``#`` comment lines aside) is
            hex digits: one frame per line (spaces, colons, ``0x`` allowed)
``raw``     anything else: the whole input is one frame
==========  =====================================================

:class:`FrameSource` iterates :class:`SourceFrame` items (one per record, in
file order, constant memory) and, last, at most one :class:`SourceEnd` when
the input stopped early (truncated or corrupt).  It never raises for a frame:
a record it cannot unwrap is a :class:`SourceFrame` with ``error`` set.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import IO, Any

__all__ = [
    "FORMATS",
    "MAX_RAW_FRAME",
    "FrameSource",
    "SourceEnd",
    "SourceError",
    "SourceFrame",
    "detect_format",
    "hex_line",
]

FORMATS = ("pcap", "pcapng", "mcap", "hex", "raw")

_PCAP_MAGICS = (b"\xa1\xb2\xc3\xd4", b"\xd4\xc3\xb2\xa1", b"\xa1\xb2\x3c\x4d", b"\x4d\x3c\xb2\xa1")
_PCAPNG_MAGIC = b"\x0a\x0d\x0d\x0a"
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_HEX_LINE = re.compile(rb"^(0x)?[0-9a-fA-F:\s]*$")
_TEXT = re.compile(rb"^[\x20-\x7e\t\r\n]*$")
#: A raw input is one frame; anything larger cannot be one.
MAX_RAW_FRAME = 1 << 20
_DETECT_WINDOW = 1 << 16
#: Comment prefixes ``v2v trace export`` writes into pcapng packets.
LABEL_PREFIX = "v2v-label "
META_PREFIX = "v2v-trace "


def hex_line(line: bytes) -> bytes | None:
    """The octets of one line of hex input [DEC-001], or None for a blank or
    ``#`` comment line.  Spaces, tabs, colons and a leading ``0x`` are allowed;
    anything else is a ValueError naming the line."""
    stripped = line.strip()
    if not stripped or stripped.startswith(b"#"):
        return None
    text = stripped.replace(b":", b"").replace(b" ", b"").replace(b"\t", b"")
    if text[:2].lower() == b"0x":
        text = text[2:]
    try:
        return bytes.fromhex(text.decode("ascii"))
    except ValueError:  # UnicodeDecodeError included
        raise ValueError(f"line is not an even number of hex digits: {stripped[:40]!r}") from None


class SourceError(Exception):
    """The input cannot be read at all (one line for the user)."""

    def __init__(self, message: str, rule: str = "DEC-001") -> None:
        super().__init__(f"{message} [{rule}]")
        self.rule = rule


@dataclass(slots=True)
class SourceFrame:
    """One frame of the input, before decoding."""

    index: int  # 0-based: record number in a capture, frame number in hex/raw/MCAP
    data: bytes | None  # the WSM data (IEEE 1609.2 Data) or a bare V2vPdu; None when unreadable
    rx_ns: int | None = None  # receive time, Unix ns (capture timestamp, MCAP log_time)
    tx_ns: int | None = None  # transmit time, Unix ns, where the input records it
    receiver: int | None = None
    label: dict[str, Any] | None = None  # ground truth a trace or its export carries
    link: dict[str, Any] | None = None  # encapsulation, src, dst, psid, radio
    error: dict[str, Any] | None = None  # {"stage", "path", "reason", "rule"} when unreadable
    not_wsmp: bool = False  # a capture record that is simply not WSMP (ARP, other UDP port)
    # for --annotate: the record as read
    raw: bytes | None = None
    linktype: int | None = None
    comments: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class SourceEnd:
    """The input ended early: ``kind`` is ``"truncated"`` or ``"corrupt"``."""

    kind: str
    message: str
    rule: str
    records: int


def detect_format(head: bytes) -> str:
    """The format of an input from its first octets (see the module docstring)."""
    if head[:4] in _PCAP_MAGICS:
        return "pcap"
    if head[:4] == _PCAPNG_MAGIC:
        return "pcapng"
    if head[:8] == _MCAP_MAGIC or (len(head) < 8 and head and _MCAP_MAGIC.startswith(head) and len(head) >= 5):
        return "mcap"
    text = head
    if len(head) == _DETECT_WINDOW:  # the window may cut the last line
        text = head[: head.rfind(b"\n") + 1] or head
    if not _TEXT.match(text):
        return "raw"
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith(b"#")]
    # Text whose first frame line is hex digits: hex lines (a later bad line
    # is that frame's error, not a reason to read the file as one raw frame).
    if lines and _HEX_LINE.match(lines[0]) and any(c in b"0123456789abcdefABCDEF" for c in lines[0]):
        return "hex"
    return "raw"


@cache
def _raw_keeping_reader() -> type:
    """A :class:`~v2vproto.capture.CaptureReader` that also remembers each
    record's raw octets and link type (what --annotate writes back)."""
    from ..capture import CaptureReader

    class RawKeepingReader(CaptureReader):
        last_raw: bytes | None = None
        last_linktype: int | None = None

        def _record(self, index: int, raw: bytes, ts_ns: int, linktype: int, *rest: Any) -> Any:  # type: ignore[override]
            self.last_raw, self.last_linktype = raw, linktype
            return super()._record(index, raw, ts_ns, linktype, *rest)

    return RawKeepingReader


class FrameSource:
    """Frames of one input (a path, or ``-`` for standard input).

    ``format`` is forced or detected; ``metadata`` is the v2vproto trace
    metadata when the input carries it (an MCAP trace: at once; a pcapng from
    ``v2v trace export``: after its first frame); ``truth`` the trace's
    ground-truth link counts (MCAP only).  ``progress()`` is (octets read,
    total octets) for a progress bar.
    """

    def __init__(self, path: str, fmt: str | None = None, *, keep_raw: bool = False) -> None:
        self.name = path
        self._tmp: str | None = None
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
        if fmt is not None and fmt not in FORMATS:
            raise SourceError(f"unknown format {fmt!r} (one of {', '.join(FORMATS)})")
        self.format = fmt or detect_format(head)
        self.detected = fmt is None
        self.keep_raw = keep_raw
        self.metadata: dict[str, Any] | None = None
        self.truth: dict[str, Any] | None = None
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

    # -- iteration -------------------------------------------------------------

    def __iter__(self) -> Iterator[SourceFrame | SourceEnd]:
        if self.format in ("pcap", "pcapng"):
            return self._capture()
        if self.format == "mcap":
            return self._mcap()
        if self.format == "hex":
            return self._hex()
        return self._raw()

    def _raw(self) -> Iterator[SourceFrame | SourceEnd]:
        if self.size == 0:
            raise SourceError("input is empty")
        if self.size > MAX_RAW_FRAME:
            raise SourceError(f"{self.name}: {self.size} octets is too large for one raw frame (is it a capture? try --format)")
        data = self._fh.read()
        self.records = 1
        yield SourceFrame(0, data)

    def _hex(self) -> Iterator[SourceFrame | SourceEnd]:
        index = 0
        for line in self._fh:  # one line in memory at a time
            try:
                data = hex_line(line)
            except ValueError as exc:
                frame = SourceFrame(index, None, error={"stage": "input", "path": "", "reason": str(exc), "rule": "ENC-002"})
            else:
                if data is None:
                    continue
                frame = SourceFrame(index, data)
            self.records += 1
            yield frame
            index += 1

    def _capture(self) -> Iterator[SourceFrame | SourceEnd]:
        from ..capture import CaptureError, CaptureTruncated, FrameError, WsmRecord

        try:
            reader = _raw_keeping_reader()(self._fh)
        except CaptureTruncated as exc:
            yield SourceEnd("truncated", exc.message, exc.rule, 0)
            return
        except CaptureError as exc:
            raise SourceError(exc.message, exc.rule) from None
        for item in reader:
            if isinstance(item, WsmRecord):
                m = item.meta
                self.records += 1
                sf = SourceFrame(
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
                )
                self._read_comments(sf)
            elif isinstance(item, FrameError):
                self.records += 1
                sf = SourceFrame(
                    item.index,
                    None,
                    rx_ns=item.timestamp_ns or None,
                    error={"stage": "link", "path": "", "reason": item.message, "rule": item.rule, "offset": item.offset},
                    not_wsmp=item.not_wsmp,
                )
            else:  # CaptureTruncated / CaptureCorrupt: always last
                kind = "truncated" if isinstance(item, CaptureTruncated) else "corrupt"
                yield SourceEnd(kind, item.message, item.rule, getattr(item, "records", self.records))
                return
            if self.keep_raw:
                sf.raw, sf.linktype = reader.last_raw, reader.last_linktype
            yield sf

    def _read_comments(self, sf: SourceFrame) -> None:
        """The ``v2v trace export`` comments: the trace metadata (first packet)
        and each packet's label, receiver and transmit time [TRC-071]."""
        for c in sf.comments:
            if c.startswith(LABEL_PREFIX):
                try:
                    lab = json.loads(c[len(LABEL_PREFIX) :])
                except ValueError:
                    continue
                if isinstance(lab, dict):
                    if isinstance(lab.get("receiver"), int):
                        sf.receiver = lab.pop("receiver")
                    if isinstance(lab.get("txNs"), int):
                        sf.tx_ns = lab.pop("txNs")
                    sf.label = lab
            elif c.startswith(META_PREFIX) and self.metadata is None:
                try:
                    meta = json.loads(c[len(META_PREFIX) :])
                except ValueError:
                    continue
                if isinstance(meta, dict):
                    self.metadata = meta

    # -- MCAP traces -----------------------------------------------------------

    def _open_mcap(self) -> None:
        from ..traces import TraceError, read_metadata

        try:
            self.metadata, self.truth, _stats = read_metadata(self.path)
        except TraceError as exc:
            raise SourceError(f"{self.name}: {exc.args[0]}", exc.rule) from None

    def _mcap(self) -> Iterator[SourceFrame | SourceEnd]:
        from ..traces import TraceError, iter_trace

        index = 0
        try:
            for item in iter_trace(self.path):
                label = json.loads(item.label.to_json(item.index)) if item.label is not None else None
                self.records += 1
                yield SourceFrame(index, item.frame, rx_ns=item.rx_ns, tx_ns=item.tx_ns, receiver=item.receiver, label=label)
                index += 1
        except TraceError as exc:
            yield SourceEnd("corrupt", f"{self.name}: {exc.args[0]} (after {index} frame(s))", exc.rule, index)
