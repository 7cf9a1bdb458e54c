"""Traces to captures and back [TRC-070]..[TRC-073].

Each received frame becomes one Ethernet frame, ethertype 0x88DC, carrying
one WSMP packet (:func:`~v2vproto.wsmp.wrap_wsm`) whose WSM data is the
frame's IEEE 1609.2 envelope; the packet timestamp is the receive time.  The
source MAC address is derived from the claimed sender's station ID
(``02:76:32`` + its low 24 bits), the destination is broadcast.

In pcapng every packet also carries the comments of :mod:`.comments`
(TRC-071), so a pcapng export imports back into the same frames, times,
labels and metadata (:func:`import_capture`).  A pcap has no comments: its
import needs the metadata from elsewhere and has no labels.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..security.envelope import DEFAULT_PSID
from ..traces.labels import Label
from ..wsmp import wrap_wsm
from .comments import CommentError, label_comment, metadata_comment, read_comments
from .errors import CaptureError, FrameError
from .mcap import TraceError, TraceWriter, iter_trace, read_metadata, unix_ns_to_time64
from .metadata import leap_seconds
from .pcap import CaptureWriter, WsmRecord, read_capture

__all__ = ["export_capture", "import_capture", "sender_mac"]


def sender_mac(station_id: int) -> str:
    """The locally administered MAC address the export gives a station."""
    low = station_id & 0xFFFFFF
    return "02:76:32:%02x:%02x:%02x" % (low >> 16, (low >> 8) & 0xFF, low & 0xFF)


def export_capture(
    trace: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    format: str | None = None,
    progress: Callable[[int], None] | None = None,
    warn: Callable[[str], None] | None = None,
) -> int:
    """Write the frames of ``trace`` to a pcap or pcapng file; returns the count."""
    meta, _summary, _stats = read_metadata(trace)
    fmt = format or ("pcapng" if Path(output).suffix.lower() == ".pcapng" else "pcap")
    n = 0
    try:
        writer = CaptureWriter(output, format=fmt)
    except (OSError, ValueError) as exc:
        raise TraceError(f"{output}: cannot write ({exc})", rule="TRC-070") from None
    with writer:
        for item in iter_trace(trace, warn=warn):
            comments: list[str] = []
            if fmt == "pcapng":
                if n == 0:
                    comments.append(metadata_comment(meta))
                if item.label is not None:
                    comments.append(label_comment(item.label, item.receiver, item.tx_ns, item.index))
            sender = item.label.sender if item.label is not None else 0
            writer.write_wsm(wrap_wsm(item.frame, DEFAULT_PSID), item.rx_ns, comments=comments, src_mac=sender_mac(sender))
            n += 1
            if progress is not None and n % 5000 == 0:
                progress(n)
    return n


def import_capture(
    capture: str | os.PathLike[str],
    output: str | os.PathLike[str] | Any,
    *,
    metadata: dict[str, Any] | None = None,
) -> int:
    """Turn a capture written by :func:`export_capture` (or any WSMP capture,
    given ``metadata``) into a trace; returns the frame count."""
    p = Path(capture)
    if not p.is_file():
        raise TraceError(f"{p}: no such file", rule="TRC-072")
    writer: TraceWriter | None = None
    n = 0
    receivers: list[int] = []
    try:
        for item in read_capture(p):
            if isinstance(item, CaptureError):
                raise TraceError(f"{p}: {item}", rule="TRC-072")
            if isinstance(item, FrameError):
                raise TraceError(f"{p}: frame {item}: not a WSMP frame", rule="TRC-072")
            assert isinstance(item, WsmRecord)
            try:
                said = read_comments(item.meta.comments)
            except CommentError as exc:
                raise TraceError(f"{p}: packet {item.meta.index + 1}: {exc}", rule="TRC-072") from None
            if writer is None:
                meta = said.metadata if said.metadata is not None else metadata
                if meta is None:
                    raise TraceError(f"{p}: carries no v2v trace metadata (export traces as pcapng)", rule="TRC-072")
                leaps = leap_seconds(meta)
                try:
                    receivers = [int(r) for r in meta["receivers"]]
                except (KeyError, TypeError, ValueError):
                    receivers = []
                if leaps is None or not receivers:
                    raise TraceError(f"{p}: the trace metadata lacks its time base or receivers", rule="TRC-072")
                writer = TraceWriter(output, meta, receivers)
            label = said.label if said.label is not None else Label("unlabelled", "", 0, False, ("ACCEPT", "DEGRADE", "REJECT"))
            receiver = said.receiver if said.receiver is not None else receivers[0]
            tx_ns = said.tx_ns if said.tx_ns is not None else item.meta.timestamp_ns
            if receiver not in receivers:
                raise TraceError(f"{p}: packet {item.meta.index + 1} is for receiver {receiver}, not in the metadata", rule="TRC-072")
            writer.write(receiver, unix_ns_to_time64(item.meta.timestamp_ns, leaps), unix_ns_to_time64(tx_ns, leaps), item.meta.data, label)  # type: ignore[arg-type]
            n += 1
        if writer is None:
            raise TraceError(f"{p}: the capture holds no frame", rule="TRC-072")
        writer.close()
    except CaptureError as exc:  # not a capture at all
        if writer is not None:
            writer.__exit__(RuntimeError, None, None)
        raise TraceError(f"{p}: {exc.message}", rule="TRC-072") from None
    except BaseException:
        if writer is not None:
            writer.__exit__(RuntimeError, None, None)
        raise
    return n
