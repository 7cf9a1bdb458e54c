"""Frames cut inside a carried certificate's long-form length determinant
(spec/security.md SEC-002, PKI-001; issue 15, the strict COER reader's
survivors in ``_coer.read_length``).

A length of 128 octets or more is written in the long form: ``8n`` and then
``n`` octets of the length (X.696 8.6).  The reader must see that the ``n``
octets are there before it reads them.  The truncation family cuts two
beacons after each of their octets, but their certificates hold no long
length, so a reader that looks at the octets past the end (a bound checked
one or two octets late) was never cut there.  These cases carry tickets
with a 200-octet name (``81 c8``), a 200-octet opaque SSP (``81 c8``) and a
300-octet opaque SSP (``82 01 2c``), and a CA certificate with a 200-octet
name second in the list, and cut each frame after every octet from the
determinant's first octet to the first octet of the value.  Two more cut a
ticket around a two-octet minChainLength (``02 00 80``) and after each octet
of a ticket holding what the beacons' tickets do not (LinkageData, a
PsidGroupPermissions with a bitmap range, an eeType and two two-octet
integers, an encryption key), and one writes a SEQUENCE OF quantity with no
octets (``00``, where the empty list is ``01 00``).

Every expectation of a cut is written from SEC-002: a frame that ends after
the count of the signer's certificate list and before the last octet of the
certificates it announces is INVALID_CERTIFICATE.  Each whole frame is sent
last, with the answer its certificates earn (PKI-003 and TRU-006 for a
ticket named or linked, not bound to the sender's station ID; PKI-010 for an
opaque SSP under a CA that allows any SSP).  The quantity ``00`` is not a
canonical quantity (PKI-004: INVALID_CERTIFICATE); ``01 00`` is an empty
list that grants no PSID (SEC-032: UNAUTHORIZED_PSID).
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

from v2vproto import codec
from v2vproto.security import Certificate, Credential, _oer

from ..model import Case, Step
from .env import OPERATOR, T0, Environment
from .families import FAMILIES, rx
from .mut_security import header, oer_uint, open_environment, open_pki, reissue, signed, tbs_data

__all__ = ["mut_scope_family"]

F = "mut-scope"

BAD_CERT = "REJECT INVALID_CERTIFICATE"
MISMATCH = "REJECT STATION_CERTIFICATE_MISMATCH"
ACCEPT = "ACCEPT OK"


def mut_scope_family(env: Environment) -> Iterator[Case]:
    t = T0
    me = env.credentials[OPERATOR]
    ticket = me.certificate
    good_tbs = tbs_data(codec.encode_pdu(env.beacon_value(OPERATOR, t, 1)), header(oer_uint(env.main.psid), t))
    root, oaa = open_pki()
    oenv = open_environment(env)

    def tbs_of(cert: Certificate, **changes: Any) -> bytes:
        value = copy.deepcopy(cert.value["toBeSigned"])
        value.update(changes)
        return _oer.encode("ToBeSignedCertificate", value)

    def carried(certs: list[bytes]) -> bytes:
        """A beacon of 1002 carrying ``certs`` (the first is the signer's),
        signed with its ticket's key over the first as sent."""
        return signed(me, good_tbs, signer=b"\x81\x01" + bytes([len(certs)]) + b"".join(certs), signer_input=certs[0])

    def cut(rule: str, description: str, frame: bytes, at: int, form: bytes, whole: str, *, first: int = 1, what: str = "length", rules: tuple[str, ...] = ("SEC-002", "PKI-001"), **kw: Any) -> Case:
        """``frame`` cut after each octet from ``at + first`` (``at`` is where
        the frame holds ``form``, a long-form length determinant or an
        integer's length and octets) to the first octet after ``form``:
        INVALID_CERTIFICATE each [SEC-002]; then whole."""
        assert frame[at : at + len(form)] == form
        steps: list[Step] = [
            rx(frame[:end], t, f"the frame cut after {end} of its {len(frame)} octets: {min(end - at, len(form))} of the {what}'s {len(form)} octets"
               + (" and the next" if end - at > len(form) else ""), expect=BAD_CERT)
            for end in range(at + first, at + len(form) + 2)
        ]  # fmt: skip
        steps.append(rx(frame, t, "the whole frame", expect=whole))
        return Case(rule, F, rules, f"{description}: INVALID_CERTIFICATE at each cut; whole, {whole}", tuple(steps), ("rx.beacon",), {}, kw.get("environment"))

    # a ticket whose id is a name of 200 octets: id 81, length 81 c8 [PKI-003]
    named = reissue(tbs_of(ticket, id=("name", "n" * 200)), env.main.aa)
    frame = carried([named])
    at = frame.index(named) + 12 + 2  # head 80 03 00 80 <HashedId8>, the toBeSigned preamble, the id tag 81
    yield cut("SEC-002-s", "a carried ticket whose id is a 200-octet name, the frame cut inside the name's length 81 c8", frame, at, b"\x81\xc8", MISMATCH)

    # tickets under the open PKI whose beacon SSP is opaque, 200 and 300 octets [PKI-010]
    for rule, size, form in (("SEC-002-t", 200, b"\x81\xc8"), ("SEC-002-u", 300, b"\x82\x01\x2c")):
        perms = [{"psid": env.main.psid, "ssp": ("opaque", b"\x01" * size)}]
        ssp_ticket = reissue(tbs_of(ticket, appPermissions=perms), oaa)
        frame = carried([ssp_ticket, oaa.certificate.coer])
        ssp = b"\x80" + form + b"\x01" * size  # the opaque tag 80, the length, the SSP
        assert ssp_ticket.count(ssp) == 1
        at = frame.index(ssp_ticket) + ssp_ticket.index(ssp) + 1
        yield cut(rule, f"a carried ticket whose opaque SSP is {size} octets, the frame cut inside the SSP's length {form.hex(' ')}", frame, at, form, ACCEPT, environment=oenv)

    # the open authorization CA re-issued with a 200-octet name, second in the list [SEC-021]
    long_ca = reissue(tbs_of(oaa.certificate, id=("name", "c" * 200)), root)
    ca = Credential(Certificate.from_bytes(long_ca), oaa.private_key)
    frame = carried([reissue(ticket.tbs_octets, ca), long_ca])
    at = frame.index(long_ca) + 12 + 2
    yield cut("SEC-002-v", "a ticket and its CA whose id is a 200-octet name, the frame cut inside the CA's name length 81 c8", frame, at, b"\x81\xc8", ACCEPT, environment=oenv)

    # a ticket whose certRequestPermissions carry minChainLength 128, the two
    # octets 00 80 (an unconstrained INTEGER: the fewest two's complement
    # octets, X.696 10.4) after its length 02: cut before the length, inside
    # and after the integer [PKI-005]
    group = {"subjectPermissions": ("explicit", [{"psid": 0x20}]), "minChainLength": 128}
    req = reissue(tbs_of(ticket, certRequestPermissions=[group]), env.main.aa)
    frame = carried([req])
    held = b"\x01\x20\x02\x00\x80"  # the range's PSID 0x20 (01 20), then minChainLength 02 00 80
    assert req.count(held) == 1
    at = frame.index(req) + req.index(held) + 2
    yield cut("PKI-005-s", "a carried ticket whose certRequestPermissions' minChainLength is 128 (02 00 80), the frame cut around that integer",
              frame, at, b"\x02\x00\x80", ACCEPT, first=0, what="integer", rules=("PKI-005", "SEC-002", "PKI-001"))  # fmt: skip

    # a ticket holding what the beacons' tickets do not (a LinkageData and a
    # PsidGroupPermissions preamble, a PsidSspRange with a bitmapSspRange open
    # type, two two-octet integers, an eeType, an encryption key's point), cut
    # after each octet from its first to its last but one [SEC-002], [PKI-001]
    group = {
        "subjectPermissions": ("explicit", [{"psid": 0x20, "sspRange": ("bitmapSspRange", {"sspValue": b"\x01", "sspBitmask": b"\xff"})}]),
        "minChainLength": 128, "chainLengthRange": -129, "eeType": (b"\xc0", 8),
    }  # fmt: skip
    link = {"iCert": 7, "linkage-value": bytes(9), "group-linkage-value": {"jValue": bytes(4), "value": bytes(9)}}
    key = {"supportedSymmAlg": "aes128Ccm", "publicKey": ("eciesNistP256", ("compressed-y-0", ticket.value["toBeSigned"]["verifyKeyIndicator"][1][1][1]))}
    rich = reissue(tbs_of(ticket, id=("linkageData", link), certRequestPermissions=[group], encryptionKey=key), env.main.aa)
    frame = carried([rich])
    start = frame.index(rich)
    steps: list[Step] = [rx(frame[:end], t, f"the frame cut after {end} of its {len(frame)} octets, {end - start} of the ticket's {len(rich)}", expect=BAD_CERT) for end in range(start, start + len(rich))]
    steps.append(rx(frame, t, "the whole frame: its id is linkageData, not the sender's binaryId [PKI-003]", expect=MISMATCH))
    yield Case("PKI-005-t", F, ("PKI-005", "SEC-002", "PKI-001"),
               "a carried ticket with LinkageData, certRequestPermissions (a bitmap range, minChainLength 128, chainLengthRange -129, eeType) and an "
               f"encryption key, the frame cut after each octet of the ticket: INVALID_CERTIFICATE at each cut; whole, {MISMATCH}",
               tuple(steps), ("rx.beacon",))  # fmt: skip

    # a SEQUENCE OF quantity written with no octets (00, where the empty list
    # is 01 00): not a quantity, so not an empty list [PKI-004]
    empty = tbs_of(ticket, appPermissions=[])
    ap = 1 + 6 + 3 + 2 + 4 + 3  # the appPermissions quantity: preamble, binaryId, cracaId, crlSeries, validityPeriod
    assert empty[1:3] == b"\x82\x04" and empty[ap : ap + 3] == b"\x01\x00\x80"
    steps = [
        rx(carried([reissue(empty[:ap] + b"\x00" + empty[ap + 2 :], env.main.aa)]), t, "its appPermissions quantity written 00 (no octets)", expect=BAD_CERT),
        rx(carried([reissue(empty, env.main.aa)]), t, "its appPermissions quantity 01 00 (an empty list): it grants no PSID [SEC-032]", expect="REJECT UNAUTHORIZED_PSID"),
    ]
    yield Case("PKI-005-u", F, ("PKI-005", "PKI-004", "SEC-032"),
               "a carried ticket whose appPermissions quantity is 00, then the same ticket with 01 00: INVALID_CERTIFICATE, then UNAUTHORIZED_PSID",
               tuple(steps), ("rx.beacon",))  # fmt: skip

    # a length written 80 (the long form with no octets) and a quantity of
    # 256 (02 01 00), each with the frame cut right after it and one octet
    # later, then whole: INVALID_CERTIFICATE each (SEC-002 for the cuts;
    # PKI-004 for 80, not a length in the fewest octets; PKI-005 for 256
    # elements, refused when the count is read)
    named = tbs_of(ticket, id=("name", "n" * 4))
    assert named[1:3] == b"\x81\x04"
    bad_length = carried([reissue(named[:2] + b"\x80" + named[3:], env.main.aa)])
    at = bad_length.index(b"\x81\x80nnnn") + 1
    many = carried([reissue(empty[:ap] + b"\x02\x01\x00" + empty[ap + 2 :], env.main.aa)])
    aq = many.index(b"\x02\x01\x00\x80")
    steps = [
        rx(bad_length[: at + 1], t, "a ticket's name length written 80, the frame cut right after it", expect=BAD_CERT),
        rx(bad_length[: at + 2], t, "the same, cut one octet later", expect=BAD_CERT),
        rx(bad_length, t, "the same whole: 80 is not a length in the fewest octets [PKI-004]", expect=BAD_CERT),
        rx(many[: aq + 1], t, "a ticket's appPermissions quantity 02 01 00 (256), the frame cut after its length octet 02", expect=BAD_CERT),
        rx(many[: aq + 2], t, "the same, cut after 02 01", expect=BAD_CERT),
        rx(many, t, "the same whole: 256 elements, more than a certificate may hold [PKI-005]", expect=BAD_CERT),
    ]
    yield Case("PKI-005-v", F, ("PKI-005", "PKI-004", "SEC-002"),
               "a carried ticket whose name length is 80, then one whose appPermissions quantity is 02 01 00, each cut right after that octet, "
               "one octet later and whole: INVALID_CERTIFICATE each", tuple(steps), ("rx.beacon",))  # fmt: skip

    # a self-signed certificate (issuer self, 81 00) third in the list, the
    # frame cut after each octet of its fixed head 80 03 00 81 00 [SEC-002]
    rc = env.main.root.certificate.coer
    assert rc[:5] == b"\x80\x03\x00\x81\x00"
    three = carried([ticket.coer, env.main.aa.certificate.coer, rc])
    rs = three.index(rc)
    steps = [rx(three[:end], t, f"the frame cut after {end - rs} of the root's {len(rc)} octets", expect=BAD_CERT) for end in range(rs, rs + 6)]
    yield Case("SEC-021-m", F, ("SEC-021", "SEC-002", "PKI-001"),
               "a carried ticket, its CA and the root (issuer self), the frame cut after each octet of the root's head: INVALID_CERTIFICATE each",
               tuple(steps), ("rx.beacon",))  # fmt: skip


    # the signer's certificate count in two octets (02 01 00 would be 256),
    # the frame cut after each octet of it: the frame ends before the count
    # does, INVALID_INPUT [SEC-002]
    whole = carried([ticket.coer])
    sc = whole.index(b"\x81\x01\x01" + ticket.coer)
    two = whole[: sc + 1] + b"\x02\x01\x00"
    steps = [rx(two[:end], t, f"the frame cut after {end - sc - 1} of the count 02 01 00", expect="REJECT INVALID_INPUT") for end in (sc + 2, sc + 3)]
    yield Case("SEC-021-n", F, ("SEC-021", "SEC-002"),
               "a certificate signer whose count is written in two octets (02 01 00), the frame cut after 02 and after 02 01: INVALID_INPUT each",
               tuple(steps), ("rx.beacon",))  # fmt: skip


FAMILIES[F] = mut_scope_family
