"""The trace file: MCAP with a fixed topic layout [TRC-001]..[TRC-007].

Layout of a version 2 trace (spec/traces.md)::

    profile           "v2vproto"
    metadata          "v2v.trace"          scenario, link, faults, receivers, PKI, time base
                      "v2v.trace.summary"  (at the end) ground-truth link counts, frames by label
    /v2v/scenario     json (jsonschema v2v.TraceMetadata)  the "v2v.trace" metadata again
    /v2v/labels       json (jsonschema v2v.Label)          one message per distinct label, before
                                                           its first use: {"id": N, ...}
    /v2v/rx/<id>/frames  cdr (omgidl v2v::RxFrame)         one message per received frame: its
                                                           distance, its label's ID and the
                                                           IEEE 1609.2 envelope; log_time =
                                                           receive time, publish_time = transmit
                                                           time, sequence = index on this receiver

Version 1 traces (``v2v-trace/1``: schemaless channels, the label of each
frame as JSON on ``/v2v/rx/<id>/labels``) are still read.

Times are nanoseconds since the Unix epoch (UTC), the MCAP convention; the
trace metadata records the leap-second offset that converts them to the
station's Time64 [TRC-003].

:class:`TraceWriter` writes messages as they come (the MCAP writer keeps one
chunk in memory).  :func:`scan_trace` / :func:`iter_trace` stream them back.
The reader walks the MCAP records itself, one chunk at a time (the mcap
library's readers parse each record in Python and cost several times more
per frame), and holds every input to the hostile-input budget [DEC-040]:
a chunk is decompressed only up to the uncompressed size it declares and
never beyond :data:`MAX_CHUNK` [DEC-041], its CRC is checked (a chunk that
fails is skipped with a warning, never used), and a file cut short yields
its frames up to the cut, then :class:`TraceTruncated` [DEC-042].
"""

from __future__ import annotations

import json
import math
import os
import re
import struct
import zlib
from collections.abc import Callable, Container, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, Any

from ..reasons import Reason
from ..security.time import EPOCH_UNIX
from ..traces.labels import Label
from .formats import MCAP_MAGIC

__all__ = [
    "FRAME_ENCODING",
    "FRAME_SCHEMA",
    "LABELS_TOPIC",
    "LABEL_ENCODING",
    "LABEL_SCHEMA",
    "MAX_CHUNK",
    "PROFILE",
    "SCENARIO_SCHEMA",
    "TRACE_FORMAT",
    "TRACE_FORMAT_V1",
    "RxFrame",
    "TraceError",
    "TraceTruncated",
    "TraceWriter",
    "frames_topic",
    "iter_trace",
    "labels_topic",
    "read_metadata",
    "scan_trace",
    "time64_to_unix_ns",
    "unix_ns_to_time64",
]

PROFILE = "v2vproto"
TRACE_FORMAT = "v2v-trace/2"
TRACE_FORMAT_V1 = "v2v-trace/1"
TRACE_FORMATS = (TRACE_FORMAT_V1, TRACE_FORMAT)
FRAME_ENCODING = "cdr"
FRAME_ENCODING_V1 = "v2v-1609dot2"
LABEL_ENCODING = "json"
SCENARIO_TOPIC = "/v2v/scenario"
LABELS_TOPIC = "/v2v/labels"
META_TRACE = "v2v.trace"
META_SUMMARY = "v2v.trace.summary"

#: The hard cap on a chunk, compressed or not, and on any other record the
#: reader reads into memory [DEC-041]: with one chunk in memory at a time,
#: reading a trace stays well inside the 256 MiB budget [DEC-040].
MAX_CHUNK = 64 << 20
#: The most distinct labels a trace may have [TRC-006].
MAX_LABELS = 1 << 18

