"""The signed envelope: a profile of IEEE 1609.2 ``Ieee1609Dot2Data``
[SEC-001]..[SEC-024].

On the wire (canonical OER)::

    03                      protocolVersion 3
    81                      content: signedData
    00                      hashId: sha256
    <tbsData>               ToBeSignedData { payload { data Ieee1609Dot2Data {
                              3, unsecuredData <UPER V2vPdu> } }, headerInfo }
    <signer>                80 <HashedId8> | 81 01 01 <Certificate> | 82
    80 <rSig> <sSig>        ecdsaNistP256Signature

:func:`parse_envelope` reads a frame once with a strict reader of canonical
OER, slicing the received ``tbsData`` octets (never re-encoding them): linear
in the frame, one encoding accepted for each value, and every other encoding
(padding bits, non-minimal lengths, quantities or integers, DEFAULT values
sent, extension bits, other rSig forms, trailing octets) rejected with the
rule that forbids it.  Carried certificates are read by the same reader
(:mod:`._coer`) into :class:`~.certificates.Certificate` objects, once.
Every failure is one :class:`EnvelopeError`.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from cryptography.hazmat.primitives.asymmetric import ec

from .._frozen import fast_init
from ..reasons import Reason
from . import _coer, _oer
from .certificates import Certificate, Credential
from .crypto import sign_1609, verify_1609
from .errors import CertificateError, EnvelopeError

__all__ = [
    "DEFAULT_PSID",
    "DEFAULT_PSID_PENCODED",
    "SIGNER_KINDS",
    "CertificateMemo",
    "EnvelopeError",
    "Location",
    "SignatureValue",
    "SignedFrame",
    "encode_psid_p",
    "parse_envelope",
    "sign_data",
    "verify_signature",
]

#: Provisional PSID of the protocol (NOT an allocated value) [SEC-040]:
#: 0x4040 = 16448, p-encoded 0xBF-C0, inside the 1609.12 private-use range
#: 0x40-20..0x40-5F (p-encoded 0pBF-A0..0pBF-DF).
DEFAULT_PSID = 0x4040
DEFAULT_PSID_PENCODED = bytes.fromhex("bfc0")

SIGNER_KINDS = ("digest", "certificate", "self")
PROTOCOL_VERSION_1609 = 3

_LAT_MIN, _LAT_MAX = -900_000_000, 900_000_001
_LON_MIN, _LON_MAX = -1_799_999_999, 1_800_000_001


def encode_psid_p(psid: int) -> bytes:
    """The IEEE 1609.12 p-encoding of a PSID (1 to 4 octets); one encoder,
    shared with the WSMP framing (raises ValueError for an impossible PSID)."""
    from ..wsmp import p_encode_psid

    return p_encode_psid(psid)


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True)
class Location:
    """A 1609.2 ThreeDLocation: 0.1 µdeg latitude/longitude, elevation in dm
    above -409.5 m (raw Uint16)."""

    latitude: int
    longitude: int
    elevation: int


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True)
class SignatureValue:
    """An EcdsaP256Signature: r (the x value, 32 octets), s, and rSig's form."""

    r: bytes
    s: bytes
    form: str = "x-only"


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True)
class SignedFrame:
    """One parsed envelope.  ``tbs_octets`` are sliced from the received frame."""

    frame: bytes
    tbs_octets: bytes
    payload: bytes
    psid: int
    generation_time: int | None
    expiry_time: int | None
    generation_location: Location | None
    signer_kind: str
    signer_digest: bytes | None
    signer_certificate: bytes | None
    signature: SignatureValue
    #: certificates after the first in a ``certificate`` signer (issuers), COER
    extra_certificates: tuple[bytes, ...] = ()
    #: a ``certificate`` signer's certificates, read once by the parse (the
    #: signer's first): nothing downstream needs to decode them again
    certificates: tuple[Certificate, ...] = ()

    def describe(self) -> dict[str, Any]:
        """A JSON-ready summary of the envelope."""
        return {
            "protocolVersion": 3,
            "psid": self.psid,
            "generationTime": self.generation_time,
            "expiryTime": self.expiry_time,
            "generationLocation": None
            if self.generation_location is None
            else {
                "latitude": self.generation_location.latitude,
                "longitude": self.generation_location.longitude,
                "elevation": self.generation_location.elevation,
            },
            "signer": {
                "kind": self.signer_kind,
                "hashedId8": None if self.signer_digest is None else self.signer_digest.hex(),
                "certificate": None if self.signer_certificate is None else self.signer_certificate.hex(),
            },
            "signature": {"form": self.signature.form, "r": self.signature.r.hex(), "s": self.signature.s.hex()},
            "payloadLength": len(self.payload),
        }


