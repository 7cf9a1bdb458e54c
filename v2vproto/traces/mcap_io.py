"""The trace file (MCAP): the names this module has always had.

The implementation is :mod:`v2vproto.frameio.mcap` (the writer of version 2
traces, the reader of versions 1 and 2, spec/traces.md TRC-001..TRC-007).
"""

from __future__ import annotations

from ..frameio.mcap import (
    FRAME_ENCODING,
    LABEL_ENCODING,
    PROFILE,
    TRACE_FORMAT,
    TRACE_FORMAT_V1,
    RxFrame,
    TraceError,
    TraceTruncated,
    TraceWriter,
    frames_topic,
    iter_trace,
    labels_topic,
    read_metadata,
    scan_trace,
    time64_to_unix_ns,
    unix_ns_to_time64,
)

__all__ = [
    "FRAME_ENCODING",
    "LABEL_ENCODING",
    "PROFILE",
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
