"""Frame sources for ``v2v decode``: the names this module has always had.

The implementation is :mod:`v2vproto.frameio` (format detection in
:mod:`~v2vproto.frameio.formats`, the readers behind
:class:`~v2vproto.frameio.source.FrameSource`).
"""

from __future__ import annotations

from ..frameio.comments import LABEL_PREFIX, META_PREFIX
from ..frameio.formats import FORMATS, detect_format, hex_line
from ..frameio.source import MAX_RAW_FRAME, FrameRecord, FrameSource, SourceEnd, SourceError, SourceFrame

__all__ = [
    "FORMATS",
    "LABEL_PREFIX",
    "META_PREFIX",
    "MAX_RAW_FRAME",
    "FrameRecord",
    "FrameSource",
    "SourceEnd",
    "SourceError",
    "SourceFrame",
    "detect_format",
    "hex_line",
]
