"""Other people's 1609.2 traffic: what it is, and why it is not ours [DEC-016].

A capture of a real radio channel carries other applications' signed
frames (BSMs, SPaT, MAP, ...).  They are not decode errors of this
protocol: :func:`foreign_envelope` describes such a frame's envelope
(version, PSID, generation time, signer digest or certificate, payload
length and octets) from :func:`~v2vproto.security.parse_envelope` when our
profile's parser reads it, else from :func:`peek_1609`, a lenient look at
the fields that come first in any IEEE 1609.2 Data (IEEE 1609.2 clause 6.3)
that reads no further than it must and never raises.
"""

from __future__ import annotations

import hashlib
from typing import Any

__all__ = ["FOREIGN_RULE", "foreign_envelope", "peek_1609"]

FOREIGN_RULE = "DEC-016"
_CONTENT = {0x80: "unsecuredData", 0x81: "signedData", 0x82: "encryptedData", 0x83: "signedCertificateRequest"}


def _length(data: bytes, off: int) -> tuple[int, int] | None:
    """An OER length determinant at ``off``: (length, offset after it)."""
    if off >= len(data):
        return None
    first = data[off]
    if first < 0x80:
        return first, off + 1
    n = first & 0x7F
    if n == 0 or n > 3 or off + 1 + n > len(data):
        return None
    return int.from_bytes(data[off + 1 : off + 1 + n], "big"), off + 1 + n


def _describe(payload: bytes) -> dict[str, Any]:
    return {"payloadLength": len(payload), "payloadHex": payload.hex()}


def peek_1609(data: bytes) -> dict[str, Any] | None:
    """The leading fields of an IEEE 1609.2 Data, or None when ``data`` is
    not even that: protocol version, content type, the payload (an
    unsecuredData, or a signedData's tbsData.payload.data), the header's
    PSID and generation time, and the signer when the header has none of
    the rarer fields."""
    if len(data) < 3 or data[0] != 3 or data[1] not in _CONTENT:
        return None
    out: dict[str, Any] = {"protocolVersion": 3, "content": _CONTENT[data[1]], "psid": None, "generationTime64": None, "signer": None}
    if data[1] == 0x80:
        got = _length(data, 2)
        if got is None or got[1] + got[0] > len(data):
            return None
        out.update(_describe(data[got[1] : got[1] + got[0]]))
        return out
    if data[1] != 0x81:
        return out
    off = 3  # after hashId
    if off >= len(data):
        return None
    pre = data[off]
    off += 1
    payload = b""
    if pre & 0x40:  # data: an Ieee1609Dot2Data, expected unsecured
        if off + 2 > len(data) or data[off] != 3 or data[off + 1] != 0x80:
            return out
        got = _length(data, off + 2)
        if got is None or got[1] + got[0] > len(data):
            return None
        payload = data[got[1] : got[1] + got[0]]
        off = got[1] + got[0]
    if pre & 0x20:  # extDataHash: a HashedData CHOICE of 32 octets
        off += 1 + 32
    out.update(_describe(payload))
    if off >= len(data):
        return out
    hpre = data[off]
    off += 1
    got = _length(data, off)  # psid: an OER integer, length-prefixed
    if got is None or got[0] > 8 or got[1] + got[0] > len(data):
        return out
    out["psid"] = int.from_bytes(data[got[1] : got[1] + got[0]], "big")
    off = got[1] + got[0]
    if hpre & 0x40:
        if off + 8 > len(data):
            return out
        out["generationTime64"] = int.from_bytes(data[off : off + 8], "big")
        off += 8
    if hpre & 0x80 or hpre & 0x07:  # extensions, CRL id, encryption key (or a padding bit): stop here
        return out
    off += 8 if hpre & 0x20 else 0  # expiryTime
    off += 10 if hpre & 0x10 else 0  # generationLocation
    off += 3 if hpre & 0x08 else 0  # p2pcdLearningRequest
    signature_at = len(data) - 66  # an ECDSA P-256 / brainpool-256 signature: choice, r point, s
    if off >= len(data) or signature_at <= off or data[signature_at] not in (0x80, 0x81):
        return out
    kind = data[off]
    if kind == 0x80 and off + 9 == signature_at:
        out["signer"] = {"kind": "digest", "digest": data[off + 1 : off + 9].hex(), "certificate": None}
    elif kind == 0x81:
        got = _length(data, off + 1)  # the quantity of certificates: a length-prefixed integer
        if got is not None and 1 <= got[0] <= 2 and got[1] + got[0] < signature_at:
            qty = int.from_bytes(data[got[1] : got[1] + got[0]], "big")
            if qty >= 1:
                cert = data[got[1] + got[0] : signature_at] if qty == 1 else None
                digest = hashlib.sha256(cert).digest()[-8:].hex() if cert else None
                out["signer"] = {"kind": "certificate", "digest": digest, "certificate": None if cert is None else cert.hex()}
    elif kind == 0x82:
        out["signer"] = {"kind": "self", "digest": None, "certificate": None}
    return out


def foreign_envelope(data: bytes, env: Any = None) -> dict[str, Any] | None:
    """The envelope of a 1609.2 frame, from a parsed envelope ``env`` (a
    :class:`~v2vproto.security.envelope.SignedFrame`) or by
    :func:`peek_1609`."""
    if env is None:
        return peek_1609(data)
    from ..security.crypto import hashed_id8

    digest = env.signer_digest
    if digest is None and env.signer_certificate is not None:
        digest = hashed_id8(env.signer_certificate)
    return {
        "protocolVersion": 3,
        "content": "signedData",
        "psid": env.psid,
        "generationTime64": env.generation_time,
        "signer": {
            "kind": env.signer_kind,
            "digest": None if digest is None else digest.hex(),
            "certificate": None if env.signer_certificate is None else env.signer_certificate.hex(),
        },
        **_describe(env.payload),
    }
