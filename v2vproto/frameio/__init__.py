"""Frames in files: one reader per format, one record type, one registry.

What every tool that reads or writes frames uses (``v2v decode``, ``v2v
trace replay / export / import``, the annotated capture):

* :mod:`.formats` -- the magics of every format and :func:`detect_format`;
* :mod:`.source` -- :class:`FrameSource`: any input -> :class:`FrameRecord`
  items (raw link bytes, WSM data, receive and transmit times, receiver,
  label, metadata), under one hostile-input budget [DEC-040];
* :mod:`.pcap` -- pcap and pcapng, read in bounded memory and written exactly;
* :mod:`.link` -- link layers down to the WSMP packet, and back up;
* :mod:`.mcap` -- the MCAP trace: writer (version 2) and streaming reader
  (versions 1 and 2);
* :mod:`.comments` -- the trace-in-pcapng comment format (TRC-071);
* :mod:`.metadata` -- trace metadata -> station configuration, ground truth;
* :mod:`.convert` -- trace <-> capture (``v2v trace export / import``).

The older module paths (``v2vproto.capture``, ``v2vproto.decoding.sources``,
``v2vproto.traces.pcap``, ``v2vproto.traces.mcap_io``) re-export from here.
"""

from __future__ import annotations

from .errors import CaptureCorrupt, CaptureError, CaptureTruncated, FrameError
from .formats import FORMATS, detect_format, hex_line
from .metadata import GroundTruth, ground_truth, station_config_for
from .source import MEMORY_BUDGET, FrameRecord, FrameSource, SourceEnd, SourceError

__all__ = [
    "FORMATS",
    "MEMORY_BUDGET",
    "CaptureCorrupt",
    "CaptureError",
    "CaptureTruncated",
    "FrameError",
    "FrameRecord",
    "FrameSource",
    "GroundTruth",
    "SourceEnd",
    "SourceError",
    "detect_format",
    "ground_truth",
    "hex_line",
    "station_config_for",
]
