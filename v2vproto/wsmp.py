"""WAVE Short Message Protocol framing (IEEE 1609.3-2016 WSMP version 3).

Every V2V frame travels as one WSMP packet whose WSM data is the IEEE 1609.2
envelope [WSM-001].  The layout (spec/transport.md)::

    N-header   octet 0      subtype (4 bits) | option indicator (1) | version (3) = 3
               [extension]  Count, then Count x (element ID, Length, contents)
               TPID         1 octet: 0 = PSID, 1 = PSID + T-header extension
    T-header   PSID         p-encoded, 1-4 octets
               [extension]  (TPID 1 only) Count, then elements
               WSM Length   1 or 2 octets (length-and-count encoding)
    WSM data   WSM Length octets

Two faces:

* :func:`wrap_wsm` / :func:`unwrap_wsm` -- plain functions on ``bytes`` for the
  send and receive hot paths: no scapy, no allocation beyond the slices;
* :class:`WSMP` -- a scapy layer bound to ethertype 0x88DC (Ethernet and
  802.11 LLC/SNAP) and to the UDP port :data:`WSM_UDP_PORT`, for building and
  inspecting captures.  Both produce the same bytes.

Every failure is a :class:`FramingError`, a :class:`~v2vproto.errors.RuleError`
carrying a :class:`~v2vproto.reasons.Reason`, the spec rule it breaks and a detail.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Iterable

from .errors import RuleError
from .reasons import Reason

__all__ = [
    "ELEMENT_CHANNEL_NUMBER",
    "ELEMENT_DATA_RATE",
    "ELEMENT_TRANSMIT_POWER",
    "ETHERTYPE_WSMP",
    "FramingError",
    "MAX_PSID",
    "MAX_WSM_LENGTH",
    "WSMP",
    "WSMP_VERSION",
    "WSM_UDP_PORT",
    "WaveElement",
    "WsmHeader",
    "decode_length",
    "encode_length",
    "p_decode_psid",
    "p_encode_psid",
    "unwrap_wsm",
    "wrap_wsm",
]

#: The ethertype of WSMP (IEEE 1609.3 / IEEE 802 registry) [WSM-009].
ETHERTYPE_WSMP = 0x88DC
#: The UDP port the IP test-rig encapsulation uses by default [WSM-010].
WSM_UDP_PORT = 51609
#: The WSMP version this implementation emits and accepts [WSM-001].
WSMP_VERSION = 3
#: Largest PSID p-encoding can carry (4 octets) [WSM-004].
MAX_PSID = 0x1020407F
#: Largest value of the length-and-count encoding (14 bits) [WSM-006].
MAX_WSM_LENGTH = 0x3FFF

#: WAVE information element IDs usable in the N-header extension [WSM-002].
ELEMENT_TRANSMIT_POWER = 4
ELEMENT_CHANNEL_NUMBER = 15
ELEMENT_DATA_RATE = 16
ELEMENT_CHANNEL_LOAD = 23
_ELEMENT_NAMES = {
    ELEMENT_TRANSMIT_POWER: "Transmit Power Used",
    ELEMENT_CHANNEL_NUMBER: "Channel Number",
    ELEMENT_DATA_RATE: "Data Rate",
    ELEMENT_CHANNEL_LOAD: "Channel Load",
}
#: Elements whose contents are exactly one octet.
_ONE_OCTET_ELEMENTS = frozenset({ELEMENT_TRANSMIT_POWER, ELEMENT_CHANNEL_NUMBER, ELEMENT_DATA_RATE})

TPID_PSID = 0
TPID_PSID_EXT = 1


class FramingError(RuleError, ValueError):
    """Bytes are not a WSMP packet we accept, or a value cannot be framed: a
    :class:`~v2vproto.errors.RuleError` ``(reason, rule, detail)``.

    ``reason`` is the verdict reason code, ``rule`` the spec rule broken,
    ``detail`` what is wrong and ``offset`` the octet where the problem was
    found (None when not about a position).  (It stays a ``ValueError``, as
    it always was.)
    """

    def __init__(self, reason: Reason, rule: str, detail: str = "", *, offset: int | None = None) -> None:
        super().__init__(reason, rule, detail)
        self.offset = offset

    @property
    def message(self) -> str:
        """The detail, under its older name."""
        return self.detail

    def __str__(self) -> str:
        where = f" at octet {self.offset}" if self.offset is not None else ""
        return f"framing error{where}: {self.detail} [{self.rule}]"

    def __reduce__(self) -> tuple[object, ...]:
        return (partial(type(self), offset=self.offset), (self.reason, self.rule, self.detail))


# -- p-encoding of PSIDs (IEEE 1609.3-2016 4.1.2, IEEE 1609.12) ---------------
#
# octets  first bits  encoded range              PSID range
#   1     0xxxxxxx    0x00       - 0x7F          0x00       - 0x7F
#   2     10xxxxxx    0x8000     - 0xBFFF        0x80       - 0x407F
#   3     110xxxxx    0xC00000   - 0xDFFFFF      0x4080     - 0x20407F
#   4     1110xxxx    0xE0000000 - 0xEFFFFFFF    0x204080   - 0x1020407F
_P_OFFSETS = (0, 0x80, 0x4080, 0x204080)
_P_PREFIX = (0x00, 0x8000, 0xC00000, 0xE0000000)


def p_encode_psid(psid: int) -> bytes:
    """The p-encoding of ``psid`` (1-4 octets) [WSM-004]."""
    if not isinstance(psid, int) or isinstance(psid, bool) or not 0 <= psid <= MAX_PSID:
        raise FramingError(Reason.INVALID_INPUT, "WSM-004", f"PSID {psid!r} is outside 0..0x{MAX_PSID:X} and cannot be p-encoded")
    for n in (1, 2, 3, 4):
        if n == 4 or psid < _P_OFFSETS[n]:
            return (_P_PREFIX[n - 1] | (psid - _P_OFFSETS[n - 1])).to_bytes(n, "big")
    raise AssertionError("unreachable")  # pragma: no cover


def p_decode_psid(buf: bytes, offset: int = 0) -> tuple[int, int]:
    """Decode a p-encoded PSID at ``offset``: (psid, offset after it) [WSM-004]."""
    if offset >= len(buf):
        raise FramingError(Reason.INVALID_INPUT, "WSM-004", "packet ends before the PSID", offset=offset)
    first = buf[offset]
    if first < 0x80:
        return first, offset + 1
    if first < 0xC0:
        n = 2
    elif first < 0xE0:
        n = 3
    elif first < 0xF0:
        n = 4
    else:
        raise FramingError(Reason.INVALID_INPUT, "WSM-004", f"invalid PSID p-encoding: first octet 0x{first:02X} (1111xxxx)", offset=offset)
    end = offset + n
    if end > len(buf):
        raise FramingError(Reason.INVALID_INPUT, "WSM-004", f"packet ends inside the {n}-octet PSID", offset=offset)
    value = int.from_bytes(buf[offset:end], "big") - _P_PREFIX[n - 1]
    return value + _P_OFFSETS[n - 1], end


# -- length and count encoding (IEEE 1609.3-2016 8.1.3) -----------------------


def encode_length(value: int, *, rule: str = "WSM-006") -> bytes:
    """The shortest length-and-count encoding of ``value`` (0..16383)."""
    if not 0 <= value <= MAX_WSM_LENGTH:
        raise FramingError(Reason.INVALID_INPUT, rule, f"{value} is outside 0..{MAX_WSM_LENGTH} (length-and-count encoding)")
    if value < 0x80:
        return bytes((value,))
    return (0x8000 | value).to_bytes(2, "big")


def decode_length(buf: bytes, offset: int, *, what: str = "WSM Length", rule: str = "WSM-006") -> tuple[int, int]:
    """Decode a length-and-count field at ``offset``: (value, offset after it).

    Strict: the first octet ``11xxxxxx`` is invalid and a two-octet form of a
    value below 128 is not the canonical encoding; both are rejected.
    """
    if offset >= len(buf):
        raise FramingError(Reason.INVALID_INPUT, rule, f"packet ends before the {what}", offset=offset)
    first = buf[offset]
    if first < 0x80:
        return first, offset + 1
    if first >= 0xC0:
        raise FramingError(Reason.INVALID_INPUT, rule, f"invalid {what} encoding: first octet 0x{first:02X} (11xxxxxx)", offset=offset)
    if offset + 2 > len(buf):
        raise FramingError(Reason.INVALID_INPUT, rule, f"packet ends inside the two-octet {what}", offset=offset)
    value = ((first & 0x3F) << 8) | buf[offset + 1]
    if value < 0x80:
        raise FramingError(Reason.INVALID_INPUT, rule, f"non-minimal two-octet {what} for {value}", offset=offset)
    return value, offset + 2


# -- header -------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class WsmHeader:
    """The decoded WSMP headers of one packet (everything but the WSM data)."""

    subtype: int
    version: int
    tpid: int
    psid: int
    #: N-header extension elements, (element ID, contents), in wire order.
    n_extensions: tuple[tuple[int, bytes], ...] = ()
    #: T-header extension elements (TPID 1 only).
    t_extensions: tuple[tuple[int, bytes], ...] = ()
    #: Octets of N-header + T-header (where the WSM data starts).
    header_length: int = 0
    #: The WSM Length field value.
    wsm_length: int = 0

    def element(self, element_id: int) -> bytes | None:
        for eid, value in self.n_extensions:
            if eid == element_id:
                return value
        return None

    @property
    def channel(self) -> int | None:
        """Channel Number element (N-header extension), if present."""
        value = self.element(ELEMENT_CHANNEL_NUMBER)
        return value[0] if value else None

    @property
    def data_rate(self) -> int | None:
        """Data Rate element in units of 500 kb/s, if present."""
        value = self.element(ELEMENT_DATA_RATE)
        return value[0] if value else None

    @property
    def tx_power(self) -> int | None:
        """Transmit Power Used element in dBm (signed), if present."""
        value = self.element(ELEMENT_TRANSMIT_POWER)
        return int.from_bytes(value, "big", signed=True) if value else None


def _encode_elements(elements: Iterable[tuple[int, bytes]], rule: str) -> bytes:
    items = list(elements)
    out = bytearray(encode_length(len(items), rule=rule))
    for element_id, value in items:
        if not 0 <= element_id <= 0xFF:
            raise FramingError(Reason.INVALID_INPUT, rule, f"WAVE element ID {element_id} is not one octet")
        value = bytes(value)
        if element_id in _ONE_OCTET_ELEMENTS and len(value) != 1:
            raise FramingError(Reason.INVALID_INPUT, rule, f"{_ELEMENT_NAMES[element_id]} element must be one octet, got {len(value)}")
        out.append(element_id)
        out += encode_length(len(value), rule=rule)
        out += value
    return bytes(out)


def _decode_elements(buf: bytes, offset: int, rule: str, where: str) -> tuple[tuple[tuple[int, bytes], ...], int]:
    count, offset = decode_length(buf, offset, what=f"{where} extension Count", rule=rule)
    elements = []
    for _ in range(count):
        if offset >= len(buf):
            raise FramingError(Reason.INVALID_INPUT, rule, f"packet ends inside the {where} extension ({count} element(s) announced)", offset=offset)
        element_id = buf[offset]
        length, start = decode_length(buf, offset + 1, what=f"{where} extension element length", rule=rule)
        end = start + length
        if end > len(buf):
            raise FramingError(Reason.INVALID_INPUT, rule, f"{where} extension element {element_id} runs past the packet", offset=offset)
        if element_id in _ONE_OCTET_ELEMENTS and length != 1:
            raise FramingError(Reason.INVALID_INPUT, rule, f"{_ELEMENT_NAMES[element_id]} element must be one octet, got {length}", offset=offset)
        elements.append((element_id, bytes(buf[start:end])))
        offset = end
    return tuple(elements), offset


def wrap_wsm(
    data: bytes,
    psid: int,
    *,
    channel: int | None = None,
    data_rate: int | None = None,
    tx_power: int | None = None,
    extra_elements: Iterable[tuple[int, bytes]] = (),
) -> bytes:
    """Frame ``data`` (the 1609.2 envelope) as one WSMP v3 packet [WSM-001].

    ``channel`` (channel number), ``data_rate`` (500 kb/s units) and
    ``tx_power`` (dBm, -128..127) go in the N-header extension, in that order,
    followed by ``extra_elements``; with none of them the option indicator is
    0 and no extension is written [WSM-002].  The TPID is always 0: PSID and
    no T-header extension [WSM-003].
    """
    elements: list[tuple[int, bytes]] = []
    if channel is not None:
        if not 0 <= channel <= 255:
            raise FramingError(Reason.INVALID_INPUT, "WSM-002", f"channel number {channel} is not one octet")
        elements.append((ELEMENT_CHANNEL_NUMBER, bytes((channel,))))
    if data_rate is not None:
        if not 0 <= data_rate <= 255:
            raise FramingError(Reason.INVALID_INPUT, "WSM-002", f"data rate {data_rate} is not one octet")
        elements.append((ELEMENT_DATA_RATE, bytes((data_rate,))))
    if tx_power is not None:
        if not -128 <= tx_power <= 127:
            raise FramingError(Reason.INVALID_INPUT, "WSM-002", f"transmit power {tx_power} dBm is outside -128..127")
        elements.append((ELEMENT_TRANSMIT_POWER, tx_power.to_bytes(1, "big", signed=True)))
    elements.extend((eid, bytes(v)) for eid, v in extra_elements)
    data = bytes(data)
    if len(data) > MAX_WSM_LENGTH:
        raise FramingError(Reason.INVALID_INPUT, "WSM-006", f"WSM data of {len(data)} octets exceeds {MAX_WSM_LENGTH}")
    if elements:
        head = bytes((0x08 | WSMP_VERSION,)) + _encode_elements(elements, "WSM-002")
    else:
        head = bytes((WSMP_VERSION,))
    return b"".join((head, bytes((TPID_PSID,)), p_encode_psid(psid), encode_length(len(data)), data))


def unwrap_wsm(frame: bytes, *, allow_trailing: bool = False) -> tuple[int, bytes, WsmHeader]:
    """Parse one WSMP packet: ``(psid, wsm_data, header)``.

    The receive hot path: plain octet indexing, no scapy.  ``allow_trailing``
    ignores octets after the WSM data (Ethernet padding, an FCS); without it
    they are an error [WSM-007].
    """
    n = len(frame)
    if n == 0:
        raise FramingError(Reason.INVALID_INPUT, "WSM-001", "empty input: no WSMP N-header", offset=0)
    first = frame[0]
    version = first & 0x07
    subtype = first >> 4
    if version != WSMP_VERSION:
        raise FramingError(
            Reason.UNSUPPORTED_PROTOCOL_VERSION,
            "WSM-001",
            f"WSMP version {version} (this implementation speaks {WSMP_VERSION})",
            offset=0,
        )
    if subtype != 0:
        raise FramingError(Reason.INVALID_INPUT, "WSM-001", f"WSMP subtype {subtype} (only 0, null networking, is used)", offset=0)
    offset = 1
    n_ext: tuple[tuple[int, bytes], ...] = ()
    if first & 0x08:
        n_ext, offset = _decode_elements(frame, offset, "WSM-002", "N-header")
    if offset >= n:
        raise FramingError(Reason.INVALID_INPUT, "WSM-003", "packet ends before the TPID", offset=offset)
    tpid = frame[offset]
    if tpid > TPID_PSID_EXT:
        raise FramingError(Reason.INVALID_INPUT, "WSM-003", f"TPID {tpid} (only 0 and 1, PSID addressing, are accepted)", offset=offset)
    psid, offset = p_decode_psid(frame, offset + 1)
    t_ext: tuple[tuple[int, bytes], ...] = ()
    if tpid == TPID_PSID_EXT:
        t_ext, offset = _decode_elements(frame, offset, "WSM-005", "T-header")
    length, offset = decode_length(frame, offset)
    end = offset + length
    if end > n:
        raise FramingError(Reason.INVALID_INPUT, "WSM-007", f"WSM Length says {length} octets but only {n - offset} follow", offset=offset)
    if end < n and not allow_trailing:
        raise FramingError(Reason.INVALID_INPUT, "WSM-007", f"{n - end} trailing octet(s) after the WSM data", offset=end)
    header = WsmHeader(subtype, version, tpid, psid, n_ext, t_ext, offset, length)
    return psid, bytes(frame[offset:end]), header


# -- scapy layers ---------------------------------------------------------------
#
# Imported lazily by attribute access so that the hot-path functions above do
# not pay for importing scapy.

_scapy_layers: dict[str, type] | None = None


def _build_scapy_layers() -> dict[str, type]:
    from scapy.fields import (
        BitField,
        ByteEnumField,
        ByteField,
        ConditionalField,
        Field,
        FieldLenField,
        PacketListField,
        StrLenField,
    )
    from scapy.layers.inet import UDP
    from scapy.layers.l2 import SNAP, Ether
    from scapy.packet import Packet, bind_bottom_up, bind_layers

    class LengthCountField(FieldLenField):
        """IEEE 1609.3 8.1.3 length-and-count: 1 or 2 octets, auto-computed."""

        def addfield(self, pkt, s, val):  # type: ignore[no-untyped-def]
            return s + encode_length(self.i2m(pkt, val))

        def getfield(self, pkt, s):  # type: ignore[no-untyped-def]
            value, used = decode_length(bytes(s[:2]), 0)
            return s[used:], value

    class PsidField(Field):  # type: ignore[type-arg]
        """A p-encoded PSID (1-4 octets)."""

        def __init__(self, name: str, default: int) -> None:
            Field.__init__(self, name, default, fmt="I")

        def addfield(self, pkt, s, val):  # type: ignore[no-untyped-def]
            return s + p_encode_psid(self.i2m(pkt, val))

        def getfield(self, pkt, s):  # type: ignore[no-untyped-def]
            psid, used = p_decode_psid(bytes(s[:4]), 0)
            return s[used:], psid

        def i2repr(self, pkt, x):  # type: ignore[no-untyped-def]
            return f"0x{x:X}" if isinstance(x, int) else repr(x)

    class AutoBitField(BitField):
        """A bit field whose None default is computed by ``auto(pkt)``."""

        __slots__ = ["auto"]

        def __init__(self, name, default, size, auto):  # type: ignore[no-untyped-def]
            BitField.__init__(self, name, default, size)
            self.auto = auto

        def i2m(self, pkt, x):  # type: ignore[no-untyped-def]
            return self.auto(pkt) if x is None else x

    class AutoByteField(ByteField):
        __slots__ = ["auto"]

        def __init__(self, name, default, auto):  # type: ignore[no-untyped-def]
            ByteField.__init__(self, name, default)
            self.auto = auto

        def i2m(self, pkt, x):  # type: ignore[no-untyped-def]
            return self.auto(pkt) if x is None else x

    class WaveElement(Packet):  # type: ignore[misc]
        name = "WAVE Information Element"
        fields_desc = [
            ByteEnumField("element_id", ELEMENT_CHANNEL_NUMBER, _ELEMENT_NAMES),
            LengthCountField("length", None, length_of="value"),
            StrLenField("value", b"", length_from=lambda p: p.length),
        ]

        def extract_padding(self, s):  # type: ignore[no-untyped-def]
            return b"", s

    # getfieldval, not attribute access: attributes of conditional fields
    # evaluate these very conditions.
    def _opt_ind(p: Packet) -> bool:
        flag = p.getfieldval("opt_ind")
        return flag == 1 or (flag is None and bool(p.getfieldval("n_ext")))

    def _t_ext(p: Packet) -> bool:
        tpid = p.getfieldval("tpid")
        return tpid == TPID_PSID_EXT or (tpid is None and bool(p.getfieldval("t_ext")))

    class WSMP(Packet):  # type: ignore[misc]
        """IEEE 1609.3-2016 WSMP version 3 packet (N-header, T-header, WSM data)."""

        name = "WSMP"
        fields_desc = [
            BitField("subtype", 0, 4),
            AutoBitField("opt_ind", None, 1, lambda p: 1 if p.getfieldval("n_ext") else 0),
            BitField("version", WSMP_VERSION, 3),
            ConditionalField(LengthCountField("n_count", None, count_of="n_ext"), _opt_ind),
            ConditionalField(
                PacketListField("n_ext", [], WaveElement, count_from=lambda p: p.n_count), _opt_ind
            ),
            AutoByteField("tpid", None, lambda p: TPID_PSID_EXT if p.getfieldval("t_ext") else TPID_PSID),
            PsidField("psid", 0),
            ConditionalField(LengthCountField("t_count", None, count_of="t_ext"), _t_ext),
            ConditionalField(
                PacketListField("t_ext", [], WaveElement, count_from=lambda p: p.t_count), _t_ext
            ),
            LengthCountField("length", None, length_of="data"),
            StrLenField("data", b"", length_from=lambda p: p.length),
        ]

        def extract_padding(self, s):  # type: ignore[no-untyped-def]
            # Octets after the WSM data are link padding, not a payload.
            return b"", s

        def mysummary(self):  # type: ignore[no-untyped-def]
            return self.sprintf("WSMP psid=%WSMP.psid% len=%WSMP.length%")

    bind_layers(Ether, WSMP, type=ETHERTYPE_WSMP)
    bind_layers(SNAP, WSMP, OUI=0, code=ETHERTYPE_WSMP)
    # Receive either direction; build with the well-known port as destination.
    bind_bottom_up(UDP, WSMP, sport=WSM_UDP_PORT)
    bind_layers(UDP, WSMP, dport=WSM_UDP_PORT)
    return {"WSMP": WSMP, "WaveElement": WaveElement}


def __getattr__(name: str) -> type:
    global _scapy_layers
    if name in ("WSMP", "WaveElement"):
        if _scapy_layers is None:
            _scapy_layers = _build_scapy_layers()
        return _scapy_layers[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
