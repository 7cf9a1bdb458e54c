"""pcap and pcapng files: read records in bounded memory, write them exactly.

Reading [WSM-011], [DEC-040], [DEC-044]: :class:`CaptureReader` parses the
file itself (struct over one record or block at a time; no library's
private API), so it knows where every record starts and ends:

* a pcap record or pcapng block is read whole only up to
  :data:`MAX_RECORD` / :data:`MAX_BLOCK` octets; a larger one is skipped
  (seek) and flagged as a :class:`~.errors.FrameError`, whatever it declares;
* an Enhanced Packet Block whose captured length exceeds its block is
  flagged and the reading goes on with the next block;
* a file that ends inside a record or a block yields what it could read and
  then one :class:`~.errors.CaptureTruncated`; a broken block (lengths that
  disagree) one :class:`~.errors.CaptureCorrupt`.

Iterating yields :class:`RawRecord` (the record as stored: index, time,
link type, octets, comments, interface), :class:`~.errors.FrameError` for a
record that cannot be used, and at most one end marker, last.  The
compatibility view :class:`WsmReader` (``v2vproto.capture.CaptureReader``)
unwraps each record to its WSMP packet.

Writing [WSM-012]: :class:`CaptureWriter` writes pcap (µs, or ns with
``nano=True``) or pcapng (ns resolution, one interface per link type and
name, per-packet comments).
"""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, NamedTuple

from ..reasons import Reason
from ..wsmp import WSM_UDP_PORT, WsmHeader
from .errors import CaptureCorrupt, CaptureError, CaptureTruncated, FrameError
from .formats import PCAP_MAGICS, PCAP_NANO_MAGICS, PCAPNG_MAGIC
from .link import SUPPORTED_LINKTYPES, LINKTYPE_ETHERNET, encapsulate, unwrap_link

__all__ = [
    "MAX_BLOCK",
    "MAX_RECORD",
    "CaptureReader",
    "CaptureWriter",
    "FrameMeta",
    "RawRecord",
    "WsmReader",
    "WsmRecord",
    "read_capture",
    "read_records",
]

#: The largest pcap record read into memory: a record that declares more
#: is skipped and flagged (no WSMP frame is larger) [DEC-044].
MAX_RECORD = 0xFFFF
#: The largest pcapng block read into memory (a packet of MAX_RECORD octets
#: plus room for its comments: the metadata comment of an exported trace);
#: a larger block is skipped and, if it is a packet, flagged [DEC-044].
MAX_BLOCK = 4 << 20
#: The most interfaces one pcapng section may describe [DEC-040].
MAX_INTERFACES = 1 << 16

_SHB, _IDB, _PB, _SPB, _ISB, _EPB = 0x0A0D0D0A, 1, 2, 3, 5, 6
_BOM = 0x1A2B3C4D
_OPT_END, _OPT_COMMENT = 0, 1
_IF_NAME, _IF_TSRESOL, _IF_TSOFFSET = 2, 9, 14


@dataclass(slots=True)
class RawRecord:
    """One packet record as stored in a capture file."""

    index: int  # 0-based record number (Wireshark's frame number - 1)
    timestamp_ns: int  # Unix ns
    linktype: int
    data: bytes  # the captured octets
    wire_length: int
    comments: tuple[str, ...] = ()
    interface: str | None = None


@dataclass(frozen=True, slots=True)
class FrameMeta:
    """Where a WSMP packet came from and what its headers said."""

    index: int  # 0-based record number in the file (Wireshark's frame number - 1)
    timestamp_ns: int  # capture time, ns since the Unix epoch
    linktype: int
    encapsulation: str  # e.g. "ethernet", "radiotap/802.11", "ethernet/ipv4/udp"
    psid: int
    header: WsmHeader
    data: bytes  # the WSM data: the IEEE 1609.2 envelope
    captured_length: int
    wire_length: int
    src: str | None = None  # MAC address, or "ip:port" for UDP
    dst: str | None = None
    comments: tuple[str, ...] = ()
    interface: str | None = None
    radio: dict[str, Any] = field(default_factory=dict)  # radiotap fields read: rate_500kbps, freq_mhz, signal_dbm


class WsmRecord(NamedTuple):
    """One WSMP packet read from a capture: ``(timestamp, wsm, meta)``.

    ``timestamp`` is seconds since the Unix epoch (float; the exact value is
    ``meta.timestamp_ns``), ``wsm`` the whole WSMP packet (N-header to the end
    of the WSM data, link padding removed).
    """

    timestamp: float
    wsm: bytes
    meta: FrameMeta

    @property
    def psid(self) -> int:
        return self.meta.psid

    @property
    def data(self) -> bytes:
        return self.meta.data


