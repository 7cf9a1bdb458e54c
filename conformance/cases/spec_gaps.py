"""Cases for decisions the spec had not made (found by mutation survivors).

- **The beacon floor follows TX-001** ([CNG-020], [TX-001]): below CBR 0.30
  the adapted interval is the station's own configured minimum interval
  (``beacon_min_interval_ms``, 1..100 ms), not a fixed 50 ms, so congestion
  control never holds back on an idle channel a beacon TX-001 allows, nor
  allows one it forbids; from CBR 0.30 the load's interval (100 ms up) holds
  whatever the configuration.  Each case stands on both sides of one
  boundary: the configured interval (20 and 80 ms, below and above the
  default; 1 and 100 ms, the bounds), and CBR 0.30 with a 20 ms station.
- **One PSID, one entry** ([PKI-006]): a certificate listing a PSID twice in
  its ``appPermissions`` is INVALID_CERTIFICATE when it is read, whatever
  its entries' SSPs and whichever PSID repeats, and so never teaches the
  station a certificate; the same ticket with distinct PSIDs is accepted.

Every step states its expected answer (``expect=``), written from the rule
text; the oracle must agree.  Case IDs take letters from ``s`` on for the
rules other families already have cases of.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

from v2vproto import codec
from v2vproto.security import _oer
from v2vproto.security.crypto import hashed_id8

from ..model import Case, Step
from .env import MS, OPERATOR, T0, Environment
from .families import FAMILIES, _own_state, rx, trigger
from .mut_security import header, oer_uint, open_environment, open_pki, reissue, signed, tbs_data

__all__ = ["spec_gaps_family"]

F = "spec-gaps"
US = 1
BEACON_CHECKS = ("count", "encoding", "signature", "identity", "cng-load")
TXB = ("tx.beacon", "tx.congestion")
SENT = "frames 1"
REFUSED = "refused BAD_REQUEST"
ACCEPT = "ACCEPT OK"
BAD_CERT = "REJECT INVALID_CERTIFICATE"
NOT_FOUND = "REJECT CERTIFICATE_NOT_FOUND"


class _ids:
    def __init__(self, first: dict[str, str]) -> None:
        self.next = dict(first)

    def __call__(self, rule: str) -> str:
        letter = self.next.get(rule, "a")
        self.next[rule] = chr(ord(letter) + 1)
        return f"{rule}-{letter}"


def spec_gaps_family(env: Environment) -> Iterator[Case]:
    ids = _ids({"CNG-020": "s", "TX-001": "s"})
    yield from _beacon_floor(env, ids)
    yield from _one_entry_per_psid(env, ids)


# -- CNG-020's floor is the configured TX-001 interval ------------------------------------


def _beacon_floor(env: Environment, ids: _ids) -> Iterator[Case]:
    t = T0

    def beacon(t_: int, note: str, expect: str, cbr: float, role: str = "test") -> Step:
        checks = BEACON_CHECKS if expect == SENT else ()
        return trigger("beacon", t_, note, checks, role, expect=expect, state=_own_state(env, t_), cbr=cbr)

    def case(rule: str, rules: tuple[str, ...], description: str, steps: list[Step], interval_ms: int) -> Case:
        return Case(ids(rule), F, (rule, *rules), description, tuple(steps), TXB, {"beacon_min_interval_ms": interval_ms})

    # below the default: a 20 ms station may beacon every 20 ms on an idle channel
    yield case("CNG-020", ("TX-001", "CNG-010"), "beacon_min_interval_ms 20 at CBR 0.2: a beacon 19.999 ms after the last is refused, 20 ms after it is sent, and again 20 ms later", [
        beacon(t, "a beacon", SENT, 0.2, "preamble"),
        beacon(t + 20 * MS - US, "a beacon 20 ms - 1 µs later", REFUSED, 0.2),
        beacon(t + 20 * MS, "a beacon 20 ms later", SENT, 0.2),
        beacon(t + 40 * MS, "a beacon 20 ms after that", SENT, 0.2),
    ], 20)
    # above the default: an 80 ms station gets no 50 ms beacon from CNG-020
    yield case("CNG-020", ("TX-001",), "beacon_min_interval_ms 80 at CBR 0.2: a beacon 50 ms after the last is refused, 79.999 ms after it too, 80 ms after it is sent", [
        beacon(t, "a beacon", SENT, 0.2, "preamble"),
        beacon(t + 50 * MS, "a beacon 50 ms later (the default interval)", REFUSED, 0.2),
        beacon(t + 80 * MS - US, "a beacon 80 ms - 1 µs after the first", REFUSED, 0.2),
        beacon(t + 80 * MS, "a beacon 80 ms after the first", SENT, 0.2),
    ], 80)
    # at CBR 0.30 the load's interval (100 ms) takes over, whatever the station's
    yield case("CNG-020", ("TX-001", "CNG-012"), "beacon_min_interval_ms 20 at CBR 0.30: the interval is 100 ms; 99.999 ms after the last is refused, 100 ms is sent", [
        beacon(t, "a beacon", SENT, 0.30, "preamble"),
        beacon(t + 20 * MS, "a beacon 20 ms later", REFUSED, 0.30),
        beacon(t + 100 * MS - US, "a beacon 100 ms - 1 µs after the first", REFUSED, 0.30),
        beacon(t + 100 * MS, "a beacon 100 ms after the first", SENT, 0.30),
    ], 20)
    # just below 0.30 the floor is still the station's own 20 ms
    yield case("CNG-020", ("TX-001",), "beacon_min_interval_ms 20 at CBR 0.29: the interval is still 20 ms; 19.999 ms is refused, 20 ms is sent", [
        beacon(t, "a beacon", SENT, 0.29, "preamble"),
        beacon(t + 20 * MS - US, "a beacon 20 ms - 1 µs later", REFUSED, 0.29),
        beacon(t + 20 * MS, "a beacon 20 ms later", SENT, 0.29),
    ], 20)
    # the smallest interval TX-001 allows: never two beacons at one instant (SEQ-003)
    yield case("TX-001", ("CNG-020",), "beacon_min_interval_ms 1 (the smallest allowed) at CBR 0.2: a beacon at the same instant as the last is refused, 0.999 ms later too, 1 ms later it is sent", [
        beacon(t, "a beacon", SENT, 0.2, "preamble"),
        beacon(t, "a second beacon at the same instant", REFUSED, 0.2),
        beacon(t + 1 * MS - US, "a beacon 1 ms - 1 µs later", REFUSED, 0.2),
        beacon(t + 1 * MS, "a beacon 1 ms later", SENT, 0.2),
    ], 1)
    # the largest interval TX-001 allows: 10 Hz on an idle channel, and CBR 0.30's interval is the same
    yield case("TX-001", ("CNG-020",), "beacon_min_interval_ms 100 (the largest allowed): at CBR 0.2 a beacon 100 ms after the last is sent, and at CBR 0.30 too", [
        beacon(t, "a beacon", SENT, 0.2, "preamble"),
        beacon(t + 100 * MS - US, "a beacon 100 ms - 1 µs later", REFUSED, 0.2),
        beacon(t + 100 * MS, "a beacon 100 ms later", SENT, 0.2),
        beacon(t + 200 * MS, "a beacon 100 ms later, at CBR 0.30", SENT, 0.30),
    ], 100)


# -- PKI-006: a PSID in at most one appPermissions entry -----------------------------------


def _one_entry_per_psid(env: Environment, ids: _ids) -> Iterator[Case]:
    t = T0
    me = env.credentials[OPERATOR]
    aa = env.main.aa
    ticket = me.certificate
    psid = env.main.psid
    own_ssp = dict(ticket.value["toBeSigned"]["appPermissions"][0])["ssp"]

    def beacon_tbs(i: int) -> tuple[bytes, int]:
        ti = t + i * 10 * MS
        return tbs_data(codec.encode_pdu(env.beacon_value(OPERATOR, ti, i + 1)), header(oer_uint(psid), ti)), ti

    def ticket_with(perms: list[dict[str, Any]], issuer: Any) -> bytes:
        value = copy.deepcopy(ticket.value["toBeSigned"])
        value["appPermissions"] = perms
        return reissue(_oer.encode("ToBeSignedCertificate", value), issuer)

    def carried(i: int, certs: list[bytes]) -> tuple[bytes, int]:
        bt, ti = beacon_tbs(i)
        return signed(me, bt, signer=b"\x81\x01" + bytes([len(certs)]) + b"".join(certs), signer_input=certs[0]), ti

    def by_digest(i: int, cert: bytes) -> tuple[bytes, int]:
        bt, ti = beacon_tbs(i)
        return signed(me, bt, signer=b"\x80" + hashed_id8(cert), signer_input=cert), ti

    def case(description: str, steps: list[Step], environment: dict[str, Any] | None = None, rules: tuple[str, ...] = ("PKI-001", "SEC-021")) -> Case:
        return Case(ids("PKI-006"), F, ("PKI-006", *rules), description, tuple(steps), ("rx.beacon",), {}, environment)

    # the same SSP twice, under the suite's own CA (which may issue the PSID)
    twice = ticket_with([{"psid": psid, "ssp": own_ssp}, {"psid": psid, "ssp": own_ssp}], aa)
    f1, t1 = carried(0, [twice])
    f2, t2 = by_digest(1, twice)
    f3 = env.beacon(OPERATOR, t + 20 * MS, 3)
    yield case("a carried ticket listing the protocol's PSID twice with the same SSP: INVALID_CERTIFICATE, and it teaches nothing", [
        rx(f1, t1, "certificate-signed beacon of 1002, its ticket's appPermissions the PSID twice (same SSP)", expect=BAD_CERT),
        rx(f2, t2, "a beacon signed by that ticket's digest", expect=NOT_FOUND),
        rx(f3, t + 20 * MS, "1002's genuine digest-signed beacon", "check", expect=ACCEPT),
    ])
    # two different SSPs: which one grants what is the ambiguity the rule removes
    other = ("bitmapSsp", b"\x01\xf9")
    mixed = ticket_with([{"psid": psid, "ssp": other}, {"psid": psid, "ssp": own_ssp}], aa)
    f1, t1 = carried(0, [mixed])
    yield case("a carried ticket listing the protocol's PSID twice, with SSPs 01 F9 and its own: INVALID_CERTIFICATE", [
        rx(f1, t1, "certificate-signed beacon of 1002, its ticket the PSID twice (two SSPs)", expect=BAD_CERT),
    ])

    _, oaa = open_pki()
    oenv = open_environment(env)

    def open_case(what: str, perms: list[dict[str, Any]], expect: str) -> Case:
        f, ti = carried(0, [ticket_with(perms, oaa), oaa.certificate.coer])
        return case(f"a carried ticket whose appPermissions are {what} (open PKI, its CA carried)", [rx(f, ti, f"certificate-signed beacon of 1002, appPermissions {what}", expect=expect)], oenv)

    own = {"psid": psid, "ssp": own_ssp}
    yield open_case("the protocol's PSID, 0x20, the protocol's PSID again (not adjacent)", [own, {"psid": 0x20}, dict(own)], BAD_CERT)
    yield open_case("the protocol's PSID and another application's PSID 0x20 twice", [own, {"psid": 0x20}, {"psid": 0x20}], BAD_CERT)
    yield open_case(f"the protocol's PSID and {psid + 1:#x}, the next PSID (each once)", [own, {"psid": psid + 1}], ACCEPT)


FAMILIES[F] = spec_gaps_family