# -- building -----------------------------------------------------------------


def sign_data(
    payload: bytes,
    *,
    credential: Credential,
    generation_time: int,
    psid: int = DEFAULT_PSID,
    expiry_time: int | None = None,
    signer: str = "digest",
    generation_location: Location | tuple[int, int, int] | None = None,
    deterministic: bool = True,
) -> bytes:
    """Wrap ``payload`` (a UPER V2vPdu) in a signed Ieee1609Dot2Data (COER).

    ``signer`` is ``digest`` (HashedId8 of the credential's certificate),
    ``certificate`` (the certificate itself) or ``self`` (no certificate: the
    signature input uses the empty string) [SEC-020].
    """
    if signer not in SIGNER_KINDS:
        raise ValueError(f"signer must be one of {SIGNER_KINDS}, not {signer!r}")
    if expiry_time is not None and expiry_time <= generation_time:
        raise ValueError("expiry_time must be later than generation_time [SEC-005]")
    header: dict[str, Any] = {"psid": psid, "generationTime": generation_time}
    if expiry_time is not None:
        header["expiryTime"] = expiry_time
    if generation_location is not None:
        loc = generation_location if isinstance(generation_location, Location) else Location(*generation_location)
        header["generationLocation"] = {"latitude": loc.latitude, "longitude": loc.longitude, "elevation": loc.elevation}
    tbs = _oer.encode(
        "ToBeSignedData",
        {
            "payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", bytes(payload))}},
            "headerInfo": header,
        },
    )
    cert = credential.certificate
    signer_octets = b"" if signer == "self" else cert.coer
    r, s = sign_1609(credential.private_key, tbs, signer_octets, deterministic=deterministic)
    if signer == "digest":
        signer_enc = b"\x80" + cert.hashed_id8
    elif signer == "certificate":
        signer_enc = b"\x81\x01\x01" + cert.coer
    else:
        signer_enc = b"\x82"
    return b"\x03\x81\x00" + tbs + signer_enc + b"\x80\x80" + r + s


# -- parsing ------------------------------------------------------------------


class CertificateMemo:
    """Certificates a receiver has read before, by their exact octets, so that
    a sender's once-a-second certificate frame is neither read nor hashed
    again each time.

    The memo holds parse results only (never trust: an entry is a certificate
    that is *well formed*, whose chain may not validate), and it is reachable
    by unauthenticated input, so each receiver owns one and it is bounded in
    entries and in octets, least recently used first out.  Losing an entry
    costs one more read, nothing else."""

    __slots__ = ("max_entries", "max_octets", "octets", "_entries")

    def __init__(self, *, max_entries: int = 1024, max_octets: int = 1 << 20) -> None:
        if max_entries < 0 or max_octets < 0:
            raise ValueError("memo bounds must be >= 0")
        self.max_entries = max_entries
        self.max_octets = max_octets
        self.octets = 0
        self._entries: OrderedDict[bytes, Certificate] = OrderedDict()

    def get(self, coer: bytes) -> Certificate | None:
        cert = self._entries.get(coer)
        if cert is not None:
            self._entries.move_to_end(coer)
        return cert

    def put(self, cert: Certificate) -> None:
        coer = cert.coer
        if coer in self._entries or len(coer) > self.max_octets:
            return
        self._entries[coer] = cert
        self.octets += len(coer)
        while len(self._entries) > self.max_entries or self.octets > self.max_octets:
            old, _ = self._entries.popitem(last=False)
            self.octets -= len(old)

    def __len__(self) -> int:
        return len(self._entries)


