"""Link layers: a captured frame down to its WSMP packet, and back up.

:func:`unwrap_link` takes one record of a capture (its link type and octets)
down to the WSMP packet [WSM-009]..[WSM-011]: ethertype 0x88DC directly or
behind LLC/SNAP (802.11, with or without radiotap), or a UDP datagram to or
from :data:`~v2vproto.wsmp.WSM_UDP_PORT` (Ethernet, raw IP, Linux cooked,
BSD loopback).  It never reads past the frame it is given and raises
:class:`FrameError` for a frame that does not carry a WSMP packet we accept.
:func:`encapsulate` wraps a WSMP packet in a link layer (scapy's public
packet classes).
"""

from __future__ import annotations

import ipaddress
import struct
from typing import Any

from ..reasons import Reason
from ..wsmp import ETHERTYPE_WSMP, WSM_UDP_PORT, FramingError, WsmHeader, unwrap_wsm
from .errors import FrameError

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
    "encapsulate",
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
    return FrameError(Reason.INVALID_INPUT, rule, msg, offset=offset, not_wsmp=not_wsmp)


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
        raise FrameError(Reason.INVALID_INPUT, "WSM-011", f"link type {linktype} is not supported", linktype=linktype, not_wsmp=True)
    body = frame[start:end]
    try:
        psid, data, header = unwrap_wsm(body, allow_trailing=trailing)
    except FramingError as exc:
        raise FrameError(
            exc.reason,
            exc.rule,
            exc.detail,
            offset=None if exc.offset is None else start + exc.offset,
        ) from None
    wsm = body[: header.header_length + header.wsm_length]
    return wsm, psid, data, header, link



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

