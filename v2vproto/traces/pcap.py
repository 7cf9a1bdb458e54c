"""Export a trace to pcap / pcapng and import it back [TRC-070]..[TRC-073].

The implementation is :mod:`v2vproto.frameio.convert`; this module keeps
the names it has always had.
"""

from __future__ import annotations

from ..frameio.comments import LABEL_PREFIX, META_PREFIX
from ..frameio.convert import export_capture, import_capture, sender_mac

__all__ = ["LABEL_PREFIX", "META_PREFIX", "export_capture", "import_capture", "sender_mac"]
