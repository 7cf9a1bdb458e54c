"""The trace file: MCAP with a fixed topic layout [TRC-001]..[TRC-051].

Layout (spec/traces.md)::

    profile           "v2vproto"
    metadata          "v2v.trace"          scenario, link, faults, receivers, PKI, time base
                      "v2v.trace.summary"  (at the end) ground-truth link counts, frames by label
    /v2v/scenario     json                 one message at the start: the "v2v.trace" metadata again
    /v2v/rx/<id>/frames  v2v-1609dot2      one message per received frame: the IEEE 1609.2
                                           envelope; log_time = receive time, publish_time =
                                           transmit time, sequence = index on this receiver
    /v2v/rx/<id>/labels  json              one message per received frame, same sequence and
                                           times: the ground-truth label (labels.Label)

Times are nanoseconds since the Unix epoch (UTC), the MCAP convention; the
trace metadata records the leap-second offset that converts them to the
station's Time64 [TRC-003].  Channels carry no schema (schema id 0).

:class:`TraceWriter` writes messages as they come (the MCAP writer keeps one
chunk in memory); :func:`iter_trace` streams them back, pairing each frame
with its label through a small buffer, so memory does not grow with the
length of a trace [TRC-051].  It reads the MCAP records itself, one chunk at
a time (the mcap library's readers parse each record in Python and cost
several times more per frame), skips the channels a caller does not want
without decoding their messages, and decodes each distinct label once
(:func:`scan_trace`, the form the replay uses).
"""

from __future__ import annotations

import json
import os
import re
import struct
from collections.abc import Callable, Container, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, Any

from ..reasons import Reason
from ..security.time import EPOCH_UNIX
from .labels import Label

__all__ = [
    "FRAME_ENCODING",
    "LABEL_ENCODING",
    "PROFILE",
    "TRACE_FORMAT",
    "RxFrame",
    "TraceError",
    "TraceWriter",
    "frames_topic",
    "iter_trace",
    "labels_topic",
    "read_metadata",
    "time64_to_unix_ns",
    "unix_ns_to_time64",
]

PROFILE = "v2vproto"
TRACE_FORMAT = "v2v-trace/1"
FRAME_ENCODING = "v2v-1609dot2"
LABEL_ENCODING = "json"
SCENARIO_TOPIC = "/v2v/scenario"
META_TRACE = "v2v.trace"
META_SUMMARY = "v2v.trace.summary"


def frames_topic(receiver: int) -> str:
    return f"/v2v/rx/{receiver}/frames"


def labels_topic(receiver: int) -> str:
    return f"/v2v/rx/{receiver}/labels"


class TraceError(Exception):
    """A trace file cannot be read or written."""

    def __init__(self, message: str, *, reason: Reason = Reason.INVALID_INPUT, rule: str = "TRC-001") -> None:
        super().__init__(message)
        self.reason = reason
        self.rule = rule

    def __str__(self) -> str:
        return f"{self.args[0]} [{self.rule}]"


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