#: The frames channel's schema (OMG IDL; messages are little-endian CDR).
FRAME_SCHEMA_NAME = "v2v::RxFrame"
FRAME_SCHEMA = """\
// One received frame of a v2vproto trace (spec/traces.md TRC-001).
module v2v {
  struct RxFrame {
    double distance_m;        // sender-receiver distance at transmit time; NaN if unknown
    uint32 label;             // the id of its label on /v2v/labels
    sequence<uint8> envelope; // the IEEE 1609.2 envelope octets as received
  };
};
"""
LABEL_SCHEMA_NAME = "v2v.Label"
LABEL_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "v2v.Label",
    "description": "One distinct ground-truth label of a v2vproto trace (spec/traces.md TRC-030); frames refer to it by id.",
    "type": "object",
    "required": ["id", "kind", "message", "sender", "invalid", "expect"],
    "properties": {
        "id": {"type": "integer", "minimum": 0},
        "kind": {"type": "string"},
        "variant": {"type": "string"},
        "message": {"type": "string"},
        "sender": {"type": "integer"},
        "invalid": {"type": "boolean"},
        "expect": {
            "type": "object",
            "required": ["outcomes", "reason"],
            "properties": {
                "outcomes": {"type": "array", "items": {"enum": ["ACCEPT", "DEGRADE", "REJECT"]}},
                "reason": {"type": ["string", "null"]},
            },
            "additionalProperties": False,
        },
    },
    "additionalProperties": False,
}
SCENARIO_SCHEMA_NAME = "v2v.TraceMetadata"
SCENARIO_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "v2v.TraceMetadata",
    "description": "The v2v.trace metadata of a v2vproto trace (spec/traces.md TRC-002).",
    "type": "object",
    "required": ["format", "scenario", "link", "faults", "receivers", "pki", "timeBase"],
    "properties": {
        "format": {"const": TRACE_FORMAT},
        "scenario": {"type": "object"},
        "link": {"type": "object"},
        "faults": {"type": "object"},
        "receivers": {"type": "array", "items": {"type": "integer"}},
        "pki": {"type": "object"},
        "timeBase": {
            "type": "object",
            "required": ["leapSeconds", "startTime64"],
            "properties": {"leapSeconds": {"type": "integer"}, "startTime64": {"type": "integer"}},
        },
    },
}

_CDR_HEADER = b"\x00\x01\x00\x00"  # CDR, little-endian
_CDR_FRAME = struct.Struct("<dII")  # distance_m, label, envelope length
_NO_LABEL = 0xFFFFFFFF


def frames_topic(receiver: int) -> str:
    return f"/v2v/rx/{receiver}/frames"


def labels_topic(receiver: int) -> str:
    """The per-receiver label channel of a version 1 trace."""
    return f"/v2v/rx/{receiver}/labels"


class TraceError(Exception):
    """A trace file cannot be read or written."""

    def __init__(self, message: str, *, reason: Reason = Reason.INVALID_INPUT, rule: str = "TRC-001") -> None:
        super().__init__(message)
        self.reason = reason
        self.rule = rule

    def __str__(self) -> str:
        return f"{self.args[0]} [{self.rule}]"


class TraceTruncated(TraceError):
    """The trace ends before its footer: the frames up to the cut were read [DEC-042]."""

    def __init__(self, message: str, *, frames: int = 0) -> None:
        super().__init__(message, rule="DEC-042")
        self.frames = frames


def time64_to_unix_ns(time64: int, leap_seconds: int) -> int:
    """Unix nanoseconds of a Time64 (µs, TAI since 2004) [TRC-003]."""
    return (int(time64) - leap_seconds * 1_000_000) * 1000 + EPOCH_UNIX * 1_000_000_000


def unix_ns_to_time64(unix_ns: int, leap_seconds: int) -> int:
    """Time64 of Unix nanoseconds (truncated to the microsecond) [TRC-003]."""
    return (int(unix_ns) - EPOCH_UNIX * 1_000_000_000) // 1000 + leap_seconds * 1_000_000


@dataclass(frozen=True, slots=True)
class RxFrame:
    """One received frame of a trace."""

    receiver: int
    rx_ns: int
    tx_ns: int
    frame: bytes
    label: Label | None
    index: int


def _base(label: Label) -> Label:
    """A label without what varies per frame (its distance, its first transmit time)."""
    return Label(label.kind, label.message, label.sender, label.invalid, label.outcomes, label.reason, label.variant)


def label_entry(lid: int, label: Label) -> dict[str, Any]:
    """The ``/v2v/labels`` message of a label."""
    d: dict[str, Any] = {"id": lid, "kind": label.kind}
    if label.variant:
        d["variant"] = label.variant
    d["message"] = label.message
    d["sender"] = label.sender
    d["invalid"] = label.invalid
    d["expect"] = {"outcomes": list(label.outcomes), "reason": label.reason}
    return d


def _label_from_entry(d: Any) -> tuple[int, Label]:
    if not isinstance(d, dict):
        raise ValueError("not a JSON object")
    lid = d["id"]
    if not isinstance(lid, int) or isinstance(lid, bool) or not 0 <= lid < _NO_LABEL:
        raise ValueError(f"id {lid!r} is not a label id")
    exp = d.get("expect") or {}
    return lid, Label(
        kind=str(d["kind"]),
        message=str(d.get("message", "")),
        sender=int(d.get("sender", 0)),
        invalid=bool(d.get("invalid", False)),
        outcomes=tuple(exp.get("outcomes") or ("ACCEPT", "DEGRADE", "REJECT")),
        reason=exp.get("reason"),
        variant=d.get("variant"),
    )


def _json(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":"), sort_keys=True).encode()


