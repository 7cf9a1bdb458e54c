"""The errors and end markers of frame I/O: one family for every format."""

from __future__ import annotations

from functools import partial

from ..reasons import Reason
from ..wsmp import FramingError

__all__ = ["CaptureCorrupt", "CaptureError", "CaptureTruncated", "FrameError"]


class FrameError(FramingError):
    """A record that does not unwrap to a WSMP packet we accept: a
    :class:`~v2vproto.wsmp.FramingError` ``(reason, rule, detail)`` that also
    names the record (``index``, ``timestamp_ns``, ``linktype``).

    ``not_wsmp`` is True when the frame is simply something else (ARP, another
    UDP port, an unsupported link type): callers usually skip those quietly.
    """

    def __init__(
        self,
        reason: Reason,
        rule: str,
        detail: str = "",
        *,
        offset: int | None = None,
        index: int = -1,
        timestamp_ns: int = 0,
        linktype: int = -1,
        not_wsmp: bool = False,
    ) -> None:
        self.index = index
        self.timestamp_ns = timestamp_ns
        self.linktype = linktype
        self.not_wsmp = not_wsmp
        super().__init__(reason, rule, detail, offset=offset)

    def __str__(self) -> str:
        where = f" at octet {self.offset}" if self.offset is not None else ""
        frame = f"frame {self.index + 1}" if self.index >= 0 else "frame"
        return f"{frame}{where}: {self.detail} [{self.rule}]"

    def __reduce__(self) -> tuple[object, ...]:
        keywords = {"offset": self.offset, "index": self.index, "timestamp_ns": self.timestamp_ns, "linktype": self.linktype, "not_wsmp": self.not_wsmp}
        return (partial(type(self), **keywords), (self.reason, self.rule, self.detail))


class CaptureError(Exception):
    """The capture file itself is unusable (raised on open, or yielded last)."""

    def __init__(self, message: str, *, rule: str = "WSM-011", reason: Reason = Reason.INVALID_INPUT) -> None:
        self.message = message
        self.rule = rule
        self.reason = reason
        super().__init__(f"{message} [{rule}]")


class CaptureTruncated(CaptureError):
    """The file ends inside a record; ``records`` records were read before."""

    def __init__(self, message: str, *, offset: int | None, records: int) -> None:
        self.offset = offset
        self.records = records
        super().__init__(message)


class CaptureCorrupt(CaptureError):
    """A structurally broken block or record stopped the reading."""

    def __init__(self, message: str, *, offset: int | None, records: int) -> None:
        self.offset = offset
        self.records = records
        super().__init__(message)