class TraceWriter:
    """Write a trace, streaming (use as a context manager)."""

    def __init__(
        self,
        output: str | os.PathLike[str] | IO[bytes],
        metadata: dict[str, Any],
        receivers: list[int],
        *,
        chunk_size: int = 1 << 20,
    ) -> None:
        from mcap.writer import CompressionType, Writer

        self._own = not hasattr(output, "write")
        self._fh: IO[bytes] = open(output, "wb") if self._own else output  # type: ignore[arg-type]
        self._w = Writer(self._fh, compression=CompressionType.ZSTD, chunk_size=chunk_size)
        self._w.start(profile=PROFILE, library="v2vproto")
        self.metadata = metadata
        self._leaps = int(metadata["timeBase"]["leapSeconds"])
        self._w.add_metadata(META_TRACE, {k: json.dumps(v, separators=(",", ":"), sort_keys=True) for k, v in metadata.items()})
        self._scn = self._w.register_channel(SCENARIO_TOPIC, LABEL_ENCODING, 0)
        self._frames: dict[int, int] = {}
        self._labels: dict[int, int] = {}
        self._seq: dict[int, int] = {}
        for rid in receivers:
            meta = {"receiver": str(rid)}
            self._frames[rid] = self._w.register_channel(frames_topic(rid), FRAME_ENCODING, 0, meta)
            self._labels[rid] = self._w.register_channel(labels_topic(rid), LABEL_ENCODING, 0, meta)
            self._seq[rid] = 0
        t0 = time64_to_unix_ns(int(metadata["timeBase"]["startTime64"]), self._leaps)
        self._w.add_message(self._scn, t0, json.dumps(metadata, separators=(",", ":"), sort_keys=True).encode(), t0, 0)
        self.count = 0
        self._closed = False

    def write(self, receiver: int, rx_time64: int, tx_time64: int, frame: bytes, label: Label) -> None:
        seq = self._seq[receiver]
        self._seq[receiver] = seq + 1
        rx = time64_to_unix_ns(rx_time64, self._leaps)
        tx = time64_to_unix_ns(tx_time64, self._leaps)
        self._w.add_message(self._frames[receiver], rx, frame, tx, seq)
        self._w.add_message(self._labels[receiver], rx, label.to_json(seq), tx, seq)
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
    if magic != b"\x89MCAP0\r\n":
        fh.close()
        raise TraceError(f"{p}: not an MCAP file (bad magic)")
    return fh


def _decode_meta(records: dict[str, str]) -> dict[str, Any]:
    try:
        return {k: json.loads(v) for k, v in records.items()}
    except ValueError as exc:
        raise TraceError(f"trace metadata is not JSON ({exc})") from None


