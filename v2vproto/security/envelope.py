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

:func:`parse_envelope` reads a frame once, slicing the received ``tbsData``
octets (never re-encoding them) and decoding only the parts that vary; the
common profile shape is parsed by structure, anything else through the OER
codec.  Every failure is one :class:`EnvelopeError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cryptography.hazmat.primitives.asymmetric import ec

from ..codec import CodecError
from ..reasons import Reason
from . import _oer
from .certificates import Credential
from .crypto import hashed_id8, sign_1609, verify_1609
from .errors import EnvelopeError

__all__ = [
    "DEFAULT_PSID",
    "DEFAULT_PSID_PENCODED",
    "SIGNER_KINDS",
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


@dataclass(frozen=True)
class Location:
    """A 1609.2 ThreeDLocation: 0.1 µdeg latitude/longitude, elevation in dm
    above -409.5 m (raw Uint16)."""

    latitude: int
    longitude: int
    elevation: int


@dataclass(frozen=True)
class SignatureValue:
    """An EcdsaP256Signature: r (the x value, 32 octets), s, and rSig's form."""

    r: bytes
    s: bytes
    form: str = "x-only"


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


#: Certificate octets that decoded before (bounded) -> their HashedId8, so
#: that a sender's once-a-second certificate frame is neither decoded nor
#: hashed again each time.
_KNOWN_CERTIFICATES: dict[bytes, bytes] = {}
_KNOWN_LIMIT = 1024


def _remember_certificate(octets: bytes) -> bytes:
    """Remember ``octets`` (a certificate that decoded); returns its HashedId8."""
    if len(_KNOWN_CERTIFICATES) >= _KNOWN_LIMIT:
        _KNOWN_CERTIFICATES.pop(next(iter(_KNOWN_CERTIFICATES)))
    digest = _KNOWN_CERTIFICATES[octets] = hashed_id8(octets)
    return digest


def _bad(detail: str, reason: Reason = Reason.INVALID_INPUT, rule: str = "SEC-002") -> EnvelopeError:
    return EnvelopeError(reason, detail, rule)


def _read_length(frame: bytes, pos: int) -> tuple[int, int]:
    """(length, next position) of a canonical OER length determinant."""
    if pos >= len(frame):
        raise _bad("frame ends inside a length determinant")
    first = frame[pos]
    if first < 0x80:
        return first, pos + 1
    n = first & 0x7F
    if n == 0 or n > 4 or pos + 1 + n > len(frame):
        raise _bad("bad length determinant")
    value = int.from_bytes(frame[pos + 1 : pos + 1 + n], "big")
    if value < 0x80 or frame[pos + 1] == 0:
        raise _bad("non-canonical length determinant")
    return value, pos + 1 + n


def parse_envelope(frame: bytes) -> SignedFrame:
    """Parse a signed frame of the profile; raises :class:`EnvelopeError` only."""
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
    tbs_start = 3
    try:
        fast = _parse_tbs_fast(frame, tbs_start)
    except IndexError:
        raise _bad("frame ends inside tbsData") from None
    if fast is None:
        fast = _parse_tbs_slow(frame, tbs_start)
    tbs_end, payload, psid, gen, exp, loc = fast
    tbs = frame[tbs_start:tbs_end]
    pos = tbs_end
    if pos >= end:
        raise _bad("frame ends before the signer")
    tag = frame[pos]
    pos += 1
    extra: tuple[bytes, ...] = ()
    signer_cert: bytes | None = None
    if tag == 0x80:
        if pos + 8 > end:
            raise _bad("frame ends inside the signer digest")
        kind, digest = "digest", frame[pos : pos + 8]
        pos += 8
    elif tag == 0x81:
        kind = "certificate"
        qlen, pos = _read_length(frame, pos)
        if qlen == 0 or pos + qlen > end:
            raise _bad("bad certificate count")
        count = int.from_bytes(frame[pos : pos + qlen], "big")
        pos += qlen
        if count < 1:
            raise _bad("signer certificate list is empty", rule="SEC-021")
        if count > 4:
            raise _bad("more than 4 signer certificates", Reason.CHAIN_WAS_TOO_LONG, "SEC-021")
        certs = []
        digest = None
        # the common case, one certificate and an x-only signature: a certificate
        # seen before is recognised by its octets without decoding or hashing it again
        if count == 1 and end - 66 > pos:
            known = frame[pos : end - 66]
            digest = _KNOWN_CERTIFICATES.get(known)
            if digest is not None:
                certs.append(known)
                pos = end - 66
                count = 0
        for _ in range(count):
            try:
                _, used = _oer.decode_prefix("Certificate", frame[pos:])
            except CodecError as exc:
                raise _bad(f"signer certificate does not decode: {exc.reason}", Reason.INVALID_CERTIFICATE) from None
            certs.append(frame[pos : pos + used])
            pos += used
            remembered = _remember_certificate(certs[-1])
            if digest is None:  # the first certificate is the signer's
                digest = remembered
        signer_cert, extra = certs[0], tuple(certs[1:])
    elif tag == 0x82:
        kind, digest = "self", None
    else:
        raise _bad("unsupported SignerIdentifier alternative", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-004")
    # signature: ecdsaNistP256Signature only
    if pos + 2 > end:
        raise _bad("frame ends before the signature")
    if frame[pos] != 0x80:
        raise _bad("signature is not ecdsaNistP256Signature", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-004")
    rtag = frame[pos + 1]
    pos += 2
    if rtag == 0x80:
        form, rlen = "x-only", 32
    elif rtag in (0x82, 0x83):
        form, rlen = ("compressed-y-0" if rtag == 0x82 else "compressed-y-1"), 32
    elif rtag == 0x84:
        form, rlen = "uncompressedP256", 64
    else:
        raise _bad("rSig is not a point or an x value")
    if pos + rlen + 32 != end:
        if pos + rlen + 32 < end:
            raise _bad(f"{end - pos - rlen - 32} trailing byte(s) after the frame", rule="SEC-002")
        raise _bad("frame ends inside the signature")
    r = frame[pos : pos + 32]
    s = frame[pos + rlen : pos + rlen + 32]
    # positional, in field order (once per received frame; keywords cost more)
    return SignedFrame(frame, tbs, payload, psid, gen, exp, loc, kind, digest, signer_cert, SignatureValue(r, s, form), extra)


_TbsParts = tuple[int, bytes, int, "int | None", "int | None", "Location | None"]


def _parse_tbs_fast(frame: bytes, pos: int) -> _TbsParts | None:
    """The profile's own shape, by structure; None means "use the codec"."""
    if frame[pos] != 0x40:  # payload: data only, no extensions
        return None
    if frame[pos + 1] != 3:
        raise _bad("inner protocolVersion is not 3", Reason.UNSUPPORTED_PROTOCOL_VERSION, "SEC-003")
    if frame[pos + 2] != 0x80:
        raise _bad("inner content is not unsecuredData", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-002")
    n, p = _read_length(frame, pos + 3)
    if p + n > len(frame):
        raise _bad("frame ends inside the payload")
    payload = frame[p : p + n]
    p += n
    pre = frame[p]
    if pre & 0x8F:  # extensions, p2pcd / missingCrl / encryptionKey, or padding
        return None
    p += 1
    plen = frame[p]
    if plen == 0 or plen > 4 or (plen > 1 and frame[p + 1] == 0):
        raise _bad("bad psid encoding")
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
        lat = int.from_bytes(frame[p : p + 4], "big", signed=True)
        lon = int.from_bytes(frame[p + 4 : p + 8], "big", signed=True)
        elev = int.from_bytes(frame[p + 8 : p + 10], "big")
        if p + 10 > len(frame):
            raise IndexError
        if not (_LAT_MIN <= lat <= _LAT_MAX and _LON_MIN <= lon <= _LON_MAX):
            raise _bad("generationLocation out of range")
        loc = Location(lat, lon, elev)
        p += 10
    if p > len(frame):
        raise IndexError
    return p, payload, psid, gen, exp, loc


def _parse_tbs_slow(frame: bytes, pos: int) -> _TbsParts:
    try:
        value, used = _oer.decode_prefix("ToBeSignedData", frame[pos:])
    except CodecError as exc:
        raise _bad(f"tbsData does not decode: {exc.reason}") from None
    data = value["payload"].get("data")
    if data is None:
        raise _bad("payload carries no data (extDataHash/omitted unsupported)", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-002")
    if data["content"][0] != "unsecuredData":
        raise _bad("inner content is not unsecuredData", Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-002")
    header = value["headerInfo"]
    loc_v = header.get("generationLocation")
    loc = None if loc_v is None else Location(loc_v["latitude"], loc_v["longitude"], loc_v["elevation"])
    return (
        pos + used,
        bytes(data["content"][1]),
        header["psid"],
        header.get("generationTime"),
        header.get("expiryTime"),
        loc,
    )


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
