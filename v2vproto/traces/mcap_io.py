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
length of a trace [TRC-051].
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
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


def iter_trace(path: str | os.PathLike[str], *, receivers: list[int] | None = None) -> Iterator[RxFrame]:
    """Stream the received frames of a trace with their labels, in file order
    (receive-time order per receiver) [TRC-051]."""
    from mcap.reader import NonSeekingReader

    fh = _open(path)
    pending_frames: dict[tuple[int, int], tuple[int, int, bytes]] = {}
    pending_labels: dict[tuple[int, int], Label] = {}
    try:
        # the non-seeking reader holds one chunk at a time; the seeking reader's
        # message queue grows with the file (mcap 1.x)
        reader = NonSeekingReader(fh)
        channel_receiver: dict[int, tuple[int, str]] = {}
        try:
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                info = channel_receiver.get(channel.id)
                if info is None:
                    parts = channel.topic.split("/")
                    if len(parts) == 5 and parts[1] == "v2v" and parts[2] == "rx" and parts[4] in ("frames", "labels"):
                        info = (int(parts[3]), parts[4])
                    else:
                        info = (-1, "")
                    channel_receiver[channel.id] = info
                rid, what = info
                if rid < 0 or (receivers is not None and rid not in receivers):
                    continue
                key = (rid, message.sequence)
                if what == "frames":
                    label = pending_labels.pop(key, None)
                    if label is None:
                        pending_frames[key] = (message.log_time, message.publish_time, bytes(message.data))
                        continue
                    yield RxFrame(rid, message.log_time, message.publish_time, bytes(message.data), label, message.sequence)
                else:
                    try:
                        _, label = Label.from_json(message.data)
                    except (ValueError, KeyError, TypeError) as exc:
                        raise TraceError(f"{path}: label {message.sequence} on {channel.topic} is not a label ({exc})") from None
                    got = pending_frames.pop(key, None)
                    if got is None:
                        pending_labels[key] = label
                        continue
                    yield RxFrame(rid, got[0], got[1], got[2], label, message.sequence)
                if len(pending_frames) + len(pending_labels) > 100_000:
                    raise TraceError(f"{path}: frames and labels are not interleaved (more than 100000 unpaired)", rule="TRC-004")
        except TraceError:
            raise
        except Exception as exc:  # the mcap reader raises assorted errors on corrupt input
            raise TraceError(f"{path}: corrupt MCAP ({type(exc).__name__}: {exc})") from None
        for (rid, seq), (rx, tx, data) in sorted(pending_frames.items()):
            yield RxFrame(rid, rx, tx, data, None, seq)
    finally:
        fh.close()