def read_metadata(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, Any] | None, dict[str, Any]]:
    """(trace metadata, summary metadata or None, MCAP statistics) of a trace."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    with _open(path) as fh:
        try:
            reader = make_reader(fh)
            header = reader.get_header()
            meta: dict[str, Any] | None = None
            summary_meta: dict[str, Any] | None = None
            for record in reader.iter_metadata():
                if record.name == META_TRACE:
                    meta = _decode_meta(record.metadata)
                elif record.name == META_SUMMARY:
                    summary_meta = _decode_meta(record.metadata)
            summary = reader.get_summary()
        except (McapError, ValueError, KeyError, EOFError, OSError) as exc:
            raise TraceError(f"{path}: corrupt MCAP ({type(exc).__name__}: {exc})") from None
        except Exception as exc:  # the mcap reader raises assorted errors on garbage
            raise TraceError(f"{path}: corrupt MCAP ({type(exc).__name__}: {exc})") from None
    if header.profile != PROFILE or meta is None or meta.get("format") != TRACE_FORMAT:
        raise TraceError(f"{path}: an MCAP file, but not a v2vproto trace (profile {header.profile!r})", rule="TRC-002")
    stats: dict[str, Any] = {}
    if summary is not None and summary.statistics is not None:
        st = summary.statistics
        stats = {
            "messages": st.message_count,
            "channels": st.channel_count,
            "chunks": st.chunk_count,
            "startNs": st.message_start_time,
            "endNs": st.message_end_time,
            "perChannel": {summary.channels[cid].topic: n for cid, n in st.channel_message_counts.items() if cid in summary.channels},
        }
    return meta, summary_meta, stats


# -- the streaming reader ---------------------------------------------------------------
#
# The mcap library's readers parse every record in Python, through a stream
# object, and build a Message dataclass per record: most of a replay's reading
# cost.  The reader below walks the same records [TRC-001] with one
# struct.unpack_from per message over each decompressed chunk, skips the
# message indexes and the summary without parsing them, and never slices the
# data of a channel the caller skips.  Like the library's non-seeking reader
# it holds one chunk at a time and does not check CRCs.

_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_DATA_END = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F
_RECORD = struct.Struct("<BQ")  # opcode, record length
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, length, channel id, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQII")  # start, end, uncompressed size, uncompressed CRC, compression length
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_RECORD_LIMIT = 4 << 30  # the mcap library's default record size limit
_MAGIC = b"\x89MCAP0\r\n"

# what a channel is to the reader
_SKIP, _FRAMES, _LABELS = 0, 1, 2


class _Corrupt(Exception):
    pass


def _topic_receiver(topic: str) -> tuple[int, str]:
    parts = topic.split("/")
    if len(parts) == 5 and parts[1] == "v2v" and parts[2] == "rx" and parts[4] in ("frames", "labels"):
        return int(parts[3]), parts[4]
    return -1, ""


def _channel_record(buf: bytes | memoryview, off: int, end: int) -> tuple[int, str]:
    """(id, topic) of the Channel record body at ``buf[off:end]``."""
    if off + 8 > end:
        raise _Corrupt("short channel record")
    (cid,) = _U16.unpack_from(buf, off)
    (n,) = _U32.unpack_from(buf, off + 4)
    if off + 8 + n > end:
        raise _Corrupt("channel topic runs past its record")
    return cid, bytes(buf[off + 8 : off + 8 + n]).decode("utf-8")


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "zstd":
        import zstandard

        return zstandard.decompress(data, size)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-not-found]

        return lz4.frame.decompress(data)
    if compression == "":
        return data
    raise _Corrupt(f"unsupported chunk compression {compression!r}")


def _iter_messages(fh: IO[bytes], want: Callable[[int, str], tuple[int, int]]) -> Iterator[tuple[int, int, int, int, int, bytes]]:
    """(kind, receiver, sequence, log_time, publish_time, data) of every message
    on a channel for which ``want(channel id, topic)`` gives (kind, receiver)
    with a kind other than _SKIP, in file order."""
    size = os.fstat(fh.fileno()).st_size
    if fh.read(8) != _MAGIC:
        raise _Corrupt("bad magic")
    pos = 8
    kinds: dict[int, tuple[int, int]] = {}  # channel id -> (kind, receiver)
    unpack_record = _RECORD.unpack_from
    unpack_message = _MESSAGE.unpack_from
    skip = (_SKIP, -1)
    while True:
        head = fh.read(9)
        if len(head) < 9:
            raise _Corrupt("the file ends inside the data section (no footer)")
        opcode, length = unpack_record(head)
        pos += 9
        if length > _RECORD_LIMIT or pos + length > size:
            raise _Corrupt(f"record 0x{opcode:02x} of {length} octets runs past the end of the file")
        if opcode == _OP_CHUNK or opcode == _OP_MESSAGE or opcode == _OP_CHANNEL:
            body = fh.read(length)
            pos += length
            if len(body) < length:
                raise _Corrupt("short read")
            if opcode == _OP_CHUNK:
                if length < 36:
                    raise _Corrupt("short chunk record")
                _start, _end, usize, _crc, clen = _CHUNK.unpack_from(body, 0)
                off = 32 + clen
                if off + 8 > length:
                    raise _Corrupt("chunk compression runs past its record")
                compression = body[32:off].decode("utf-8")
                (dlen,) = _U64.unpack_from(body, off)
                off += 8
                if off + dlen > length or usize > _RECORD_LIMIT:
                    raise _Corrupt("chunk data runs past its record")
                buf = _decompress(compression, body[off : off + dlen], usize)
                blen = len(buf)
                del body
            else:  # a record outside chunks: parse it as a one-record chunk
                buf = head + body
                blen = len(buf)
                del body
            off = 0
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
                        raise _Corrupt(f"no channel record found with id {cid}")
                    if info is not skip:
                        yield info[0], info[1], seq, log_time, publish_time, buf[off + 31 : nxt]
                    off = nxt
                    continue
                (rlen,) = _U64.unpack_from(buf, off + 1)
                nxt = off + 9 + rlen
                if nxt > blen:
                    raise _Corrupt("record runs past its chunk")
                if op == _OP_CHANNEL:
                    cid, topic = _channel_record(buf, off + 9, nxt)
                    kind, rid = want(cid, topic)
                    kinds[cid] = skip if kind == _SKIP else (kind, rid)
                off = nxt
        else:
            fh.seek(length, 1)
            pos += length
            if opcode == _OP_FOOTER:
                if fh.read(8) != _MAGIC:
                    raise _Corrupt("bad magic at the end of the file")
                return


# -- labels -------------------------------------------------------------------------------
#
# A label is ``{"seq":N,<the rest>,"distanceM":D}`` [TRC-030]; within a trace
# "the rest" repeats (one per kind, sender and expectation), so a label is
# decoded once per distinct rest and the sequence number and distance are
# checked and read from the text around it.  Anything else -- other key
# orders, whitespace, a first decode -- takes json.loads, so every label reads
# as Label.from_json reads it.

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


def scan_trace(
    path: str | os.PathLike[str], *, receivers: Container[int] | None = None, skip: Container[int] = ()
) -> Iterator[tuple[int, int, int, int, bytes, Label | None, int | float | None]]:
    """The fast form of :func:`iter_trace`: ``(receiver, sequence, rx_ns,
    tx_ns, frame, label, distance)`` tuples, where ``label`` has no distance
    (it is the same object for every frame with the same label) and
    ``distance`` is the label's ``distanceM``.  Receivers not in
    ``receivers`` (when given) and receivers in ``skip`` are passed over
    without decoding their messages."""
    fh = _open(path)
    pending_frames: dict[tuple[int, int], tuple[int, int, bytes]] = {}
    pending_labels: dict[tuple[int, int], tuple[Label, int | float | None]] = {}
    labels = _LabelDecoder()
    decode = labels.decode

    def want(cid: int, topic: str) -> tuple[int, int]:
        rid, what = _topic_receiver(topic)
        if rid < 0 or rid in skip or (receivers is not None and rid not in receivers):
            return _SKIP, rid
        return (_FRAMES if what == "frames" else _LABELS), rid

    # a label directly follows its frame [TRC-004], so the last frame waits in
    # ``held`` and the dictionaries take only what arrives out of that order
    held: tuple[int, int, int, int, bytes] | None = None
    try:
        try:
            for kind, rid, seq, rx, tx, data in _iter_messages(fh, want):
                if kind == _FRAMES:
                    if pending_labels:
                        got = pending_labels.pop((rid, seq), None)
                        if got is not None:
                            yield rid, seq, rx, tx, data, got[0], got[1]
                            if len(pending_frames) + len(pending_labels) + (held is not None) > 100_000:
                                raise TraceError(f"{path}: frames and labels are not interleaved (more than 100000 unpaired)", rule="TRC-004")
                            continue
                    if held is not None:
                        pending_frames[(held[0], held[1])] = held[2:]
                    if pending_frames:
                        pending_frames.pop((rid, seq), None)  # a later frame of the same sequence supersedes
                    held = (rid, seq, rx, tx, data)
                    continue
                try:
                    label, dist = decode(data)
                except (ValueError, KeyError, TypeError) as exc:
                    raise TraceError(f"{path}: label {seq} on {labels_topic(rid)} is not a label ({exc})") from None
                if held is not None and held[1] == seq and held[0] == rid:
                    yield rid, seq, held[2], held[3], held[4], label, dist
                    held = None
                else:
                    frame = pending_frames.pop((rid, seq), None) if pending_frames else None
                    if frame is None:
                        pending_labels[(rid, seq)] = (label, dist)
                        continue
                    yield rid, seq, frame[0], frame[1], frame[2], label, dist
                if len(pending_frames) + len(pending_labels) + (held is not None) > 100_000:
                    raise TraceError(f"{path}: frames and labels are not interleaved (more than 100000 unpaired)", rule="TRC-004")
        except TraceError:
            raise
        except Exception as exc:  # _Corrupt, or anything a garbage record makes the parsing raise
            raise TraceError(f"{path}: corrupt MCAP ({type(exc).__name__}: {exc})") from None
        if held is not None:
            pending_frames[(held[0], held[1])] = held[2:]
        for (rid, seq), (rx, tx, data) in sorted(pending_frames.items()):
            yield rid, seq, rx, tx, data, None, None
    finally:
        fh.close()


def iter_trace(path: str | os.PathLike[str], *, receivers: list[int] | None = None) -> Iterator[RxFrame]:
    """Stream the received frames of a trace with their labels, in file order
    (receive-time order per receiver) [TRC-051]."""
    for rid, seq, rx, tx, frame, label, dist in scan_trace(path, receivers=None if receivers is None else set(receivers)):
        yield RxFrame(rid, rx, tx, frame, None if label is None else _with_distance(label, dist), seq)