def _bad(detail: str, reason: Reason = Reason.INVALID_INPUT, rule: str = "SEC-002") -> EnvelopeError:
    return EnvelopeError(reason, rule, detail)


def _noncanonical(detail: str) -> EnvelopeError:
    return EnvelopeError(Reason.INVALID_INPUT, "SEC-001", detail)


def _read_length(frame: bytes, pos: int) -> tuple[int, int]:
    """(length, next position) of a canonical OER length determinant [SEC-001]."""
    try:
        return _coer.read_length(frame, pos, len(frame), "SEC-001")
    except _coer.Fault as fault:
        raise _bad(fault.detail, rule=fault.rule) from None


def parse_envelope(frame: bytes, memo: CertificateMemo | None = None) -> SignedFrame:
    """Parse a signed frame of the profile with the strict canonical reader:
    one pass, linear in the frame; every encoding but the canonical one and
    every value outside the profile raises :class:`EnvelopeError` (only) with
    the rule that forbids it [SEC-001]..[SEC-006], [SEC-012], [SEC-021].

    ``memo`` is the receiver's :class:`CertificateMemo`: a carried certificate
    whose octets it holds is not read again (a station passes its own; without
    one every certificate is read)."""
    if frame.__class__ is not bytes:
        if not isinstance(frame, (bytes, bytearray, memoryview)):
            raise _bad("frame is not bytes")
        frame = bytes(frame)
    end = len(frame)
    if end < 3:
        raise _bad("frame too short for an Ieee1609Dot2Data")
    if frame[0] != PROTOCOL_VERSION_1609:
        raise _bad(f"protocolVersion {frame[0]} (must be 3)", Reason.UNSUPPORTED_PROTOCOL_VERSION, "SEC-003")
    if frame[1] != 0x81:
        if frame[1] in (0x80, 0x82, 0x83, 0x84):
            raise _bad("content is not signedData", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-004")
        raise _bad("bad Ieee1609Dot2Content tag")
    if frame[2] != 0x00:
        raise _bad("hashId is not sha256", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-004")
    try:
        tbs_end, payload, psid, gen, exp, loc = _read_tbs(frame, 3)
    except IndexError:
        raise _bad("frame ends inside tbsData") from None
    tbs = frame[3:tbs_end]
    pos = tbs_end
    if pos >= end:
        raise _bad("frame ends before the signer")
    tag = frame[pos]
    pos += 1
    extra: tuple[bytes, ...] = ()
    certs: tuple[Certificate, ...] = ()
    signer_cert: bytes | None = None
    parts: list[tuple[int, int, dict[str, Any]]] = []
    if tag == 0x80:
        if pos + 8 > end:
            raise _bad("frame ends inside the signer digest")
        kind, digest = "digest", frame[pos : pos + 8]
        pos += 8
    elif tag == 0x81:
        kind = "certificate"
        try:
            count, pos = _coer.read_quantity(frame, pos, end, "SEC-001")
        except _coer.Fault as fault:
            raise _bad(fault.detail, rule=fault.rule) from None
        if count < 1:
            raise _bad("signer certificate list is empty", rule="SEC-021")
        if count > 4:
            raise _bad("more than 4 signer certificates", Reason.CHAIN_WAS_TOO_LONG, "SEC-021")
        digest = None
        known = None
        # the common case, one certificate and an x-only signature: a certificate
        # read before is recognised by its octets without reading or hashing it again
        if memo is not None and count == 1 and end - 66 > pos:
            known = memo.get(frame[pos : end - 66])
        if known is not None:
            certs = (known,)
            pos = end - 66
        else:
            budget = _coer.FRAME_ELEMENT_BUDGET  # shared by the frame's certificates [SEC-021], [PKI-005]
            read = _coer.read_certificate  # the strict reader [PKI-004], each certificate once
            try:
                for _ in range(count):
                    value, _, _, stop, budget = read(frame, pos, end, budget)
                    parts.append((pos, stop, value))
                    pos = stop
            except _coer.Fault as fault:
                raise _bad(f"signer certificate: {fault.detail}", Reason.INVALID_CERTIFICATE, fault.rule) from None
    elif tag == 0x82:
        kind, digest = "self", None
    else:
        raise _bad("unsupported SignerIdentifier alternative", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-004")
    # signature: ecdsaNistP256Signature, rSig x-only [SEC-012]
    if pos + 2 > end:
        raise _bad("frame ends before the signature")
    if frame[pos] != 0x80:
        raise _bad("signature is not ecdsaNistP256Signature", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-004")
    if frame[pos + 1] != 0x80:
        raise _bad(f"rSig must be x-only (tag 80), not {frame[pos + 1]:02x}", rule="SEC-012")
    pos += 2
    if pos + 64 != end:
        if pos + 64 < end:
            raise _bad(f"{end - pos - 64} trailing byte(s) after the frame", rule="SEC-002")
        raise _bad("frame ends inside the signature")
    if parts:
        # the whole frame is read: only now are certificates built (and hashed),
        # each from one copy of its octets (its toBeSigned is sliced from that
        # copy if it is ever verified)
        build = Certificate.build
        try:
            certs = tuple([build(frame[a:b], v) for a, b, v in parts])
        except CertificateError as exc:
            raise _bad(f"signer certificate: {exc.detail}", exc.reason, exc.rule) from None
        # the memo is looked up for one-certificate frames only (above), so only
        # they fill it: a frame carrying a chain costs no memo work [SEC-007]
        if count == 1:
            if memo is not None:
                memo.put(certs[0])
        else:
            extra = tuple([c.coer for c in certs[1:]])
    if certs:
        signer_cert = certs[0].coer
        digest = certs[0].hashed_id8
    # positional, in field order (once per received frame; keywords cost more)
    return SignedFrame(
        frame, tbs, payload, psid, gen, exp, loc, kind, digest, signer_cert, SignatureValue(frame[pos : pos + 32], frame[pos + 32 :]), extra, certs
    )


_TbsParts = tuple[int, bytes, int, "int | None", "int | None", "Location | None"]


def _read_tbs(frame: bytes, pos: int) -> _TbsParts:
    """ToBeSignedData of the profile, canonical COER only (IndexError when the
    frame ends inside it)."""
    # SignedDataPayload preamble: extension bit, data, extDataHash, 5 padding bits
    pre = frame[pos]
    if pre != 0x40:
        if pre & 0x1F:
            raise _noncanonical(f"SignedDataPayload: padding bits {pre & 0x1F:02x} set in the preamble")
        if pre & 0x80:
            raise _bad("SignedDataPayload carries an extension (omitted): outside the profile")
        if pre == 0x00:
            raise _noncanonical("SignedDataPayload carries neither data nor extDataHash (not a 1609.2 value)")
        if pre == 0x20:
            raise _bad("payload carries no data (extDataHash/omitted unsupported)", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-002")
        raise _bad("SignedDataPayload carries both data and extDataHash (the profile sends data only)")
    if frame[pos + 1] != 3:
        raise _bad("inner protocolVersion is not 3", Reason.UNSUPPORTED_PROTOCOL_VERSION, "SEC-003")
    if frame[pos + 2] != 0x80:
        raise _bad("inner content is not unsecuredData", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-002")
    n, p = _read_length(frame, pos + 3)
    if p + n > len(frame):
        raise _bad("frame ends inside the payload")
    payload = frame[p : p + n]
    p += n
    # HeaderInfo preamble: extension bit, six OPTIONAL bits, one padding bit
    pre = frame[p]
    if pre & 0x81:
        if pre & 0x01:
            raise _noncanonical("headerInfo: padding bit set in the preamble")
        raise _bad("headerInfo carries an extension component: outside the profile", rule="SEC-006")
    p += 1
    plen = frame[p]
    if plen == 0 or (plen > 1 and frame[p + 1] == 0):
        raise _noncanonical(f"psid: non-minimal integer {frame[p : p + 1 + plen].hex()}")
    if plen > 4:
        raise _bad("psid longer than 4 octets")
    psid = int.from_bytes(frame[p + 1 : p + 1 + plen], "big")
    p += 1 + plen
    gen = exp = None
    loc = None
    if pre & 0x40:
        gen = int.from_bytes(frame[p : p + 8], "big")
        p += 8
    if pre & 0x20:
        exp = int.from_bytes(frame[p : p + 8], "big")
        p += 8
    if pre & 0x10:
        if p + 10 > len(frame):
            raise IndexError
        lat = int.from_bytes(frame[p : p + 4], "big", signed=True)
        lon = int.from_bytes(frame[p + 4 : p + 8], "big", signed=True)
        elev = int.from_bytes(frame[p + 8 : p + 10], "big")
        if not (_LAT_MIN <= lat <= _LAT_MAX and _LON_MIN <= lon <= _LON_MAX):
            raise _bad("generationLocation out of range")
        loc = Location(lat, lon, elev)
        p += 10
    if pre & 0x0E:
        p = _skip_header_rest(frame, p, pre)
    if p > len(frame):
        raise IndexError
    return p, payload, psid, gen, exp, loc


def _skip_header_rest(frame: bytes, p: int, pre: int) -> int:
    """Read (canonically) and pass over the root HeaderInfo components the
    profile's senders never send but a receiver tolerates [SEC-006]:
    p2pcdLearningRequest, missingCrlIdentifier, encryptionKey."""
    if pre & 0x08:  # p2pcdLearningRequest HashedId3
        p += 3
    if pre & 0x04:  # missingCrlIdentifier: extensible SEQUENCE, no optional
        mpre = frame[p]
        if mpre & 0x7F:
            raise _noncanonical("missingCrlIdentifier: padding bits set in the preamble")
        if mpre & 0x80:
            raise _bad("missingCrlIdentifier carries an extension: outside the profile", rule="SEC-006")
        p += 1 + 3 + 2
    if pre & 0x02:  # encryptionKey
        tag = frame[p]
        p += 1
        if tag == 0x80:  # public: PublicEncryptionKey
            if frame[p] != 0:
                raise _bad("encryptionKey: SymmAlgorithm outside the profile", rule="SEC-006")
            if frame[p + 1] not in (0x80, 0x81):
                raise _bad("encryptionKey: BasePublicEncryptionKey alternative outside the profile", rule="SEC-006")
            try:
                _, p = _coer.read_point(frame, p + 2, len(frame), "SEC-002")
            except _coer.Fault as fault:
                raise _bad(fault.detail, rule=fault.rule) from None
        elif tag == 0x81:  # symmetric: aes128Ccm
            if frame[p] != 0x80:
                raise _bad("encryptionKey: SymmetricEncryptionKey alternative outside the profile", rule="SEC-006")
            p += 1 + 16
        else:
            raise _bad(f"encryptionKey: EncryptionKey alternative {tag:02x}", rule="SEC-002")
    return p


# -- verifying ----------------------------------------------------------------


def verify_signature(
    frame: SignedFrame,
    public_key: ec.EllipticCurvePublicKey,
    signer_cert_octets: bytes,
    *,
    signer_cert_hash: bytes | None = None,
) -> bool:
    """The 1609.2 signature check over the received ``tbs_octets`` [SEC-010]:
    ECDSA-P256-SHA256 over SHA-256(tbs) || SHA-256(signer_cert_octets), where
    ``signer_cert_octets`` is b"" for a self-signed frame.  ``signer_cert_hash``
    is SHA-256(signer_cert_octets) when the caller has it already (a cached
    certificate's ``sha256``)."""
    sig = frame.signature
    return verify_1609(public_key, frame.tbs_octets, signer_cert_octets, sig.r, sig.s, signer_hash=signer_cert_hash)
