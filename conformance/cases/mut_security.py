"""Cases that pin the strict COER reader and the envelope and certificate
parsers down (issue 15): every length, count and size bound tested at it and
on both sides of it, each preamble bit, each CHOICE alternative the profile
reads, each element budget, and each cause of a refusal on its own, in the
envelope (spec/security.md SEC-001..SEC-021) and in certificates
(PKI-001..PKI-005, TIM-004).

Every frame is otherwise perfect: it is signed over its ``tbsData`` octets as
sent and over its carried certificate as sent, and every re-encoded
certificate's ``toBeSigned`` is re-signed by its real issuer, so what decides
a verdict is only the octets the case is about.  Every step states its
expected answer (``expect=``), written from the spec; the oracle must agree.

Some cases need a CA that may issue any PSID with any SSP (a 4-octet PSID, an
opaque or 31-octet SSP, a 16-element permission list): the *open* PKI below,
a root and an authorization CA of its own.  Its root is one more trust anchor
of those cases' ``configure`` (the suite's anchors are kept), and its
authorization CA travels in the frame, second after the ticket [SEC-021].
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from functools import cache
from typing import Any

from v2vproto import codec
from v2vproto.security import Credential, _oer, issue_certificate
from v2vproto.security.certificates import group_permissions
from v2vproto.security.crypto import hashed_id8, private_key_from_seed, sign_1609

from ..caseids import CaseIds
from ..model import Case, Step
from ..protocol import b64encode
from .env import MS, OPERATOR, PEER2, SEED, T0, Environment, _t32, environment
from .families import FAMILIES, query, rx

__all__ = ["mut_security_family"]

F = "mut-security"

#: the first ID each rule's cases here take: the letters before are the
#: cases of the other families (canonical.py, families.py, pinning.py)
_FIRST_FREE = {
    "SEC-001": "g", "SEC-002": "h", "SEC-003": "c", "SEC-004": "c", "SEC-005": "a", "SEC-006": "b",
    "SEC-012": "e", "SEC-021": "a", "PKI-001": "b", "PKI-003": "a", "PKI-004": "g", "PKI-005": "b",
    "TIM-004": "h", "PKI-022": "o", "PKI-012": "d", "PKI-010": "a", "SEC-032": "b",
}

ACCEPT = "ACCEPT OK"
BAD_INPUT = "REJECT INVALID_INPUT"
BAD_CERT = "REJECT INVALID_CERTIFICATE"
UNSUPPORTED = "REJECT UNSUPPORTED_CONTENT_TYPE"
OTHER_PSID = "REJECT UNAUTHORIZED_PSID"
MISMATCH = "REJECT STATION_CERTIFICATE_MISMATCH"
EXPIRED = "REJECT CERTIFICATE_EXPIRED"


# -- octets ------------------------------------------------------------------------


def oer_length(n: int) -> bytes:
    """The canonical OER length determinant of ``n`` (X.696 8.6)."""
    if n < 0x80:
        return bytes([n])
    body = n.to_bytes((n.bit_length() + 7) // 8, "big")
    return bytes([0x80 | len(body)]) + body


def oer_uint(n: int) -> bytes:
    """A semi-constrained INTEGER in the fewest octets, with its length octet."""
    body = n.to_bytes(max(1, (n.bit_length() + 7) // 8), "big")
    return bytes([len(body)]) + body


def header(
    psid: bytes,
    gen: int | None,
    *,
    exp: int | None = None,
    loc: bytes | None = None,
    p2pcd: bytes | None = None,
    crl: bytes | None = None,
    key: bytes | None = None,
    bits: int = 0,
) -> bytes:
    """HeaderInfo octets, component by component in order: ``psid`` as given
    (length octet included), each other component present when given as
    octets; ``bits`` are OR-ed into the preamble."""
    pre = bits
    out = psid
    for bit, part in ((0x40, None if gen is None else gen.to_bytes(8, "big")), (0x20, None if exp is None else exp.to_bytes(8, "big")), (0x10, loc), (0x08, p2pcd), (0x04, crl), (0x02, key)):
        if part is not None:
            pre |= bit
            out += part
    return bytes([pre]) + out


def location(lat: int, lon: int, elevation: int = 0x1000) -> bytes:
    """A ThreeDLocation as on the wire: latitude, longitude (4 octets, two's
    complement), elevation (2 octets)."""
    return lat.to_bytes(4, "big", signed=True) + lon.to_bytes(4, "big", signed=True) + elevation.to_bytes(2, "big")


def tbs_data(pdu: bytes, head: bytes, *, pre: int = 0x40, inner: bytes = b"\x03\x80", length: bytes | None = None, tail: bytes = b"") -> bytes:
    """ToBeSignedData octets: the SignedDataPayload preamble ``pre``, the
    inner Ieee1609Dot2Data (``inner`` = version and content tag, then the
    length of ``pdu`` (canonical unless ``length`` is given) and ``pdu``),
    ``tail`` (further payload components), then ``head`` (HeaderInfo)."""
    return bytes([pre]) + inner + (oer_length(len(pdu)) if length is None else length) + pdu + tail + head


def signed(cred: Credential, tbs: bytes, *, signer: bytes | None = None, signer_input: bytes | None = None, signature: bytes | None = None) -> bytes:
    """A frame of ``tbs`` as given, signed by ``cred`` over it and over
    ``signer_input`` (the credential's certificate by default): digest signer
    unless ``signer`` (SignerIdentifier octets) is given; ``signature``
    replaces the 66 octets ``80 80 r s``."""
    r, s = sign_1609(cred.private_key, tbs, cred.certificate.coer if signer_input is None else signer_input)
    sig = b"\x80\x80" + r + s if signature is None else signature
    return b"\x03\x81\x00" + tbs + (b"\x80" + cred.hashed_id8 if signer is None else signer) + sig


def reissue(tbs: bytes, issuer: Credential, *, head: bytes | None = None, tail: bytes | None = None, issuer_octets: bytes | None = None) -> bytes:
    """A certificate with ``toBeSigned`` octets ``tbs`` (as given), signed by
    ``issuer`` (whose certificate is ``issuer_octets``, its own by default):
    head ``80 03 00 80 <issuer HashedId8>`` unless given; ``tail`` replaces
    the signature octets ``80 80 r s``."""
    issuer_octets = issuer.certificate.coer if issuer_octets is None else issuer_octets
    r, s = sign_1609(issuer.private_key, tbs, issuer_octets)
    if head is None:
        head = b"\x80\x03\x00\x80" + hashed_id8(issuer_octets)
    return head + tbs + (b"\x80\x80" + r + s if tail is None else tail)


# -- the open PKI --------------------------------------------------------------------


def _root(seed: str, name: str, permissions: dict[str, Any]) -> Credential:
    """A self-signed test root of 2026-01-01, ten years, issuing ``permissions``
    (one PsidGroupPermissions), its key from the suite's seed and ``seed``."""
    key = private_key_from_seed(SEED + seed, "root")
    cert = issue_certificate(
        subject_key=key.public_key(),
        issuer=None,
        self_key=key,
        start=_t32("2026-01-01T00:00:00Z"),
        duration=("years", 10),
        name=name,
        cert_issue_permissions=[permissions],
    )
    return Credential(cert, key)


@cache
def open_pki() -> tuple[Credential, Credential]:
    """(root, authorization CA) that may issue every PSID with every SSP."""
    start = _t32("2026-01-01T00:00:00Z")
    root_cred = _root("-open", "v2vproto open test root CA", group_permissions(None, min_chain_length=2))
    aa_key = private_key_from_seed(SEED + "-open", "aa")
    aa = issue_certificate(
        subject_key=aa_key.public_key(),
        issuer=root_cred,
        start=start,
        duration=("years", 5),
        name="v2vproto open test authorization CA",
        cert_issue_permissions=[group_permissions(None)],
    )
    return root_cred, Credential(aa, aa_key)


def open_environment(env: Environment, root: Credential | None = None) -> dict[str, Any]:
    """``configure`` fields of a case with the open PKI's root (or ``root``)
    as one more anchor."""
    from ..iut import config_parameters

    anchors = env.configure(config_parameters())["trustAnchors"]
    return {"trustAnchors": [*anchors, b64encode((open_pki()[0] if root is None else root).certificate.coer)]}


#: the bitmap root's range for the protocol's PSID: version octet 1 fixed, the
#: function bits free (sspValue 01 00, sspBitmask ff 00)
_ROOT_RANGE = (b"\x01\x00", b"\xff\x00")


#: the opaque root's range for the protocol's PSID: the empty SSP and two others
_OPAQUE_RANGE = (b"", b"\x01\xff", b"\x01\xf9")


@cache
def opaque_root(psid: int) -> Credential:
    """A root that may issue ``psid`` only with the opaque SSPs of
    :data:`_OPAQUE_RANGE` [PKI-010], [PKI-022]."""
    group = {"subjectPermissions": ("explicit", [{"psid": psid, "sspRange": ("opaque", list(_OPAQUE_RANGE))}]), "minChainLength": 2}
    return _root("-opaque", "v2vproto opaque test root CA", group)


@cache
def bitmap_root(psid: int) -> Credential:
    """A root that may issue ``psid`` only, within :data:`_ROOT_RANGE`: the
    issuer against which a subordinate CA's bitmap range is compared [PKI-022]."""
    return _root("-bitmap", "v2vproto bitmap test root CA", group_permissions({psid: _ROOT_RANGE}, min_chain_length=2))


# -- the family ------------------------------------------------------------------------


def mut_security_family(env: Environment) -> Iterator[Case]:
    t = T0
    ids = CaseIds(_FIRST_FREE)
    me = env.credentials[OPERATOR]
    aa = env.main.aa
    ticket = me.certificate
    psid = oer_uint(env.main.psid)
    pdu = codec.encode_pdu(env.beacon_value(OPERATOR, t, 1))
    std = header(psid, t)

    def case(rule: str, rules: tuple[str, ...], description: str, steps: list[Step], *, environment: dict[str, Any] | None = None, parameters: dict[str, Any] | None = None) -> Case:
        return Case(ids(rule), F, (rule, *rules), description, tuple(steps), ("rx.beacon",), parameters or {}, environment)

    def one(rule: str, rules: tuple[str, ...], description: str, frame: bytes, expect: str, note: str | None = None, **kw: Any) -> Case:
        return case(rule, rules, f"{description}: {expect}", [rx(frame, t, note or description, expect=expect)], **kw)

    def beacon_of(size: int) -> bytes:
        """A valid beacon PDU of 1002 exactly ``size`` octets long."""
        return _sized_beacon(env, t, size)

    # == the envelope ======================================================================
    good_tbs = tbs_data(pdu, std)
    # -- SEC-002/SEC-004: the three head octets, the shortest frames
    yield one("SEC-002", (), "a frame of one octet (03)", b"\x03", BAD_INPUT)
    yield one("SEC-002", (), "a frame of two octets (03 81)", b"\x03\x81", BAD_INPUT)
    yield one("SEC-002", (), "a frame of three octets (03 81 00), ending before tbsData", b"\x03\x81\x00", BAD_INPUT)
    for tag, name in ((0x82, "encryptedData"), (0x83, "signedCertificateRequest"), (0x84, "signedX509CertificateRequest")):
        frame = signed(me, good_tbs)
        yield one("SEC-004", (), f"content {name} (tag {tag:02x}) instead of signedData", frame[:1] + bytes([tag]) + frame[2:], UNSUPPORTED)
    frame = signed(me, good_tbs)
    yield one("SEC-002", ("SEC-001",), "an Ieee1609Dot2Content tag 85, no alternative of the root", frame[:1] + b"\x85" + frame[2:], BAD_INPUT)
    yield one("SEC-004", (), "a complete unsecuredData Ieee1609Dot2Data of three octets (03 80 00)", b"\x03\x80\x00", UNSUPPORTED)
    # -- SignedDataPayload preamble and inner data
    ext_hash = b"\x80" + bytes(range(32))  # extDataHash sha256HashedData
    yield one("SEC-002", (), "a SignedDataPayload carrying extDataHash only (preamble 20)", signed(me, bytes([0x20]) + ext_hash + std), UNSUPPORTED)
    yield one("SEC-001", (), "a SignedDataPayload preamble with padding bit 10 set", signed(me, tbs_data(pdu, std, pre=0x50)), BAD_INPUT)
    yield one("SEC-001", (), "a SignedDataPayload preamble with padding bit 08 set on extDataHash only (28)", signed(me, bytes([0x28]) + ext_hash + std), BAD_INPUT)
    yield one("SEC-002", (), "a SignedDataPayload with the extension bit set and data (c0)", signed(me, tbs_data(pdu, std, pre=0xC0)), BAD_INPUT)
    yield one("SEC-004", ("SEC-002",), "inner content signedData (tag 81) instead of unsecuredData", signed(me, tbs_data(pdu, std, inner=b"\x03\x81")), UNSUPPORTED)
    # -- the payload's length determinant around 128 and 256 [SEC-001]
    p128, p255, p256 = beacon_of(128), beacon_of(255), beacon_of(256)
    yield one("SEC-001", (), "a 128-octet V2vPdu with its length as 81 80 (the fewest octets)", signed(me, tbs_data(p128, std)), ACCEPT)
    yield one("SEC-001", (), "a 128-octet V2vPdu with its length as 80 (a long form of no octets)", signed(me, tbs_data(p128, std, length=b"\x80")), BAD_INPUT)
    yield one("SEC-001", (), "a 128-octet V2vPdu with its length as 82 00 80 (not the fewest octets)", signed(me, tbs_data(p128, std, length=b"\x82\x00\x80")), BAD_INPUT)
    yield one("SEC-001", (), "a 255-octet V2vPdu with its length as 81 ff", signed(me, tbs_data(p255, std)), ACCEPT)
    yield one("SEC-001", (), "a 256-octet V2vPdu with its length as 82 01 00", signed(me, tbs_data(p256, std)), ACCEPT)
    yield one("SEC-001", (), "a 256-octet V2vPdu with its length as 83 00 01 00 (not the fewest octets)", signed(me, tbs_data(p256, std, length=b"\x83\x00\x01\x00")), BAD_INPUT)
    yield one("SEC-001", (), "a V2vPdu length as 84 00 00 00 66 (a long form of four octets, more than the profile's three)", signed(me, tbs_data(pdu, std, length=b"\x84\x00\x00\x00" + bytes([len(pdu)]))), BAD_INPUT)
    # -- the psid: length octet 0, 1..4 octets, 5 octets [SEC-001], [SEC-002]
    yield one("SEC-001", (), "a psid of length 0 (00)", signed(me, tbs_data(pdu, header(b"\x00", t))), BAD_INPUT)
    yield one("SEC-001", ("RCV-003",), "psid 0 in one octet (01 00): canonical, but not the protocol's PSID", signed(me, tbs_data(pdu, header(b"\x01\x00", t))), OTHER_PSID)
    yield one("SEC-001", (), "psid 0x20 in two octets (02 00 20, not the fewest)", signed(me, tbs_data(pdu, header(b"\x02\x00\x20", t))), BAD_INPUT)
    yield one("SEC-002", ("RCV-003", "PKI-005"), "a 4-octet psid (04 40 40 40 40): readable, but not the protocol's PSID", signed(me, tbs_data(pdu, header(b"\x04\x40\x40\x40\x40", t))), OTHER_PSID)
    yield one("SEC-002", ("PKI-005",), "a 5-octet psid (05 01 00 00 00 00), longer than 4 octets", signed(me, tbs_data(pdu, header(b"\x05\x01\x00\x00\x00\x00", t))), BAD_INPUT)
    # -- generationLocation: each bound of latitude and longitude, and one past [SEC-002]
    lat0, lon0 = 473977000, 85456000
    for lat, lon, expect in (
        (900_000_001, lon0, ACCEPT), (900_000_002, lon0, BAD_INPUT), (-900_000_000, lon0, ACCEPT), (-900_000_001, lon0, BAD_INPUT),
        (lat0, 1_800_000_001, ACCEPT), (lat0, 1_800_000_002, BAD_INPUT), (lat0, -1_799_999_999, ACCEPT), (lat0, -1_800_000_000, BAD_INPUT),
    ):
        what = f"latitude {lat}" if lon == lon0 else f"longitude {lon}"
        yield one("SEC-005", ("SEC-002",), f"a generationLocation with {what}", signed(me, tbs_data(pdu, header(psid, t, loc=location(lat, lon)))), expect)
    # -- the HeaderInfo components a receiver reads and ignores [SEC-006]
    crl = b"\x00" + b"\x00\x00\x00" + b"\x00\x01"  # MissingCrlIdentifier: preamble, cracaId, crlSeries
    yield one("SEC-006", (), "a headerInfo with a canonical missingCrlIdentifier", signed(me, tbs_data(pdu, header(psid, t, crl=crl))), ACCEPT)
    yield one("SEC-006", ("SEC-001",), "a missingCrlIdentifier with preamble padding bit 01 set", signed(me, tbs_data(pdu, header(psid, t, crl=b"\x01" + crl[1:]))), BAD_INPUT)
    yield one("SEC-006", (), "a missingCrlIdentifier with its extension bit set", signed(me, tbs_data(pdu, header(psid, t, crl=b"\x80" + crl[1:] + b"\x00"))), BAD_INPUT)
    yield one("SEC-006", (), "a headerInfo with p2pcdLearningRequest and missingCrlIdentifier", signed(me, tbs_data(pdu, header(psid, t, p2pcd=b"\x01\x02\x03", crl=crl))), ACCEPT)
    x = bytes(range(1, 33))
    for tag, point, name in ((0x80, x, "x-only"), (0x81, b"", "fill"), (0x82, x, "compressed-y-0"), (0x83, x, "compressed-y-1"), (0x84, x + x, "uncompressedP256")):
        key = b"\x80\x00\x80" + bytes([tag]) + point  # public: aes128Ccm, eciesNistP256
        yield one("SEC-006", (), f"a headerInfo encryptionKey (public, eciesNistP256, {name} point)", signed(me, tbs_data(pdu, header(psid, t, key=key))), ACCEPT)
    yield one("SEC-006", (), "a headerInfo encryptionKey (public, eciesBrainpoolP256r1)", signed(me, tbs_data(pdu, header(psid, t, key=b"\x80\x00\x81\x82" + x))), ACCEPT)
    yield one("SEC-006", (), "a headerInfo encryptionKey (symmetric, aes128Ccm)", signed(me, tbs_data(pdu, header(psid, t, key=b"\x81\x80" + bytes(16)))), ACCEPT)
    yield one("SEC-006", (), "a headerInfo encryptionKey whose SymmAlgorithm is 1 (an extension value)", signed(me, tbs_data(pdu, header(psid, t, key=b"\x80\x01\x80\x82" + x))), BAD_INPUT)
    yield one("SEC-006", (), "a headerInfo encryptionKey whose BasePublicEncryptionKey is an extension alternative (82)", signed(me, tbs_data(pdu, header(psid, t, key=b"\x80\x00\x82\x82" + x))), BAD_INPUT)
    yield one("SEC-006", ("SEC-002",), "a headerInfo encryptionKey whose EccP256CurvePoint tag is 85", signed(me, tbs_data(pdu, header(psid, t, key=b"\x80\x00\x80\x85" + x))), BAD_INPUT)
    yield one("SEC-006", (), "a headerInfo encryptionKey whose SymmetricEncryptionKey is an extension alternative (81)", signed(me, tbs_data(pdu, header(psid, t, key=b"\x81\x81" + bytes(16)))), BAD_INPUT)
    yield one("SEC-006", ("SEC-002",), "a headerInfo encryptionKey of EncryptionKey tag 82 (no alternative)", signed(me, tbs_data(pdu, header(psid, t, key=b"\x82\x80" + bytes(16)))), BAD_INPUT)
    # -- the signer [SEC-004], [SEC-021]
    yield one("SEC-004", (), "a SignerIdentifier of tag 83 (an extension alternative)", signed(me, good_tbs, signer=b"\x83"), UNSUPPORTED)
    yield one("SEC-021", ("SEC-001",), "a certificate signer whose quantity has a length octet of 0 (81 00)", signed(me, good_tbs, signer=b"\x81\x00" + ticket.coer, signer_input=ticket.coer), BAD_INPUT)
    yield one("SEC-021", (), "a certificate signer listing no certificate (81 01 00)", signed(me, good_tbs, signer=b"\x81\x01\x00"), BAD_INPUT)
    yield one("SEC-021", ("SEC-001",), "a certificate signer whose quantity is four octets long (81 04 01 00 00 00)", signed(me, good_tbs, signer=b"\x81\x04\x01\x00\x00\x00" + ticket.coer, signer_input=ticket.coer), BAD_INPUT)
    root = env.main.root.certificate.coer
    chain5 = [ticket.coer, aa.certificate.coer, root, ticket.coer, aa.certificate.coer]
    yield one("SEC-021", ("PKI-025",), "a certificate signer listing five certificates (more than four)", signed(me, good_tbs, signer=b"\x81\x01\x05" + b"".join(chain5), signer_input=ticket.coer), "REJECT CHAIN_WAS_TOO_LONG")
    yield one("SEC-021", ("PKI-025",), "a certificate signer whose 3-octet quantity is 65,536", signed(me, good_tbs, signer=b"\x81\x03\x01\x00\x00" + b"".join(chain5), signer_input=ticket.coer), "REJECT CHAIN_WAS_TOO_LONG")
    yield one("SEC-021", ("PKI-020",), "a certificate signer listing four certificates (the ticket, its CA, the root twice): no more than four", signed(me, good_tbs, signer=b"\x81\x01\x04" + b"".join(chain5[:3] + [root]), signer_input=ticket.coer), ACCEPT)
    yield one("SEC-021", ("PKI-020",), "a certificate signer listing the ticket, its CA and the root (three)", signed(me, good_tbs, signer=b"\x81\x01\x03" + b"".join(chain5[:3]), signer_input=ticket.coer), ACCEPT)
    yield one("SEC-021", ("PKI-020",), "a certificate signer listing the ticket and its CA (two)", signed(me, good_tbs, signer=b"\x81\x01\x02" + b"".join(chain5[:2]), signer_input=ticket.coer), ACCEPT)
    cert_frame = signed(me, good_tbs, signer=b"\x81\x01\x01" + ticket.coer, signer_input=ticket.coer)
    later = t + 100 * MS
    again = signed(me, tbs_data(codec.encode_pdu(env.beacon_value(OPERATOR, later, 2)), header(psid, later)), signer=b"\x81\x01\x01" + ticket.coer, signer_input=ticket.coer)
    yield case(
        "SEC-021",
        ("SEC-008", "SEC-030"),
        "two certificate-signed beacons carrying the same ticket: both ACCEPT (the second's ticket is recognised, not read again)",
        [rx(cert_frame, t, "certificate-signed beacon seq 1", expect=ACCEPT), rx(again, later, "certificate-signed beacon seq 2, the same ticket", expect=ACCEPT), query("neighbors", later, expect="neighbors: 1002 seq 2 limited")],
    )
    # a ticket learnt from a frame that carries it with its CA verifies later
    # digest-signed frames: it is remembered under its own HashedId8 [SEC-031]
    p2 = env.credentials[PEER2]
    p2_tbs = tbs_data(codec.encode_pdu(env.beacon_value(PEER2, t, 1)), header(psid, t))
    p2_later = tbs_data(codec.encode_pdu(env.beacon_value(PEER2, t + 100 * MS, 2)), header(psid, t + 100 * MS))
    yield case(
        "SEC-021",
        ("SEC-031", "PKI-020"),
        "1004's ticket, carried with its CA (two certificates), is learnt under its own HashedId8: a later digest-signed beacon of 1004 is ACCEPTed",
        [
            rx(signed(p2, p2_tbs, signer=b"\x81\x01\x02" + p2.certificate.coer + aa.certificate.coer), t, "beacon of 1004 carrying its ticket and its CA", expect=ACCEPT),
            rx(signed(p2, p2_later), t + 100 * MS, "digest-signed beacon of 1004", expect=ACCEPT),
        ],
    )
    # a ticket read once is recognised by its exact octets: a later frame whose
    # ticket is followed by one octet too many, or whose signature is one
    # octet short, is refused as that frame, not taken for the memorised one
    t2, t3 = t + 100 * MS, t + 200 * MS
    b2 = tbs_data(codec.encode_pdu(env.beacon_value(OPERATOR, t2, 2)), header(psid, t2))
    b3 = tbs_data(codec.encode_pdu(env.beacon_value(OPERATOR, t3, 3)), header(psid, t3))
    extra = signed(me, b2, signer=b"\x81\x01\x01" + ticket.coer + b"\x80", signer_input=ticket.coer)
    short = signed(me, b3, signer=b"\x81\x01\x01" + ticket.coer, signer_input=ticket.coer)[:-1]
    yield case(
        "SEC-021",
        ("SEC-002", "SEC-008"),
        "after a certificate-signed beacon, the same ticket followed by one octet too many, then by a signature one octet short: REJECT INVALID_INPUT each",
        [
            rx(cert_frame, t, "certificate-signed beacon seq 1", expect=ACCEPT),
            rx(extra, t2, "beacon seq 2: the same ticket, one octet 80 after it, then the signature (67 octets)", expect=BAD_INPUT),
            rx(short, t3, "beacon seq 3: the same ticket, then a signature of 65 octets", expect=BAD_INPUT),
        ],
    )
    # -- the signature [SEC-004], [SEC-012]
    r, s = sign_1609(me.private_key, good_tbs, ticket.coer)
    yield one("SEC-004", (), "a signature of tag 81 (ecdsaBrainpoolP256r1Signature)", signed(me, good_tbs, signature=b"\x81\x80" + r + s), UNSUPPORTED)
    yield one("SEC-012", (), "an rSig of tag 81 (fill) before r and s", signed(me, good_tbs, signature=b"\x80\x81" + r + s), BAD_INPUT)
    yield one("SEC-012", (), "an rSig of tag 83 (compressed-y-1) carrying r", signed(me, good_tbs, signature=b"\x80\x83" + r + s), BAD_INPUT)
    yield one("SEC-002", (), "a frame ending right after its tbsData, without a signer", b"\x03\x81\x00" + good_tbs, BAD_INPUT)
    yield one("SEC-001", ("SEC-002",), "a V2vPdu length as 83 01 00 80 (65,664 octets, more than the frame holds) before a 128-octet V2vPdu", signed(me, tbs_data(p128, std, length=b"\x83\x01\x00\x80")), BAD_INPUT)
    yield one("SEC-002", (), "a frame ending after the signer, without a signature", signed(me, good_tbs, signature=b""), BAD_INPUT)
    yield one("SEC-002", (), "a frame ending after the signature's first octet (80)", signed(me, good_tbs, signature=b"\x80"), BAD_INPUT)

    # == certificates ========================================================================
    tt = ticket.tbs_octets

    def carried(certs: list[bytes], *, key: Credential = me, beacon: bytes | None = None) -> bytes:
        """A certificate-signed beacon of 1002 (``beacon``, tbsData: seq 1 at T0
        by default) carrying ``certs`` (the first is the signer's), signed with
        ``key`` over the first as sent."""
        return signed(key, good_tbs if beacon is None else beacon, signer=b"\x81\x01" + bytes([len(certs)]) + b"".join(certs), signer_input=certs[0])

    def beacon_tbs(i: int) -> tuple[bytes, int]:
        """(tbsData of 1002's beacon seq i + 1 at T0 + i * 10 ms, that time)."""
        ti = t + i * 10 * MS
        return tbs_data(codec.encode_pdu(env.beacon_value(OPERATOR, ti, i + 1)), header(psid, ti)), ti

    def bound(rule: str, rules: tuple[str, ...], description: str, items: list[tuple[str, bytes, str]]) -> Case:
        """One bound tested on its sides: each item (what, a ticket's toBeSigned
        octets re-signed by the main CA, expected answer) is one carried-ticket
        beacon, a later sequence number and 10 ms later each."""
        steps = []
        for i, (what, tbs, expect) in enumerate(items):
            bt, ti = beacon_tbs(i)
            steps.append(rx(carried([reissue(tbs, aa)], beacon=bt), ti, f"beacon seq {i + 1}, its carried ticket {what}", expect=expect))
        return case(rule, rules, description, steps)

    def ticket_tbs(**changes: Any) -> dict[str, Any]:
        value = copy.deepcopy(ticket.value["toBeSigned"])
        for k, v in changes.items():
            if v is None:
                value.pop(k, None)
            else:
                value[k] = v
        return value

    def enc_tbs(value: dict[str, Any]) -> bytes:
        return _oer.encode("ToBeSignedCertificate", value)

    def main_ticket(tbs: bytes, **kw: Any) -> bytes:
        return carried([reissue(tbs, aa, **kw)])

    _, oaa = open_pki()
    oenv = open_environment(env)

    def open_ticket(tbs: bytes) -> bytes:
        return carried([reissue(tbs, oaa), oaa.certificate.coer])

    def open_one(rule: str, rules: tuple[str, ...], description: str, tbs: bytes, expect: str) -> Case:
        return one(rule, rules, description + " (open PKI)", open_ticket(tbs), expect, environment=oenv)

    # -- the fixed head: version, type, issuer [PKI-001]
    c = ticket.coer
    yield case(
        "PKI-001",
        (),
        "a carried ticket of version 2, then one of version 4 (the profile's is 3): REJECT INVALID_CERTIFICATE each",
        [rx(carried([c[:1] + bytes([v]) + c[2:]]), t, f"certificate-signed beacon, its ticket of version {v}", expect=BAD_CERT) for v in (2, 4)],
    )
    yield one("PKI-001", (), "a carried ticket of type implicit (01)", carried([c[:2] + b"\x01" + c[3:]]), BAD_CERT)
    yield one("PKI-001", (), "a carried ticket whose preamble says no signature (00)", carried([b"\x00" + c[1:]]), BAD_CERT)
    yield one("SEC-001", ("PKI-001",), "a carried ticket whose issuer is an alternative the profile excludes (82)", carried([c[:3] + b"\x82" + c[4:]]), BAD_CERT)
    rc = env.main.root.certificate.coer
    yield one("PKI-001", ("SEC-021",), "a carried root whose self issuer names sha384 (81 01)", carried([c, aa.certificate.coer, rc[:4] + b"\x01" + rc[5:]]), BAD_CERT)
    yield one("PKI-001", (), "a carried ticket whose signature is ecdsaBrainpoolP256r1Signature (81)", carried([c[:-66] + b"\x81" + c[-65:]]), BAD_CERT)
    yield one("PKI-004", (), "a carried ticket whose rSig is compressed-y-0 (82)", carried([c[:-65] + b"\x82" + c[-64:]]), BAD_CERT)
    # -- toBeSigned's preamble [PKI-001]
    yield bound(
        "PKI-001",
        (),
        "a carried ticket whose toBeSigned has its extension bit set, then one that says a region is present (the profile has neither): REJECT INVALID_CERTIFICATE each",
        [("with toBeSigned's extension bit set", bytes([tt[0] | 0x80]) + tt[1:], BAD_CERT), ("with toBeSigned's region bit set", bytes([tt[0] | 0x40]) + tt[1:], BAD_CERT)],
    )
    # optional components the profile allows: assuranceLevel, certRequestPermissions, canRequestRollover, encryptionKey
    yield one("PKI-001", (), "a carried ticket with assuranceLevel", main_ticket(enc_tbs(ticket_tbs(assuranceLevel=b"\x20"))), ACCEPT)
    yield one("PKI-001", (), "a carried ticket with canRequestRollover", main_ticket(enc_tbs(ticket_tbs(canRequestRollover=None) | {"canRequestRollover": None})), ACCEPT)
    for tag, name, point in ((0x80, "eciesNistP256", ("compressed-y-1", x)), (0x81, "eciesBrainpoolP256r1", ("x-only", x))):
        ek = {"supportedSymmAlg": "aes128Ccm", "publicKey": (name, point)}
        yield one("PKI-001", (), f"a carried ticket with an encryptionKey ({name})", main_ticket(enc_tbs(ticket_tbs() | {"encryptionKey": ek})), ACCEPT)
    # certRequestPermissions: a PsidGroupPermissions list the reader reads like certIssuePermissions
    req = [{"subjectPermissions": ("explicit", [{"psid": 0x20}])}]
    yield one("PKI-001", (), "a carried ticket with certRequestPermissions", main_ticket(enc_tbs(ticket_tbs() | {"certRequestPermissions": req})), ACCEPT)
    # -- the validityPeriod's Duration alternative [PKI-001], [TIM-004]
    yield one("SEC-001", ("PKI-001",), "a carried ticket whose Duration alternative is 87 (none)", main_ticket(_with_duration_tag(tt, 0x87)), BAD_CERT)
    yield one("SEC-001", ("PKI-001",), "a carried ticket whose Duration alternative is 7f (none)", main_ticket(_with_duration_tag(tt, 0x7F)), BAD_CERT)
    # the Time32 validity window, at the frame's second: each unit's length exactly
    at = t // 1_000_000
    for unit, seconds, count in (("seconds", 1, 5000), ("minutes", 60, 600), ("hours", 3600, 100), ("sixtyHours", 216_000, 3)):
        for last, expect in ((at, ACCEPT), (at - 1, EXPIRED)):
            start = last - count * seconds
            value = ticket_tbs(validityPeriod={"start": start, "duration": (unit, count)})
            edge = "ends at the frame's second" if last == at else "ends one second before the frame's"
            yield one("TIM-004", ("PKI-024", "PKI-001"), f"a carried ticket valid for {count} {unit} from Time32 {start}: it {edge}", main_ticket(enc_tbs(value)), expect)
    # a year is 31556952 s: a ticket of one year from its CA's start, and a
    # frame generated at its last second, or one second later
    aa_start = aa.certificate.validity[0]
    value = ticket_tbs(validityPeriod={"start": aa_start, "duration": ("years", 1)})
    year_ticket = reissue(enc_tbs(value), aa)
    for after, expect in ((0, ACCEPT), (1, EXPIRED)):
        tl = (aa_start + 31_556_952 + after) * 1_000_000
        late_tbs = tbs_data(codec.encode_pdu(env.beacon_value(OPERATOR, tl, 1)), header(psid, tl))
        frame = signed(me, late_tbs, signer=b"\x81\x01\x01" + year_ticket, signer_input=year_ticket)
        edge = "at the ticket's last second (start + 31556952 s)" if after == 0 else "one second after the ticket's last (start + 31556953 s)"
        yield case("TIM-004", ("PKI-024", "PKI-001"), f"a beacon generated {edge}, carrying a ticket valid for 1 years: {expect}", [rx(frame, tl, f"certificate-signed beacon generated {edge}", expect=expect)])
    for unit, count, span in (("milliseconds", 65535, 65), ("microseconds", 65535, 0)):
        for start, expect in ((at - span, ACCEPT), (at - span - 1, EXPIRED)):
            value = ticket_tbs(validityPeriod={"start": start, "duration": (unit, count)})
            edge = "ends at the frame's second" if expect == ACCEPT else "ends one second before the frame's"
            yield one("TIM-004", ("PKI-024", "PKI-001"), f"a carried ticket valid for {count} {unit} ({span} whole seconds) from Time32 {start}: it {edge}", main_ticket(enc_tbs(value)), expect)
    # -- the CertificateId alternatives [PKI-001], [PKI-003]
    yield one("PKI-003", ("TRU-006",), "a carried ticket whose id is a name, not the station's binaryId", main_ticket(enc_tbs(ticket_tbs(id=("name", "aircraft 1002")))), MISMATCH)
    yield one("PKI-003", ("TRU-006",), "a carried ticket whose id is none", main_ticket(enc_tbs(ticket_tbs(id=("none", None)))), MISMATCH)
    link = {"iCert": 7, "linkage-value": bytes(9)}
    yield one("PKI-003", ("TRU-006",), "a carried ticket whose id is linkageData", main_ticket(enc_tbs(ticket_tbs(id=("linkageData", link)))), MISMATCH)
    yield one("PKI-003", ("TRU-006",), "a carried ticket whose id is linkageData with a group-linkage-value", main_ticket(enc_tbs(ticket_tbs(id=("linkageData", {**link, "group-linkage-value": {"jValue": bytes(4), "value": bytes(9)}})))), MISMATCH)
    head_at = 1  # toBeSigned preamble, then the id
    assert tt[head_at] == 0x82 and tt[head_at + 1] == 4
    yield one("PKI-003", (), "a carried ticket whose binaryId is 3 octets", main_ticket(tt[:head_at] + b"\x82\x03" + tt[head_at + 3 : head_at + 6] + tt[head_at + 6 :]), BAD_CERT)
    yield one("SEC-001", ("PKI-001",), "a carried ticket whose CertificateId tag is 84 (none)", main_ticket(tt[:head_at] + b"\x84" + tt[head_at + 6 :]), BAD_CERT)
    lv = enc_tbs(ticket_tbs(id=("linkageData", link)))
    assert lv[head_at] == 0x80 and lv[head_at + 1] == 0x00
    yield one("PKI-004", (), "a carried ticket whose LinkageData preamble has padding bit 40 set", main_ticket(lv[: head_at + 1] + b"\x40" + lv[head_at + 2 :]), BAD_CERT)
    named = enc_tbs(ticket_tbs(id=("name", "x")))
    assert named[head_at : head_at + 3] == b"\x81\x01x"
    yield one("PKI-001", (), "a carried ticket whose name is not UTF-8 (ff)", main_ticket(named[: head_at + 2] + b"\xff" + named[head_at + 3 :]), BAD_CERT)
    # -- lengths around 128 and 256, in a certificate: the id's name [PKI-001], [PKI-004]
    for n, form, expect in ((127, None, MISMATCH), (127, b"\x81\x7f", BAD_CERT), (128, None, MISMATCH), (255, None, MISMATCH), (256, None, BAD_CERT)):
        body = enc_tbs(ticket_tbs(id=("name", "n" * min(n, 255))))
        if n == 256:  # one more octet than Hostname allows, length 82 01 00
            body = body[:head_at] + b"\x81\x82\x01\x00" + b"n" * 256 + body[head_at + 3 + 255 :]
        elif form is not None:
            body = body[:head_at] + b"\x81" + form + body[head_at + 2 :]
        how = (form or oer_length(n)).hex()
        yield one("PKI-004" if form else "PKI-003", ("TRU-006",) if expect == MISMATCH else ("PKI-001",), f"a carried ticket whose id is a name of {n} octets, its length as {how}", main_ticket(body), expect)

    # -- appPermissions: PsidSsp preamble, PSID lengths, SSP alternatives and sizes [PKI-001], [PKI-004], [PKI-005]
    ap = 1 + 6 + 3 + 2 + 4 + 3  # the appPermissions quantity: preamble, id, cracaId, crlSeries, validityPeriod
    assert tt[ap : ap + 2] == b"\x01\x01" and tt[ap + 2] == 0x80
    entry_end = ap + 3 + len(psid) + 5  # PsidSsp: 80 <psid> 81 03 02 01 ff
    yield one("PKI-004", (), "a carried ticket whose PsidSsp preamble has padding bit 40 set", main_ticket(tt[: ap + 2] + b"\xc0" + tt[ap + 3 :]), BAD_CERT)
    yield one("PKI-004", ("PKI-001",), "a carried ticket whose PSID has a length octet of 0", main_ticket(tt[: ap + 3] + b"\x00" + tt[ap + 3 + len(psid) :]), BAD_CERT)
    yield one("PKI-005", ("PKI-001",), "a carried ticket whose PSID is 5 octets long", main_ticket(tt[: ap + 3] + b"\x05\x01\x00\x00\x40\x40" + tt[ap + 3 + len(psid) :]), BAD_CERT)
    yield one("SEC-032", ("PKI-001", "TRU-004"), "a carried ticket whose appPermissions list is empty (01 00): it grants no PSID", main_ticket(tt[:ap] + b"\x01\x00" + tt[entry_end:]), OTHER_PSID)
    yield one("PKI-004", (), "a carried ticket whose SSP alternative is 82 (none)", main_ticket(tt[: ap + 3 + len(psid)] + b"\x82" + tt[ap + 4 + len(psid) :]), BAD_CERT)
    ssp_at = ap + 3 + len(psid)
    assert tt[ssp_at : ssp_at + 5] == b"\x81\x03\x02\x01\xf9"[:2] + tt[ssp_at + 2 : ssp_at + 5]
    yield one("PKI-004", (), "a carried ticket whose bitmapSsp open type is one octet longer than its value", main_ticket(tt[:ssp_at] + b"\x81\x04\x02" + tt[ssp_at + 3 : ssp_at + 5] + b"\x00" + tt[ssp_at + 5 :]), BAD_CERT)
    opaque = tt[:ssp_at] + b"\x80\x02" + tt[ssp_at + 3 : ssp_at + 5] + tt[ssp_at + 5 :]  # the same two octets, opaque
    yield one("PKI-010", ("PKI-022",), "a carried ticket whose SSP is opaque (the octets of a bitmapSsp that its CA's bitmap range allows)", main_ticket(opaque), "REJECT INCONSISTENT_CHAIN_PERMISSIONS")
    yield open_one("PKI-010", ("PKI-001",), "a carried ticket whose SSP is opaque, under a CA that allows any SSP: beacons need no SSP bit", opaque, ACCEPT)
    for n, expect in ((0, ACCEPT), (31, ACCEPT), (32, BAD_CERT)):
        body = tt[:ssp_at] + b"\x81" + oer_length(n + 1) + bytes([n]) + b"\x01" * n + tt[ssp_at + 5 :]
        yield open_one("PKI-012", ("PKI-001",), f"a carried ticket whose bitmapSsp is {n} octets (BitmapSsp is 0..31)", body, expect)
    four = enc_tbs(ticket_tbs(appPermissions=[{"psid": env.main.psid}, {"psid": 0x40000001}]))
    yield open_one("PKI-005", ("PKI-001",), "a carried ticket that grants a 4-octet PSID (40000001) besides the protocol's", four, ACCEPT)

    # -- the element budget: 16 in a frame, shared; 32 in a certificate [PKI-005], [SEC-021]
    def perms(n: int) -> list[dict[str, Any]]:
        return [{"psid": env.main.psid}] + [{"psid": 0x100 + i} for i in range(n - 1)]

    oknown = {**oenv, "certificates": [*env.configure({})["certificates"], b64encode(oaa.certificate.coer)]}
    for n, expect in ((16, ACCEPT), (17, BAD_CERT)):
        body = reissue(enc_tbs(ticket_tbs(appPermissions=perms(n))), oaa)
        yield one("PKI-005", ("SEC-021",), f"a carried ticket with {n} appPermissions entries, alone in its frame (open PKI, its CA known)", carried([body]), expect, environment=oknown)
    for n, expect in ((15, ACCEPT), (16, BAD_CERT)):
        body = reissue(enc_tbs(ticket_tbs(appPermissions=perms(n))), oaa)
        yield one("PKI-005", ("SEC-021",), f"a carried ticket with {n} appPermissions entries and its CA (one more element) in one frame: {n + 1} elements", carried([body, oaa.certificate.coer]), expect, environment=oenv)
    big = reissue(enc_tbs(ticket_tbs(appPermissions=perms(32))), oaa)
    big_env = {**oenv, "certificates": [*env.configure({})["certificates"], b64encode(oaa.certificate.coer), b64encode(big)]}
    yield case(
        "PKI-005",
        ("SEC-031",),
        "a configured ticket with 32 appPermissions entries (the most a certificate may hold) verifies a digest-signed beacon: ACCEPT OK",
        [rx(signed(me, good_tbs, signer=b"\x80" + hashed_id8(big), signer_input=big), t, "digest-signed beacon naming the 32-entry ticket", expect=ACCEPT)],
        environment=big_env,
    )

    # -- PsidGroupPermissions (a ticket's certRequestPermissions, read as certIssuePermissions are) [PKI-004]
    def requests(**group: Any) -> bytes:
        return enc_tbs(ticket_tbs() | {"certRequestPermissions": [{"subjectPermissions": ("explicit", [{"psid": 0x20}]), **group}]})

    plain = requests()
    gp = plain.index(b"\x01\x01\x00\x80\x01\x01\x00\x01\x20", ap)  # quantity, group preamble, explicit, quantity, range preamble, psid
    yield one("PKI-004", (), "certRequestPermissions whose PsidGroupPermissions preamble has padding bit 10 set", main_ticket(plain[: gp + 2] + b"\x10" + plain[gp + 3 :]), BAD_CERT)
    yield one("SEC-001", ("PKI-001",), "certRequestPermissions whose SubjectPermissions alternative is 82 (an extension)", main_ticket(plain[: gp + 3] + b"\x82" + plain[gp + 4 :]), BAD_CERT)
    yield one("PKI-001", (), "certRequestPermissions for all PSIDs (SubjectPermissions all)", main_ticket(enc_tbs(ticket_tbs() | {"certRequestPermissions": [{"subjectPermissions": ("all", None)}]})), ACCEPT)
    yield one("PKI-004", (), "certRequestPermissions whose PsidSspRange preamble has padding bit 40 set", main_ticket(plain[: gp + 6] + b"\x40" + plain[gp + 7 :]), BAD_CERT)
    yield one("PKI-004", (), "certRequestPermissions whose range PSID is not in the fewest octets (02 00 20)", main_ticket(plain[: gp + 7] + b"\x02\x00\x20" + plain[gp + 9 :]), BAD_CERT)
    yield one("PKI-005", ("PKI-001",), "certRequestPermissions whose range PSID is 5 octets long", main_ticket(plain[: gp + 7] + b"\x05\x01\x00\x00\x00\x20" + plain[gp + 9 :]), BAD_CERT)
    yield one("PKI-004", ("PKI-001",), "certRequestPermissions whose range PSID has a length octet of 0", main_ticket(plain[: gp + 7] + b"\x00" + plain[gp + 9 :]), BAD_CERT)
    yield one("PKI-005", ("PKI-001",), "certRequestPermissions whose range PSID is 4 octets (40000001)", main_ticket(plain[: gp + 7] + b"\x04\x40\x00\x00\x01" + plain[gp + 9 :]), ACCEPT)
    # minChainLength and chainLengthRange: unconstrained INTEGERs, fewest two's complement octets, at most 4
    after = gp + 9  # the group's DEFAULT components follow the subjectPermissions
    for bit, name, octets, expect in (
        (0x80, "minChainLength", b"\x01\x02", ACCEPT),
        (0x80, "minChainLength", b"\x02\x00\x80", ACCEPT),
        (0x80, "minChainLength", b"\x02\x00\x7f", BAD_CERT),
        (0x80, "minChainLength", b"\x01\x80", ACCEPT),
        (0x80, "minChainLength", b"\x02\xff\x80", BAD_CERT),
        (0x80, "minChainLength", b"\x02\xff\x7f", ACCEPT),
        (0x80, "minChainLength", b"\x04\x01\x00\x00\x00", ACCEPT),
        (0x80, "minChainLength", b"\x05\x01\x00\x00\x00\x00", BAD_CERT),
        (0x80, "minChainLength", b"\x00", BAD_CERT),
        (0x40, "chainLengthRange", b"\x01\x00", BAD_CERT),
        (0x40, "chainLengthRange", b"\x01\xff", ACCEPT),
    ):
        body = plain[: gp + 2] + bytes([bit]) + plain[gp + 3 : after] + octets + plain[after:]
        value = int.from_bytes(octets[1:], "big", signed=True) if octets[1:] else None
        what = f"{name} {octets.hex()}" + (f" ({value})" if value is not None else "")
        rule = "PKI-004" if expect == BAD_CERT and len(octets) <= 4 else "PKI-005"
        yield one(rule, ("PKI-001",), f"certRequestPermissions with {what}", main_ticket(body), expect)
    def with_ee(ee: bytes) -> bytes:
        return plain[: gp + 2] + b"\x20" + plain[gp + 3 : after] + ee + plain[after:]

    yield one("PKI-004", (), "certRequestPermissions with eeType 80 (its DEFAULT {app}, sent)", main_ticket(with_ee(b"\x80")), BAD_CERT)
    yield bound(
        "PKI-001",
        ("PKI-022",),
        "certRequestPermissions' eeType holds app and enrol only: a0 and 81 (other bits) REJECT INVALID_CERTIFICATE, c0 and 40 ACCEPT OK",
        [(f"with eeType {ee.hex()}", with_ee(ee), expect) for ee, expect in ((b"\xa0", BAD_CERT), (b"\x81", BAD_CERT), (b"\xc0", ACCEPT), (b"\x40", ACCEPT))],
    )
    # SspRange alternatives: opaque (a list), all, bitmapSspRange (an extension: an open type)
    rng_at = gp + 6
    assert plain[rng_at : rng_at + 3] == b"\x00\x01\x20"

    def ranged(rng: bytes) -> bytes:
        return plain[:rng_at] + b"\x80\x01\x20" + rng + plain[rng_at + 3 :]

    yield one("PKI-001", (), "certRequestPermissions with an opaque SspRange of two entries, the first empty", main_ticket(ranged(b"\x80\x01\x02\x00\x02\x02\x03")), ACCEPT)
    yield one("PKI-001", (), "certRequestPermissions with SspRange all", main_ticket(ranged(b"\x81")), ACCEPT)
    yield one("SEC-001", ("PKI-001",), "certRequestPermissions with an SspRange of tag 83 (none)", main_ticket(ranged(b"\x83")), BAD_CERT)
    def bitmap_range(nv: int, nm: int) -> bytes:
        inner = oer_length(nv) + b"\x01" * nv + oer_length(nm) + b"\xff" * nm
        return ranged(b"\x82" + oer_length(len(inner)) + inner)

    for field, sizes in (("sspValue", ((0, 1), (33, 1), (1, 1), (32, 1))), ("sspBitmask", ((1, 0), (1, 33), (1, 32)))):
        items = [(f"with a bitmapSspRange of a {nv}-octet sspValue and a {nm}-octet sspBitmask", bitmap_range(nv, nm), ACCEPT if 1 <= nv <= 32 and 1 <= nm <= 32 else BAD_CERT) for nv, nm in sizes]
        yield bound("PKI-001", (), f"certRequestPermissions' bitmapSspRange {field} is 1..32 octets: 0 and 33 REJECT INVALID_CERTIFICATE, 1 and 32 ACCEPT OK", items)
    inner = b"\x01\x01\x01\xff"
    yield one("PKI-004", (), "certRequestPermissions with a bitmapSspRange whose open type is one octet longer than its value", main_ticket(ranged(b"\x82" + oer_length(len(inner) + 1) + inner + b"\x00")), BAD_CERT)
    # neither appPermissions nor certIssuePermissions: certRequestPermissions alone
    only_req = enc_tbs(ticket_tbs(appPermissions=None) | {"certRequestPermissions": [{"subjectPermissions": ("all", None)}]})
    yield one("PKI-001", (), "a carried ticket with certRequestPermissions but neither appPermissions nor certIssuePermissions", main_ticket(only_req), BAD_CERT)

    # -- a subordinate CA's issuing permissions within its root's [PKI-022]:
    # the bitmap root fixes the version octet to 1 (value 01 00, mask ff 00);
    # each authorization CA below it is re-issued with one range, and issues
    # 1002's ticket (SSP 01 ff) again; the frame carries both
    broot = bitmap_root(env.main.psid)
    benv = open_environment(env, broot)
    aa_key = aa.private_key
    for what, subject, expect in (
        ("the root's own range (01 00 / ff 00)", ("explicit", [{"psid": env.main.psid, "sspRange": ("bitmapSspRange", {"sspValue": b"\x01\x00", "sspBitmask": b"\xff\x00"})}]), ACCEPT),
        ("a range that also fixes the first function bit (81 00 / ff 80)", ("explicit", [{"psid": env.main.psid, "sspRange": ("bitmapSspRange", {"sspValue": b"\x01\x80", "sspBitmask": b"\xff\x80"})}]), ACCEPT),
        ("a range that frees the version octet's lowest bit (01 00 / fe 00)", ("explicit", [{"psid": env.main.psid, "sspRange": ("bitmapSspRange", {"sspValue": b"\x01\x00", "sspBitmask": b"\xfe\x00"})}]), "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("a range that frees the version octet (01 00 / 7f 00)", ("explicit", [{"psid": env.main.psid, "sspRange": ("bitmapSspRange", {"sspValue": b"\x01\x00", "sspBitmask": b"\x7f\x00"})}]), "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("a range that fixes the version octet to 2 (02 00 / ff 00)", ("explicit", [{"psid": env.main.psid, "sspRange": ("bitmapSspRange", {"sspValue": b"\x02\x00", "sspBitmask": b"\xff\x00"})}]), "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),

        ("an opaque range (01 ff)", ("explicit", [{"psid": env.main.psid, "sspRange": ("opaque", [b"\x01\xff"])}]), "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("any SSP for the PSID (no sspRange)", ("explicit", [{"psid": env.main.psid}]), "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("every PSID (SubjectPermissions all)", ("all", None), "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("sspRange all for the PSID", ("explicit", [{"psid": env.main.psid, "sspRange": ("all", None)}]), "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("another PSID besides (0x20)", ("explicit", [{"psid": 0x20}, {"psid": env.main.psid, "sspRange": ("bitmapSspRange", {"sspValue": b"\x01\x00", "sspBitmask": b"\xff\x00"})}]), "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
    ):
        sub_value = copy.deepcopy(aa.certificate.value["toBeSigned"])
        sub_value["certIssuePermissions"] = [{"subjectPermissions": subject}]
        sub = reissue(enc_tbs(sub_value), broot)
        child = reissue(tt, aa, issuer_octets=sub)
        yield one("PKI-022", ("PKI-020",), f"a carried authorization CA under a root whose range is 01 00 / ff 00, with {what}, and its ticket (SSP 01 ff)", carried([child, sub]), expect, environment=benv)
    # a range of another length than the root's, with a ticket whose SSP has that length
    sub_value = copy.deepcopy(aa.certificate.value["toBeSigned"])
    sub_value["certIssuePermissions"] = [{"subjectPermissions": ("explicit", [{"psid": env.main.psid, "sspRange": ("bitmapSspRange", {"sspValue": b"\x01\x00\x00", "sspBitmask": b"\xff\x00\x00"})}])}]
    sub = reissue(enc_tbs(sub_value), broot)
    long_ssp = tt[:ssp_at] + b"\x81\x04\x03\x01\xff\x00" + tt[ssp_at + 5 :]
    yield one("PKI-022", ("PKI-020", "PKI-012"), "a carried authorization CA under a root whose range is 01 00 / ff 00, with a range of three octets (01 00 00 / ff 00 00), and its ticket (SSP 01 ff 00)", carried([reissue(long_ssp, aa, issuer_octets=sub), sub]), "REJECT INCONSISTENT_CHAIN_PERMISSIONS", environment=benv)
    # a ticket's SSP against its CA's bitmap range (01 00 / ff 00) [PKI-022], [PKI-012]
    for what, ssp_octets, expect in (
        ("01 f9 00 (three octets)", b"\x01\xf9\x00", "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("01 (one octet)", b"\x01", "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("00 ff (version 0)", b"\x00\xff", "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("01 00 (no function)", b"\x01\x00", ACCEPT),
    ):
        body = tt[:ssp_at] + b"\x81" + oer_length(len(ssp_octets) + 1) + bytes([len(ssp_octets)]) + ssp_octets + tt[ssp_at + 5 :]
        yield one("PKI-010", ("PKI-022", "PKI-012"), f"a carried ticket whose bitmapSsp is {what}, under its CA's range 01 00 / ff 00", main_ticket(body), expect)
    body = tt[:ssp_at] + b"\x81\x03\x02\x03\xff" + tt[ssp_at + 5 :]
    yield one("PKI-010", ("PKI-022", "PKI-012"), "a carried ticket whose bitmapSsp is 03 ff (version 3), under its CA's range 01 00 / ff 00", main_ticket(body), "REJECT INCONSISTENT_CHAIN_PERMISSIONS")
    no_ssp = tt[: ap + 2] + b"\x00" + tt[ap + 3 : ssp_at] + tt[ssp_at + 5 :]
    yield one("PKI-010", ("PKI-022",), "a carried ticket that grants the PSID with no SSP, under its CA's bitmap range", main_ticket(no_ssp), "REJECT INCONSISTENT_CHAIN_PERMISSIONS")

    # -- opaque ranges [PKI-010], [PKI-022]: a root that may issue the PSID with
    # the opaque SSPs (empty), 01 ff and 01 f9 only; an authorization CA below it with
    # one range, and 1002's ticket with one SSP; the frame carries both
    oroot2 = opaque_root(env.main.psid)
    openv = open_environment(env, oroot2)

    def opaque_sub(subject_range: tuple[str, Any]) -> bytes:
        value = copy.deepcopy(aa.certificate.value["toBeSigned"])
        value["certIssuePermissions"] = [{"subjectPermissions": ("explicit", [{"psid": env.main.psid, "sspRange": subject_range}])}]
        return reissue(enc_tbs(value), oroot2)

    same = ("opaque", list(_OPAQUE_RANGE))
    for what, rng, ticket_tbs_octets, ticket_what, expect in (
        ("the root's three opaque SSPs", same, opaque, "opaque SSP 01 ff", ACCEPT),
        ("the empty opaque SSP only", ("opaque", [b""]), no_ssp, "no SSP", ACCEPT),
        ("one of them (01 ff)", ("opaque", [b"\x01\xff"]), opaque, "opaque SSP 01 ff", ACCEPT),
        ("01 ff and 02 00 (one the root does not list)", ("opaque", [b"\x01\xff", b"\x02\x00"]), opaque, "opaque SSP 01 ff", "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("a bitmap range (01 00 / ff 00)", ("bitmapSspRange", {"sspValue": b"\x01\x00", "sspBitmask": b"\xff\x00"}), tt, "bitmapSsp 01 ff", "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("the root's three opaque SSPs", same, tt, "bitmapSsp 01 ff (the octets of a listed opaque SSP)", "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
        ("the root's three opaque SSPs", same, tt[:ssp_at] + b"\x80\x02\x01\x00" + tt[ssp_at + 5 :], "opaque SSP 01 00 (not listed)", "REJECT INCONSISTENT_CHAIN_PERMISSIONS"),
    ):
        sub = opaque_sub(rng)
        child = reissue(ticket_tbs_octets, aa, issuer_octets=sub)
        yield one("PKI-010", ("PKI-022", "PKI-020"), f"under a root listing opaque SSPs (empty), 01 ff and 01 f9, a carried authorization CA with {what}, and its ticket with {ticket_what}", carried([child, sub]), expect, environment=openv)

    # -- padding bit 01 of each preamble the cursor reads [PKI-004]
    yield bound(
        "SEC-001",
        ("PKI-004",),
        "padding bit 01 set in the preamble of a PsidSsp (81: ssp present too), a LinkageData, a PsidGroupPermissions and a PsidSspRange: REJECT INVALID_CERTIFICATE each",
        [
            ("whose PsidSsp preamble is 81", tt[: ap + 2] + b"\x81" + tt[ap + 3 :], BAD_CERT),
            ("whose LinkageData preamble is 01", lv[: head_at + 1] + b"\x01" + lv[head_at + 2 :], BAD_CERT),
            ("whose certRequestPermissions' PsidGroupPermissions preamble is 01", plain[: gp + 2] + b"\x01" + plain[gp + 3 :], BAD_CERT),
            ("whose certRequestPermissions' PsidSspRange preamble is 01", plain[: gp + 6] + b"\x01" + plain[gp + 7 :], BAD_CERT),
        ],
    )
    # -- what toBeSigned must and may hold [PKI-001]
    ek = {"supportedSymmAlg": "aes128Ccm", "publicKey": ("eciesNistP256", ("compressed-y-0", x))}
    yield one("PKI-001", (), "a carried ticket with an encryptionKey but neither appPermissions nor certIssuePermissions", main_ticket(enc_tbs(ticket_tbs(appPermissions=None) | {"encryptionKey": ek})), BAD_CERT)
    aa_enc = copy.deepcopy(aa.certificate.value["toBeSigned"]) | {"encryptionKey": ek}
    aa_with_key = reissue(enc_tbs(aa_enc), env.main.root)
    yield one("SEC-021", ("PKI-001", "PKI-022"), "a carried authorization CA with an encryptionKey (re-issued by the root), and its ticket", carried([reissue(tt, aa, issuer_octets=aa_with_key), aa_with_key]), ACCEPT)
    yield one("PKI-003", ("TRU-006",), "a carried ticket whose id is an empty name (Hostname of 0 octets)", main_ticket(enc_tbs(ticket_tbs(id=("name", "")))), MISMATCH)
    yield open_one("PKI-005", ("PKI-001",), "a carried ticket that grants PSID 0 (01 00, the fewest octets) besides the protocol's", enc_tbs(ticket_tbs(appPermissions=[{"psid": 0}, {"psid": env.main.psid}])), ACCEPT)
    yield one("PKI-001", (), "a carried ticket whose crlSeries is 1", main_ticket(enc_tbs(ticket_tbs(crlSeries=1))), ACCEPT)

    # -- a negative chainLengthRange is read as negative: an authorization CA
    # re-issued by the root with chainLengthRange -2 allows at most
    # 1 - 2 = -1 certificates below it, so its ticket is outside [PKI-022]
    aa_value = copy.deepcopy(aa.certificate.value["toBeSigned"])
    aa_value["certIssuePermissions"][0]["chainLengthRange"] = -2
    aa_neg = reissue(enc_tbs(aa_value), env.main.root)
    child = reissue(tt, aa, issuer_octets=aa_neg)
    yield one("PKI-022", ("PKI-004",), "a carried authorization CA whose chainLengthRange is -2 (01 fe), with its ticket", carried([child, aa_neg]), "REJECT INCONSISTENT_CHAIN_PERMISSIONS")

    # -- the ticket's encryptionKey and verifyKeyIndicator [PKI-001]
    def enc_key(octets: bytes) -> bytes:
        body = enc_tbs(ticket_tbs())
        vk = len(body) - 35
        return bytes([body[0] | 0x01]) + body[1:vk] + octets + body[vk:]

    yield bound(
        "PKI-001",
        (),
        "a carried ticket whose encryptionKey SymmAlgorithm is 1 (an extension value), then one whose BasePublicEncryptionKey alternative is 82 (an extension): REJECT INVALID_CERTIFICATE each",
        [("with SymmAlgorithm 1", enc_key(b"\x01\x80\x82" + x), BAD_CERT), ("with BasePublicEncryptionKey alternative 82", enc_key(b"\x00\x82\x82" + x), BAD_CERT)],
    )
    vk = len(tt) - 35
    assert tt[vk : vk + 3] == b"\x80\x80\x82"
    yield one("PKI-001", (), "a carried ticket whose verifyKeyIndicator is a reconstructionValue (81)", main_ticket(tt[:vk] + b"\x81" + tt[vk + 1 :]), BAD_CERT)
    yield one("PKI-001", (), "a carried ticket whose verificationKey is ecdsaBrainpoolP256r1 (81)", main_ticket(tt[: vk + 1] + b"\x81" + tt[vk + 2 :]), BAD_CERT)
    yield bound(
        "PKI-001",
        (),
        "a carried ticket whose verificationKey point is x-only (80), then one uncompressed (84, x then y): the key must be compressed, REJECT INVALID_CERTIFICATE each",
        [("with an x-only key", tt[: vk + 2] + b"\x80" + tt[vk + 3 :], BAD_CERT), ("with an uncompressed key", tt[: vk + 2] + b"\x84" + tt[vk + 3 :] + bytes(32), BAD_CERT)],
    )


def _with_duration_tag(tbs: bytes, tag: int) -> bytes:
    """``tbs`` (a ticket's toBeSigned, binaryId) with its Duration's CHOICE tag replaced."""
    at = 1 + 6 + 3 + 2 + 4  # preamble, id 82 04 <4>, cracaId, crlSeries, start
    if not 0x80 <= tbs[at] <= 0x86:
        raise AssertionError("not a Duration tag")
    return tbs[:at] + bytes([tag]) + tbs[at + 1 :]


@cache
def _sized_beacon_value(size: int) -> tuple[int, int, int]:
    """(tracks, of which with a stationId, waypoints) giving a beacon of ``size`` octets."""
    env = _env()
    for n in range(17):
        for sid in range(n + 1):
            for m in range(9):
                if len(codec.encode_pdu(_shaped(env, T0, n, sid, m))) == size:
                    return n, sid, m
    raise AssertionError(f"no beacon of {size} octets")


def _env() -> Environment:
    return environment()


def _shaped(env: Environment, t: int, tracks: int, with_id: int, waypoints: int) -> tuple[str, dict[str, Any]]:
    kind, body = env.beacon_value(OPERATOR, t, 1)
    track = body["awareness"]["tracks"][0]
    body["awareness"]["tracks"] = [dict(track, trackId=i, cooperative=i < with_id, **({"stationId": 2000 + i} if i < with_id else {})) for i in range(tracks)]
    horizon = body["intent"]["horizonMs"]
    position = body["intent"]["waypoints"][0]["position"]
    body["intent"]["waypoints"] = [{"timeOffsetMs": horizon * (i + 1) // waypoints, "position": position} for i in range(waypoints)]
    return kind, body


def _sized_beacon(env: Environment, t: int, size: int) -> bytes:
    """A valid beacon PDU of 1002 at ``t``, exactly ``size`` octets long."""
    return codec.encode_pdu(_shaped(env, t, *_sized_beacon_value(size)))


FAMILIES[F] = mut_security_family