class TraceWriter:
    """Write a version 2 trace, streaming (use as a context manager)."""

    def __init__(
        self,
        output: str | os.PathLike[str] | IO[bytes],
        metadata: dict[str, Any],
        receivers: list[int],
        *,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
    ) -> None:
        from mcap.writer import CompressionType, Writer

        metadata = {**metadata, "format": TRACE_FORMAT}
        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}[compression]
        self._own = not hasattr(output, "write")
        self._fh: IO[bytes] = open(output, "wb") if self._own else output  # type: ignore[arg-type]
        self._w = Writer(self._fh, compression=kind, chunk_size=chunk_size)
        self._w.start(profile=PROFILE, library="v2vproto")
        self.metadata = metadata
        self._leaps = int(metadata["timeBase"]["leapSeconds"])
        self._w.add_metadata(META_TRACE, {k: json.dumps(v, separators=(",", ":"), sort_keys=True) for k, v in metadata.items()})
        scenario_schema = self._w.register_schema(SCENARIO_SCHEMA_NAME, "jsonschema", _json(SCENARIO_SCHEMA))
        label_schema = self._w.register_schema(LABEL_SCHEMA_NAME, "jsonschema", _json(LABEL_SCHEMA))
        frame_schema = self._w.register_schema(FRAME_SCHEMA_NAME, "omgidl", FRAME_SCHEMA.encode())
        self._scn = self._w.register_channel(SCENARIO_TOPIC, LABEL_ENCODING, scenario_schema)
        self._label_channel = self._w.register_channel(LABELS_TOPIC, LABEL_ENCODING, label_schema)
        self._frames: dict[int, int] = {}
        self._seq: dict[int, int] = {}
        for rid in receivers:
            self._frames[rid] = self._w.register_channel(frames_topic(rid), FRAME_ENCODING, frame_schema, {"receiver": str(rid)})
            self._seq[rid] = 0
        self._label_ids: dict[Label, int] = {}
        t0 = time64_to_unix_ns(int(metadata["timeBase"]["startTime64"]), self._leaps)
        self._w.add_message(self._scn, t0, _json(metadata), t0, 0)
        self.count = 0
        self._closed = False

    def write(self, receiver: int, rx_time64: int, tx_time64: int, frame: bytes, label: Label | None) -> None:
        seq = self._seq[receiver]
        self._seq[receiver] = seq + 1
        rx = time64_to_unix_ns(rx_time64, self._leaps)
        tx = time64_to_unix_ns(tx_time64, self._leaps)
        lid, dist = _NO_LABEL, math.nan
        if label is not None:
            base = _base(label)
            got = self._label_ids.get(base)
            if got is None:
                if len(self._label_ids) >= MAX_LABELS:
                    raise TraceError(f"more than {MAX_LABELS} distinct labels", rule="TRC-006")
                got = self._label_ids[base] = len(self._label_ids)
                self._w.add_message(self._label_channel, rx, _json(label_entry(got, base)), tx, got)
            lid = got
            if label.distance_m is not None:
                dist = round(label.distance_m, 1)
        frame = bytes(frame)
        self._w.add_message(self._frames[receiver], rx, _CDR_HEADER + _CDR_FRAME.pack(dist, lid, len(frame)) + frame, tx, seq)
        self.count += 1

    def close(self, summary: dict[str, Any] | None = None) -> None:
        if self._closed:
            return
        self._closed = True
        if summary is not None:
            self._w.add_metadata(META_SUMMARY, {k: json.dumps(v, separators=(",", ":"), sort_keys=True) for k, v in summary.items()})
        self._w.finish()
        if self._own:
            self._fh.close()

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        if exc_type is None:
            self.close()
        elif self._own:
            self._fh.close()


# -- the record walker [TRC-001], [DEC-040]..[DEC-042] ---------------------------------
#
# The mcap library's readers parse every record in Python, through a stream
# object, and build a Message dataclass per record: most of a replay's reading
# cost.  The walker below reads the same records with one struct.unpack_from
# per message over each decompressed chunk, skips message indexes and the
# summary without parsing them, and never slices the data of a channel the
# caller skips.  It holds one chunk at a time.

_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_OP_METADATA, _OP_STATISTICS, _OP_METADATA_INDEX, _OP_DATA_END = 0x0C, 0x0B, 0x0D, 0x0F
_RECORD = struct.Struct("<BQ")  # opcode, record length
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, length, channel id, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQII")  # start, end, uncompressed size, uncompressed CRC, compression length
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")

# what a channel is to the reader
_SKIP, _FRAMES, _LABELS, _FRAMES2, _LABELS2 = 0, 1, 2, 3, 4


class _Corrupt(Exception):
    pass


#: Warnings passed on one by one; past this many, only their number [DEC-040].
MAX_WARNINGS = 100


