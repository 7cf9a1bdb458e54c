"""Capture files: stream WSMP frames out of pcap / pcapng, write them back.

The implementation is :mod:`v2vproto.frameio` (:mod:`~v2vproto.frameio.pcap`
and :mod:`~v2vproto.frameio.link`); this module keeps the names it has
always had.  Reading [WSM-011]::

    with CaptureReader("drive.pcapng") as reader:
        for item in reader:
            if isinstance(item, WsmRecord):
                timestamp, wsm, meta = item         # meta.psid, meta.data, ...
            elif isinstance(item, FrameError):      # a frame we cannot unwrap
                ...                                 # the iteration goes on
            else:                                   # CaptureTruncated / CaptureCorrupt,
                ...                                 # always the last item

Writing [WSM-012]: :class:`CaptureWriter` writes pcap or pcapng (by suffix or
``format=``); in pcapng each record may carry comments.
"""

from __future__ import annotations

from .frameio.errors import CaptureCorrupt, CaptureError, CaptureTruncated, FrameError
from .frameio.link import (
    LINKTYPE_ETHERNET,
    LINKTYPE_IEEE802_11,
    LINKTYPE_IEEE802_11_RADIOTAP,
    LINKTYPE_IPV4,
    LINKTYPE_IPV6,
    LINKTYPE_LINUX_SLL,
    LINKTYPE_LINUX_SLL2,
    LINKTYPE_LOOP,
    LINKTYPE_NULL,
    LINKTYPE_RAW,
    SUPPORTED_LINKTYPES,
    encapsulate,
    unwrap_link,
)
from .frameio.pcap import CaptureWriter, FrameMeta, WsmRecord, read_capture
from .frameio.pcap import WsmReader as CaptureReader

__all__ = [
    "LINKTYPE_ETHERNET",
    "LINKTYPE_IEEE802_11",
    "LINKTYPE_IEEE802_11_RADIOTAP",
    "LINKTYPE_IPV4",
    "LINKTYPE_IPV6",
    "LINKTYPE_LINUX_SLL",
    "LINKTYPE_LINUX_SLL2",
    "LINKTYPE_LOOP",
    "LINKTYPE_NULL",
    "LINKTYPE_RAW",
    "SUPPORTED_LINKTYPES",
    "CaptureCorrupt",
    "CaptureError",
    "CaptureReader",
    "CaptureTruncated",
    "CaptureWriter",
    "FrameError",
    "FrameMeta",
    "WsmRecord",
    "encapsulate",
    "read_capture",
    "unwrap_link",
]
