"""How the strict reader reads a ticket's appPermissions (issue 14, reject
cost): the PSID of each element and the length of an opaque SSP, which the
reader reads inline, element by element [SEC-008].

- *PSIDs of two and three octets* [TRU-004], [PKI-001]: a PSID is the
  integer its octets spell, all of them.  A ticket that grants only 2040, or
  only 404001 or 014040 (three octets), does not grant the protocol's PSID
  (4040), so its beacon is UNAUTHORIZED_PSID; a reader that took the wrong
  octets of the PSID (the first two of three, the last two, the second one
  twice) reads 4040 and accepts it.  Under a root whose range is exactly
  4040 and 404001, a ticket granting those two is within it [PKI-022]; a
  reader that read 404001 with its length octet, or with the octets before
  it, would find it outside.
- *Opaque SSPs of 200 and 300 octets* [PKI-001], [PKI-004]: their lengths
  are the long forms ``81 c8`` and ``82 01 2c``, and a ticket carrying them
  for other PSIDs, besides the protocol's, is a ticket of the profile.  A
  length in more octets than it needs (``82 00 c8`` for 200) or the long form
  of no octets (``80``) is not canonical OER: INVALID_CERTIFICATE, even when
  the octets after it would make a well-formed ticket of another reading;
  a length of three octets (``83 01 00 5a``) runs past the end of the ticket
  and of the frame [SEC-002].
  A frame cut inside such an SSP's head is INVALID_CERTIFICATE [SEC-002].

The tickets are issued by the open PKI of :mod:`.mut_security` (a CA that
may grant every PSID with every SSP), or by that two-PSID root, the root one
more trust anchor, so the reading is all that decides.  Every step states its answer from the spec
(``expect=``); IDs come from :class:`conformance.caseids.CaseIds`, the next
free ID of each rule when this module was written [IUT-021].
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

from v2vproto import codec
from v2vproto.security import _oer
from v2vproto.security.certificates import group_permissions

from ..caseids import CaseIds
from ..model import Case, Step
from .env import MS, OPERATOR, T0, Environment
from .families import FAMILIES, rx
from .mut_security import _root, header, oer_uint, open_environment, open_pki, reissue, signed, tbs_data

__all__ = ["reader_lists_family"]

F = "reader-lists"

#: the first free ID of each rule when this module was written
_FIRST_FREE = {"TRU-004": "c", "PKI-004": "x", "SEC-002": "aa", "PKI-022": "b"}

ACCEPT = "ACCEPT OK"
BAD_CERT = "REJECT INVALID_CERTIFICATE"
OTHER_PSID = "REJECT UNAUTHORIZED_PSID"
#: the SSP the operator's ticket has for the protocol's PSID
_SSP = b"\x01\xff"


def reader_lists_family(env: Environment) -> Iterator[Case]:
    ids = CaseIds(_FIRST_FREE)
    me = env.credentials[OPERATOR]
    _, oaa = open_pki()
    oenv = open_environment(env)
    psid = env.main.psid

    def case(rule: str, rules: tuple[str, ...], description: str, steps: list[Step]) -> Case:
        return Case(ids(rule), F, (rule, *rules), description, tuple(steps), ("rx.beacon",), {}, oenv)

    def beacon(i: int) -> tuple[bytes, int]:
        """(tbsData of 1002's beacon seq i + 1 at T0 + i * 10 ms, that time)."""
        ti = T0 + i * 10 * MS
        return tbs_data(codec.encode_pdu(env.beacon_value(OPERATOR, ti, i + 1)), header(oer_uint(psid), ti)), ti

    def ticket_tbs(permissions: list[dict[str, Any]]) -> bytes:
        """The operator's ticket's toBeSigned (COER) with these appPermissions."""
        value = copy.deepcopy(me.certificate.value["toBeSigned"])
        value["appPermissions"] = permissions
        return _oer.encode("ToBeSignedCertificate", value)

    def carrying(tbs: bytes, i: int) -> tuple[bytes, int]:
        """1002's beacon seq i + 1, signed with its key and carrying a ticket of
        ``tbs`` issued by the open CA, and the CA's certificate."""
        bt, ti = beacon(i)
        ticket = reissue(tbs, oaa)
        certs = [ticket, oaa.certificate.coer]
        return signed(me, bt, signer=b"\x81\x01\x02" + b"".join(certs), signer_input=ticket), ti

    def only(p: int, i: int) -> tuple[bytes, int]:
        return carrying(ticket_tbs([{"psid": p, "ssp": ("bitmapSsp", _SSP)}]), i)

    # -- PSIDs of two and three octets [TRU-004]
    frame, ti = only(0x2040, 0)
    yield case(
        "TRU-004",
        ("PKI-001", "SEC-032"),
        "a carried ticket that grants only PSID 2040 (two octets, not the protocol's 4040): REJECT UNAUTHORIZED_PSID",
        [rx(frame, ti, "certificate-signed beacon, its ticket granting 2040 only", expect=OTHER_PSID)],
    )
    steps = []
    for i, p in enumerate((0x404001, 0x014040)):
        frame, ti = only(p, i)
        steps.append(rx(frame, ti, f"certificate-signed beacon seq {i + 1}, its ticket granting {p:06x} only (three octets)", expect=OTHER_PSID))
    yield case(
        "TRU-004",
        ("PKI-001", "SEC-032"),
        "carried tickets that grant only PSID 404001, then only 014040 (three octets each, neither the protocol's 4040): REJECT UNAUTHORIZED_PSID each",
        steps,
    )

    # a root that may issue the protocol's PSID and 404001, and nothing else:
    # the ticket's three-octet PSID is within its range only as 404001 [PKI-022]
    root = _root("-psids", "v2vproto three-octet PSID test root CA", group_permissions({psid: None, 0x404001: None}))
    ticket = reissue(ticket_tbs([{"psid": psid, "ssp": ("bitmapSsp", _SSP)}, {"psid": 0x404001}]), root, issuer_octets=root.certificate.coer)
    bt, ti = beacon(3)
    yield Case(
        ids("PKI-022"),
        F,
        ("PKI-022", "PKI-001", "SEC-032"),
        "a carried ticket granting 4040 and 404001 (three octets), issued by a root whose range is exactly those two PSIDs: ACCEPT",
        (rx(signed(me, bt, signer=b"\x81\x01\x01" + ticket, signer_input=ticket), ti, "certificate-signed beacon seq 4, its ticket under the two-PSID root", expect=ACCEPT),),
        ("rx.beacon",),
        {},
        open_environment(env, root),
    )

    # -- opaque SSPs of 200 and 300 octets [PKI-001], [PKI-004]
    long_ssps = [
        {"psid": 0x20, "ssp": ("opaque", b"\x5a" * 300)},
        {"psid": 0x21, "ssp": ("opaque", b"\xa5" * 200)},
        {"psid": psid, "ssp": ("bitmapSsp", _SSP)},
    ]
    tbs = ticket_tbs(long_ssps)
    assert tbs.count(b"\x01\x20\x80\x82\x01\x2c") == 1 and tbs.count(b"\x01\x21\x80\x81\xc8") == 1
    frame, ti = carrying(tbs, 0)
    yield case(
        "PKI-004",
        ("PKI-001", "SEC-008"),
        "a carried ticket with opaque SSPs of 300 and 200 octets for PSIDs 20 and 21 (lengths 82 01 2c and 81 c8) besides the protocol's: ACCEPT",
        [rx(frame, ti, "certificate-signed beacon, its ticket's opaque SSPs of 300 and 200 octets", expect=ACCEPT)],
    )
    # the same frame cut inside the 300-octet SSP's head: after its tag (80),
    # then after the first two octets of its length (82 01) [SEC-002]
    at = frame.index(b"\x01\x20\x80\x82\x01\x2c") + 3
    yield case(
        "SEC-002",
        ("PKI-001", "SEC-008"),
        "that frame cut after the opaque SSP's tag (80), then after the first two octets of its length (82 01), inside the carried ticket: REJECT INVALID_CERTIFICATE each",
        [
            rx(frame[:at], ti, "the frame's first octets, up to the 300-octet SSP's tag", expect=BAD_CERT),
            rx(frame[: at + 2], ti, "the frame's first octets, up to 82 01 of that SSP's length", expect=BAD_CERT),
        ],
    )
    wide = tbs.replace(b"\x01\x21\x80\x81\xc8", b"\x01\x21\x80\x82\x00\xc8")
    frame, ti = carrying(wide, 0)
    yield case(
        "PKI-004",
        ("PKI-001", "SEC-008"),
        "a carried ticket whose opaque SSP of 200 octets has its length in two octets (82 00 c8, not 81 c8): REJECT INVALID_CERTIFICATE",
        [rx(frame, ti, "certificate-signed beacon, its ticket's SSP length 82 00 c8", expect=BAD_CERT)],
    )
    # 83 01 00 xx: a length of three octets, 65,536 and more, past the end of
    # any frame (and of this ticket, whose next 256 octets would make it
    # well formed read as 82 01 00) [PKI-001]
    tbs = ticket_tbs([{"psid": 0x22, "ssp": ("opaque", b"\x5a" * 256)}, {"psid": psid, "ssp": ("bitmapSsp", _SSP)}])
    assert tbs.count(b"\x01\x22\x80\x82\x01\x00") == 1
    frame, ti = carrying(tbs.replace(b"\x01\x22\x80\x82\x01\x00", b"\x01\x22\x80\x83\x01\x00"), 0)
    yield case(
        "SEC-002",
        ("PKI-001", "SEC-008"),
        "a carried ticket whose opaque SSP's length is 83 01 00 5a (three octets: 65,626, past the end of the ticket): REJECT INVALID_CERTIFICATE",
        [rx(frame, ti, "certificate-signed beacon, its ticket's SSP length 83 01 00 5a", expect=BAD_CERT)],
    )
    tbs = ticket_tbs([{"psid": 0x22, "ssp": ("opaque", b"\x5a" * 128)}, {"psid": psid, "ssp": ("bitmapSsp", _SSP)}])
    assert tbs.count(b"\x01\x22\x80\x81\x80") == 1
    frame, ti = carrying(tbs.replace(b"\x01\x22\x80\x81\x80", b"\x01\x22\x80\x80"), 0)
    yield case(
        "PKI-004",
        ("PKI-001", "SEC-008"),
        "a carried ticket whose opaque SSP's length is the long form of no octets (80) followed by 128 octets: REJECT INVALID_CERTIFICATE",
        [rx(frame, ti, "certificate-signed beacon, its ticket's SSP length octet 80", expect=BAD_CERT)],
    )


FAMILIES[F] = reader_lists_family