class _Status:
    """How the walk ended, and what it skipped (with a warning each, the
    first MAX_WARNINGS of them; then one line with how many more)."""

    __slots__ = ("end", "warn", "warnings")

    def __init__(self, warn: Callable[[str], None] | None) -> None:
        self.end: tuple[str, str] | None = None  # ("truncated" | "corrupt", message)
        self.warn = warn
        self.warnings = 0

    def warning(self, message: str) -> None:
        if self.warn is None:
            raise TraceError(message, rule="DEC-041")
        self.warnings += 1
        if self.warnings <= MAX_WARNINGS:
            self.warn(message)

    def close(self) -> None:
        if self.warn is not None and self.warnings > MAX_WARNINGS:
            self.warn(f"... and {self.warnings - MAX_WARNINGS} more warning(s) like these")


def _string(buf: bytes | memoryview, off: int, end: int) -> tuple[str, int]:
    if off + 4 > end:
        raise _Corrupt("string runs past its record")
    (n,) = _U32.unpack_from(buf, off)
    off += 4
    if off + n > end:
        raise _Corrupt("string runs past its record")
    return bytes(buf[off : off + n]).decode("utf-8"), off + n


def _string_map(buf: bytes | memoryview, off: int, end: int) -> tuple[dict[str, str], int]:
    if off + 4 > end:
        raise _Corrupt("map runs past its record")
    (n,) = _U32.unpack_from(buf, off)
    off += 4
    stop = off + n
    if stop > end:
        raise _Corrupt("map runs past its record")
    out: dict[str, str] = {}
    while off < stop:
        k, off = _string(buf, off, stop)
        v, off = _string(buf, off, stop)
        out[k] = v
    return out, stop


def _channel_record(buf: bytes | memoryview, off: int, end: int) -> tuple[int, str, str]:
    """(id, topic, message encoding) of the Channel record body at ``buf[off:end]``."""
    if off + 4 > end:
        raise _Corrupt("short channel record")
    (cid,) = _U16.unpack_from(buf, off)
    topic, off = _string(buf, off + 4, end)
    encoding, _ = _string(buf, off, end)
    return cid, topic, encoding


_ZSTD: Any = None


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    """The chunk's records, never more than ``size`` octets [DEC-041]."""
    global _ZSTD
    if compression == "zstd":
        import zstandard

        declared = zstandard.frame_content_size(data)
        if declared >= 0 and declared != size:
            raise _Corrupt(f"its zstd data declares {declared} octets, the chunk {size}")
        if _ZSTD is None:
            _ZSTD = zstandard.ZstdDecompressor()
        if declared == size:  # the library allocates exactly the declared size
            return _ZSTD.decompress(data, max_output_size=size)
        with _ZSTD.stream_reader(data) as reader:
            return reader.read(size + 1)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-not-found]

        return lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
    if compression == "":
        return data
    raise _Corrupt(f"unsupported chunk compression {compression!r}")