@dataclass(slots=True)
class _Interface:
    linktype: int
    snaplen: int
    tsresol_num: int = 1_000_000_000  # ns = ticks * num // den
    tsresol_den: int = 1_000_000
    tsoffset_ns: int = 0
    name: str | None = None


def _text(raw: bytes) -> str:
    return raw.decode("utf-8", "replace")


class CaptureReader:
    """Stream the records of a pcap or pcapng file (see the module docstring).

    Opening a file that is not a capture raises :class:`CaptureError`, one
    cut inside its file header :class:`CaptureTruncated`.  Memory use is one
    record (at most :data:`MAX_BLOCK`), whatever the file size or what it
    declares.
    """

    def __init__(self, source: str | os.PathLike[str] | IO[bytes]) -> None:
        if isinstance(source, (str, os.PathLike)):
            self.name = str(source)
            try:
                self._f: IO[bytes] = open(source, "rb")
            except OSError as exc:
                raise CaptureError(f"{self.name}: cannot open ({exc.strerror})") from None
            self._owns = True
        else:
            self.name = getattr(source, "name", "<stream>")
            self._f = source
            self._owns = False
        try:
            self._size: int | None = os.fstat(self._f.fileno()).st_size
        except (OSError, AttributeError, io.UnsupportedOperation, ValueError):
            self._size = None
        self._pos = self._tell0()
        self.records = 0
        self.linktype: int | None = None
        magic = self._f.read(4)
        self._pos += len(magic)
        try:
            if len(magic) < 4 and any(m.startswith(magic) for m in (*PCAP_MAGICS, PCAPNG_MAGIC)):
                raise CaptureTruncated(f"{self.name}: file ends inside the capture header", offset=0, records=0)
            if magic in PCAP_MAGICS:
                self.format = "pcap"
                self._open_pcap(magic)
            elif magic == PCAPNG_MAGIC:
                self.format = "pcapng"
                self._open_pcapng()
            else:
                raise CaptureError(f"{self.name}: not a pcap or pcapng file (magic {magic.hex()})")
        except CaptureError:
            self.close()
            raise

    # -- plumbing ------------------------------------------------------------------

    def _tell0(self) -> int:
        try:
            return self._f.tell()
        except (OSError, ValueError, io.UnsupportedOperation):
            return 0

    def __enter__(self) -> CaptureReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._owns and not self._f.closed:
            self._f.close()

    def _read(self, n: int) -> bytes:
        data = self._f.read(n)
        self._pos += len(data)
        return data

    def _skip(self, n: int) -> int:
        """Skip ``n`` octets without reading them into memory; returns how
        many were there."""
        if self._size is not None:
            n = min(n, max(self._size - self._pos, 0))
            try:
                self._f.seek(n, 1)
                self._pos += n
                return n
            except (OSError, io.UnsupportedOperation):
                pass
        done = 0
        while done < n:
            chunk = self._f.read(min(n - done, 1 << 16))
            if not chunk:
                break
            done += len(chunk)
        self._pos += done
        return done

    # -- pcap ----------------------------------------------------------------------

    def _open_pcap(self, magic: bytes) -> None:
        rest = self._read(20)
        if len(rest) < 20:
            raise CaptureTruncated(f"{self.name}: file ends inside the capture header", offset=0, records=0)
        self._endian = ">" if magic in (PCAP_MAGICS[0], PCAP_NANO_MAGICS[0]) else "<"
        _major, _minor, _zone, _sigfigs, snaplen, network = struct.unpack(self._endian + "HHiIII", rest)
        self.linktype = network & 0x0FFFFFFF
        self.snaplen = snaplen
        self._tick_ns = 1 if magic in PCAP_NANO_MAGICS else 1000
        self._rec = struct.Struct(self._endian + "IIII")

    def _pcap_records(self) -> Iterator[RawRecord | FrameError | CaptureError]:
        index = 0
        while True:
            start = self._pos
            head = self._read(16)
            if not head:
                return
            if len(head) < 16:
                yield CaptureTruncated(
                    f"{self.name}: {len(head)} octet(s) after record {index} do not make a whole record", offset=start, records=index
                )
                return
            sec, sub, caplen, wirelen = self._rec.unpack(head)
            ts_ns = sec * 1_000_000_000 + sub * self._tick_ns
            if caplen > MAX_RECORD:
                got = self._skip(caplen)
                if got < caplen:
                    yield CaptureTruncated(f"{self.name}: file ends inside record {index + 1} ({got} of {caplen} octets)", offset=start, records=index)
                    return
                yield FrameError(
                    Reason.INVALID_INPUT, "DEC-044", f"record of {caplen} octets is larger than any WSMP frame (read at most {MAX_RECORD})",
                    index=index, timestamp_ns=ts_ns, linktype=self.linktype or -1,
                )  # fmt: skip
                index += 1
                continue
            data = self._read(caplen)
            if len(data) < caplen:
                yield CaptureTruncated(f"{self.name}: file ends inside record {index + 1} ({len(data)} of {caplen} octets)", offset=start, records=index)
                return
            yield RawRecord(index, ts_ns, self.linktype or 0, data, wirelen)
            index += 1

    # -- pcapng --------------------------------------------------------------------

    def _open_pcapng(self) -> None:
        self._interfaces: list[_Interface] = []
        self._endian = "<"
        rest = self._read(8)
        if len(rest) < 8:
            raise CaptureTruncated(f"{self.name}: file ends inside the capture header", offset=0, records=0)
        problem = self._section(rest, 0)
        if problem is not None:
            raise CaptureError(f"{self.name}: unreadable section header ({problem.message})")

    def _section(self, head8: bytes, start: int) -> CaptureError | None:
        """A Section Header Block whose first 12 octets were read: byte order,
        then skip the rest of the block (raises CaptureTruncated when the
        first one is cut)."""
        if head8[4:8] == b"\x4d\x3c\x2b\x1a":
            self._endian = "<"
        elif head8[4:8] == b"\x1a\x2b\x3c\x4d":
            self._endian = ">"
        else:
            return CaptureCorrupt(f"{self.name}: section header at octet {start} has no byte-order magic", offset=start, records=self.records)
        (blen,) = struct.unpack(self._endian + "I", head8[:4])
        self._interfaces = []
        return self._finish_block(start, blen, 12, kind="section header", inside_header=start == 0)

    def _finish_block(self, start: int, blen: int, read: int, *, kind: str, inside_header: bool = False) -> CaptureError | None:
        if blen < 12 or blen % 4:
            return CaptureCorrupt(f"{self.name}: invalid block length {blen} at octet {start}", offset=start, records=self.records)
        got = self._skip(blen - 4 - read)
        tail = self._read(4) if got == blen - 4 - read else b""
        if len(tail) < 4:
            if inside_header:
                raise CaptureTruncated(f"{self.name}: file ends inside the capture header", offset=0, records=0)
            return CaptureTruncated(
                f"{self.name}: file ends inside a {blen}-octet {kind} block at octet {start} (after {self.records} record(s))",
                offset=start, records=self.records,
            )  # fmt: skip
        (tlen,) = struct.unpack(self._endian + "I", tail)
        if tlen != blen:
            return CaptureCorrupt(f"{self.name}: block at octet {start} has mismatched lengths {blen}/{tlen}", offset=start, records=self.records)
        return None

    def _options(self, body: bytes, off: int) -> Iterator[tuple[int, bytes]]:
        u16 = struct.Struct(self._endian + "HH")
        end = len(body)
        while off + 4 <= end:
            code, olen = u16.unpack_from(body, off)
            off += 4
            if code == _OPT_END or off + olen > end:
                return
            yield code, body[off : off + olen]
            off += olen + (-olen % 4)

    def _interface(self, body: bytes) -> None:
        if len(body) < 8:
            self._interfaces.append(_Interface(-1, 0))
            return
        linktype, _res, snaplen = struct.unpack_from(self._endian + "HHI", body)
        itf = _Interface(linktype, snaplen)
        for code, value in self._options(body, 8):
            if code == _IF_TSRESOL and value:
                v = value[0]
                if v & 0x80:
                    if (v & 0x7F) <= 64:
                        itf.tsresol_den = 1 << (v & 0x7F)
                elif v <= 18:
                    itf.tsresol_den = 10**v
            elif code == _IF_TSOFFSET and len(value) == 8:
                itf.tsoffset_ns = struct.unpack(self._endian + "q", value)[0] * 1_000_000_000
            elif code == _IF_NAME:
                itf.name = _text(value)
        self._interfaces.append(itf)

    def _pcapng_records(self) -> Iterator[RawRecord | FrameError | CaptureError]:
        while True:
            start = self._pos
            head = self._read(12)
            if not head:
                return
            if len(head) < 12:
                yield CaptureTruncated(f"{self.name}: file ends inside a block header at octet {start}", offset=start, records=self.records)
                return
            btype_raw = head[:4]
            if btype_raw == PCAPNG_MAGIC:
                problem = self._section(head[4:12], start)
                if problem is not None:
                    yield problem
                    return
                continue
            btype, blen = struct.unpack(self._endian + "II", head[:8])
            if blen < 12 or blen % 4:
                yield CaptureCorrupt(f"{self.name}: invalid block length {blen} at octet {start}", offset=start, records=self.records)
                return
            if self._size is not None and start + blen > self._size:
                yield CaptureTruncated(
                    f"{self.name}: file ends inside a {blen}-octet block at octet {start} (after {self.records} record(s))",
                    offset=start, records=self.records,
                )  # fmt: skip
                return
            first = head[8:12]
            if blen > MAX_BLOCK:  # read nothing more of it [DEC-044]
                problem = self._finish_block(start, blen, 12, kind="large")
                if problem is not None:
                    yield problem
                    return
                if btype in (_EPB, _SPB, _PB):
                    yield FrameError(
                        Reason.INVALID_INPUT, "DEC-044", f"packet block of {blen} octets exceeds the {MAX_BLOCK}-octet bound (not read)",
                        index=self.records,
                    )  # fmt: skip
                    self.records += 1
                elif btype == _IDB:
                    self._interfaces.append(_Interface(-1, 0))
                continue
            body = first + self._read(blen - 12)
            if len(body) < blen - 8:
                yield CaptureTruncated(
                    f"{self.name}: file ends inside a {blen}-octet block at octet {start} (after {self.records} record(s))",
                    offset=start, records=self.records,
                )  # fmt: skip
                return
            (tlen,) = struct.unpack_from(self._endian + "I", body, len(body) - 4)
            if tlen != blen:
                yield CaptureCorrupt(f"{self.name}: block at octet {start} has mismatched lengths {blen}/{tlen}", offset=start, records=self.records)
                return
            body = body[:-4]
            if btype == _IDB:
                if len(self._interfaces) >= MAX_INTERFACES:
                    yield CaptureCorrupt(f"{self.name}: more than {MAX_INTERFACES} interfaces in one section (octet {start})", offset=start, records=self.records)
                    return
                self._interface(body)
            elif btype in (_EPB, _SPB, _PB):
                yield self._packet(btype, body, start)
                self.records += 1

    def _packet(self, btype: int, body: bytes, start: int) -> RawRecord | FrameError:
        index = self.records
        e = self._endian
        if btype == _SPB:
            if len(body) < 4:
                return FrameError(Reason.INVALID_INPUT, "WSM-011", f"simple packet block at octet {start} is too short", index=index)
            (wirelen,) = struct.unpack_from(e + "I", body)
            ifid, ticks, opts_at = 0, None, None
            itf = self._interfaces[0] if self._interfaces else None
            caplen = min(wirelen, itf.snaplen or wirelen) if itf else wirelen
            data_at = 4
        else:
            fixed = 20
            if len(body) < fixed:
                return FrameError(Reason.INVALID_INPUT, "WSM-011", f"packet block at octet {start} is shorter than its fixed fields", index=index)
            if btype == _EPB:
                ifid, high, low, caplen, wirelen = struct.unpack_from(e + "IIIII", body)
            else:  # the obsolete Packet Block
                ifid, _drops, high, low, caplen, wirelen = struct.unpack_from(e + "HHIIII", body)
            ticks = (high << 32) | low
            data_at = fixed
            opts_at = data_at + caplen + (-caplen % 4)
            itf = self._interfaces[ifid] if ifid < len(self._interfaces) else None
        linktype = itf.linktype if itf is not None else -1
        ts_ns = 0
        if itf is not None and ticks is not None:
            ts_ns = ticks * itf.tsresol_num // itf.tsresol_den + itf.tsoffset_ns
        if itf is None:
            return FrameError(Reason.INVALID_INPUT, "WSM-011", f"packet block at octet {start} names interface {ifid}, which no interface block describes", index=index, timestamp_ns=ts_ns)
        if data_at + caplen > len(body):  # [DEC-044]
            return FrameError(
                Reason.INVALID_INPUT, "DEC-044", f"captured length {caplen} exceeds its {len(body) + 12}-octet block at octet {start}",
                index=index, timestamp_ns=ts_ns, linktype=linktype,
            )  # fmt: skip
        if caplen > MAX_RECORD:
            return FrameError(Reason.INVALID_INPUT, "DEC-044", f"record of {caplen} octets is larger than any WSMP frame", index=index, timestamp_ns=ts_ns, linktype=linktype)
        comments: tuple[str, ...] = ()
        if opts_at is not None and opts_at < len(body):
            comments = tuple(_text(v) for code, v in self._options(body, opts_at) if code == _OPT_COMMENT)
        return RawRecord(index, ts_ns, linktype, body[data_at : data_at + caplen], wirelen, comments, itf.name)

    # -- iteration -------------------------------------------------------------------

    def __iter__(self) -> Iterator[RawRecord | FrameError | CaptureError]:
        try:
            if self.format == "pcap":
                for item in self._pcap_records():
                    if isinstance(item, RawRecord) or isinstance(item, FrameError):
                        self.records += 1
                    yield item
            else:
                yield from self._pcapng_records()
        except CaptureTruncated as exc:  # inside the file header, found while iterating
            yield exc


