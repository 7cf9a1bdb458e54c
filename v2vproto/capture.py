"""Capture files: stream WSMP frames out of pcap / pcapng, write them back.

Reading [WSM-011]::

    with CaptureReader("drive.pcapng") as reader:
        for item in reader:
            if isinstance(item, WsmRecord):
                timestamp, wsm, meta = item         # meta.psid, meta.data, ...
            elif isinstance(item, FrameError):      # a frame we cannot unwrap
                ...                                 # the iteration goes on
            else:                                   # CaptureTruncated / CaptureCorrupt,
                ...                                 # always the last item

The reader iterates with scapy's ``RawPcapReader`` / ``RawPcapNgReader`` (one
record in memory at a time), detects the link type of each record (Ethernet,
802.11 with or without radiotap, Linux cooked, BSD loopback, raw IPv4/IPv6)
and unwraps it down to the WSMP packet: ethertype 0x88DC directly or behind
LLC/SNAP, or a UDP datagram to or from :data:`~v2vproto.wsmp.WSM_UDP_PORT`.
It never raises for a frame: a frame it cannot unwrap is yielded as a
:class:`FrameError`; a file that ends inside a record yields what it could
read and then one :class:`CaptureTruncated`.

Writing [WSM-012]: :class:`CaptureWriter` writes pcap or pcapng (by suffix or
``format=``); in pcapng each record may carry comments (``opt_comment``).
:func:`encapsulate` wraps a WSMP packet in the link layer of a link type.
"""

from __future__ import annotations

import io
import logging
import os
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import IO, Any, NamedTuple

from .reasons import Reason
from .wsmp import ETHERTYPE_WSMP, WSM_UDP_PORT, FramingError, WsmHeader, unwrap_wsm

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

# -- link types (tcpdump.org LINKTYPE_ values, as stored in capture files) ----
LINKTYPE_NULL = 0
LINKTYPE_ETHERNET = 1
LINKTYPE_RAW = 101
LINKTYPE_IEEE802_11 = 105
LINKTYPE_LOOP = 108
LINKTYPE_LINUX_SLL = 113
LINKTYPE_IEEE802_11_RADIOTAP = 127
LINKTYPE_IPV4 = 228
LINKTYPE_IPV6 = 229
LINKTYPE_LINUX_SLL2 = 276

SUPPORTED_LINKTYPES = {
    LINKTYPE_NULL: "null",
    LINKTYPE_ETHERNET: "ethernet",
    LINKTYPE_RAW: "raw-ip",
    LINKTYPE_IEEE802_11: "802.11",
    LINKTYPE_LOOP: "loop",
    LINKTYPE_LINUX_SLL: "linux-sll",
    LINKTYPE_IEEE802_11_RADIOTAP: "radiotap",
    LINKTYPE_IPV4: "ipv4",
    LINKTYPE_IPV6: "ipv6",
    LINKTYPE_LINUX_SLL2: "linux-sll2",
}

_ETH_IPV4 = 0x0800
_ETH_IPV6 = 0x86DD
_VLAN_TAGS = (0x8100, 0x88A8, 0x9100)
_SNAP_PREFIX = b"\xaa\xaa\x03\x00\x00\x00"
_MAX_RECORD = 0xFFFF  # scapy reads at most this much of a record (scapy.data.MTU)


# -- results --------------------------------------------------------------------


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


