"""Cases at the WSMP layer (spec/transport.md), for IUTs that declare
``rx.wsmp``: the frame of an ``rx`` is the WSMP packet, and the
implementation applies the WSMP receive rules before the security layer
[IUT-013].  Every step states its expected answer (``expect=``).

The sender's halves of the WSMP rules, and the link layers below WSMP
(WSM-009, WSM-010), are outside what an adapter can show: ``trigger``
returns envelopes, and ``rx`` starts at the WSMP packet (spec/transport.md
says so beside those rules).
"""

from __future__ import annotations

from collections.abc import Iterator

from v2vproto.wsmp import encode_length, p_encode_psid, wrap_wsm

from ..model import Case, Step
from ..protocol import b64encode
from .env import MS, OPERATOR, T0, Environment

__all__ = ["wsmp_family"]

PSID = 0x4040  # the default PSID [SEC-040], [WSM-008]
W = ("rx.beacon", "rx.wsmp")


def wsm(frame: bytes, t: int, note: str, expect: str, role: str = "test") -> Step:
    return Step("rx", {"time": t, "frame": b64encode(frame), "layer": "wsmp"}, role, note, expect=expect)


def _raw(first: int, tpid: int, psid: bytes, length: bytes, data: bytes, ext: bytes = b"", t_ext: bytes = b"") -> bytes:
    """A WSMP packet assembled octet by octet (what wrap_wsm refuses to make)."""
    return bytes((first,)) + ext + bytes((tpid,)) + psid + t_ext + length + data


