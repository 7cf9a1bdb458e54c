"""Export a trace to pcap / pcapng and import it back [TRC-070]..[TRC-073].

Each received frame becomes one Ethernet frame, ethertype 0x88DC, carrying
one WSMP packet (:func:`~v2vproto.wsmp.wrap_wsm`) whose WSM data is the
frame's IEEE 1609.2 envelope; the packet timestamp is the receive time.  The
source MAC address is derived from the claimed sender's station ID
(``02:76:32`` + its low 24 bits), the destination is broadcast.

In pcapng every packet also carries a comment ``v2v-label {...}``: the
receiver, the transmit time (ns) and the ground-truth label; the first
packet's first comment is ``v2v-trace {...}``, the trace metadata.  So a
pcapng export imports back into the same frames, times, labels and metadata
(:func:`import_capture`).  A pcap has no comments: its import needs the
metadata from elsewhere and has no labels.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..capture import CaptureError, CaptureWriter, FrameError, WsmRecord, read_capture
from ..security.envelope import DEFAULT_PSID
from ..wsmp import wrap_wsm
from .labels import Label
from .mcap_io import TraceError, TraceWriter, iter_trace, read_metadata, unix_ns_to_time64

__all__ = ["export_capture", "import_capture", "sender_mac"]

LABEL_PREFIX = "v2v-label "
META_PREFIX = "v2v-trace "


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
        for item in iter_trace(trace):
            comments: list[str] = []
            if fmt == "pcapng":
                if n == 0:
                    comments.append(META_PREFIX + json.dumps(meta, separators=(",", ":"), sort_keys=True))
                if item.label is not None:
                    lab = json.loads(item.label.to_json(item.index))
                    lab["receiver"] = item.receiver
                    lab["txNs"] = item.tx_ns
                    comments.append(LABEL_PREFIX + json.dumps(lab, separators=(",", ":")))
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
    try:
        for item in read_capture(p):
            if isinstance(item, CaptureError):
                raise TraceError(f"{p}: {item}", rule="TRC-072")
            if isinstance(item, FrameError):
                raise TraceError(f"{p}: frame {item}: not a WSMP frame", rule="TRC-072")
            assert isinstance(item, WsmRecord)
            comments = item.meta.comments
            if writer is None:
                meta = metadata
                for c in comments:
                    if c.startswith(META_PREFIX):
                        try:
                            meta = json.loads(c[len(META_PREFIX):])
                        except ValueError as exc:
                            raise TraceError(f"{p}: the trace metadata comment is not JSON ({exc})", rule="TRC-072") from None
                if meta is None:
                    raise TraceError(f"{p}: carries no v2v trace metadata (export traces as pcapng)", rule="TRC-072")
                leaps = int(meta["timeBase"]["leapSeconds"])
                receivers = [int(r) for r in meta["receivers"]]
                writer = TraceWriter(output, meta, receivers)
            label: Label | None = None
            receiver = receivers[0]
            tx_ns = item.meta.timestamp_ns
            for c in comments:
                if c.startswith(LABEL_PREFIX):
                    try:
                        raw = json.loads(c[len(LABEL_PREFIX):])
                        _, label = Label.from_json(json.dumps(raw))
                        receiver = int(raw.get("receiver", receiver))
                        tx_ns = int(raw.get("txNs", tx_ns))
                    except (ValueError, KeyError, TypeError) as exc:
                        raise TraceError(f"{p}: packet {item.meta.index + 1}: bad label comment ({exc})", rule="TRC-072") from None
            if label is None:
                label = Label("unlabelled", "", 0, False, ("ACCEPT", "DEGRADE", "REJECT"))
            rx64 = unix_ns_to_time64(item.meta.timestamp_ns, leaps)
            tx64 = unix_ns_to_time64(tx_ns, leaps)
            if receiver not in receivers:
                raise TraceError(f"{p}: packet {item.meta.index + 1} is for receiver {receiver}, not in the metadata", rule="TRC-072")
            writer.write(receiver, rx64, tx64, item.meta.data, label)
            n += 1
        if writer is None:
            raise TraceError(f"{p}: the capture holds no frame", rule="TRC-072")
        writer.close()
    except CaptureError as exc:
        if writer is not None:
            writer.__exit__(RuntimeError, None, None)
        raise TraceError(str(exc.args[0] if exc.args else exc), rule="TRC-072") from None
    except BaseException:
        if writer is not None:
            writer.__exit__(RuntimeError, None, None)
        raise
    return n