class FrameError(FramingError):
    """A record that does not unwrap to a WSMP packet we accept.

    ``not_wsmp`` is True when the frame is simply something else (ARP, another
    UDP port, an unsupported link type): callers usually skip those quietly.
    """

    def __init__(
        self,
        message: str,
        *,
        rule: str,
        reason: Reason = Reason.INVALID_INPUT,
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
        super().__init__(message, rule=rule, reason=reason, offset=offset)

    def __str__(self) -> str:
        where = f" at octet {self.offset}" if self.offset is not None else ""
        frame = f"frame {self.index + 1}" if self.index >= 0 else "frame"
        return f"{frame}{where}: {self.message} [{self.rule}]"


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


# -- link-layer unwrapping -----------------------------------------------------


def _mac(b: bytes) -> str:
    return ":".join(f"{x:02x}" for x in b)


class _Link:
    """Mutable scratch for one unwrap: what we learnt on the way down."""

    __slots__ = ("parts", "src", "dst", "radio")

    def __init__(self) -> None:
        self.parts: list[str] = []
        self.src: str | None = None
        self.dst: str | None = None
        self.radio: dict[str, Any] = {}


def _err(msg: str, *, offset: int | None = None, not_wsmp: bool = False, rule: str = "WSM-009") -> FrameError:
    return FrameError(msg, rule=rule, offset=offset, not_wsmp=not_wsmp)


def _ethertype_payload(ethertype: int, buf: bytes, off: int, link: _Link, udp_port: int) -> tuple[int, int, bool]:
    """Dispatch on an ethertype: (start, end, allow_trailing) of the WSMP packet."""
    if ethertype == ETHERTYPE_WSMP:
        return off, len(buf), True
    if ethertype == _ETH_IPV4:
        return _ipv4(buf, off, link, udp_port)
    if ethertype == _ETH_IPV6:
        return _ipv6(buf, off, link, udp_port)
    raise _err(f"ethertype 0x{ethertype:04X} is neither WSMP (0x88DC) nor IP", offset=off - 2, not_wsmp=True)


def _ethernet(buf: bytes, off: int, link: _Link, udp_port: int) -> tuple[int, int, bool]:
    if len(buf) < off + 14:
        raise _err("frame shorter than an Ethernet header", offset=off)
    link.parts.append("ethernet")
    link.dst, link.src = _mac(buf[off : off + 6]), _mac(buf[off + 6 : off + 12])
    off += 12
    (ethertype,) = struct.unpack_from("!H", buf, off)
    while ethertype in _VLAN_TAGS:
        if len(buf) < off + 6:
            raise _err("frame ends inside a VLAN tag", offset=off)
        off += 4
        (ethertype,) = struct.unpack_from("!H", buf, off)
    off += 2
    if ethertype <= 1500:  # 802.3 length: LLC/SNAP follows
        return _llc_snap(buf, off, link, udp_port)
    return _ethertype_payload(ethertype, buf, off, link, udp_port)


def _llc_snap(buf: bytes, off: int, link: _Link, udp_port: int) -> tuple[int, int, bool]:
    if buf[off : off + 6] != _SNAP_PREFIX or len(buf) < off + 8:
        raise _err("LLC header is not SNAP with OUI 00-00-00", offset=off, not_wsmp=True)
    link.parts.append("snap")
    (ethertype,) = struct.unpack_from("!H", buf, off + 6)
    return _ethertype_payload(ethertype, buf, off + 8, link, udp_port)


def _ieee80211(buf: bytes, off: int, link: _Link, udp_port: int, fcs: bool) -> tuple[int, int, bool]:
    end = len(buf) - (4 if fcs else 0)
    if end < off + 24:
        raise _err("frame shorter than an 802.11 header", offset=off)
    fc0, fc1 = buf[off], buf[off + 1]
    ftype, subtype = (fc0 >> 2) & 0x3, fc0 >> 4
    link.parts.append("802.11")
    if ftype != 2:
        raise _err(f"802.11 frame type {ftype} is not a data frame", offset=off, not_wsmp=True)
    if subtype & 0x4:
        raise _err("802.11 null-data frame carries no payload", offset=off, not_wsmp=True)
    if fc1 & 0x40:
        raise _err("802.11 frame is protected (encrypted)", offset=off, not_wsmp=True)
    link.dst, link.src = _mac(buf[off + 4 : off + 10]), _mac(buf[off + 10 : off + 16])
    hlen = 24
    if fc1 & 0x03 == 0x03:  # ToDS and FromDS: a fourth address
        hlen += 6
    if subtype & 0x8:  # QoS data
        hlen += 2
        if fc1 & 0x80:  # +HTC
            hlen += 4
    start, stop, _ = _llc_snap(buf[:end], off + hlen, link, udp_port)
    return start, stop, True


# radiotap fields 0..5: (alignment, size); we stop after field 5
_RADIOTAP_FIELDS = ((8, 8), (1, 1), (1, 1), (2, 4), (2, 2), (1, 1))


def _radiotap(buf: bytes, off: int, link: _Link, udp_port: int) -> tuple[int, int, bool]:
    if len(buf) < off + 8 or buf[off] != 0:
        raise _err("not a version-0 radiotap header", offset=off)
    (rt_len,) = struct.unpack_from("<H", buf, off + 2)
    if rt_len < 8 or len(buf) < off + rt_len:
        raise _err(f"radiotap length {rt_len} runs past the frame", offset=off + 2)
    link.parts.append("radiotap")
    (present,) = struct.unpack_from("<I", buf, off + 4)
    pos = off + 8
    word = present
    while word & 0x80000000:  # extended present bitmaps
        if pos + 4 > off + rt_len:
            raise _err("radiotap present bitmaps run past the header", offset=pos)
        (word,) = struct.unpack_from("<I", buf, pos)
        pos += 4
    flags = 0
    for bit, (align, size) in enumerate(_RADIOTAP_FIELDS):
        if not present & (1 << bit):
            continue
        pos += (-(pos - off)) % align
        if pos + size > off + rt_len:
            break
        if bit == 1:
            flags = buf[pos]
        elif bit == 2:
            link.radio["rate_500kbps"] = buf[pos]
        elif bit == 3:
            link.radio["freq_mhz"] = struct.unpack_from("<H", buf, pos)[0]
        elif bit == 5:
            link.radio["signal_dbm"] = struct.unpack_from("b", buf, pos)[0]
        pos += size
    if flags & 0x40:
        raise _err("radiotap flags report a bad FCS", offset=off, not_wsmp=True)
    return _ieee80211(buf, off + rt_len, link, udp_port, fcs=bool(flags & 0x10))


def _udp(buf: bytes, off: int, end: int, link: _Link, udp_port: int, src: str, dst: str) -> tuple[int, int, bool]:
    if end < off + 8:
        raise _err("IP packet ends inside the UDP header", offset=off, rule="WSM-010")
    sport, dport, ulen = struct.unpack_from("!HHH", buf, off)
    link.parts.append("udp")
    link.src, link.dst = f"{src}:{sport}", f"{dst}:{dport}"
    if udp_port not in (sport, dport):
        raise _err(f"UDP {sport} -> {dport} is not the WSM port {udp_port}", offset=off, not_wsmp=True, rule="WSM-010")
    if ulen < 8 or off + ulen > end:
        raise _err(f"UDP length {ulen} does not fit the IP packet", offset=off + 4, rule="WSM-010")
    # The datagram is exactly one WSMP packet: no trailing octets [WSM-010].
    return off + 8, off + ulen, False


def _ipv4(buf: bytes, off: int, link: _Link, udp_port: int) -> tuple[int, int, bool]:
    if len(buf) < off + 20 or buf[off] >> 4 != 4:
        raise _err("not an IPv4 header", offset=off, not_wsmp=True)
    ihl = (buf[off] & 0x0F) * 4
    total, frag, proto = struct.unpack_from("!H2xHxB", buf, off + 2)
    link.parts.append("ipv4")
    if ihl < 20 or total < ihl or off + total > len(buf):
        raise _err(f"IPv4 lengths (header {ihl}, total {total}) do not fit the frame", offset=off, rule="WSM-010")
    if proto != 17:
        raise _err(f"IPv4 protocol {proto} is not UDP", offset=off + 9, not_wsmp=True, rule="WSM-010")
    if frag & 0x3FFF:
        raise _err("fragmented IPv4 datagram (fragments are not reassembled)", offset=off + 6, rule="WSM-010")
    src = ".".join(str(x) for x in buf[off + 12 : off + 16])
    dst = ".".join(str(x) for x in buf[off + 16 : off + 20])
    return _udp(buf, off + ihl, off + total, link, udp_port, src, dst)


def _ipv6(buf: bytes, off: int, link: _Link, udp_port: int) -> tuple[int, int, bool]:
    import ipaddress

    if len(buf) < off + 40 or buf[off] >> 4 != 6:
        raise _err("not an IPv6 header", offset=off, not_wsmp=True)
    plen, nxt = struct.unpack_from("!HB", buf, off + 4)
    link.parts.append("ipv6")
    if off + 40 + plen > len(buf):
        raise _err(f"IPv6 payload length {plen} runs past the frame", offset=off + 4, rule="WSM-010")
    if nxt != 17:
        raise _err(f"IPv6 next header {nxt} is not UDP (extension headers are not followed)", offset=off + 6, not_wsmp=True, rule="WSM-010")
    src = f"[{ipaddress.IPv6Address(buf[off + 8 : off + 24])}]"
    dst = f"[{ipaddress.IPv6Address(buf[off + 24 : off + 40])}]"
    return _udp(buf, off + 40, off + 40 + plen, link, udp_port, src, dst)


def _raw_ip(buf: bytes, off: int, link: _Link, udp_port: int) -> tuple[int, int, bool]:
    if len(buf) <= off:
        raise _err("empty IP packet", offset=off)
    version = buf[off] >> 4
    if version == 4:
        return _ipv4(buf, off, link, udp_port)
    if version == 6:
        return _ipv6(buf, off, link, udp_port)
    raise _err(f"IP version {version}", offset=off, not_wsmp=True)


def _null(buf: bytes, off: int, link: _Link, udp_port: int, big_endian: bool) -> tuple[int, int, bool]:
    if len(buf) < off + 4:
        raise _err("frame shorter than the loopback header", offset=off)
    raw = buf[off : off + 4]
    # DLT_NULL is in the writer's byte order, DLT_LOOP always big-endian.
    family = int.from_bytes(raw, "big") if big_endian else min(int.from_bytes(raw, "big"), int.from_bytes(raw, "little"))
    link.parts.append("loopback")
    if family == 2:
        return _ipv4(buf, off + 4, link, udp_port)
    if family in (10, 23, 24, 28, 30):
        return _ipv6(buf, off + 4, link, udp_port)
    raise _err(f"loopback address family {family} is not IP", offset=off, not_wsmp=True)


def _sll(buf: bytes, off: int, link: _Link, udp_port: int, version: int) -> tuple[int, int, bool]:
    hlen, proto_at = (16, 14) if version == 1 else (20, 0)
    if len(buf) < off + hlen:
        raise _err("frame shorter than the Linux cooked header", offset=off)
    (proto,) = struct.unpack_from("!H", buf, off + proto_at)
    link.parts.append("linux-sll" if version == 1 else "linux-sll2")
    return _ethertype_payload(proto, buf, off + hlen, link, udp_port)


def unwrap_link(linktype: int, frame: bytes, *, udp_port: int = WSM_UDP_PORT) -> tuple[bytes, int, bytes, WsmHeader, _Link]:
    """Unwrap one captured frame to its WSMP packet.

    Returns ``(wsm, psid, data, header, link)`` where ``wsm`` is the WSMP
    packet without link padding; raises :class:`FrameError` when the frame
    does not carry a WSMP packet we accept.
    """
    link = _Link()
    if linktype == LINKTYPE_ETHERNET:
        start, end, trailing = _ethernet(frame, 0, link, udp_port)
    elif linktype == LINKTYPE_IEEE802_11_RADIOTAP:
        start, end, trailing = _radiotap(frame, 0, link, udp_port)
    elif linktype == LINKTYPE_IEEE802_11:
        start, end, trailing = _ieee80211(frame, 0, link, udp_port, fcs=False)
    elif linktype in (LINKTYPE_RAW, LINKTYPE_IPV4, LINKTYPE_IPV6):
        start, end, trailing = _raw_ip(frame, 0, link, udp_port)
    elif linktype in (LINKTYPE_NULL, LINKTYPE_LOOP):
        start, end, trailing = _null(frame, 0, link, udp_port, big_endian=linktype == LINKTYPE_LOOP)
    elif linktype == LINKTYPE_LINUX_SLL:
        start, end, trailing = _sll(frame, 0, link, udp_port, 1)
    elif linktype == LINKTYPE_LINUX_SLL2:
        start, end, trailing = _sll(frame, 0, link, udp_port, 2)
    else:
        raise FrameError(f"link type {linktype} is not supported", rule="WSM-011", linktype=linktype, not_wsmp=True)
    body = frame[start:end]
    try:
        psid, data, header = unwrap_wsm(body, allow_trailing=trailing)
    except FramingError as exc:
        raise FrameError(
            exc.message,
            rule=exc.rule,
            reason=exc.reason,
            offset=None if exc.offset is None else start + exc.offset,
        ) from None
    wsm = body[: header.header_length + header.wsm_length]
    return wsm, psid, data, header, link


# -- reading ------------------------------------------------------------------


class _QuietScapy:
    """Silence scapy's own pcap warnings while it reads: we report them typed."""

    _logger = logging.getLogger("scapy.runtime")

    def __enter__(self) -> None:
        self._level = self._logger.level
        self._logger.setLevel(logging.ERROR)

    def __exit__(self, *exc: object) -> None:
        self._logger.setLevel(self._level)


_PCAP_MAGICS = {b"\xa1\xb2\xc3\xd4", b"\xd4\xc3\xb2\xa1", b"\xa1\xb2\x3c\x4d", b"\x4d\x3c\xb2\xa1"}
_PCAPNG_MAGIC = b"\x0a\x0d\x0d\x0a"


def _construct(cls: type, name: str, fdesc: IO[bytes], magic: bytes) -> Any:
    # scapy's reader metaclass insists on opening the file itself; we have
    # already opened it and read the magic, so build the instance directly.
    reader = object.__new__(cls)
    reader.__init__(name, fdesc, magic)
    return reader


class CaptureReader:
    """Stream the records of a pcap or pcapng file as WSMP packets.

    Iterating yields :class:`WsmRecord`, :class:`FrameError` (per frame, the
    iteration continues) and, last, at most one :class:`CaptureTruncated` or
    :class:`CaptureCorrupt`.  Opening a file that is not a capture raises
    :class:`CaptureError`.  Memory use is one record, whatever the file size.
    """

    def __init__(self, source: str | os.PathLike[str] | IO[bytes], *, udp_port: int = WSM_UDP_PORT) -> None:
        from scapy.utils import RawPcapNgReader, RawPcapReader

        self.udp_port = udp_port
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
            self._start = self._f.tell()
        except (OSError, AttributeError, io.UnsupportedOperation):
            self._size = None
            self._start = 0
        magic = self._f.read(4)
        if len(magic) < 4 and any(m.startswith(magic) for m in _PCAP_MAGICS | {_PCAPNG_MAGIC}):
            self.close()
            raise CaptureTruncated(f"{self.name}: file ends inside the capture header", offset=0, records=0)
        try:
            with _QuietScapy():
                if magic in _PCAP_MAGICS:
                    self.format = "pcap"
                    self._reader: Any = _construct(RawPcapReader, self.name, self._f, magic)
                elif magic == _PCAPNG_MAGIC:
                    self.format = "pcapng"
                    self._reader = _construct(RawPcapNgReader, self.name, self._f, magic)
                else:
                    raise CaptureError(f"{self.name}: not a pcap or pcapng file (magic {magic.hex()})")
        except CaptureError:
            self.close()
            raise
        except Exception as exc:  # scapy: Scapy_Exception for short / bad headers
            self.close()
            if self._size is not None and self._size < self._start + 64:
                raise CaptureTruncated(f"{self.name}: file ends inside the capture header ({exc})", offset=0, records=0) from None
            raise CaptureError(f"{self.name}: unreadable capture header ({exc})") from None
        self.linktype: int | None = getattr(self._reader, "linktype", None)
        #: nanoseconds per tick of a pcap record's sub-second field
        self._pcap_tick_ns = 1 if getattr(self._reader, "nano", False) else 1000

    # context manager / closing
    def __enter__(self) -> "CaptureReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._owns and not self._f.closed:
            self._f.close()

    def _tell(self) -> int | None:
        try:
            return self._f.tell()
        except (OSError, ValueError, io.UnsupportedOperation):
            return None

    def __iter__(self) -> Iterator[WsmRecord | FrameError | CaptureError]:
        index = 0
        last_end = self._tell()
        while True:
            try:
                with _QuietScapy():
                    raw, meta = self._reader._read_packet()
            except EOFError:
                break
            except Exception as exc:  # anything scapy did not foresee
                yield CaptureCorrupt(f"{self.name}: unreadable record after {index} record(s): {exc}", offset=last_end, records=index)
                return
            if self.format == "pcap":
                ts_ns = meta.sec * 1_000_000_000 + meta.usec * self._pcap_tick_ns
                caplen, wirelen, linktype, comments, ifname = meta.caplen, meta.wirelen, self.linktype, None, None
                if len(raw) < min(caplen, _MAX_RECORD):
                    yield CaptureTruncated(
                        f"{self.name}: file ends inside record {index + 1} ({len(raw)} of {caplen} octets)",
                        offset=last_end,
                        records=index,
                    )
                    return
            else:
                ticks = (meta.tshigh << 32) | meta.tslow
                ts_ns = ticks * 1_000_000_000 // meta.tsresol
                caplen, wirelen, linktype = len(raw), meta.wirelen, meta.linktype
                comments, ifname = meta.comments, meta.ifname
            last_end = self._tell()
            yield self._record(index, raw, ts_ns, linktype, caplen, wirelen, comments, ifname)
            index += 1
        end_problem = self._check_end(last_end, index)
        if end_problem is not None:
            yield end_problem

    def _record(
        self, index: int, raw: bytes, ts_ns: int, linktype: int, caplen: int, wirelen: int, comments: Any, ifname: Any
    ) -> WsmRecord | FrameError:
        if caplen > _MAX_RECORD:
            return FrameError(f"record of {caplen} octets is larger than any WSMP frame", rule="WSM-011", index=index, timestamp_ns=ts_ns, linktype=linktype)
        if caplen < wirelen:
            # Cut by the capture's snap length: only whole frames can be checked.
            note = f" (captured {caplen} of {wirelen} octets)"
        else:
            note = ""
        try:
            wsm, psid, data, header, link = unwrap_link(linktype, raw, udp_port=self.udp_port)
        except FrameError as exc:
            exc.index, exc.timestamp_ns, exc.linktype = index, ts_ns, linktype
            if note:
                exc.message += note
            return exc
        texts = tuple(c.decode("utf-8", "replace") if isinstance(c, bytes) else str(c) for c in (comments or ()))
        if isinstance(ifname, bytes):
            ifname = ifname.decode("utf-8", "replace")
        meta = FrameMeta(
            index=index,
            timestamp_ns=ts_ns,
            linktype=linktype,
            encapsulation="/".join(link.parts),
            psid=psid,
            header=header,
            data=data,
            captured_length=caplen,
            wire_length=wirelen,
            src=link.src,
            dst=link.dst,
            comments=texts,
            interface=ifname,
            radio=link.radio,
        )
        return WsmRecord(ts_ns / 1e9, wsm, meta)

    def _check_end(self, last_end: int | None, records: int) -> CaptureError | None:
        """After scapy's EOF: did the file really end at a record boundary?"""
        if self._size is None or last_end is None:
            return None
        if self.format == "pcap":
            if self._size > last_end:
                return CaptureTruncated(
                    f"{self.name}: {self._size - last_end} octet(s) after record {records} do not make a whole record",
                    offset=last_end,
                    records=records,
                )
            return None
        return self._walk_pcapng(last_end, records)

    def _walk_pcapng(self, pos: int, records: int) -> CaptureError | None:
        """Check the blocks after the last packet scapy returned."""
        endian = getattr(self._reader, "endian", "<")
        f = self._f
        while pos < self._size:  # type: ignore[operator]
            f.seek(pos)
            head = f.read(12)
            if len(head) < 12:
                return CaptureTruncated(f"{self.name}: file ends inside a block header at octet {pos}", offset=pos, records=records)
            btype = struct.unpack_from(endian + "I", head)[0]
            if btype == 0x0A0D0D0A:  # a new section may switch byte order
                endian = ">" if head[8:12] == b"\x1a\x2b\x3c\x4d" else "<"
            (blen,) = struct.unpack_from(endian + "I", head, 4)
            if blen < 12 or blen % 4:
                return CaptureCorrupt(f"{self.name}: invalid block length {blen} at octet {pos}", offset=pos, records=records)
            if pos + blen > self._size:  # type: ignore[operator]
                return CaptureTruncated(
                    f"{self.name}: file ends inside a {blen}-octet block at octet {pos} (after {records} record(s))",
                    offset=pos,
                    records=records,
                )
            f.seek(pos + blen - 4)
            (tail,) = struct.unpack(endian + "I", f.read(4))
            if tail != blen:
                return CaptureCorrupt(f"{self.name}: block at octet {pos} has mismatched lengths {blen}/{tail}", offset=pos, records=records)
            if btype in (2, 3, 6):
                return CaptureCorrupt(f"{self.name}: unreadable packet block at octet {pos}", offset=pos, records=records)
            pos += blen
        return None


def read_capture(source: str | os.PathLike[str] | IO[bytes], *, udp_port: int = WSM_UDP_PORT) -> Iterator[WsmRecord | FrameError | CaptureError]:
    """Iterate a capture file (see :class:`CaptureReader`), closing it at the end.

    Unlike the reader's constructor, a file cut inside its header is not
    raised but yielded (one :class:`CaptureTruncated`, nothing else).
    """
    try:
        reader = CaptureReader(source, udp_port=udp_port)
    except CaptureTruncated as exc:
        yield exc
        return
    with reader:
        yield from reader


# -- encapsulation and writing --------------------------------------------------


def encapsulate(
    wsm: bytes,
    linktype: int = LINKTYPE_ETHERNET,
    *,
    udp: bool = False,
    src_mac: str = "02:00:00:00:00:01",
    dst_mac: str = "ff:ff:ff:ff:ff:ff",
    src_ip: str = "192.0.2.1",
    dst_ip: str = "192.0.2.255",
    sport: int = WSM_UDP_PORT,
    dport: int = WSM_UDP_PORT,
    freq_mhz: int = 5890,
) -> bytes:
    """Wrap a WSMP packet in the link layer of ``linktype``.

    ``udp=True`` (or an IP link type) sends it as a UDP datagram on
    :data:`~v2vproto.wsmp.WSM_UDP_PORT` [WSM-010]; otherwise it follows
    ethertype 0x88DC, behind LLC/SNAP on 802.11 (OCB data frame, wildcard
    BSSID) [WSM-009].
    """
    from scapy.layers.dot11 import Dot11, RadioTap
    from scapy.layers.inet import IP, UDP
    from scapy.layers.l2 import LLC, SNAP, Ether
    from scapy.packet import Raw

    payload = Raw(bytes(wsm))
    if linktype in (LINKTYPE_RAW, LINKTYPE_IPV4):
        return bytes(IP(src=src_ip, dst=dst_ip) / UDP(sport=sport, dport=dport) / payload)
    if udp:
        inner = IP(src=src_ip, dst=dst_ip) / UDP(sport=sport, dport=dport) / payload
        ethertype = _ETH_IPV4
    else:
        inner, ethertype = payload, ETHERTYPE_WSMP
    if linktype == LINKTYPE_ETHERNET:
        return bytes(Ether(src=src_mac, dst=dst_mac, type=ethertype) / inner)
    if linktype in (LINKTYPE_IEEE802_11, LINKTYPE_IEEE802_11_RADIOTAP):
        frame = (
            Dot11(type=2, subtype=0, addr1=dst_mac, addr2=src_mac, addr3="ff:ff:ff:ff:ff:ff")
            / LLC(dsap=0xAA, ssap=0xAA, ctrl=3)
            / SNAP(OUI=0, code=ethertype)
            / inner
        )
        if linktype == LINKTYPE_IEEE802_11_RADIOTAP:
            frame = RadioTap(present="Rate+Channel", Rate=6, ChannelFrequency=freq_mhz, ChannelFlags="OFDM+5GHz") / frame
        return bytes(frame)
    raise ValueError(f"cannot encapsulate for link type {linktype}")


class CaptureWriter:
    """Write frames to a pcap or pcapng file, streaming.

    ``format`` is ``"pcap"`` or ``"pcapng"``; by default ``.pcapng`` files are
    pcapng and everything else pcap.  Timestamps are integer nanoseconds since
    the Unix epoch, stored at microsecond resolution (or nanosecond for
    ``nano=True`` pcap).  Comments need pcapng [WSM-012].
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        linktype: int = LINKTYPE_ETHERNET,
        format: str | None = None,
        nano: bool = False,
    ) -> None:
        from scapy.utils import RawPcapNgWriter, RawPcapWriter

        self.path = Path(path)
        self.format = format or ("pcapng" if self.path.suffix.lower() == ".pcapng" else "pcap")
        if self.format not in ("pcap", "pcapng"):
            raise ValueError(f"unknown capture format {self.format!r} (pcap or pcapng)")
        if linktype not in SUPPORTED_LINKTYPES:
            raise ValueError(f"link type {linktype} is not one the reader supports")
        self.linktype = linktype
        self.nano = nano and self.format == "pcap"
        if self.format == "pcap":
            self._w: Any = RawPcapWriter(str(self.path), linktype=linktype, nano=self.nano, snaplen=262144)
        else:
            self._w = RawPcapNgWriter(str(self.path))
            self._w.linktype = linktype
        self._w.write_header(None)
        self.count = 0

    def __enter__(self) -> "CaptureWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._w.close()

    def write(self, frame: bytes, timestamp_ns: int, *, comments: Sequence[str] = ()) -> None:
        """Append one link-layer frame (already in this file's link type)."""
        frame = bytes(frame)
        if isinstance(comments, str):
            comments = (comments,)
        if self.format == "pcap":
            if comments:
                raise CaptureError("pcap cannot carry per-packet comments; write pcapng", rule="WSM-012")
            sec, rem = divmod(int(timestamp_ns), 1_000_000_000)
            self._w._write_packet(frame, linktype=self.linktype, sec=sec, usec=rem if self.nano else rem // 1000)
        else:
            encoded = [c.encode("utf-8") for c in comments]
            # A Fraction keeps the timestamp exact through scapy's arithmetic.
            self._w._write_packet(frame, linktype=self.linktype, sec=Fraction(int(timestamp_ns), 1_000_000_000), comments=encoded or None)
        self.count += 1

    def write_wsm(self, wsm: bytes, timestamp_ns: int, *, comments: Sequence[str] = (), **link: Any) -> None:
        """Append one WSMP packet, wrapped for this file's link type (see :func:`encapsulate`)."""
        self.write(encapsulate(wsm, self.linktype, **link), timestamp_ns, comments=comments)
