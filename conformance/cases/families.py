"""The case builders, one function per family.

A case ID is ``<RULE>-<suffix>``: the spec rule the case is mainly about
(its first rule, so IDs follow the spec's sections) and letters numbering
that rule's cases, in the order written here: ``a`` to ``z``, then ``aa``,
``ab``, ... (bijective base 26, spec/iut-protocol.md IUT-021,
:mod:`conformance.caseids`).  IDs are stable: a new case of a rule takes the
next free suffix (:class:`conformance.caseids.CaseIds`); a withdrawn case's
ID is not reused.

Builders write traces only -- frames, times, the steps' roles.  The expected
answers come from running each trace through the reference oracle
(:func:`conformance.cases.catalog`), never from this file.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from functools import cache
from typing import Any

from v2vproto import codec

from ..caseids import case_id
from ..model import Case, Step
from ..protocol import b64encode
from .env import (
    BAD_SSP_ID,
    DEEP_CHAIN_ID,
    EXPIRED_ID,
    FUTURE_ID,
    IUT_ID,
    LONG_SSP_ID,
    MS,
    MULTI_PSID_ID,
    NO_FUNCTION_ID,
    NO_PSID_ID,
    OPERATOR,
    OTHER_PSIDS_ID,
    PEER,
    PEER2,
    S,
    T0,
    V2_SSP_ID,
    Environment,
    _pem,
)

__all__ = ["FAMILIES"]

RX_ALL = ("rx.beacon", "rx.coordination")


# -- step helpers -------------------------------------------------------------------


# ``expect`` (optional everywhere): the answer the step states, in the grammar
# of conformance/cases/expect.py; the oracle must give exactly it.


def rx(frame: bytes, t: int, note: str, role: str = "test", expect: str | None = None) -> Step:
    return Step("rx", {"time": t, "frame": b64encode(frame)}, role, note, expect=expect)


def pre(frame: bytes, t: int, note: str, expect: str | None = None) -> Step:
    return rx(frame, t, note, "preamble", expect)


def tick(t: int, note: str = "advance the clock", role: str = "test", expect: str | None = None) -> Step:
    return Step("tick", {"time": t}, role, note, expect=expect)


def query(what: str, t: int, note: str = "", expect: str | None = None) -> Step:
    return Step("query", {"what": what, "time": t}, "check", note or f"read the {what}", expect=expect)


def trigger(action: str, t: int, note: str, checks: tuple[str, ...] = (), role: str = "test", expect: str | None = None, **fields: Any) -> Step:
    return Step("trigger", {"time": t, "action": action, **fields}, role, note, tx_checks=checks, expect=expect)


def flip(frame: bytes, index: int, mask: int = 0x01) -> bytes:
    b = bytearray(frame)
    b[index] ^= mask
    return bytes(b)


@cache
def _edited_module(old: str, new: str) -> Any:
    """The application module, UPER, with one textual edit: the encoder of a
    module this suite's codec refuses to be, to make payloads it cannot make."""
    import asn1tools

    from v2vproto._resources import resource_path

    text = resource_path("asn1", "V2V-Tactical.asn").read_text(encoding="utf-8")
    if text.count(old) != 1:
        raise RuntimeError(f"the module no longer contains {old!r} exactly once")
    return asn1tools.compile_string(text.replace(old, new), "uper")


#: Intent.waypoints widened from SIZE (0..8) to SIZE (0..15): both ranges need
#: a 4-bit length determinant (X.691 11.9.3.3: 9 or 16 values), so for up to 8
#: waypoints the encoding is byte for byte the real module's, and 9 waypoints
#: are encoded exactly as if the bound did not exist [ENC-004].
WIDE_WAYPOINTS = ("waypoints   SEQUENCE (SIZE (0..8)) OF Waypoint,", "waypoints   SEQUENCE (SIZE (0..15)) OF Waypoint,")
#: OperatingState with one extension addition, futureState, after its marker:
#: what a later version of the module could send.  A version-1 decoder reads
#: the extension bit set and extension index 0, which it does not define
#: [ENC-007].
LATER_OPERATING_STATE = (
    "nominal, degraded, contingency, emergency, holding, landing, takeoff, ...\n",
    "nominal, degraded, contingency, emergency, holding, landing, takeoff, ..., futureState\n",
)

#: A V2vPdu whose V2vMessage is an extension alternative no version defines
#: (UPER, X.691 23): ``01`` protocolVersion 1 (8 bits); ``80`` = bit 1 the
#: CHOICE's extension bit (set), bit 0 "normally small number" (index < 64),
#: then 6 bits 000000, extension alternative index 0 (the module has none);
#: ``01`` the open type's length determinant (one octet); ``00`` its content.
#: Four whole octets, no padding bits [ENC-007].
UNKNOWN_MESSAGE_ALTERNATIVE = bytes.fromhex("01800100")


def _uper_pdu(module: Any, value: tuple[str, dict[str, Any]]) -> bytes:
    return bytes(module.encode("V2vPdu", {"protocolVersion": 1, "message": value}))


_Builder = Callable[[Environment], Iterator[Case]]


def _case(cid: str, family: str, rules: tuple[str, ...], description: str, steps: list[Step], requires: tuple[str, ...] = ("rx.beacon",)) -> Case:
    return Case(cid, family, rules, description, tuple(steps), requires)


# -- codec robustness ----------------------------------------------------------------