def _iter_messages(
    fh: IO[bytes], want: Callable[[int, str, str], tuple[int, int]], status: _Status
) -> Iterator[tuple[int, int, int, int, int, bytes]]:
    """(kind, receiver, sequence, log_time, publish_time, data) of every message
    on a channel for which ``want(channel id, topic, encoding)`` gives (kind,
    receiver) with a kind other than _SKIP, in file order.  Ends at the data
    section's end; a cut or a broken record outside chunks ends it early with
    ``status.end`` set; a bad chunk is skipped with ``status.warning``."""
    size = os.fstat(fh.fileno()).st_size
    if fh.read(8) != MCAP_MAGIC:
        status.end = ("corrupt", "bad magic")
        return
    pos = 8
    kinds: dict[int, tuple[int, int]] = {}  # channel id -> (kind, receiver)
    unknown: set[int] = set()
    unpack_record = _RECORD.unpack_from
    unpack_message = _MESSAGE.unpack_from
    skip = (_SKIP, -1)
    first = True
    while True:
        head = fh.read(9)
        if first and len(head) == 9 and head[0] != _OP_HEADER:
            status.end = ("corrupt", f"the first record (opcode 0x{head[0]:02x}) is not a header")
            return
        first = False
        if len(head) < 9:
            status.end = ("truncated", f"the file ends at octet {pos + len(head)}, inside the data section (no footer)")
            return
        opcode, length = unpack_record(head)
        start = pos
        pos += 9
        if pos + length > size:
            status.end = ("truncated", f"the file ends inside a {length}-octet record (opcode 0x{opcode:02x}) at octet {start}")
            return
        if opcode == _OP_FOOTER or opcode == _OP_DATA_END:
            # the data section is whole; is the rest of the file there?
            fh.seek(size - 8)
            if size < pos + length + 8 or fh.read(8) != MCAP_MAGIC:
                status.end = ("truncated", "the file is cut after its data section (no footer; every frame was read)")
            return
        if opcode != _OP_CHUNK and opcode != _OP_MESSAGE and opcode != _OP_CHANNEL:
            fh.seek(length, 1)
            pos += length
            continue
        if length > MAX_CHUNK:
            fh.seek(length, 1)
            pos += length
            status.warning(f"record at octet {start} of {length} octets is over the {MAX_CHUNK}-octet cap: skipped")
            continue
        body = fh.read(length)
        pos += length
        if len(body) < length:
            status.end = ("truncated", f"the file ends inside the record at octet {start}")
            return
        if opcode == _OP_CHUNK:
            try:
                if length < 36:
                    raise _Corrupt("short chunk record")
                _start, _end, usize, crc, clen = _CHUNK.unpack_from(body, 0)
                off = 32 + clen
                if off + 8 > length:
                    raise _Corrupt("its compression name runs past the record")
                compression = body[32:off].decode("utf-8", "replace")
                (dlen,) = _U64.unpack_from(body, off)
                off += 8
                if off + dlen > length:
                    raise _Corrupt("its data runs past the record")
                if usize > MAX_CHUNK:
                    raise _Corrupt(f"it declares {usize} octets uncompressed, over the {MAX_CHUNK}-octet cap")
                data = body[off : off + dlen]
                del body
                buf = _decompress(compression, data, usize)
                del data
                if len(buf) != usize:
                    got = f"more than {usize}" if len(buf) > usize else str(len(buf))
                    raise _Corrupt(f"it decompresses to {got} octets, not the {usize} it declares")
                if crc and zlib.crc32(buf) != crc:
                    raise _Corrupt(f"CRC mismatch (declared {crc:08x}, computed {zlib.crc32(buf):08x})")
            except _Corrupt as exc:
                status.warning(f"chunk at octet {start}: {exc}; its records are skipped")
                continue
            except Exception as exc:  # the decompressors' own errors on garbage
                status.warning(f"chunk at octet {start}: does not decompress ({type(exc).__name__}: {exc}); its records are skipped")
                continue
        else:  # a record outside chunks: parse it as a one-record chunk
            buf = head + body
            del body
        blen = len(buf)
        off = 0
        try:
            while off < blen:
                if off + 9 > blen:
                    raise _Corrupt("record header runs past its chunk")
                op = buf[off]
                if op == _OP_MESSAGE:
                    if off + 31 > blen:
                        raise _Corrupt("short message record")
                    _, mlen, cid, seq, log_time, publish_time = unpack_message(buf, off)
                    nxt = off + 9 + mlen
                    if mlen < 22 or nxt > blen:
                        raise _Corrupt("message record runs past its chunk")
                    info = kinds.get(cid)
                    if info is None:
                        if cid not in unknown:
                            unknown.add(cid)
                            status.warning(f"messages on channel {cid}, whose channel record is missing or was in a skipped chunk: skipped")
                        info = kinds[cid] = skip
                    if info is not skip:
                        yield info[0], info[1], seq, log_time, publish_time, buf[off + 31 : nxt]
                    off = nxt
                    continue
                (rlen,) = _U64.unpack_from(buf, off + 1)
                nxt = off + 9 + rlen
                if nxt > blen:
                    raise _Corrupt("record runs past its chunk")
                if op == _OP_CHANNEL:
                    cid, topic, encoding = _channel_record(buf, off + 9, nxt)
                    kind, rid = want(cid, topic, encoding)
                    kinds[cid] = skip if kind == _SKIP else (kind, rid)
                off = nxt
        except (_Corrupt, UnicodeDecodeError) as exc:
            status.warning(f"chunk at octet {start}: {exc}; the rest of it is skipped")


# -- metadata -----------------------------------------------------------------------


def _open(path: str | os.PathLike[str]) -> IO[bytes]:
    p = Path(path)
    if p.is_dir():
        raise TraceError(f"{p}: is a directory, expected an MCAP trace")
    try:
        fh = p.open("rb")
    except FileNotFoundError:
        raise TraceError(f"{p}: no such file") from None
    except OSError as exc:
        raise TraceError(f"{p}: cannot read ({exc.strerror})") from None
    magic = fh.read(8)
    fh.seek(0)
    if magic != MCAP_MAGIC:
        fh.close()
        raise TraceError(f"{p}: not an MCAP file (bad magic)")
    return fh


def _decode_meta(records: dict[str, str]) -> dict[str, Any]:
    try:
        return {k: json.loads(v) for k, v in records.items()}
    except ValueError as exc:
        raise TraceError(f"trace metadata is not JSON ({exc})") from None


def _read_record(fh: IO[bytes], size: int, at: int, limit: int = MAX_CHUNK) -> tuple[int, bytes] | None:
    """(opcode, body) of the record at ``at``, or None past the end / too large."""
    if at + 9 > size:
        return None
    fh.seek(at)
    opcode, length = _RECORD.unpack(fh.read(9))
    if length > limit or at + 9 + length > size:
        return None
    return opcode, fh.read(length)