def read_records(source: str | os.PathLike[str] | IO[bytes]) -> Iterator[RawRecord | FrameError | CaptureError]:
    """Iterate the raw records of a capture, closing it at the end; a file
    cut inside its header yields one :class:`CaptureTruncated`."""
    try:
        reader = CaptureReader(source)
    except CaptureTruncated as exc:
        yield exc
        return
    with reader:
        yield from reader


# -- the WSMP view --------------------------------------------------------------------


def unwrap_record(rec: RawRecord, udp_port: int = WSM_UDP_PORT) -> WsmRecord | FrameError:
    """One raw record down to its WSMP packet (:func:`~.link.unwrap_link`)."""
    caplen = len(rec.data)
    try:
        wsm, psid, data, header, link = unwrap_link(rec.linktype, rec.data, udp_port=udp_port)
    except FrameError as exc:
        exc.index, exc.timestamp_ns, exc.linktype = rec.index, rec.timestamp_ns, rec.linktype
        if caplen < rec.wire_length:  # cut by the snap length: only whole frames can be checked
            exc.detail += f" (captured {caplen} of {rec.wire_length} octets)"
        return exc
    meta = FrameMeta(
        index=rec.index,
        timestamp_ns=rec.timestamp_ns,
        linktype=rec.linktype,
        encapsulation="/".join(link.parts),
        psid=psid,
        header=header,
        data=data,
        captured_length=caplen,
        wire_length=rec.wire_length,
        src=link.src,
        dst=link.dst,
        comments=rec.comments,
        interface=rec.interface,
        radio=link.radio,
    )
    return WsmRecord(rec.timestamp_ns / 1e9, wsm, meta)


