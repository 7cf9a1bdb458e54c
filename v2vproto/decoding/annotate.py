"""``v2v decode --annotate OUT.pcapng``: the capture written back with its
verdicts [DEC-030]..[DEC-032].

Every record of the input is written to OUT in order, with its timestamp
and octets as read; a WSMP record gets one more pcapng comment (after any it
already had, so a ``v2v trace export`` file keeps its labels and imports
back), a line starting ``v2v-decode``: what the frame is and its verdict.
Wireshark shows it as the packet comment (``frame.comment``).  OUT is
written under a temporary name beside it and renamed when complete, so an
interrupted run leaves no half file; the input is only ever read.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from ..frameio.link import LINKTYPE_ETHERNET, SUPPORTED_LINKTYPES
from ..frameio.pcap import CaptureWriter
from ..frameio.source import FrameRecord as SourceFrame
from .records import Decoded

__all__ = ["ANNOTATION_PREFIX", "Annotator", "annotation"]

ANNOTATION_PREFIX = "v2v-decode "


def annotation(d: Decoded) -> str:
    """The one-line comment of a decoded frame, e.g.
    ``v2v-decode beacon station 1001 seq 42 age 31.2 ms: ACCEPT OK [RCV-010]``."""
    rec = d.record
    parts: list[str] = []
    if d.kind:
        parts.append(d.kind)
        if rec.get("lifecycle"):
            parts.append(f"{rec['lifecycle']}/{rec.get('function')}")
    if d.station is not None:
        parts.append(f"station {d.station}")
    signer = rec.get("signer") or {}
    if signer.get("digest"):
        parts.append(f"signer {signer['digest']}")
    if d.sequence is not None:
        parts.append(f"seq {d.sequence}")
    if rec.get("generationTime"):
        parts.append(f"gen {rec['generationTime']}")
    if rec.get("ageMs") is not None:
        parts.append(f"age {rec['ageMs']:.1f} ms")
    head = " ".join(parts) or "frame"
    verdict = rec.get("verdict")
    if rec.get("foreign"):
        tail = f"FOREIGN {rec['foreign']['reason']} [{rec['foreign']['rule']}]"
    elif verdict:
        tail = f"{verdict['outcome']} {verdict['reason']} [{verdict['rule']}]"
    elif rec.get("error"):
        e = rec["error"]
        tail = f"ERROR {e.get('reason')} [{e.get('rule')}]"
    else:
        tail = "UNVERIFIED (decoded, not verified)"
    return f"{ANNOTATION_PREFIX}{head}: {tail}"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class Annotator:
    """Write records to a pcapng beside ``path``; :meth:`commit` renames it
    into place with the mode every other output gets (0666 less the umask,
    as ``open`` would give) [DEC-031]."""

    def __init__(self, path: str) -> None:
        self.path = Path(path)
        fd, self._tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".part", dir=str(self.path.parent or "."))
        os.close(fd)
        self._w: CaptureWriter | None = None
        self.count = 0

    def write(self, sf: SourceFrame, decoded: Decoded | None) -> None:
        if sf.raw is None or sf.linktype is None:
            return
        if self._w is None:
            self._w = CaptureWriter(self._tmp, linktype=sf.linktype if sf.linktype in SUPPORTED_LINKTYPES else LINKTYPE_ETHERNET, format="pcapng")
        comments = list(sf.comments)
        if decoded is not None:
            comments.append(annotation(decoded))
        # a record of another link type (or interface) goes on its own interface
        self._w.write(sf.raw, sf.rx_ns or 0, comments=comments, linktype=sf.linktype, interface=sf.interface)
        self.count += 1

    def commit(self) -> None:
        if self._w is None:  # nothing read: still an (empty) pcapng
            self._w = CaptureWriter(self._tmp, format="pcapng")
        self._w.close()
        os.chmod(self._tmp, 0o666 & ~_umask())
        os.replace(self._tmp, self.path)

    def abort(self) -> None:
        if self._w is not None:
            try:
                self._w.close()
            except Exception:
                pass
        try:
            os.unlink(self._tmp)
        except OSError:
            pass