def _summary(fh: IO[bytes], size: int) -> tuple[dict[str, str] | None, dict[str, Any]]:
    """(the summary metadata record's map, statistics) from the footer's
    summary section; (None, {}) for a file without a footer."""
    if size < 8 + 9 + 20 + 8 + 9:
        return None, {}
    fh.seek(size - 8 - 29)
    tail = fh.read(37)
    if tail[-8:] != MCAP_MAGIC or tail[0] != _OP_FOOTER:
        return None, {}
    summary_start, summary_offset_start, _crc = struct.unpack_from("<QQI", tail, 9)
    footer_at = size - 37
    if not summary_start or not 8 <= summary_start <= footer_at:
        return None, {}
    stop = summary_offset_start if summary_start <= summary_offset_start <= footer_at else footer_at
    topics: dict[int, str] = {}
    counts: dict[int, int] = {}
    st: dict[str, Any] = {}
    meta_at: int | None = None
    at = summary_start
    while at < stop:
        got = _read_record(fh, size, at, limit=1 << 24)
        if got is None:
            break
        op, body = got
        at += 9 + len(body)
        try:
            if op == _OP_CHANNEL:
                cid, topic, _enc = _channel_record(body, 0, len(body))
                topics[cid] = topic
            elif op == _OP_STATISTICS and len(body) >= 42:
                n, _schemas, channels, _att, _meta, chunks, t0, t1 = struct.unpack_from("<QHIIIIQQ", body)
                st = {"messages": n, "channels": channels, "chunks": chunks, "startNs": t0, "endNs": t1}
                if len(body) >= 46:  # channel_message_counts: a map of u16 -> u64
                    (mlen,) = _U32.unpack_from(body, 42)
                    off, end = 46, min(46 + mlen, len(body))
                    while off + 10 <= end:
                        cid, cnt = struct.unpack_from("<HQ", body, off)
                        counts[cid] = cnt
                        off += 10
            elif op == _OP_METADATA_INDEX and len(body) >= 16:
                offset, _length = struct.unpack_from("<QQ", body)
                name, _ = _string(body, 16, len(body))
                if name == META_SUMMARY:
                    meta_at = offset
        except (_Corrupt, UnicodeDecodeError, struct.error):
            break
    if st:
        st["perChannel"] = {topics[c]: n for c, n in counts.items() if c in topics}
    summary_meta = None
    if meta_at is not None:
        got = _read_record(fh, size, meta_at, limit=1 << 24)
        if got is not None and got[0] == _OP_METADATA:
            try:
                name, off = _string(got[1], 0, len(got[1]))
                if name == META_SUMMARY:
                    summary_meta, _ = _string_map(got[1], off, len(got[1]))
            except (_Corrupt, UnicodeDecodeError):
                summary_meta = None
    return summary_meta, st


def read_metadata(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, Any] | None, dict[str, Any]]:
    """(trace metadata, summary metadata or None, MCAP statistics) of a trace.

    The trace metadata comes from the data section (it precedes the
    frames), so a trace cut short still has it; the summary metadata and the
    statistics come from the summary section the footer points to, absent
    in a cut trace.  Every record read is bounded [DEC-040]."""
    with _open(path) as fh:
        size = os.fstat(fh.fileno()).st_size
        fh.seek(8)
        profile = None
        meta: dict[str, str] | None = None
        at = 8
        try:
            got = _read_record(fh, size, at, limit=1 << 20)
            if got is None or got[0] != _OP_HEADER:
                raise TraceError(f"{path}: corrupt MCAP (no header record)")
            profile, _ = _string(got[1], 0, len(got[1]))
            at += 9 + len(got[1])
            while at + 9 <= size:  # the first records: the trace metadata precedes the frames
                fh.seek(at)
                opcode, length = _RECORD.unpack(fh.read(9))
                if opcode in (_OP_FOOTER, _OP_DATA_END) or at + 9 + length > size:
                    break
                if opcode == _OP_METADATA and length <= 1 << 24:
                    body = fh.read(length)
                    name, off = _string(body, 0, len(body))
                    if name == META_TRACE:
                        meta, _ = _string_map(body, off, len(body))
                        break
                at += 9 + length
            summary_map, stats = _summary(fh, size)
        except (_Corrupt, UnicodeDecodeError, struct.error) as exc:
            raise TraceError(f"{path}: corrupt MCAP ({exc})") from None
    decoded = _decode_meta(meta) if meta is not None else None
    if profile != PROFILE or decoded is None or decoded.get("format") not in TRACE_FORMATS:
        raise TraceError(f"{path}: an MCAP file, but not a v2vproto trace (profile {profile!r})", rule="TRC-002")
    summary_meta = _decode_meta(summary_map) if summary_map is not None else None
    return decoded, summary_meta, stats


