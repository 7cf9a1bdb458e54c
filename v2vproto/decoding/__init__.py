"""Decoding what the radio logged: the library under ``v2v decode`` (spec/decoding.md).

* :mod:`.sources` -- pcap / pcapng / MCAP / hex / raw inputs -> frames, streaming;
* :mod:`.records` -- one frame -> the decoded record (and the station's verdict);
* :mod:`.summary` -- per-sender and overall figures (:mod:`v2vproto.linkstats`);
* :mod:`.annotate` -- the capture written back with a comment per packet.
"""

from __future__ import annotations

from .annotate import ANNOTATION_PREFIX, Annotator, annotation
from .records import Decoded, FrameDecoder, station_config_for
from ..frameio.formats import FORMATS, detect_format
from ..frameio.source import FrameRecord, FrameSource, SourceEnd, SourceError, SourceFrame
from .summary import Summary

__all__ = [
    "ANNOTATION_PREFIX",
    "FORMATS",
    "Annotator",
    "Decoded",
    "FrameDecoder",
    "FrameSource",
    "SourceEnd",
    "SourceError",
    "SourceFrame",
    "Summary",
    "annotation",
    "detect_format",
    "station_config_for",
]