def codec_family(env: Environment) -> Iterator[Case]:
    F = "codec"
    t = T0
    good = env.beacon(OPERATOR, t, 1)
    after = lambda: rx(env.beacon(OPERATOR, t + 100 * MS, 2), t + 100 * MS, "a valid beacon afterwards is still accepted", "check")  # noqa: E731
    yield _case("SEC-002-a", F, ("SEC-002", "RCV-008"), "one octet after the signature is INVALID_INPUT", [rx(good + b"\x00", t, "valid beacon + 1 trailing octet"), query("neighbors", t)])
    yield _case("SEC-002-b", F, ("SEC-002",), "a frame cut inside the signature is INVALID_INPUT", [rx(good[:-10], t, "beacon without its last 10 octets"), after()])
    yield _case("SEC-002-c", F, ("SEC-002",), "a frame cut inside tbsData is INVALID_INPUT", [rx(good[:40], t, "the first 40 octets of a beacon"), after()])
    yield _case("SEC-002-d", F, ("SEC-002", "RCV-002"), "an empty frame is rejected and the receiver goes on", [rx(b"", t, "empty frame"), after()])
    yield _case("SEC-002-e", F, ("SEC-002", "RCV-002"), "64 octets of 0xFF are rejected and the receiver goes on", [rx(b"\xff" * 64, t, "garbage"), after()])
    yield _case("SEC-003-a", F, ("SEC-003",), "outer protocolVersion 2 is UNSUPPORTED_PROTOCOL_VERSION", [rx(b"\x02" + good[1:], t, "beacon with protocolVersion 2"), query("neighbors", t)])
    yield _case("SEC-003-b", F, ("SEC-003",), "inner protocolVersion 2 is UNSUPPORTED_PROTOCOL_VERSION", [rx(good[:4] + b"\x02" + good[5:], t, "beacon with inner protocolVersion 2"), query("neighbors", t)])
    yield _case("SEC-004-a", F, ("SEC-004",), "unsecuredData content is UNSUPPORTED_CONTENT_TYPE", [rx(b"\x03\x80" + good[2:], t, "content tag unsecuredData"), query("neighbors", t)])
    yield _case("SEC-004-b", F, ("SEC-004",), "a hashId other than sha256 is UNSUPPORTED_CONTENT_TYPE", [rx(good[:2] + b"\x01" + good[3:], t, "hashId sha384"), query("neighbors", t)])
    value = env.beacon_value(OPERATOR, t, 1)
    pdu = codec.encode_pdu(value)
    yield _case("ENC-002-a", F, ("ENC-002", "RCV-005", "RCV-007"), "a signed, truncated V2vPdu is rejected", [rx(env.sign(pdu[:30], OPERATOR, t), t, "authentic frame, V2vPdu cut to 30 octets"), query("neighbors", t)])
    yield _case("ENC-003-a", F, ("ENC-003", "RCV-007"), "a signed V2vPdu with a trailing octet is rejected", [rx(env.sign(pdu + b"\x00", OPERATOR, t), t, "authentic frame, V2vPdu + 1 trailing octet"), query("neighbors", t)])
    yield _case("ENC-005-a", F, ("ENC-005", "MSG-001"), "a V2vPdu of protocolVersion 2 is UNSUPPORTED_PROTOCOL_VERSION", [rx(env.sign(b"\x02" + pdu[1:], OPERATOR, t), t, "authentic frame, V2vPdu version 2"), query("neighbors", t)])
    yield _case("MSG-013-a", F, ("MSG-013",), "payload generationTime differing from the header's is INCONSISTENT_PAYLOAD", [rx(env.beacon(OPERATOR, t, 1, envelope_time=t + 5 * MS), t + 5 * MS, "payload time 5 ms before the header's"), query("neighbors", t + 5 * MS)])
    bad_wp = env.beacon_value(OPERATOR, t, 1)[1]["intent"]["waypoints"][::-1]
    yield _case("MSG-014-a", F, ("MSG-014",), "intent waypoints out of order are INCONSISTENT_PAYLOAD", [rx(env.beacon(OPERATOR, t, 1, intent__waypoints=bad_wp), t, "waypoints in decreasing time"), query("neighbors", t)])
    yield _case("MSG-015-a", F, ("MSG-015",), "authority lapsing before the generation time is INCONSISTENT_PAYLOAD", [rx(env.beacon(OPERATOR, t, 1, authority__validUntil=t // MS - 1), t, "authority.validUntil = generationTime - 1 ms"), query("neighbors", t)])
    coord = ("rx.coordination",)
    yield _case("MSG-030-a", F, ("MSG-030",), "a coordination message whose sender is not a participant is INCONSISTENT_PAYLOAD", [rx(env.coordination("propose", OPERATOR, t, 1, participants=(PEER, IUT_ID), initiator=OPERATOR), t, "PROPOSE by 1002 naming participants 1003, 1001"), query("transactions", t)], coord)
    yield _case("MSG-031-a", F, ("MSG-031",), "validity.notBefore after notAfter is INCONSISTENT_PAYLOAD", [rx(env.coordination("propose", OPERATOR, t, 1, validity_ms=-1000), t, "notAfter 1 s before notBefore"), query("transactions", t)], coord)
    kind, body = env.coordination_value("propose", OPERATOR, t, 1)
    body["parameters"] = ("release", {"releaseTime": t // MS + 1000})
    yield _case("MSG-032-a", F, ("MSG-032",), "parameters of another function are INCONSISTENT_PAYLOAD", [rx(env.sign((kind, body), OPERATOR, t), t, "yieldPass PROPOSE carrying release parameters"), query("transactions", t)], coord)
    kind, body = env.coordination_value("propose", OPERATOR, t, 1)
    del body["parameters"]
    yield _case("MSG-035-a", F, ("MSG-035",), "a PROPOSE without parameters is INCONSISTENT_PAYLOAD", [rx(env.sign((kind, body), OPERATOR, t), t, "PROPOSE without parameters"), query("transactions", t)], coord)
    # payloads the codec refuses to encode, made deliberately and signed by a
    # known ticket (digest signer, fresh): only their UPER is wrong
    yield _case(
        "ENC-007-a",
        F,
        ("ENC-007", "ENC-002", "RCV-007"),
        "a V2vMessage of an unknown extension alternative is a decode error, not an empty message",
        [rx(env.sign(UNKNOWN_MESSAGE_ALTERNATIVE, OPERATOR, t), t, "authentic frame, V2vPdu 01 80 01 00 (extension alternative 0)"), query("neighbors", t), after()],
    )
    kind, body = env.beacon_value(OPERATOR, t, 1)
    body["operatingState"] = "futureState"
    later = _uper_pdu(_edited_module(*LATER_OPERATING_STATE), (kind, body))
    yield _case(
        "ENC-007-b",
        F,
        ("ENC-007", "RCV-007"),
        "an unknown extension value of an ENUMERATED (operatingState) is a decode error, never a default",
        [rx(env.sign(later, OPERATOR, t), t, "authentic beacon whose operatingState is extension value 0 (a later version's)"), query("neighbors", t)],
    )
    kind, body = env.beacon_value(OPERATOR, t, 1)
    position = body["intent"]["waypoints"][0]["position"]
    horizon = body["intent"]["horizonMs"]
    body["intent"]["waypoints"] = [{"timeOffsetMs": horizon * (i + 1) // 9, "position": position} for i in range(9)]
    oversize = _uper_pdu(_edited_module(*WIDE_WAYPOINTS), (kind, body))
    yield _case(
        "ENC-004-a",
        F,
        ("ENC-004", "RCV-007"),
        "nine intent waypoints (SIZE 0..8) are refused on decode",
        [rx(env.sign(oversize, OPERATOR, t), t, "authentic beacon with 9 waypoints in time order (length determinant 9)"), query("neighbors", t)],
    )


# -- security ------------------------------------------------------------------------


def _with_header_extra(env: Environment, value: tuple[str, dict[str, Any]], signer_id: int, t: int) -> bytes:
    """A digest-signed frame whose headerInfo also carries p2pcdLearningRequest:
    a component the fast path of a parser never sees and a re-encoding of the
    parsed header loses.  Signed over the octets as sent [SEC-011]."""
    return env.sign_header(value, signer_id, {"psid": env.main.psid, "generationTime": t, "p2pcdLearningRequest": b"\x0a\x0b\x0c"})


def security_family(env: Environment) -> Iterator[Case]:
    F = "security"
    t = T0
    good = env.beacon(OPERATOR, t, 1)
    yield _case("SEC-030-a", F, ("SEC-030", "TRU-001", "BEL-001"), "an authentic digest-signed beacon is ACCEPTed and heard", [rx(good, t, "authentic beacon of 1002, digest signer"), query("neighbors", t)])
    yield _case("SEC-030-b", F, ("SEC-030", "SEC-021"), "an authentic certificate-signed beacon is ACCEPTed", [rx(env.beacon(OPERATOR, t, 1, signer="certificate"), t, "authentic beacon of 1002, certificate signer"), query("neighbors", t)])
    payload_at = 10  # an octet inside the V2vPdu (stationId / generationTime)
    yield _case("TRU-005-a", F, ("TRU-005", "SEC-011", "RCV-008"), "one payload bit flipped: CRYPTO_VERIFICATION_FAILURE, no belief", [rx(flip(good, payload_at + 20), t, "beacon with one bit of its kinematics flipped"), query("neighbors", t)])
    yield _case("TRU-005-b", F, ("TRU-005", "SEC-010"), "one bit of s flipped: CRYPTO_VERIFICATION_FAILURE", [rx(flip(good, len(good) - 1), t, "beacon with the last bit of s flipped"), query("neighbors", t)])
    yield _case("TRU-005-c", F, ("TRU-005", "SEC-010"), "one bit of r flipped: CRYPTO_VERIFICATION_FAILURE", [rx(flip(good, len(good) - 40), t, "beacon with one bit of r flipped"), query("neighbors", t)])
    cert_frame = env.beacon(OPERATOR, t, 1, signer="certificate")
    yield _case("TRU-005-d", F, ("TRU-005", "SEC-010"), "a certificate-signed frame with a flipped header bit is rejected", [rx(flip(cert_frame, payload_at + 30), t, "certificate-signed beacon, one bit flipped"), query("neighbors", t)])
    coord = env.coordination("propose", OPERATOR, t, 1)
    yield _case("TRU-005-e", F, ("TRU-005", "RCV-008", "GEN-003"), "a forged PROPOSE creates no transaction", [rx(flip(coord, payload_at + 12), t, "PROPOSE with one bit flipped"), query("transactions", t)], RX_ALL)
    yield _case("SEC-011-a", F, ("SEC-011", "SEC-005"), "the signature covers tbsData as received, not a re-encoding", [rx(_with_header_extra(env, env.beacon_value(OPERATOR, t, 1), OPERATOR, t), t, "beacon whose header also carries p2pcdLearningRequest"), query("neighbors", t)])
    yield _case("SEC-023-a", F, ("SEC-023", "TRU-001"), "a self-signed frame is CERTIFICATE_NOT_FOUND", [rx(env.beacon(OPERATOR, t, 1, signer="self"), t, "beacon with signer self"), query("neighbors", t)])
    yield _case("TRU-001-a", F, ("TRU-001", "SEC-031"), "a digest naming no known certificate is CERTIFICATE_NOT_FOUND", [rx(env.beacon(PEER2, t, 1), t, "digest-signed beacon of 1004, whose ticket the IUT does not know"), query("neighbors", t)])
    yield _case(
        "SEC-031-a",
        F,
        ("SEC-031",),
        "a certificate learnt from a certificate-signed frame verifies later digest-signed frames",
        [
            pre(env.beacon(PEER2, t, 1), t, "digest-signed beacon of unknown 1004"),
            rx(env.beacon(PEER2, t + 100 * MS, 2, signer="certificate"), t + 100 * MS, "certificate-signed beacon of 1004"),
            rx(env.beacon(PEER2, t + 200 * MS, 3), t + 200 * MS, "digest-signed beacon of 1004 again"),
            query("neighbors", t + 200 * MS, "1004 heard, from its latest beacon"),
        ],
    )
    yield _case("TRU-002-a", F, ("TRU-002", "PKI-021", "PKI-020"), "a ticket under an untrusted root is rejected", [rx(env.sign(env.beacon_value(OPERATOR, t, 1), OPERATOR, t, signer="certificate", rogue=True), t, "beacon of 1002 signed by a ticket of a rogue root"), query("neighbors", t)])
    cf = env.beacon(OPERATOR, t, 1, signer="certificate")
    yield _case("PKI-023-a", F, ("PKI-023", "TRU-002", "PKI-020"), "a carried ticket whose issuer signature is broken is rejected", [rx(flip(cf, len(cf) - 67), t, "certificate-signed beacon, one bit of the ticket's signature flipped"), query("neighbors", t)])
    yield _case("TRU-003-a", F, ("TRU-003", "PKI-024", "TIM-004"), "a ticket expired at the generation time is CERTIFICATE_EXPIRED", [rx(env.beacon(EXPIRED_ID, t, 1), t, "beacon of 1005, ticket expired 2025"), query("neighbors", t)])
    yield _case("TRU-003-b", F, ("TRU-003", "PKI-024"), "a ticket not yet valid is CERTIFICATE_NOT_YET_VALID", [rx(env.beacon(FUTURE_ID, t, 1), t, "beacon of 1006, ticket valid from 2027"), query("neighbors", t)])
    yield _case("RCV-004-a", F, ("RCV-004", "SEC-005"), "a header without generationTime is INVALID_INPUT", [rx(env.sign_header(env.beacon_value(OPERATOR, t, 1), OPERATOR, {"psid": env.main.psid}), t, "header with psid only"), query("neighbors", t)])
    yield _case("RCV-001-a", F, ("RCV-001", "RCV-006"), "relevance is checked before the signature: a stale forged frame is too old", [rx(flip(env.beacon(OPERATOR, t, 1, validityMs=5000), 30), t + 2 * S, "forged beacon, 2 s old"), query("neighbors", t + 2 * S)])
    yield _case("RCV-001-b", F, ("RCV-001",), "the PSID is checked before the signer: unknown signer under another PSID is UNAUTHORIZED_PSID", [rx(env.sign(env.beacon_value(PEER2, t, 1), PEER2, t, psid=0x20), t, "beacon of unknown 1004 under PSID 0x20"), query("neighbors", t)])
    yield _case("RCV-003-a", F, ("RCV-003", "SEC-040"), "another PSID is UNAUTHORIZED_PSID", [rx(env.sign(env.beacon_value(OPERATOR, t, 1), OPERATOR, t, psid=0x20), t, "beacon under PSID 0x20"), query("neighbors", t)])
    yield _case("TRU-006-a", F, ("TRU-006", "MSG-011", "PKI-003"), "a beacon naming another station than its ticket's is STATION_CERTIFICATE_MISMATCH", [rx(env.beacon(PEER, t, 1, signer_id=OPERATOR), t, "beacon of 1003 signed with 1002's ticket"), query("neighbors", t)])
    rx_c = RX_ALL
    yield _case("TRU-007-a", F, ("TRU-007", "PKI-011"), "PRIORITY from a ticket without it is FUNCTION_NOT_PERMITTED_BY_SSP", [rx(env.coordination("propose", PEER, t, 1, function="priority", participants=(PEER, IUT_ID)), t, "PRIORITY PROPOSE of basic 1003"), query("transactions", t)], rx_c)
    yield _case("TRU-007-b", F, ("TRU-007", "PKI-010"), "PRIORITY from an operator ticket is ACCEPTed", [rx(env.coordination("propose", OPERATOR, t, 1, function="priority"), t, "PRIORITY PROPOSE of operator 1002"), query("transactions", t)], rx_c)
    yield _case("TRU-007-c", F, ("TRU-007", "PKI-011"), "CONTINGENCY from a ticket without it is FUNCTION_NOT_PERMITTED_BY_SSP", [rx(env.coordination("propose", PEER, t, 1, function="contingency", participants=(PEER, IUT_ID)), t, "CONTINGENCY PROPOSE of basic 1003"), query("transactions", t)], rx_c)
    yield _case("PKI-022-a", F, ("PKI-022", "TRU-002"), "a ticket whose SSP is outside its CA's range is INCONSISTENT_CHAIN_PERMISSIONS", [rx(env.coordination("propose", BAD_SSP_ID, t, 1, participants=(BAD_SSP_ID, IUT_ID)), t, "yieldPass PROPOSE of 1007 (SSP version 2)"), query("transactions", t)], rx_c)
    yield _case("TRU-007-d", F, ("TRU-007", "PKI-010"), "a ticket whose SSP grants no function may not propose", [rx(env.coordination("propose", NO_FUNCTION_ID, t, 1, participants=(NO_FUNCTION_ID, IUT_ID)), t, "yieldPass PROPOSE of 1008 (SSP 01 00)"), query("transactions", t)], rx_c)
    # tickets of the wide PKI: their chains validate (the CA may issue other
    # PSIDs, and SSPs of any version for ours), so the PSID permission and the
    # SSP are what is tested, not the chain
    no_psid = env.beacon(NO_PSID_ID, t, 1)
    yield _case("TRU-004-a", F, ("TRU-004", "SEC-032"), "a ticket whose chain validates but that does not grant the PSID is UNAUTHORIZED_PSID", [rx(no_psid, t, "beacon of 1009 under our PSID; its ticket grants only PSID 0x20"), query("neighbors", t)])
    yield _case("TRU-004-b", F, ("TRU-004", "PKI-022"), "a ticket that grants the PSID among others is ACCEPTed", [rx(env.beacon(MULTI_PSID_ID, t, 1), t, "beacon of 1011, whose ticket grants our PSID and 0x20"), query("neighbors", t)])
    yield _case("SEC-032-a", F, ("SEC-032", "SEC-021", "TRU-004"), "a carried ticket whose appPermissions hold other PSIDs only is UNAUTHORIZED_PSID", [rx(env.beacon(OTHER_PSIDS_ID, t, 1, signer="certificate"), t, "certificate-signed beacon of 1010; its ticket grants PSIDs 0x20 and 0x21"), query("neighbors", t)])
    yield _case("SEC-030-c", F, ("SEC-030", "SEC-032", "TRU-004"), "the PSID permission is checked before the signature: a forged frame of a ticket without the PSID is UNAUTHORIZED_PSID", [rx(flip(no_psid, payload_at + 20), t, "beacon of 1009 (ticket without our PSID), one bit flipped"), query("neighbors", t)])
    yield _case(
        "PKI-025-a",
        F,
        ("PKI-025", "PKI-020", "TRU-002"),
        "a ticket four certificates from its anchor (maximum 3) is CHAIN_WAS_TOO_LONG",
        [rx(env.beacon(DEEP_CHAIN_ID, t, 1), t, "beacon of 1014: ticket < authorization CA < CA < trusted root, every link otherwise valid"), query("neighbors", t)],
    )
    for cid, sid, ssp in (("PKI-012-a", V2_SSP_ID, "version 2: 02 FF"), ("PKI-012-b", LONG_SSP_ID, "three octets: 01 F9 00")):
        yield _case(
            cid,
            F,
            ("PKI-012", "TRU-007", "PKI-010"),
            f"an SSP of another {'version' if cid.endswith('a') else 'length'} grants no function: the ticket may beacon, not propose",
            [
                rx(env.beacon(sid, t, 1), t, f"beacon of {sid} (SSP {ssp}): beacons need no SSP bit"),
                rx(env.coordination("propose", sid, t + 10 * MS, 1, participants=(sid, IUT_ID)), t + 10 * MS, f"yieldPass PROPOSE of {sid} (SSP {ssp})"),
                query("transactions", t + 10 * MS),
            ],
            rx_c,
        )


# -- relevance and freshness ---------------------------------------------------------------


def relevance_family(env: Environment) -> Iterator[Case]:
    F = "relevance"
    t = T0
    yield _case("RLV-001-a", F, ("RLV-001",), "a beacon 50 ms in the future (within tolerance) is ACCEPTed", [rx(env.beacon(OPERATOR, t + 50 * MS, 1), t, "generated 50 ms after the receive time"), query("neighbors", t)])
    yield _case("RLV-001-b", F, ("RLV-001",), "a beacon 200 ms in the future is GENERATION_TIME_TOO_FAR_IN_FUTURE", [rx(env.beacon(OPERATOR, t + 200 * MS, 1), t, "generated 200 ms after the receive time"), query("neighbors", t)])
    yield _case("RLV-001-c", F, ("RLV-001",), "a beacon 4 s in the future is GENERATION_TIME_TOO_FAR_IN_FUTURE", [rx(env.beacon(OPERATOR, t + 4 * S, 1), t, "generated 4 s after the receive time"), query("neighbors", t)])
    yield _case("RLV-001-d", F, ("RLV-001",), "a coordination message 1 s in the future is rejected", [rx(env.coordination("propose", OPERATOR, t + S, 1), t, "PROPOSE generated 1 s after the receive time"), query("transactions", t)], RX_ALL)
    yield _case("RLV-002-a", F, ("RLV-002", "DEG-001"), "a beacon 900 ms old is authentic but stale: DEGRADE", [rx(env.beacon(OPERATOR, t, 1), t + 900 * MS, "received 900 ms after generation"), query("neighbors", t + 900 * MS)])
    yield _case("RLV-002-b", F, ("RLV-002",), "a beacon 1.1 s old is GENERATION_TIME_TOO_FAR_IN_PAST", [rx(env.beacon(OPERATOR, t, 1, validityMs=2000), t + 1100 * MS, "received 1.1 s after generation"), query("neighbors", t + 1100 * MS)])
    yield _case("RLV-002-c", F, ("RLV-002",), "a beacon 10 s old is GENERATION_TIME_TOO_FAR_IN_PAST", [rx(env.beacon(OPERATOR, t, 1, validityMs=20000), t + 10 * S, "received 10 s after generation"), query("neighbors", t + 10 * S)])
    yield _case(
        "RLV-002-d",
        F,
        ("RLV-002", "DEG-001", "LIF-005"),
        "a PROPOSE 1.5 s old is within the coordination maximum age: DEGRADE, and it expires at the next timer",
        [
            rx(env.coordination("propose", OPERATOR, t, 1), t + 1500 * MS, "received 1.5 s after generation"),
            query("transactions", t + 1500 * MS, "accepted: proposed until a timer runs"),
            tick(t + 1500 * MS, "the next timer: older than the proposal timeout, it expires [LIF-005]"),
            query("transactions", t + 1500 * MS, "expired"),
        ],
        RX_ALL + ("timers",),
    )
    yield _case("RLV-002-e", F, ("RLV-002",), "a PROPOSE 2.5 s old is GENERATION_TIME_TOO_FAR_IN_PAST", [rx(env.coordination("propose", OPERATOR, t, 1), t + 2500 * MS, "received 2.5 s after generation"), query("transactions", t + 2500 * MS)], RX_ALL)
    yield _case("RLV-003-a", F, ("RLV-003",), "a header expiryTime in the past is EXPIRY_TIME_IN_PAST", [rx(env.sign(env.beacon_value(OPERATOR, t, 1), OPERATOR, t, expiry_time=t + 100 * MS), t + 150 * MS, "header expiry 100 ms after generation, received at 150 ms"), query("neighbors", t + 150 * MS)])
    yield _case("RLV-004-b", F, ("RLV-004", "SEC-005"), "a header expiryTime equal to generationTime is EXPIRY_TIME_BEFORE_GENERATION_TIME", [rx(env.sign_header(env.beacon_value(OPERATOR, t, 1), OPERATOR, {"psid": env.main.psid, "generationTime": t, "expiryTime": t}), t, "expiryTime = generationTime"), query("neighbors", t)])
    yield _case(
        "RCV-010-a",
        F,
        ("RCV-010", "IUT-005"),
        "station time never runs backwards: a later request with an earlier time uses the latest clock",
        [pre(env.beacon(PEER, t + 1500 * MS, 1), t + 1500 * MS, "a beacon of 1003 at t+1.5 s"), rx(env.beacon(OPERATOR, t, 1, validityMs=5000), t, "a beacon of 1002 generated at t, delivered with time t"), query("neighbors", t + 1500 * MS)],
    )
    kind, body = env.coordination_value("propose", OPERATOR, t, 1)
    body["validity"] = {"notBefore": t // MS - 5000, "notAfter": t // MS - 1000}
    yield _case("RLV-004-a", F, ("RLV-004",), "a validity window ending before generation is EXPIRY_TIME_BEFORE_GENERATION_TIME", [rx(env.sign((kind, body), OPERATOR, t), t, "PROPOSE whose window ended 1 s before it was generated"), query("transactions", t)], RX_ALL)
    yield _case("RLV-005-a", F, ("RLV-005",), "a beacon past its validityMs is EXPIRY_TIME_IN_PAST", [rx(env.beacon(OPERATOR, t, 1, validityMs=100), t + 200 * MS, "validityMs 100, received 200 ms after generation"), query("neighbors", t + 200 * MS)])
    yield _case("RLV-005-b", F, ("RLV-005",), "a PROPOSE received after its validity window is EXPIRY_TIME_IN_PAST", [rx(env.coordination("propose", OPERATOR, t, 1, validity_ms=500), t + 1000 * MS, "PROPOSE with a 500 ms window, received 1 s later"), query("transactions", t + 1000 * MS)], RX_ALL)


# -- replay, duplicate, reorder, sequence ----------------------------------------------------------


def replay_family(env: Environment) -> Iterator[Case]:
    F = "replay"
    t = T0
    b1 = env.beacon(OPERATOR, t, 1)
    yield _case("RPL-001-a", F, ("RPL-001",), "a beacon received twice: the copy is REPLAYED_SPDU", [pre(b1, t, "beacon"), rx(b1, t + 50 * MS, "the same frame 50 ms later"), query("neighbors", t + 50 * MS)])
    yield _case("RPL-001-b", F, ("RPL-001",), "a duplicate delivered at the same instant is REPLAYED_SPDU", [pre(b1, t, "beacon"), rx(b1, t, "the same frame at the same time")])
    p = env.coordination("propose", OPERATOR, t, 1)
    yield _case("RPL-001-c", F, ("RPL-001",), "a PROPOSE replayed 1.5 s later (still fresh) is REPLAYED_SPDU", [pre(p, t, "PROPOSE"), rx(p, t + 1500 * MS, "the same PROPOSE 1.5 s later"), query("transactions", t + 1500 * MS)], RX_ALL)
    pp = env.coordination("propose", OPERATOR, t, 1, participants=(OPERATOR, PEER))
    cm = env.coordination("commit", PEER, t + 100 * MS, 1, initiator=OPERATOR, participants=(OPERATOR, PEER))
    yield _case(
        "RPL-001-d",
        F,
        ("RPL-001", "LIF-004"),
        "a replayed COMMIT is REPLAYED_SPDU, not a second commitment",
        [pre(pp, t, "PROPOSE 1002 -> 1003"), pre(cm, t + 100 * MS, "COMMIT by 1003"), rx(cm, t + 300 * MS, "the same COMMIT again"), query("transactions", t + 300 * MS)],
        RX_ALL,
    )
    yield _case("RPL-002-a", F, ("RPL-002", "TRU-005"), "a forged copy first does not make the genuine frame a replay", [pre(flip(b1, 30), t, "forged copy of the beacon"), rx(b1, t + 10 * MS, "the genuine beacon"), query("neighbors", t + 10 * MS)])
    yield _case("RPL-002-b", F, ("RPL-002", "RCV-006"), "the replay check comes before the signature: a re-signed-looking copy is REPLAYED_SPDU", [pre(b1, t, "beacon"), rx(flip(b1, len(b1) - 1), t + 20 * MS, "the same frame with a flipped signature bit"), query("neighbors", t + 20 * MS)])
    early = env.coordination("commit", PEER, t + 20 * MS, 1, initiator=OPERATOR, participants=(OPERATOR, PEER))
    yield _case(
        "RPL-002-c",
        F,
        ("RPL-002", "LIF-001"),
        "a COMMIT refused because it overtook its PROPOSE is REPLAYED_SPDU when it comes again after the PROPOSE",
        [
            pre(early, t + 30 * MS, "COMMIT by 1003, ahead of its PROPOSE (UNKNOWN_TRANSACTION)"),
            pre(pp, t + 60 * MS, "the PROPOSE 1002 -> 1003, late"),
            rx(early, t + 90 * MS, "the same COMMIT again"),
            query("transactions", t + 90 * MS, "still PROPOSED: the copy is no commitment"),
        ],
        RX_ALL,
    )
    many = [env.beacon(OPERATOR, t + i * 10 * MS, i + 1, validityMs=5000) for i in range(8)]
    yield Case(
        "RPL-004-a",
        F,
        ("RPL-004",),
        "with 4 replay keys per sender, a key dropped from memory is still refused (floor)",
        tuple([pre(f, t + i * 10 * MS, f"beacon seq {i + 1}") for i, f in enumerate(many)] + [rx(many[0], t + 200 * MS, "beacon seq 1 again"), query("neighbors", t + 200 * MS)]),
        ("rx.beacon",),
        {"replay_per_sender": 4},
    )
    yield Case(
        "SEQ-004-a",
        F,
        ("SEQ-004", "BEL-002"),
        "a sender silent for longer than the sequence memory starts afresh",
        (
            pre(env.beacon(OPERATOR, t, 500), t, "beacon seq 500"),
            tick(t + 11 * S, "11 s of silence", "preamble"),
            rx(env.beacon(OPERATOR, t + 11 * S, 3), t + 11 * S, "beacon seq 3"),
            query("neighbors", t + 11 * S),
        ),
        ("rx.beacon", "timers", "query.neighbors"),
    )
    b2 = env.beacon(OPERATOR, t + 100 * MS, 2)
    yield _case("RPL-001-e", F, ("RPL-001", "SEQ-003"), "replaying an older beacon after a newer one is REPLAYED_SPDU", [pre(b1, t, "beacon seq 1"), pre(b2, t + 100 * MS, "beacon seq 2"), rx(b1, t + 150 * MS, "beacon seq 1 again"), query("neighbors", t + 150 * MS)])
    yield _case("SEQ-003-a", F, ("SEQ-003", "BEL-001"), "a reordered older beacon is ACCEPTed as OUT_OF_ORDER_BEACON and does not update belief", [pre(b2, t + 100 * MS, "beacon seq 2 first"), rx(b1, t + 110 * MS, "beacon seq 1 afterwards"), query("neighbors", t + 110 * MS)])
    yield _case("SEQ-003-b", F, ("SEQ-003",), "a newer sequence with an older generation time does not update belief", [pre(b2, t + 100 * MS, "beacon seq 2 at t+100"), rx(env.beacon(OPERATOR, t + 50 * MS, 3), t + 120 * MS, "beacon seq 3 generated at t+50"), query("neighbors", t + 120 * MS)])
    w1 = env.beacon(OPERATOR, t, 65535)
    w2 = env.beacon(OPERATOR, t + 100 * MS, 0)
    yield _case("SEQ-001-a", F, ("SEQ-001", "MSG-012"), "beacon sequence 65535 then 0 is in order (wrap-around)", [pre(w1, t, "beacon seq 65535"), rx(w2, t + 100 * MS, "beacon seq 0"), query("neighbors", t + 100 * MS)])
    w3 = env.beacon(OPERATOR, t + 200 * MS, 1)
    yield _case("SEQ-001-b", F, ("SEQ-001",), "beacon sequence 65534, 65535, 0, 1 are all in order", [pre(env.beacon(OPERATOR, t - 100 * MS, 65534), t - 100 * MS, "beacon seq 65534"), pre(w1, t, "beacon seq 65535"), rx(w2, t + 100 * MS, "beacon seq 0"), rx(w3, t + 200 * MS, "beacon seq 1"), query("neighbors", t + 200 * MS)])
    h1 = env.beacon(OPERATOR, t, 100)
    h2 = env.beacon(OPERATOR, t + 100 * MS, 100 + 32768)
    yield _case("SEQ-001-c", F, ("SEQ-001",), "a sequence exactly half the range ahead is not newer", [pre(h1, t, "beacon seq 100"), rx(h2, t + 100 * MS, "beacon seq 32868"), query("neighbors", t + 100 * MS)])
    cw1 = env.coordination("propose", OPERATOR, t, 65535)
    cw2 = env.coordination("abort", OPERATOR, t + 100 * MS, 0)
    yield _case("SEQ-001-d", F, ("SEQ-001", "SEQ-002"), "coordination sequence 65535 then 0 is in order (wrap-around)", [pre(cw1, t, "PROPOSE seq 65535"), rx(cw2, t + 100 * MS, "ABORT seq 0"), query("transactions", t + 100 * MS)], RX_ALL)
    yield _case(
        "SEQ-002-a",
        F,
        ("SEQ-002",),
        "a coordination message older in sequence than the last accepted is SEQUENCE_REGRESSION",
        [pre(env.coordination("propose", OPERATOR, t, 5), t, "PROPOSE seq 5"), rx(env.coordination("abort", OPERATOR, t + 100 * MS, 4), t + 100 * MS, "ABORT seq 4"), query("transactions", t + 100 * MS)],
        RX_ALL,
    )
    yield _case(
        "SEQ-002-b",
        F,
        ("SEQ-002",),
        "a coordination message repeating the last sequence number (new time) is SEQUENCE_REGRESSION",
        [pre(env.coordination("propose", OPERATOR, t, 5), t, "PROPOSE seq 5"), rx(env.coordination("abort", OPERATOR, t + 100 * MS, 5), t + 100 * MS, "ABORT seq 5"), query("transactions", t + 100 * MS)],
        RX_ALL,
    )


# -- lifecycle ---------------------------------------------------------------------------


def lifecycle_family(env: Environment) -> Iterator[Case]:
    F = "lifecycle"
    t = T0
    R = RX_ALL + ("query.transactions",)
    TR = R + ("timers",)
    pair = (OPERATOR, PEER)

    def P(t_: int = t, seq: int = 1, **kw: Any) -> bytes:
        kw.setdefault("participants", pair)
        return env.coordination("propose", OPERATOR, t_, seq, **kw)

    def by(lifecycle: str, who: int, t_: int, seq: int, **kw: Any) -> bytes:
        kw.setdefault("participants", pair)
        return env.coordination(lifecycle, who, t_, seq, initiator=OPERATOR, **kw)

    yield _case("LIF-001-a", F, ("LIF-001", "BEL-005"), "a PROPOSE naming the IUT opens a proposed transaction", [rx(P(participants=(OPERATOR, IUT_ID)), t, "PROPOSE 1002 -> 1001"), query("transactions", t)], R)
    yield _case("LIF-004-a", F, ("LIF-004",), "the only responder's COMMIT makes it committed", [pre(P(), t, "PROPOSE 1002 -> 1003"), rx(by("commit", PEER, t + 100 * MS, 1), t + 100 * MS, "COMMIT by 1003"), query("transactions", t + 100 * MS)], R)
    tri = (OPERATOR, PEER, PEER2)
    yield _case(
        "LIF-004-b",
        F,
        ("LIF-004",),
        "with two responders, one COMMIT leaves it proposed and the second commits it",
        [
            pre(env.beacon(PEER2, t - 10 * MS, 1, signer="certificate"), t - 10 * MS, "1004 introduces its ticket"),
            pre(P(participants=tri), t, "PROPOSE 1002 -> 1003, 1004"),
            rx(by("commit", PEER, t + 100 * MS, 1, participants=tri), t + 100 * MS, "COMMIT by 1003"),
            query("transactions", t + 100 * MS, "still proposed"),
            rx(by("commit", PEER2, t + 200 * MS, 1, participants=tri), t + 200 * MS, "COMMIT by 1004"),
            query("transactions", t + 200 * MS, "now committed"),
        ],
        R,
    )
    yield _case(
        "LIF-003-a",
        F,
        ("LIF-003", "RCV-008"),
        "a COMMIT from a station outside the participants is NOT_A_PARTICIPANT",
        [
            pre(env.beacon(PEER2, t - 10 * MS, 1, signer="certificate"), t - 10 * MS, "1004 introduces its ticket"),
            pre(P(), t, "PROPOSE 1002 -> 1003"),
            rx(by("commit", PEER2, t + 100 * MS, 1, participants=(OPERATOR, PEER, PEER2)), t + 100 * MS, "COMMIT by 1004, listing itself as a participant"),
            query("transactions", t + 100 * MS),
        ],
        R,
    )
    yield _case(
        "LIF-003-b",
        F,
        ("LIF-003",),
        "an ABORT from a station outside the participants is NOT_A_PARTICIPANT",
        [pre(P(), t, "PROPOSE 1002 -> 1003"), rx(env.coordination("abort", PEER2, t + 100 * MS, 1, initiator=OPERATOR, participants=(OPERATOR, PEER, PEER2), signer="certificate"), t + 100 * MS, "ABORT by 1004"), query("transactions", t + 100 * MS)],
        R,
    )
    yield _case("LIF-002-a", F, ("LIF-002",), "a COMMIT for an unknown transaction is UNKNOWN_TRANSACTION", [rx(by("commit", PEER, t, 1), t, "COMMIT by 1003 for a transaction never proposed"), query("transactions", t)], R)
    yield _case("LIF-008-a", F, ("LIF-008",), "a second PROPOSE with the same transaction ID is TRANSACTION_ID_REUSED", [pre(P(), t, "PROPOSE txid 7"), rx(P(t + 100 * MS, 2, function="admission"), t + 100 * MS, "another PROPOSE txid 7"), query("transactions", t + 100 * MS)], R)
    yield _case(
        "LIF-005-a",
        F,
        ("LIF-005",),
        "an unanswered proposal expires after the proposal timeout",
        [pre(P(), t, "PROPOSE 1002 -> 1003"), tick(t + 500 * MS, "0.5 s later: nothing expires"), tick(t + 1100 * MS, "1.1 s later: the proposal expires"), query("transactions", t + 1100 * MS)],
        TR,
    )
    yield _case(
        "LIF-006-a",
        F,
        ("LIF-006", "GEN-005"),
        "a commitment expires at the end of its validity window",
        [
            pre(P(validity_ms=3000), t, "PROPOSE with a 3 s window"),
            pre(by("commit", PEER, t + 100 * MS, 1, validity_ms=3000), t + 100 * MS, "COMMIT by 1003"),
            tick(t + 2 * S, "2 s: still committed"),
            query("transactions", t + 2 * S, "still committed"),
            tick(t + 3100 * MS, "3.1 s: the window has ended"),
            query("transactions", t + 3100 * MS, "expired"),
        ],
        TR,
    )
    yield _case(
        "LIF-006-b",
        F,
        ("LIF-006",),
        "a COMMIT after the proposal expired is TRANSACTION_EXPIRED",
        [pre(P(), t, "PROPOSE 1002 -> 1003"), tick(t + 1100 * MS, "the proposal times out", "preamble"), rx(by("commit", PEER, t + 1200 * MS, 1), t + 1200 * MS, "late COMMIT by 1003"), query("transactions", t + 1200 * MS)],
        TR,
    )
    yield _case(
        "LIF-007-a",
        F,
        ("LIF-007",),
        "a cleared transaction absorbs a later ABORT (INVALID_LIFECYCLE_TRANSITION)",
        [
            pre(P(), t, "PROPOSE"),
            pre(by("commit", PEER, t + 100 * MS, 1), t + 100 * MS, "COMMIT by 1003"),
            pre(env.coordination("clear", OPERATOR, t + 200 * MS, 2, participants=pair), t + 200 * MS, "CLEAR by 1002"),
            rx(by("abort", PEER, t + 300 * MS, 2), t + 300 * MS, "ABORT by 1003 after the CLEAR"),
            query("transactions", t + 300 * MS),
        ],
        R,
    )
    yield _case("LIF-001-b", F, ("LIF-001",), "a CLEAR of a merely proposed transaction is INVALID_LIFECYCLE_TRANSITION", [pre(P(), t, "PROPOSE"), rx(env.coordination("clear", OPERATOR, t + 100 * MS, 2, participants=pair), t + 100 * MS, "CLEAR by 1002 before any COMMIT"), query("transactions", t + 100 * MS)], R)
    yield _case("LIF-001-c", F, ("LIF-001",), "the initiator's ABORT of its proposal aborts it", [pre(P(), t, "PROPOSE"), rx(env.coordination("abort", OPERATOR, t + 100 * MS, 2, participants=pair), t + 100 * MS, "ABORT by 1002"), query("transactions", t + 100 * MS)], R)
    yield _case("LIF-001-d", F, ("LIF-001", "LIF-004"), "a responder's ABORT of a commitment aborts it", [pre(P(), t, "PROPOSE"), pre(by("commit", PEER, t + 100 * MS, 1), t + 100 * MS, "COMMIT"), rx(by("abort", PEER, t + 200 * MS, 2), t + 200 * MS, "ABORT by 1003"), query("transactions", t + 200 * MS)], R)
    yield _case("LIF-010-a", F, ("LIF-010",), "a COMMIT with terms other than the proposal's is INCONSISTENT_PAYLOAD", [pre(P(), t, "PROPOSE, 5 s window"), rx(by("commit", PEER, t + 100 * MS, 1, validity_ms=9000), t + 100 * MS, "COMMIT with a 9 s window"), query("transactions", t + 100 * MS)], R)
    yield _case(
        "LIF-009-a",
        F,
        ("LIF-009",),
        "concurrent transactions are independent: aborting one leaves the other",
        [pre(P(), t, "PROPOSE txid 7"), pre(P(t + 10 * MS, 2, txid=8), t + 10 * MS, "PROPOSE txid 8"), rx(env.coordination("abort", OPERATOR, t + 100 * MS, 3, txid=8, participants=pair), t + 100 * MS, "ABORT txid 8"), query("transactions", t + 100 * MS)],
        R,
    )
    yield Case(
        "LIF-012-a",
        F,
        ("LIF-012",),
        "with room for one transaction and none terminal, a new PROPOSE is TRANSACTION_TABLE_FULL",
        (pre(P(), t, "PROPOSE txid 7"), rx(P(t + 10 * MS, 2, txid=8), t + 10 * MS, "PROPOSE txid 8"), query("transactions", t + 10 * MS)),
        R,
        {"max_transactions": 1},
    )
    yield _case(
        "RCV-009-a",
        F,
        ("RCV-009", "LIF-005"),
        "receive fires the timers due at its time first",
        [pre(P(), t, "PROPOSE"), rx(env.beacon(PEER, t + 1200 * MS, 1), t + 1200 * MS, "a beacon 1.2 s later, no tick"), query("transactions", t + 1200 * MS)],
        R,
    )
    yield _case("LIF-011-a", F, ("LIF-011",), "a PROPOSE with a 40 s window is COMMITMENT_VALIDITY_TOO_LONG", [rx(P(validity_ms=40_000), t, "PROPOSE with a 40 s window"), query("transactions", t)], R)
    yield _case("LIF-004-c", F, ("LIF-004", "LIF-003"), "the initiator's own COMMIT is not a responder's", [pre(P(), t, "PROPOSE 1002 -> 1003"), rx(env.coordination("commit", OPERATOR, t + 100 * MS, 2, participants=pair), t + 100 * MS, "COMMIT by the initiator 1002"), query("transactions", t + 100 * MS)], R)


# -- degrade ------------------------------------------------------------------------------------


def degrade_family(env: Environment) -> Iterator[Case]:
    F = "degrade"
    t = T0
    D = ("rx.beacon", "degrade", "query.neighbors")
    yield _case("DEG-001-a", F, ("DEG-001", "GEN-004"), "a beacon 400 ms old is DEGRADED_PAST_DEADLINE with reduced authority", [rx(env.beacon(OPERATOR, t, 1), t + 400 * MS, "received 400 ms after generation"), query("neighbors", t + 400 * MS)], D)
    yield _case("DEG-001-b", F, ("DEG-001",), "a beacon 200 ms old is within the tactical deadline: ACCEPT", [rx(env.beacon(OPERATOR, t, 1), t + 200 * MS, "received 200 ms after generation"), query("neighbors", t + 200 * MS)], D)
    yield _case("DEG-002-a", F, ("DEG-002",), "a 2D fix is DEGRADED_LOW_INTEGRITY", [rx(env.beacon(OPERATOR, t, 1, navIntegrity__gnssStatus="fix2d"), t, "gnssStatus fix2d"), query("neighbors", t)], D)
    yield _case("DEG-002-b", F, ("DEG-002",), "a protection level beyond the bound is DEGRADED_LOW_INTEGRITY", [rx(env.beacon(OPERATOR, t, 1, navIntegrity__horizontalProtectionLevel=900), t, "HPL 90 m"), query("neighbors", t)], D)
    yield _case("DEG-002-c", F, ("DEG-002",), "jamming detected is DEGRADED_LOW_INTEGRITY", [rx(env.beacon(OPERATOR, t, 1, navIntegrity__jammingDetected=True), t, "jammingDetected"), query("neighbors", t)], D)
    yield _case("DEG-003-a", F, ("DEG-003", "GEN-004", "BEL-004"), "suspected GNSS spoofing is DEGRADED_SPOOFING_SUSPECTED with no authority", [rx(env.beacon(OPERATOR, t, 1, navIntegrity__spoofingSuspected=True), t, "spoofingSuspected"), query("neighbors", t)], D)
    yield _case("DEG-004-a", F, ("DEG-004",), "low intent confidence is DEGRADED_LOW_CONFIDENCE", [rx(env.beacon(OPERATOR, t, 1, intent__confidence=30), t, "intent confidence 30 %"), query("neighbors", t)], D)
    yield _case("DEG-004-b", F, ("DEG-004",), "low own-track quality is DEGRADED_LOW_CONFIDENCE", [rx(env.beacon(OPERATOR, t, 1, awareness__ownTrackQuality=20), t, "ownTrackQuality 20 %"), query("neighbors", t)], D)
    yield _case("DEG-005-a", F, ("DEG-005",), "a horizontal accuracy beyond the bound is DEGRADED_LOW_ACCURACY", [rx(env.beacon(OPERATOR, t, 1, kinematics__horizontalAccuracy=400), t, "horizontal accuracy 40 m"), query("neighbors", t)], D)
    from v2vproto.station.neighbors import DISTANCE_UNAVAILABLE

    yield _case("DEG-005-b", F, ("DEG-005", "MSG-002"), "an accuracy at its unavailable sentinel is low accuracy, never a value", [rx(env.beacon(OPERATOR, t, 1, kinematics__horizontalAccuracy=DISTANCE_UNAVAILABLE), t, "horizontal accuracy unavailable"), query("neighbors", t)], D)
    yield _case("DEG-007-a", F, ("DEG-007", "GEN-003"), "a frame both rejectable and degradable is REJECTed", [rx(flip(env.beacon(OPERATOR, t, 1, navIntegrity__spoofingSuspected=True), 40), t, "forged beacon with spoofingSuspected"), query("neighbors", t)], D)
    yield _case("BEL-004-a", F, ("BEL-004", "MSG-015"), "after authority.validUntil a neighbor's authority is none", [pre(env.beacon(OPERATOR, t, 1, authority__validUntil=t // MS + 100), t, "authority valid 100 ms"), query("neighbors", t + 50 * MS, "authority still claimed"), query("neighbors", t + 200 * MS, "authority lapsed")], D)
    yield _case("DEG-006-a", F, ("DEG-006",), "spoofing and lateness together: the most severe cause is the reason", [rx(env.beacon(OPERATOR, t, 1, navIntegrity__spoofingSuspected=True), t + 400 * MS, "spoofingSuspected, 400 ms old"), query("neighbors", t + 400 * MS)], D)
    yield _case("DEG-006-b", F, ("DEG-006",), "low accuracy and low confidence: authority limited", [rx(env.beacon(OPERATOR, t, 1, kinematics__horizontalAccuracy=400, intent__confidence=30), t, "accuracy 40 m, confidence 30 %"), query("neighbors", t)], D)


# -- belief --------------------------------------------------------------------------------------


def belief_family(env: Environment) -> Iterator[Case]:
    F = "belief"
    t = T0
    B = ("rx.beacon", "query.neighbors", "timers")
    yield _case(
        "BEL-002-a",
        F,
        ("BEL-002",),
        "a neighbor silent for longer than the expiry leaves the table",
        [pre(env.beacon(OPERATOR, t, 1), t, "beacon of 1002"), tick(t + 2 * S, "2 s of silence"), query("neighbors", t + 2 * S), tick(t + 3100 * MS, "3.1 s of silence"), query("neighbors", t + 3100 * MS)],
        B,
    )
    yield _case(
        "BEL-001-a",
        F,
        ("BEL-001",),
        "each newer beacon replaces the neighbor's state",
        [pre(env.beacon(OPERATOR, t, 1), t, "seq 1"), rx(env.beacon(OPERATOR, t + 100 * MS, 2), t + 100 * MS, "seq 2"), rx(env.beacon(PEER, t + 150 * MS, 9), t + 150 * MS, "1003 seq 9"), query("neighbors", t + 150 * MS)],
        B,
    )
    yield Case(
        "BEL-003-a",
        F,
        ("BEL-003",),
        "with room for two neighbors, the least recently heard is evicted",
        (
            pre(env.beacon(OPERATOR, t, 1), t, "1002"),
            pre(env.beacon(PEER, t + 10 * MS, 1), t + 10 * MS, "1003"),
            rx(env.beacon(PEER2, t + 20 * MS, 1, signer="certificate"), t + 20 * MS, "1004"),
            query("neighbors", t + 20 * MS),
        ),
        B,
        {"max_neighbors": 2},
    )
    yield _case("GEN-003-a", F, ("GEN-003", "RLV-002"), "a rejected beacon creates no neighbor entry", [rx(env.beacon(PEER, t, 1), t + 3 * S, "3 s old beacon of 1003"), query("neighbors", t + 3 * S)], B)


# -- transmit side -------------------------------------------------------------------------------


def _own_state(env: Environment, t: int) -> dict[str, Any]:
    _, body = env.beacon_value(IUT_ID, t, 0)
    return codec.to_json("TacticalBeacon", body)


def transmit_family(env: Environment) -> Iterator[Case]:
    F = "transmit"
    t = T0
    TB = ("tx.beacon",)
    TC = ("tx.coordination", "rx.coordination")
    ALL = ("count", "encoding", "signature", "identity", "sequence", "certificate", "validity", "accepted")

    def beacon(t_: int, note: str, role: str = "test", checks: tuple[str, ...] = ALL) -> Step:
        return trigger("beacon", t_, note, checks, role, state=_own_state(env, t_))

    yield _case("TX-003-a", F, ("TX-003", "SEC-010", "SEC-020", "MSG-011", "MSG-013"), "an emitted beacon is a signed frame of the IUT a reference receiver accepts", [beacon(t, "emit a beacon")], TB)
    yield _case("TX-002-a", F, ("TX-002", "MSG-012"), "beacon sequence numbers increase by one", [beacon(t + i * 100 * MS, f"beacon {i}") for i in range(5)], TB)
    yield _case("TX-005-a", F, ("TX-005", "SEC-022"), "the full certificate at least once per period, the digest otherwise", [beacon(t + i * 100 * MS, f"beacon at {i * 100} ms") for i in range(12)], TB)
    yield _case("TX-001-a", F, ("TX-001",), "a beacon sooner than the minimum interval is refused", [beacon(t, "beacon", "preamble"), trigger("beacon", t + 20 * MS, "another beacon 20 ms later", state=_own_state(env, t + 20 * MS))], TB)
    yield _case("TX-001-b", F, ("TX-001", "MSG-010"), "beacons 100 ms apart (10 Hz) are all emitted", [beacon(t + i * 100 * MS, f"beacon at {i * 100} ms") for i in range(3)], TB)
    yield _case("TX-003-b", F, ("TX-003",), "an emitted beacon carries a validity within the beacon maximum age", [beacon(t, "emit a beacon", checks=("count", "encoding", "validity"))], TB)
    params = codec.to_json("FunctionParameters", ("yieldPass", {"yielder": PEER, "passer": IUT_ID, "crossingPoint": {"latitude": 473_977_000, "longitude": 85_456_000, "altitude": 52_000}}))
    prop = dict(function="yieldPass", participants=[IUT_ID, PEER], resource={"kind": "crossing", "id": 12}, parameters=params)
    CC = ("count", "encoding", "signature", "identity", "sequence", "certificate", "validity")
    yield _case("TX-004-a", F, ("TX-004", "LIF-011"), "a PROPOSE is emitted with the requested validity window", [trigger("propose", t, "propose a 5 s yieldPass", CC + ("accepted",), durationMs=5000, **prop)], TC)
    yield _case("TX-004-b", F, ("TX-004",), "a commitment longer than the bound is refused", [trigger("propose", t, "propose a 40 s yieldPass", durationMs=40_000, **prop)], TC)
    yield _case(
        "TX-007-a",
        F,
        ("TX-007", "LIF-004", "LIF-010"),
        "the IUT commits to a proposal naming it, with the proposal's terms",
        [pre(env.coordination("propose", OPERATOR, t, 1, participants=(OPERATOR, IUT_ID)), t, "PROPOSE 1002 -> 1001"), trigger("commit", t + 100 * MS, "commit to (1002, 7)", CC, initiator=OPERATOR, transactionId=7), query("transactions", t + 100 * MS)],
        TC + ("query.transactions",),
    )
    yield _case(
        "TX-007-b",
        F,
        ("TX-007", "LIF-004"),
        "the initiator may not commit to its own proposal",
        [trigger("propose", t, "propose", CC, "preamble", durationMs=5000, **prop), trigger("commit", t + 100 * MS, "commit to its own proposal", initiator=IUT_ID, transactionId=0)],
        TC,
    )
    yield _case(
        "TX-007-c",
        F,
        ("TX-007", "LIF-002"),
        "no step of an unknown transaction is emitted",
        [trigger("abort", t, "abort a transaction never proposed", initiator=OPERATOR, transactionId=99)],
        TC,
    )
    yield _case(
        "TX-006-a",
        F,
        ("TX-006", "TX-002"),
        "two proposals get distinct transaction IDs and increasing sequence numbers",
        [trigger("propose", t, "first proposal", CC, durationMs=5000, **prop), trigger("propose", t + 100 * MS, "second proposal", CC, durationMs=5000, **prop), query("transactions", t + 100 * MS)],
        TC + ("query.transactions",),
    )
    yield _case(
        "TX-007-d",
        F,
        ("TX-007", "LIF-001"),
        "the IUT clears its commitment after the responder's COMMIT",
        [
            trigger("propose", t, "propose to 1003", CC, "preamble", durationMs=5000, **prop),
            pre(env.coordination("commit", PEER, t + 100 * MS, 1, initiator=IUT_ID, txid=0, participants=(IUT_ID, PEER), not_before=t, function="yieldPass"), t + 100 * MS, "COMMIT by 1003"),
            query("transactions", t + 100 * MS, "committed"),
            trigger("clear", t + 200 * MS, "clear it", CC, initiator=IUT_ID, transactionId=0),
            query("transactions", t + 200 * MS, "cleared"),
        ],
        TC + ("query.transactions",),
    )


# -- scenario traces (v2vproto.traces) ------------------------------------------------------


#: (fault family, density per km², aircraft) of each scenario case, in ID order
SCENARIOS = (
    ("spoof", 20.0, 6),
    ("spoof", 80.0, 10),
    ("replay", 20.0, 6),
    ("replay", 80.0, 10),
    ("reorder", 20.0, 6),
    ("reorder", 80.0, 10),
    ("mixed", 20.0, 6),
    ("mixed", 80.0, 10),
)
_SCENARIO_RULES = {
    "spoof": ("TRU-001", "TRU-005", "TRU-006", "TRU-007"),
    "replay": ("RPL-001", "RLV-002"),
    "reorder": ("SEQ-003", "SEQ-002"),
    "mixed": ("GEN-003", "RPL-001", "TRU-005", "RLV-001"),
}


def receiver_environment(pki: Any, receiver: int, time: int) -> dict[str, Any]:
    """The configure environment of one receiving aircraft of a trace's PKI:
    the root as anchor, every other aircraft's ticket known in advance (as
    after a while on the air), its own identity, and the starting time."""
    me = pki.aircraft[receiver]
    return {
        "trustAnchors": [b64encode(pki.root.certificate.coer)],
        "certificates": [b64encode(pki.aa.certificate.coer)] + [b64encode(c.certificate.coer) for sid, c in sorted(pki.aircraft.items()) if sid != receiver],
        "identity": {"stationId": receiver, "certificate": b64encode(me.certificate.coer), "privateKey": _pem(me)},
        "time": time,
    }


@cache
def scenario_traces() -> list[tuple[str, str, float, int, list[tuple[int, bytes, Any]], dict[str, Any]]]:
    """(case ID, fault family, density, aircraft, [(rx time, frame, label)],
    configure environment) of every scenario case: the frames one receiver
    (the scenario's ego aircraft, played by the IUT) gets."""
    from v2vproto.traces import FaultConfig, ScenarioConfig, TraceConfig, build_trace_pki, iter_received
    from v2vproto.traces.scenario import Scenario

    out = []
    for i, (fault, density, n) in enumerate(SCENARIOS):
        cfg = TraceConfig(
            scenario=ScenarioConfig(n_aircraft=n, density=density, duration_s=1.5, seed=100 + i),
            faults=FaultConfig(rates={fault: 0.2}),
            pki_seed=f"v2vproto-conformance-scenario-{i}",
        )
        frames = [(rid, rx64, frame, label) for rid, rx64, _tx, frame, label in iter_received(cfg)]
        receiver = frames[0][0]
        pki, _rogue = build_trace_pki(cfg, Scenario(cfg.scenario).operators)
        env = receiver_environment(pki, receiver, frames[0][1])
        cid = case_id("TRC-042", i + 1)
        out.append((cid, fault, density, n, [(rx64, frame, label) for rid, rx64, frame, label in frames if rid == receiver], env))
    return out


def scenario_family(env: Environment) -> Iterator[Case]:
    for cid, fault, density, n, frames, environment in scenario_traces():
        steps = tuple(rx(frame, t_, f"{label.kind}{'/' + label.variant if label.variant else ''} {label.message} of {label.sender}") for t_, frame, label in frames)
        yield Case(
            cid,
            "scenario",
            ("TRC-042", "GEN-002", *_SCENARIO_RULES[fault]),
            f"scenario trace: {fault} faults at {density:g} aircraft/km² ({n} aircraft, 1.5 s, {len(frames)} frames at one receiver)",
            steps,
            RX_ALL,
            environment=environment,
        )


#: family name -> builder, in catalog order.
FAMILIES: dict[str, _Builder] = {
    "codec": codec_family,
    "security": security_family,
    "relevance": relevance_family,
    "replay": replay_family,
    "lifecycle": lifecycle_family,
    "degrade": degrade_family,
    "belief": belief_family,
    "transmit": transmit_family,
    "scenario": scenario_family,
}