# -- labels of version 1 traces ----------------------------------------------------------
#
# A v1 label is ``{"seq":N,<the rest>,"distanceM":D}`` [TRC-030]; within a
# trace "the rest" repeats (one per kind, sender and expectation), so a label
# is decoded once per distinct rest and the sequence number and distance are
# checked and read from the text around it.  Anything else -- other key
# orders, whitespace, a first decode -- takes json.loads, so every label reads
# as Label.from_json reads it.  (Version 2 traces need none of this: a frame
# names its label's id.)

_NUMBER = re.compile(rb"-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][-+]?[0-9]+)?")
_DIST_KEY = b',"distanceM":'
_LABEL_CACHE_LIMIT = 1 << 14


class _LabelDecoder:
    """Label.from_json, memoized on the part of a label that repeats."""

    __slots__ = ("_by_rest", "_by_label")

    def __init__(self) -> None:
        self._by_rest: dict[bytes, Label] = {}  # the rest -> its Label without a distance
        self._by_label: dict[Label, Label] = {}  # interned Labels without a distance

    def decode(self, data: bytes) -> tuple[Label, int | float | None]:
        """(the label without its distance -- the same object for the same
        label --, the distance)."""
        rest = dist = None
        if data[:7] == b'{"seq":' and data[-1:] == b"}":
            comma = data.find(b",", 7)
            if comma > 7 and data[7:comma].isdigit() and (comma == 8 or data[7] != 0x30):
                i = data.rfind(_DIST_KEY)
                if i > comma:
                    rest, dist = data[comma + 1 : i], data[i + 13 : -1]
                else:
                    rest = data[comma + 1 : -1]
                if dist is not None and _NUMBER.fullmatch(dist) is None:
                    rest = None
        if rest is not None:
            base = self._by_rest.get(rest)
            if base is not None:
                if dist is None:
                    return base, None
                return base, float(dist) if (b"." in dist or b"e" in dist or b"E" in dist) else int(dist)
        _, label = Label.from_json(data)
        base = self._intern(label)
        if rest is not None:
            try:
                d = json.loads(b"{" + rest + b"}")
            except ValueError:
                d = None
            if isinstance(d, dict) and "seq" not in d and "distanceM" not in d:
                if len(self._by_rest) >= _LABEL_CACHE_LIMIT:
                    self._by_rest.clear()
                self._by_rest[rest] = base
        return base, label.distance_m

    def _intern(self, label: Label) -> Label:
        base = label if label.distance_m is None else replace(label, distance_m=None)
        got = self._by_label.get(base)
        if got is None:
            if len(self._by_label) >= _LABEL_CACHE_LIMIT:
                self._by_label.clear()
                self._by_rest.clear()
            self._by_label[base] = got = base
        return got


def _with_distance(label: Label, distance: int | float | None) -> Label:
    if distance is None:
        return label
    return Label(label.kind, label.message, label.sender, label.invalid, label.outcomes, label.reason, label.variant, distance)


# -- the streaming reader ---------------------------------------------------------------


def _topic_receiver(topic: str) -> tuple[int, str]:
    parts = topic.split("/")
    if len(parts) == 5 and parts[1] == "v2v" and parts[2] == "rx" and parts[4] in ("frames", "labels"):
        try:
            return int(parts[3]), parts[4]
        except ValueError:
            return -1, ""
    return -1, ""


_UNPAIRED_LIMIT = 100_000