def wsmp_family(env: Environment) -> Iterator[Case]:
    F = "wsmp"
    t = T0
    spdu = env.beacon(OPERATOR, t, 1)
    spdu2 = env.beacon(OPERATOR, t + 100 * MS, 2)
    good = wrap_wsm(spdu, PSID)
    P = p_encode_psid(PSID)
    L = encode_length(len(spdu))
    after = lambda: wsm(wrap_wsm(spdu2, PSID), t + 100 * MS, "a valid packet afterwards", "ACCEPT OK", "check")  # noqa: E731

    def case(cid: str, rules: tuple[str, ...], description: str, steps: list[Step]) -> Case:
        return Case(cid, F, rules, description, tuple(steps), W)

    yield case("WSM-001-a", ("WSM-001", "WSM-004", "WSM-008"), "a WSMP v3 packet, subtype 0, TPID 0, PSID 0x4040, carrying a valid beacon: ACCEPT", [wsm(good, t, "the beacon in WSMP", "ACCEPT OK")])
    yield case("WSM-001-b", ("WSM-001",), "WSMP version 2 is UNSUPPORTED_PROTOCOL_VERSION", [wsm(_raw(0x02, 0, P, L, spdu), t, "N-header version 2", "REJECT UNSUPPORTED_PROTOCOL_VERSION"), after()])
    yield case("WSM-001-c", ("WSM-001",), "WSMP subtype 1 is INVALID_INPUT", [wsm(_raw(0x13, 0, P, L, spdu), t, "N-header subtype 1", "REJECT INVALID_INPUT"), after()])
    yield case("WSM-001-d", ("WSM-001",), "an empty WSMP packet is INVALID_INPUT", [wsm(b"", t, "no octets", "REJECT INVALID_INPUT"), after()])
    yield case(
        "WSM-002-a",
        ("WSM-002",),
        "an N-header extension with channel, data rate, power and an unknown element is accepted (unknown elements kept, not refused)",
        [wsm(wrap_wsm(spdu, PSID, channel=172, data_rate=12, tx_power=-3, extra_elements=[(99, b"\x01\x02\x03")]), t, "N-header extension of four elements", "ACCEPT OK")],
    )
    ext = bytes((3, 15, 1, 172))  # Count 3, but one element follows
    yield case("WSM-002-b", ("WSM-002",), "an N-header extension whose Count announces more elements than it holds is INVALID_INPUT", [wsm(_raw(0x0B, 0, P, L, spdu, ext=ext), t, "Count 3, one element", "REJECT INVALID_INPUT"), after()])
    yield case("WSM-002-c", ("WSM-002",), "a channel-number element of two octets is INVALID_INPUT", [wsm(_raw(0x0B, 0, P, L, spdu, ext=bytes((1, 15, 2, 172, 0))), t, "channel number element of length 2", "REJECT INVALID_INPUT"), after()])
    yield case("WSM-002-d", ("WSM-002",), "an N-header whose option indicator is set and whose extension has Count 0 is accepted", [wsm(_raw(0x0B, 0, P, L, spdu, ext=b"\x00"), t, "option indicator 1, Count 0", "ACCEPT OK")])
    yield case("WSM-003-a", ("WSM-003", "WSM-005"), "TPID 1 with a T-header extension of one element is accepted (the element skipped)", [wsm(_raw(0x03, 1, P, L, spdu, t_ext=bytes((1, 99, 2, 0xAA, 0xBB))), t, "TPID 1, T-header Count 1", "ACCEPT OK")])
    for tpid in (2, 5):
        yield case(f"WSM-003-{'bc'[tpid == 5]}", ("WSM-003",), f"TPID {tpid} is INVALID_INPUT", [wsm(_raw(0x03, tpid, P, L, spdu), t, f"TPID {tpid}", "REJECT INVALID_INPUT"), after()])
    yield case("WSM-004-a", ("WSM-004",), "a PSID whose first octet is 1111xxxx is INVALID_INPUT", [wsm(_raw(0x03, 0, b"\xf0\x00\x00\x00\x00", L, spdu), t, "PSID octet F0", "REJECT INVALID_INPUT"), after()])
    yield case("WSM-004-b", ("WSM-004",), "a packet that ends inside its PSID is INVALID_INPUT", [wsm(bytes((0x03, 0)) + P[:1], t, "PSID cut after one of its two octets", "REJECT INVALID_INPUT"), after()])
    yield case("WSM-005-a", ("WSM-005",), "a T-header element that runs past the packet is INVALID_INPUT", [wsm(_raw(0x03, 1, P, b"", b"", t_ext=bytes((1, 99, 40, 0xAA))), t, "T-header element of length 40, one octet present", "REJECT INVALID_INPUT"), after()])
    two = (0x8000 | len(spdu)).to_bytes(2, "big") if len(spdu) >= 0x80 else None
    yield case("WSM-006-a", ("WSM-006",), "a WSM Length whose first octet is 11xxxxxx is INVALID_INPUT", [wsm(_raw(0x03, 0, P, b"\xc0\x10", spdu), t, "Length C0 10", "REJECT INVALID_INPUT"), after()])
    short = env.sign(b"\x01\x02", OPERATOR, t)[:60]
    yield case("WSM-006-b", ("WSM-006",), "a two-octet WSM Length for a value below 128 is INVALID_INPUT (not the shortest form)", [wsm(_raw(0x03, 0, P, (0x8000 | len(short)).to_bytes(2, "big"), short), t, f"Length 80 {len(short):02X} for {len(short)} octets", "REJECT INVALID_INPUT"), after()])
    if two is not None:
        yield case("WSM-006-c", ("WSM-006",), "the two-octet WSM Length of a beacon over 127 octets is the shortest form: ACCEPT", [wsm(_raw(0x03, 0, P, two, spdu), t, f"Length {two.hex()}", "ACCEPT OK")])
    yield case("WSM-007-a", ("WSM-007",), "a packet that ends before its WSM data does is INVALID_INPUT", [wsm(good[:-5], t, "the last 5 octets of the WSM data missing", "REJECT INVALID_INPUT"), after()])
    yield case("WSM-007-b", ("WSM-007",), "an octet after the WSM data of a bare packet is INVALID_INPUT", [wsm(good + b"\x00", t, "one trailing octet", "REJECT INVALID_INPUT"), after()])
    yield case("WSM-008-a", ("WSM-008",), "a WSM of another PSID is not handed to the security layer: UNAUTHORIZED_PSID", [wsm(wrap_wsm(spdu, 0x20), t, "the beacon in a WSM of PSID 0x20", "REJECT UNAUTHORIZED_PSID"), after()])
    yield case(
        "WSM-008-b",
        ("WSM-008", "RCV-003"),
        "a WSM of our PSID carrying an envelope of another PSID is UNAUTHORIZED_PSID by the security layer",
        [wsm(wrap_wsm(env.sign(env.beacon_value(OPERATOR, t, 1), OPERATOR, t, psid=0x20), PSID), t, "WSM PSID 0x4040, 1609.2 PSID 0x20", "REJECT UNAUTHORIZED_PSID")],
    )
    yield case(
        "WSM-008-c",
        ("WSM-008", "RPL-001"),
        "the same envelope in two WSMP packets with different headers is a replay: the WSMP header is not part of what is remembered",
        [
            wsm(good, t, "the beacon, bare N-header", "ACCEPT OK"),
            wsm(wrap_wsm(spdu, PSID, channel=172), t + 10 * MS, "the same envelope, N-header with a channel number", "REJECT REPLAYED_SPDU"),
        ],
    )