class WsmReader(CaptureReader):
    """A :class:`CaptureReader` that unwraps each record to its WSMP packet:
    iterating yields :class:`WsmRecord`, :class:`FrameError` (per frame, the
    iteration continues) and, last, at most one :class:`CaptureTruncated` or
    :class:`CaptureCorrupt` (``v2vproto.capture.CaptureReader``)."""

    def __init__(self, source: str | os.PathLike[str] | IO[bytes], *, udp_port: int = WSM_UDP_PORT) -> None:
        super().__init__(source)
        self.udp_port = udp_port

    def __iter__(self) -> Iterator[WsmRecord | FrameError | CaptureError]:  # type: ignore[override]
        for item in super().__iter__():
            yield unwrap_record(item, self.udp_port) if isinstance(item, RawRecord) else item


def read_capture(source: str | os.PathLike[str] | IO[bytes], *, udp_port: int = WSM_UDP_PORT) -> Iterator[WsmRecord | FrameError | CaptureError]:
    """Iterate a capture file as WSMP packets (see :class:`WsmReader`),
    closing it at the end; a file cut inside its header is yielded as one
    :class:`CaptureTruncated`, not raised."""
    try:
        reader = WsmReader(source, udp_port=udp_port)
    except CaptureTruncated as exc:
        yield exc
        return
    with reader:
        yield from reader


