"""Non-canonical encodings: one case per form the strict reference refuses
[SEC-001], [SEC-002], [SEC-006], [SEC-012], [PKI-004], [PKI-005].

Each frame is otherwise perfect: the envelope signature is computed over the
tbsData octets as sent (non-canonical ones included) and over the carried
certificate's octets as sent, and a re-encoded certificate's toBeSigned is
re-signed by its real issuer, so a receiver that decodes leniently (and
checks signatures, as it must) ACCEPTs it.  The only fault is the encoding.

:func:`forms` builds the frames (tests reuse it); :func:`canonical_family`
turns them into cases.  Expected answers come from the reference oracle.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from v2vproto import codec
from v2vproto.security import Credential, _oer
from v2vproto.security.crypto import hashed_id8, sign_1609

from ..model import Case
from .env import MS, OPERATOR, T0, Environment
from .families import FAMILIES, _case, query, rx

__all__ = ["Form", "canonical_family", "forms"]

#: (case ID, rules, description, frame)
Form = tuple[str, tuple[str, ...], str, bytes]


def _tbs(env: Environment, t: int, seq: int, *, payload: dict[str, Any] | None = None, header: dict[str, Any] | None = None) -> tuple[bytes, bytes]:
    """(canonical ToBeSignedData octets, the V2vPdu) of a beacon of OPERATOR at ``t``."""
    pdu = codec.encode_pdu(env.beacon_value(OPERATOR, t, seq))
    data = {"data": {"protocolVersion": 3, "content": ("unsecuredData", pdu)}}
    value = {
        "payload": {**data, **(payload or {})},
        "headerInfo": {"psid": env.main.psid, "generationTime": t, **(header or {})},
    }
    return _oer.encode("ToBeSignedData", value), pdu


def _frame(cred: Credential, tbs: bytes, *, signer: bytes | None = None, signer_input: bytes | None = None, rsig: bytes | None = None) -> bytes:
    """A frame over ``tbs`` exactly as given, signed by ``cred``: digest signer
    unless ``signer`` (the SignerIdentifier octets) is given; ``signer_input``
    is the certificate octets the signature covers (the credential's own by
    default); ``rsig`` replaces the x-only rSig encoding (r is kept)."""
    r, s = sign_1609(cred.private_key, tbs, cred.certificate.coer if signer_input is None else signer_input)
    sig = b"\x80" + (b"\x80" + r if rsig is None else rsig(r)) + s
    return b"\x03\x81\x00" + tbs + (b"\x80" + cred.hashed_id8 if signer is None else signer) + sig


def _reissue(cert_coer: bytes, tbs: bytes, issuer: Credential, *, issuer_octets: bytes | None = None, head: bytes | None = None) -> bytes:
    """A certificate with toBeSigned ``tbs`` (as given), signed by ``issuer``
    (over ``issuer_octets``, the issuer certificate as the child names it)."""
    issuer_octets = issuer.certificate.coer if issuer_octets is None else issuer_octets
    r, s = sign_1609(issuer.private_key, tbs, issuer_octets)
    if head is None:
        head = b"\x80\x03\x00\x80" + hashed_id8(issuer_octets)
    return head + tbs + b"\x80\x80" + r + s


def _patch(octets: bytes, old: bytes, new: bytes) -> bytes:
    if octets.count(old) != 1:
        raise AssertionError(f"{old.hex()} is not found exactly once")
    return octets.replace(old, new)


def _carried(env: Environment, t: int, seq: int, certs: list[bytes]) -> bytes:
    """A certificate-signed beacon carrying ``certs`` (first: the signer's,
    as sent), the signature covering the first as sent."""
    tbs, _ = _tbs(env, t, seq)
    signer = b"\x81\x01" + bytes([len(certs)]) + b"".join(certs)
    return _frame(env.credentials[OPERATOR], tbs, signer=signer, signer_input=certs[0])


def forms(env: Environment, t: int = T0) -> list[Form]:
    """Every non-canonical (or out-of-profile) form of the suite, as frames."""
    me = env.credentials[OPERATOR]
    aa, root = env.main.aa, env.main.root
    ticket = me.certificate
    out: list[Form] = []

    def add(cid: str, rules: tuple[str, ...], text: str, frame: bytes) -> None:
        out.append((cid, rules, text, frame))

    tbs, pdu = _tbs(env, t, 1)
    lenlen = 1 if len(pdu) < 128 else 2
    header_at = 3 + lenlen + len(pdu)  # 40 03 80 <len> <pdu> | header
    assert tbs[header_at] == 0x40 and len(pdu) < 256
    long_len = (b"\x81" + tbs[3:4]) if lenlen == 1 else (b"\x82\x00" + tbs[4:5])
    # -- the envelope [SEC-001]
    add("SEC-001-a", ("SEC-001",), "headerInfo's preamble padding bit set", _frame(me, tbs[:header_at] + bytes([tbs[header_at] | 0x01]) + tbs[header_at + 1 :]))
    add("SEC-001-b", ("SEC-001",), "SignedDataPayload's preamble padding bit set", _frame(me, bytes([tbs[0] | 0x01]) + tbs[1:]))
    add("SEC-001-c", ("SEC-001",), f"the payload's length determinant not in the fewest octets ({long_len.hex()})", _frame(me, tbs[:3] + long_len + tbs[3 + lenlen :]))
    psid = tbs[header_at + 1 : header_at + 2 + tbs[header_at + 1]]
    wide_psid = bytes([psid[0] + 1, 0]) + psid[1:]
    add("SEC-001-d", ("SEC-001",), f"the psid as a non-minimal integer ({wide_psid.hex()})", _frame(me, tbs[: header_at + 1] + wide_psid + tbs[header_at + 1 + len(psid) :]))
    cert_tbs, _ = _tbs(env, t, 1)
    add("SEC-001-e", ("SEC-001", "SEC-021"), "the signer's certificate count as 02 00 01", _frame(me, cert_tbs, signer=b"\x81\x02\x00\x01" + ticket.coer))
    neither = _oer.encode("ToBeSignedData", {"payload": {}, "headerInfo": {"psid": env.main.psid, "generationTime": t}})
    add("SEC-001-f", ("SEC-001", "SEC-002"), "a SignedDataPayload with neither data nor extDataHash", _frame(me, neither))
    both, _ = _tbs(env, t, 1, payload={"extDataHash": ("sha256HashedData", bytes(range(32)))})
    add("SEC-002-f", ("SEC-002", "SEC-001"), "a SignedDataPayload with both data and extDataHash", _frame(me, both))
    ext, _ = _tbs(env, t, 1, header={"pduFunctionalType": 1})
    add("SEC-006-a", ("SEC-006", "SEC-005"), "a headerInfo with an extension component (pduFunctionalType)", _frame(me, ext))
    # -- the signature [SEC-012]
    add("SEC-012-a", ("SEC-012", "SEC-001"), "rSig compressed-y-0 carrying r", _frame(me, tbs, rsig=lambda r: b"\x82" + r))
    add("SEC-012-b", ("SEC-012", "SEC-001"), "rSig uncompressedP256 carrying r and any y", _frame(me, tbs, rsig=lambda r: b"\x84" + r + bytes(32)))
    # -- the carried certificate [PKI-004]: the issuer signature still verifies
    c = ticket.coer
    add("PKI-004-a", ("PKI-004", "SEC-001", "PKI-020"), "the ticket's preamble padding bit set (issuer signature intact)", _carried(env, t, 1, [bytes([c[0] | 0x01]) + c[1:]]))
    x_y = c[:-65] + b"\x84" + c[-64:-32] + bytes(range(32)) + c[-32:]
    add("PKI-004-b", ("PKI-004", "SEC-001", "PKI-020"), "the ticket's rSig uncompressed with any y (issuer signature intact)", _carried(env, t, 1, [x_y]))
    tt = ticket.tbs_octets
    assert tt[0] & 0x10  # appPermissions present
    perms = tt.index(b"\x01\x01\x80")  # the appPermissions quantity, then PsidSsp's preamble
    reissued = _reissue(c, tt[:perms] + b"\x02\x00\x01" + tt[perms + 2 :], aa)
    add("PKI-004-c", ("PKI-004", "SEC-001"), "the ticket's appPermissions count as 02 00 01 (re-signed by its CA)", _carried(env, t, 1, [reissued]))
    old_psid = tt[perms + 3 : perms + 3 + len(psid)]
    reissued = _reissue(c, tt[: perms + 3] + wide_psid + tt[perms + 3 + len(old_psid) :], aa)
    add("PKI-004-d", ("PKI-004", "SEC-001"), "the ticket's PSID as a non-minimal integer (re-signed by its CA)", _carried(env, t, 1, [reissued]))
    ssp_at = perms + 3 + len(old_psid)
    assert tt[ssp_at] == 0x81  # bitmapSsp, an open type: 81 <len> <BitmapSsp>
    reissued = _reissue(c, tt[: ssp_at + 1] + b"\x81" + tt[ssp_at + 1 :], aa)
    add("PKI-004-e", ("PKI-004", "SEC-001"), "the ticket's bitmapSsp open-type length in the long form (re-signed by its CA)", _carried(env, t, 1, [reissued]))
    # a CA certificate with a DEFAULT value sent: the AA's group with
    # minChainLength 1 written out, re-signed by the root; the ticket re-issued by it
    group = _oer.encode("PsidGroupPermissions", aa.certificate.value["toBeSigned"]["certIssuePermissions"][0])
    assert group[0] == 0x00
    aa_tbs = _patch(aa.certificate.tbs_octets, group, b"\x80" + group[1:] + b"\x01\x01")
    aa_head = aa.certificate.coer[: len(aa.certificate.coer) - len(aa.certificate.tbs_octets) - 66]
    aa_default = _reissue(aa.certificate.coer, aa_tbs, root, head=aa_head)
    child = _reissue(c, tt, aa, issuer_octets=aa_default)
    add("PKI-004-f", ("PKI-004", "SEC-001", "PKI-022"), "a carried CA certificate sending minChainLength's DEFAULT value (re-signed by the root)", _carried(env, t, 1, [child, aa_default]))
    # a ticket over the element budget: 4,000 PsidSsp entries, refused at
    # its count, before they are read [PKI-005], [SEC-008]
    after_perms = perms + 2 + 1 + len(old_psid) + 5  # quantity, then the one PsidSsp: 80 <psid> 81 03 02 01 f9
    many = tt[:perms] + b"\x02\x0f\xa0" + b"".join(b"\x00\x02" + (0x100 + i).to_bytes(2, "big") for i in range(4_000)) + tt[after_perms:]
    add("PKI-005-a", ("PKI-005", "SEC-008"), "a ticket with 4,000 PsidSsp entries (re-signed by its CA), a 16 KB frame", _carried(env, t, 1, [_reissue(c, many, aa)]))
    return out


def canonical_family(env: Environment) -> Iterator[Case]:
    F = "canonical"
    t = T0
    later = t + 100 * MS
    for cid, rules, text, frame in forms(env, t):
        yield _case(
            cid,
            F,
            rules,
            f"{text}: REJECT, no belief",
            [
                rx(frame, t, f"authentic beacon of {OPERATOR}, correctly signed, but {text}"),
                query("neighbors", t),
                rx(env.beacon(OPERATOR, later, 2), later, "a canonical beacon afterwards is ACCEPTed", "check"),
            ],
        )


FAMILIES["canonical"] = canonical_family