def scan_trace(
    path: str | os.PathLike[str],
    *,
    receivers: Container[int] | None = None,
    skip: Container[int] = (),
    warn: Callable[[str], None] | None = None,
) -> Iterator[tuple[int, int, int, int, bytes, Label | None, int | float | None]]:
    """The fast form of :func:`iter_trace`: ``(receiver, sequence, rx_ns,
    tx_ns, frame, label, distance)`` tuples, where ``label`` has no distance
    (it is the same object for every frame with the same label) and
    ``distance`` is the label's ``distanceM``.  Receivers not in
    ``receivers`` (when given) and receivers in ``skip`` are passed over
    without decoding their messages.

    A chunk that fails its checks (size, decompression, CRC) is skipped and
    reported to ``warn(message)``; without ``warn`` it raises
    :class:`TraceError`.  A trace cut short yields its frames up to the cut,
    then raises :class:`TraceTruncated`; a corrupt one :class:`TraceError`."""
    fh = _open(path)
    status = _Status(warn)
    table: dict[int, Label] = {}
    pending_frames: dict[tuple[int, int], tuple[int, int, bytes]] = {}
    pending_labels: dict[tuple[int, int], tuple[Label, int | float | None]] = {}
    labels = _LabelDecoder()
    decode = labels.decode
    unpack_frame = _CDR_FRAME.unpack_from
    frames = 0

    def want(cid: int, topic: str, encoding: str) -> tuple[int, int]:
        if topic == LABELS_TOPIC:
            return _LABELS2, -1
        rid, what = _topic_receiver(topic)
        if rid < 0 or rid in skip or (receivers is not None and rid not in receivers):
            return _SKIP, rid
        if what == "frames":
            return (_FRAMES2 if encoding == FRAME_ENCODING else _FRAMES), rid
        return _LABELS, rid

    # v1: a label directly follows its frame [TRC-004], so the last frame
    # waits in ``held`` and the dictionaries take only what arrives out of order
    held: tuple[int, int, int, int, bytes] | None = None
    try:
        try:
            for kind, rid, seq, rx, tx, data in _iter_messages(fh, want, status):
                if kind == _FRAMES2:
                    if data[:4] != _CDR_HEADER or len(data) < 20:
                        status.warning(f"frame {seq} on {frames_topic(rid)} is not a CDR RxFrame: skipped")
                        continue
                    dist, lid, n = unpack_frame(data, 4)
                    if 20 + n > len(data):
                        status.warning(f"frame {seq} on {frames_topic(rid)}: its envelope runs past the message: skipped")
                        continue
                    label = table.get(lid)
                    if label is None and lid != _NO_LABEL:
                        status.warning(f"frame {seq} on {frames_topic(rid)} names label {lid}, which /v2v/labels has not defined")
                    frames += 1
                    yield rid, seq, rx, tx, data[20 : 20 + n], label, (None if dist != dist else dist)
                    continue
                if kind == _LABELS2:
                    try:
                        lid, label = _label_from_entry(json.loads(data))
                    except (ValueError, KeyError, TypeError) as exc:
                        status.warning(f"label {seq} on {LABELS_TOPIC} is not a label ({exc}): skipped")
                        continue
                    if lid not in table and len(table) >= MAX_LABELS:
                        raise TraceError(f"{path}: more than {MAX_LABELS} distinct labels", rule="TRC-006")
                    table[lid] = label
                    continue
                if kind == _FRAMES:
                    if pending_labels:
                        got = pending_labels.pop((rid, seq), None)
                        if got is not None:
                            frames += 1
                            yield rid, seq, rx, tx, data, got[0], got[1]
                            continue
                    if held is not None:
                        pending_frames[(held[0], held[1])] = held[2:]
                    if pending_frames:
                        pending_frames.pop((rid, seq), None)  # a later frame of the same sequence supersedes
                    held = (rid, seq, rx, tx, data)
                    if len(pending_frames) + len(pending_labels) > _UNPAIRED_LIMIT:
                        raise TraceError(f"{path}: frames and labels are not interleaved (more than {_UNPAIRED_LIMIT} unpaired)", rule="TRC-004")
                    continue
                try:
                    label, dist = decode(data)
                except (ValueError, KeyError, TypeError) as exc:
                    raise TraceError(f"{path}: label {seq} on {labels_topic(rid)} is not a label ({exc})") from None
                if held is not None and held[1] == seq and held[0] == rid:
                    frames += 1
                    yield rid, seq, held[2], held[3], held[4], label, dist
                    held = None
                else:
                    frame = pending_frames.pop((rid, seq), None) if pending_frames else None
                    if frame is None:
                        pending_labels[(rid, seq)] = (label, dist)
                        if len(pending_frames) + len(pending_labels) > _UNPAIRED_LIMIT:
                            raise TraceError(f"{path}: frames and labels are not interleaved (more than {_UNPAIRED_LIMIT} unpaired)", rule="TRC-004")
                        continue
                    frames += 1
                    yield rid, seq, frame[0], frame[1], frame[2], label, dist
        except TraceError:
            raise
        except Exception as exc:  # anything a garbage record makes the parsing raise
            raise TraceError(f"{path}: corrupt MCAP ({type(exc).__name__}: {exc})") from None
        status.close()
        if held is not None:
            pending_frames[(held[0], held[1])] = held[2:]
        for (rid, seq), (rx, tx, data) in sorted(pending_frames.items()):
            frames += 1
            yield rid, seq, rx, tx, data, None, None
        if status.end is not None:
            kind, message = status.end
            if kind == "truncated":
                raise TraceTruncated(f"{path}: {message}; {frames} frame(s) read up to there", frames=frames)
            raise TraceError(f"{path}: corrupt MCAP ({message})")
    finally:
        fh.close()


def iter_trace(
    path: str | os.PathLike[str], *, receivers: list[int] | None = None, warn: Callable[[str], None] | None = None
) -> Iterator[RxFrame]:
    """Stream the received frames of a trace with their labels, in file order
    (receive-time order per receiver) [TRC-051]; see :func:`scan_trace` for
    bad chunks and cut traces."""
    for rid, seq, rx, tx, frame, label, dist in scan_trace(path, receivers=None if receivers is None else set(receivers), warn=warn):
        yield RxFrame(rid, rx, tx, frame, None if label is None else _with_distance(label, dist), seq)