# -- writing ----------------------------------------------------------------------------


def _option(code: int, value: bytes) -> bytes:
    return struct.pack("<HH", code, len(value)) + value + b"\x00" * (-len(value) % 4)


class CaptureWriter:
    """Write frames to a pcap or pcapng file, streaming.

    ``format`` is ``"pcap"`` or ``"pcapng"``; by default ``.pcapng`` files are
    pcapng and everything else pcap.  Timestamps are integer nanoseconds since
    the Unix epoch, stored exactly in pcapng (nanosecond resolution) and at
    microsecond resolution in pcap (nanosecond with ``nano=True``).  Comments
    need pcapng [WSM-012].  ``output`` may be a path or a binary file object.
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | IO[bytes],
        *,
        linktype: int = LINKTYPE_ETHERNET,
        format: str | None = None,
        nano: bool = False,
    ) -> None:
        if hasattr(path, "write"):
            self._fh: IO[bytes] = path  # type: ignore[assignment]
            self._own = False
            self.path = Path(getattr(path, "name", "<stream>"))
        else:
            self.path = Path(path)  # type: ignore[arg-type]
            self._own = True
        self.format = format or ("pcapng" if self.path.suffix.lower() == ".pcapng" else "pcap")
        if self.format not in ("pcap", "pcapng"):
            raise ValueError(f"unknown capture format {self.format!r} (pcap or pcapng)")
        if linktype not in SUPPORTED_LINKTYPES:
            raise ValueError(f"link type {linktype} is not one the reader supports")
        self.linktype = linktype
        self.nano = nano and self.format == "pcap"
        if self._own:
            self._fh = open(self.path, "wb")
        self._interfaces: dict[tuple[int, str | None], int] = {}
        if self.format == "pcap":
            magic = 0xA1B23C4D if self.nano else 0xA1B2C3D4
            self._fh.write(struct.pack("<IHHiIII", magic, 2, 4, 0, 0, 262144, linktype))
        else:
            shb_body = struct.pack("<IHHq", _BOM, 1, 0, -1)
            self._fh.write(struct.pack("<II", _SHB, 12 + len(shb_body)) + shb_body + struct.pack("<I", 12 + len(shb_body)))
            self._interface(linktype, None)
        self.count = 0
        self._closed = False

    def __enter__(self) -> CaptureWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._fh.flush()
        if self._own:
            self._fh.close()

    def _interface(self, linktype: int, name: str | None) -> int:
        key = (linktype, name)
        got = self._interfaces.get(key)
        if got is None:
            opts = _option(_IF_TSRESOL, b"\x09")  # nanoseconds
            if name:
                opts += _option(_IF_NAME, name.encode("utf-8"))
            body = struct.pack("<HHI", linktype, 0, 262144) + opts + _option(_OPT_END, b"")
            self._fh.write(struct.pack("<II", _IDB, 12 + len(body)) + body + struct.pack("<I", 12 + len(body)))
            got = self._interfaces[key] = len(self._interfaces)
        return got

    def write(
        self, frame: bytes, timestamp_ns: int, *, comments: Sequence[str] = (), linktype: int | None = None, interface: str | None = None
    ) -> None:
        """Append one link-layer frame (in this file's link type, or, in
        pcapng, on an interface of ``linktype`` / ``interface``)."""
        frame = bytes(frame)
        if isinstance(comments, str):
            comments = (comments,)
        ts = int(timestamp_ns)
        if self.format == "pcap":
            if comments:
                raise CaptureError("pcap cannot carry per-packet comments; write pcapng", rule="WSM-012")
            if linktype not in (None, self.linktype):
                raise CaptureError(f"a pcap file has one link type ({self.linktype}), not {linktype}; write pcapng", rule="WSM-012")
            sec, rem = divmod(ts, 1_000_000_000)
            self._fh.write(struct.pack("<IIII", sec, rem if self.nano else rem // 1000, len(frame), len(frame)) + frame)
        else:
            ifid = self._interface(self.linktype if linktype is None else linktype, interface)
            opts = b"".join(_option(_OPT_COMMENT, c.encode("utf-8")) for c in comments)
            if opts:
                opts += _option(_OPT_END, b"")
            body = struct.pack("<IIIII", ifid, ts >> 32, ts & 0xFFFFFFFF, len(frame), len(frame)) + frame + b"\x00" * (-len(frame) % 4) + opts
            self._fh.write(struct.pack("<II", _EPB, 12 + len(body)) + body + struct.pack("<I", 12 + len(body)))
        self.count += 1

    def write_wsm(self, wsm: bytes, timestamp_ns: int, *, comments: Sequence[str] = (), **link: Any) -> None:
        """Append one WSMP packet, wrapped for this file's link type (see :func:`~.link.encapsulate`)."""
        self.write(encapsulate(wsm, self.linktype, **link), timestamp_ns, comments=comments)
