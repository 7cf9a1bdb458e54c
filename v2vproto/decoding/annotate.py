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

from .records import Decoded
from .sources import SourceFrame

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
    if verdict:
        tail = f"{verdict['outcome']} {verdict['reason']} [{verdict['rule']}]"
    elif rec.get("error"):
        e = rec["error"]
        tail = f"ERROR {e.get('reason')} [{e.get('rule')}]"
    else:
        tail = "UNVERIFIED (decoded, not verified)"
    return f"{ANNOTATION_PREFIX}{head}: {tail}"


class Annotator:
    """Write records to a pcapng beside ``path``; :meth:`commit` renames it into place."""

    def __init__(self, path: str) -> None:
        self.path = Path(path)
        fd, self._tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".part", dir=str(self.path.parent or "."))
        os.close(fd)
        self._w: Any = None
        self._ifnames: dict[int, bytes | None] = {}
        self.count = 0

    def write(self, sf: SourceFrame, decoded: Decoded | None) -> None:
        from ..capture import CaptureWriter

        if sf.raw is None or sf.linktype is None:
            return
        if self._w is None:
            self._w = CaptureWriter(self._tmp, linktype=sf.linktype, format="pcapng")
            self._ifnames[sf.linktype] = None
        comments = list(sf.comments)
        if decoded is not None:
            comments.append(annotation(decoded))
        ts = sf.rx_ns or 0
        if sf.linktype in self._ifnames and self._ifnames[sf.linktype] is None:
            self._w.write(sf.raw, ts, comments=comments)
        else:
            # A record of another link type goes on its own interface.
            from fractions import Fraction

            ifname = self._ifnames.setdefault(sf.linktype, f"linktype-{sf.linktype}".encode())
            self._w._w._write_packet(
                sf.raw, linktype=sf.linktype, sec=Fraction(int(ts), 1_000_000_000), ifname=ifname, comments=[c.encode() for c in comments] or None
            )
        self.count += 1

    def commit(self) -> None:
        if self._w is None:  # nothing read: still an (empty) pcapng
            from ..capture import CaptureWriter

            self._w = CaptureWriter(self._tmp, format="pcapng")
        self._w.close()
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
