"""Explicit 1609.2 certificates: issue, decode, and the certificate profile
[PKI-001]..[PKI-012].

A :class:`Certificate` is decoded once from its COER octets; it keeps those
octets (the input to HashedId8 and to the signatures it verifies), the sliced
``toBeSigned`` octets, the loaded public key, its validity window as Time32
``(start, end)``, its application permissions ``psid_ssps`` and its issuing
permissions.  Certificates are immutable and hashable by identity, so caches
can hold them.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from cryptography.hazmat.primitives.asymmetric import ec

from cryptography.exceptions import InvalidSignature

from ..reasons import Reason
from . import _coer, _oer
from .crypto import compress_point, hashed_id3, hashed_id8, load_point, sign_1609, verify_1609
from .errors import CertificateError
from .ssp import OpaqueSsp

__all__ = [
    "DURATION_SECONDS",
    "Certificate",
    "Credential",
    "IssuePermission",
    "LazyPublicKey",
    "group_permissions",
    "hashed_id3",
    "hashed_id8",
    "issue_certificate",
    "read_parts",
]

_sha256 = hashlib.sha256

#: Seconds per unit of each Duration alternative (a year is 31556952 s).
DURATION_SECONDS: dict[str, float] = {
    "microseconds": 1e-6,
    "milliseconds": 1e-3,
    "seconds": 1,
    "minutes": 60,
    "hours": 3600,
    "sixtyHours": 216_000,
    "years": 31_556_952,
}



def read_parts(
    data: bytes, pos: int, end: int, budget: int = _coer.ELEMENT_BUDGET
) -> tuple[dict[str, Any], int, int, int, int]:
    """The strict canonical read of one certificate (:func:`._coer.read_certificate`):
    (value, toBeSigned start, toBeSigned end, end, element budget left), or
    :class:`CertificateError` naming the rule the octets break [PKI-001],
    [PKI-004], [PKI-005]."""
    try:
        return _coer.read_certificate(data, pos, end, budget)
    except _coer.Fault as fault:
        raise CertificateError(Reason.INVALID_CERTIFICATE, fault.rule, fault.detail) from None


class LazyPublicKey:
    """A certificate's verification key, decompressed on first use.

    Point decompression costs nearly as much as a verify, so a certificate
    that arrives with a frame (perhaps junk) does not pay it until a
    signature is to be checked with its key.  A point that is not on the curve
    verifies nothing (:meth:`verify` raises InvalidSignature)."""

    __slots__ = ("point", "_key")

    def __init__(self, form: str, x: bytes) -> None:
        self.point = (form, bytes(x))
        self._key: ec.EllipticCurvePublicKey | None = None

    def load(self) -> ec.EllipticCurvePublicKey:
        """The key (raises ValueError for a point not on the curve)."""
        if self._key is None:
            self._key = load_point(*self.point)
        return self._key

    def verify(self, signature: bytes, data: bytes, algorithm: Any) -> None:
        key = self._key  # loaded once: one verify per received frame goes through here
        if key is None:
            try:
                key = self.load()
            except ValueError:
                raise InvalidSignature from None
        key.verify(signature, data, algorithm)

    def __reduce__(self) -> tuple[Any, ...]:
        return (LazyPublicKey, self.point)  # copies and pickles carry the point, not the key

    def __getattr__(self, name: str) -> Any:
        # the key's other methods (public_bytes, public_numbers, curve, ...);
        # never for private or special names, so copy and pickle see no key
        if name.startswith("_") or name == "point":
            raise AttributeError(name)
        return getattr(self.load(), name)


@dataclass(frozen=True)
class IssuePermission:
    """One PsidGroupPermissions entry of a CA certificate.

    ``psids`` is None for ``all``, else psid -> range, where a range is None
    (any SSP), ``("bitmap", value, mask)`` or ``("opaque", (ssp, ...))``.
    """

    psids: Mapping[int, tuple[Any, ...] | None] | None
    min_chain_length: int = 1
    chain_length_range: int = 0
    app: bool = True

    def covers_psid(self, psid: int) -> bool:
        return self.psids is None or psid in self.psids

    def permits_ssp(self, psid: int, ssp: bytes | None) -> bool:
        """Whether an end-entity appPermissions entry (psid, ssp) is within this
        permission (1609.2 BitmapSspRange / opaque consistency) [PKI-022]."""
        if self.psids is None:
            return True
        if psid not in self.psids:
            return False
        rng = self.psids[psid]
        if rng is None:
            return True
        if rng[0] == "bitmap":
            value, mask = rng[1], rng[2]
            # an opaque SSP is never within a bitmap range [PKI-010]
            if ssp is None or isinstance(ssp, OpaqueSsp) or len(ssp) != len(value):
                return False
            return all((s & m) == (v & m) for s, v, m in zip(ssp, value, mask))
        if rng[0] == "opaque":
            if ssp is None:
                return b"" in rng[1]
            return isinstance(ssp, OpaqueSsp) and bytes(ssp) in rng[1]
        return False

    def contains(self, other: IssuePermission) -> bool:
        """Whether a subordinate CA's permission ``other`` is within this one."""
        if self.psids is None:
            return True
        if other.psids is None:
            return False
        for psid, rng in other.psids.items():
            if psid not in self.psids:
                return False
            mine = self.psids[psid]
            if mine is None:
                continue
            if rng is None or rng[0] != mine[0]:
                return False
            if mine[0] == "bitmap":
                v1, m1, v2, m2 = mine[1], mine[2], rng[1], rng[2]
                if len(v1) != len(v2):
                    return False
                # every bit I fix must be fixed to the same value below
                if any((a & ~b) & 0xFF for a, b in zip(m1, m2)) or any(
                    (x & m) != (y & m) for x, y, m in zip(v1, v2, m1)
                ):
                    return False
            elif not set(rng[1]) <= set(mine[1]):
                return False
        return True


def _ranges(value: Any) -> Mapping[int, tuple[Any, ...] | None] | None:
    kind, body = value
    if kind == "all":
        return None
    out: dict[int, tuple[Any, ...] | None] = {}
    for entry in body:
        rng = entry.get("sspRange")
        if rng is None or rng[0] == "all":
            out[entry["psid"]] = None
        elif rng[0] == "bitmapSspRange":
            out[entry["psid"]] = ("bitmap", bytes(rng[1]["sspValue"]), bytes(rng[1]["sspBitmask"]))
        elif rng[0] == "opaque":
            out[entry["psid"]] = ("opaque", tuple(bytes(x) for x in rng[1]))
        else:
            raise CertificateError(Reason.INVALID_CERTIFICATE, "PKI-001", f"unsupported SspRange {rng[0]}")
    return out


def group_permissions(
    psids: Mapping[int, tuple[bytes, bytes] | None] | None = None,
    *,
    min_chain_length: int = 1,
    chain_length_range: int = 0,
) -> dict[str, Any]:
    """A PsidGroupPermissions value: ``psids`` None for all PSIDs, else psid ->
    None (any SSP) or (sspValue, sspBitmask)."""
    if psids is None:
        subject: tuple[str, Any] = ("all", None)
    else:
        entries = []
        for psid, rng in sorted(psids.items()):
            entry: dict[str, Any] = {"psid": psid}
            if rng is not None:
                entry["sspRange"] = ("bitmapSspRange", {"sspValue": rng[0], "sspBitmask": rng[1]})
            entries.append(entry)
        subject = ("explicit", entries)
    value: dict[str, Any] = {"subjectPermissions": subject}
    # canonical OER: DEFAULT values are omitted
    if min_chain_length != 1:
        value["minChainLength"] = min_chain_length
    if chain_length_range != 0:
        value["chainLengthRange"] = chain_length_range
    return value


@dataclass(frozen=True, eq=False)
class Certificate:
    """A decoded explicit certificate of the profile [PKI-001]."""

    coer: bytes
    value: dict[str, Any] = field(repr=False)
    tbs_octets: bytes = field(repr=False)
    hashed_id8: bytes
    hashed_id3: bytes = field(repr=False)
    public_key: ec.EllipticCurvePublicKey | LazyPublicKey = field(repr=False)
    issuer_digest: bytes | None  # None when self-signed
    validity: tuple[int, int]  # Time32 start, end
    psid_ssps: Mapping[int, bytes | None]
    issue_permissions: tuple[IssuePermission, ...]
    station_id: int | None
    name: str | None
    signature: tuple[bytes, bytes] = field(repr=False)

    @cached_property
    def sha256(self) -> bytes:
        """SHA-256 of :attr:`coer` (its last 8 octets are :attr:`hashed_id8`): the
        second half of the 1609.2 signing input of every frame this certificate
        signs, so a receiver hashes it once, not once per frame [SEC-010]."""
        return hashlib.sha256(self.coer).digest()

    @property
    def is_self_signed(self) -> bool:
        return self.issuer_digest is None

    @property
    def is_ca(self) -> bool:
        return bool(self.issue_permissions)

    def valid_at(self, time32: int) -> bool:
        return self.validity[0] <= time32 <= self.validity[1]

    def verify_signed_by(self, issuer: Certificate | None) -> bool:
        """Check this certificate's signature: by ``issuer``, or by its own key
        when self-signed (``issuer`` None) [PKI-002]."""
        if issuer is None:
            return verify_1609(self.public_key, self.tbs_octets, b"", *self.signature)
        # the issuer's SHA-256 was computed when it was built: not hashed again
        return verify_1609(issuer.public_key, self.tbs_octets, issuer.coer, *self.signature, signer_hash=issuer.sha256)

    @classmethod
    def from_bytes(cls, coer: bytes) -> Certificate:
        """Read and profile-check one certificate (the whole of ``coer``) with
        the strict canonical reader: any encoding but the canonical one is
        INVALID_CERTIFICATE [PKI-004]."""
        coer = bytes(coer)
        cert, used = cls.read(coer, 0, len(coer))
        if used != len(coer):
            raise CertificateError(
                Reason.INVALID_CERTIFICATE, "PKI-001", f"{len(coer) - used} trailing byte(s) after the certificate"
            )
        return cert

    @classmethod
    def read(cls, data: bytes, pos: int, end: int) -> tuple[Certificate, int]:
        """Read one certificate at ``data[pos:]`` (not past ``end``): (the
        certificate, the position after it).  One linear pass; raises
        :class:`CertificateError` only."""
        value, _, _, stop, _ = read_parts(data, pos, end)
        return cls.build(data[pos:stop], value), stop

    @classmethod
    def build(cls, coer: bytes, value: dict[str, Any], tbs_octets: bytes | None = None) -> Certificate:
        """A certificate from its octets and the value the strict reader read
        from them (:func:`read_parts`); checks what the reader leaves to
        semantics (duplicate PSIDs).  ``tbs_octets`` None: the reader's
        ``toBeSigned`` octets, which lie between the certificate's head and
        its 66-octet signature, sliced from ``coer`` when first needed.

        Only what every carried certificate needs is made here: its hash and
        issuer.  The rest (permissions, validity, identity, key, signature,
        the ``toBeSigned`` octets) is made on first use
        (:meth:`__getattr__`), so a frame carrying certificates nobody will
        look at (an issuer nobody knows, a check that fails first) costs their
        read and their hash, not their interpretation nor a second copy of
        their octets [SEC-008]."""
        tbs = value["toBeSigned"]
        perms = tbs.get("appPermissions", ())
        if len(perms) > 1 and len({entry["psid"] for entry in perms}) != len(perms):
            seen: set[int] = set()
            for entry in perms:  # name the first PSID met twice
                if entry["psid"] in seen:
                    raise CertificateError(
                        Reason.INVALID_CERTIFICATE, "PKI-006", f"PSID {entry['psid']} appears twice in appPermissions"
                    )
                seen.add(entry["psid"])
        id_kind, id_value = tbs["id"]
        if id_kind == "binaryId" and len(id_value) != 4:
            raise CertificateError(Reason.INVALID_CERTIFICATE, "PKI-003", "binaryId must be the 4-octet station ID")
        issuer_kind, issuer_value = value["issuer"]
        digest = _sha256(coer).digest()
        # the fields stored straight into the instance (a frozen dataclass's
        # __init__ sets them one by one through object.__setattr__; this runs
        # for every carried certificate)
        cert = object.__new__(cls)
        d = cert.__dict__
        d["coer"] = coer
        d["value"] = value
        if tbs_octets is not None:
            d["tbs_octets"] = tbs_octets
        d["hashed_id8"] = digest[-8:]
        d["issuer_digest"] = None if issuer_kind == "self" else bytes(issuer_value)
        d["sha256"] = digest  # the cached_property, computed once here
        return cert

    def __getattr__(self, name: str) -> Any:
        # only for the fields :meth:`build` leaves to first use (never for
        # private or special names, so copy and pickle see a plain instance):
        # what a signature check needs, from the octets and the value ...
        d = self.__dict__
        if name == "tbs_octets":
            # the reader's head is 12 octets (sha256AndDigest) or 5 (self), its tail the signature
            coer = d["coer"]
            d[name] = tbs = coer[5 if d["issuer_digest"] is None else 12 : len(coer) - 66]
            return tbs
        if name == "signature":
            sig = d["value"]["signature"][1]
            d[name] = pair = (bytes(sig["rSig"][1]), bytes(sig["sSig"]))
            return pair
        if name == "hashed_id3":
            d[name] = short = self.sha256[-3:]
            return short
        # ... and what the chain and the checks read, interpreted from the value
        if name not in _DEFERRED:
            raise AttributeError(name)
        d.update(_interpret(d["value"]))
        return d[name]

    def describe(self) -> dict[str, Any]:
        """A JSON-ready summary."""
        return {
            "hashedId8": self.hashed_id8.hex(),
            "issuer": "self" if self.issuer_digest is None else self.issuer_digest.hex(),
            "stationId": self.station_id,
            "name": self.name,
            "validity": {"start": self.validity[0], "end": self.validity[1]},
            "appPermissions": {str(p): (s.hex() if s is not None else None) for p, s in self.psid_ssps.items()},
            "ca": self.is_ca,
        }


#: The :class:`Certificate` fields :meth:`Certificate.build` makes on first use.
_DEFERRED = frozenset({"public_key", "validity", "psid_ssps", "issue_permissions", "station_id", "name"})


def _interpret(value: dict[str, Any]) -> dict[str, Any]:
    """The deferred fields of a certificate whose value the strict reader read
    (which checked the profile: durations and permissions are of the profile
    [PKI-001]; :meth:`Certificate.build` checked the rest)."""
    tbs = value["toBeSigned"]
    psid_ssps: dict[int, bytes | None] = {}
    for entry in tbs.get("appPermissions", ()):
        ssp = entry.get("ssp")
        if ssp is None:
            psid_ssps[entry["psid"]] = None
        elif ssp[0] == "bitmapSsp":
            psid_ssps[entry["psid"]] = bytes(ssp[1])
        else:  # an opaque SSP is never read as a bitmap [PKI-010]
            psid_ssps[entry["psid"]] = OpaqueSsp(ssp[1])
    groups = tbs.get("certIssuePermissions")
    issue = () if not groups else tuple(
        IssuePermission(
            psids=_ranges(g["subjectPermissions"]),
            min_chain_length=g.get("minChainLength", 1),
            chain_length_range=g.get("chainLengthRange", 0),
            app=bool(g.get("eeType", (b"\x80", 8))[0][0] & 0x80),
        )
        for g in groups
    )
    period = tbs["validityPeriod"]
    unit, count = period["duration"]
    start = period["start"]
    id_kind, id_value = tbs["id"]
    return {
        "public_key": LazyPublicKey(*tbs["verifyKeyIndicator"][1][1]),
        "validity": (start, start + int(count * DURATION_SECONDS[unit])),
        "psid_ssps": psid_ssps,
        "issue_permissions": issue,
        "station_id": int.from_bytes(id_value, "big") if id_kind == "binaryId" else None,
        "name": id_value if id_kind == "name" else None,
    }


@dataclass(frozen=True, eq=False)
class Credential:
    """What a station signs with: its certificate and the matching private key."""

    certificate: Certificate
    private_key: ec.EllipticCurvePrivateKey = field(repr=False)

    @property
    def hashed_id8(self) -> bytes:
        return self.certificate.hashed_id8

    @property
    def station_id(self) -> int | None:
        return self.certificate.station_id


def issue_certificate(
    *,
    subject_key: ec.EllipticCurvePublicKey,
    issuer: Credential | None,
    self_key: ec.EllipticCurvePrivateKey | None = None,
    start: int,
    duration: tuple[str, int],
    station_id: int | None = None,
    name: str | None = None,
    app_permissions: Mapping[int, bytes | None] | None = None,
    cert_issue_permissions: Sequence[dict[str, Any]] | None = None,
    crl_series: int = 0,
    craca_id: bytes = b"\x00\x00\x00",
    deterministic: bool = True,
) -> Certificate:
    """Issue an explicit certificate.

    ``issuer`` None makes it self-signed with ``self_key`` (the subject's
    private key).  ``station_id`` binds an aircraft (CertificateId binaryId,
    4 octets big-endian) [PKI-003]; otherwise ``name`` (Hostname) is used.
    ``app_permissions`` maps PSID -> SSP octets (bitmapSsp) or None.
    """
    if station_id is not None:
        cert_id: tuple[str, Any] = ("binaryId", int(station_id).to_bytes(4, "big"))
    elif name is not None:
        cert_id = ("name", name)
    else:
        cert_id = ("none", None)
    tbs: dict[str, Any] = {
        "id": cert_id,
        "cracaId": craca_id,
        "crlSeries": crl_series,
        "validityPeriod": {"start": start, "duration": duration},
        "verifyKeyIndicator": ("verificationKey", ("ecdsaNistP256", compress_point(subject_key))),
    }
    if app_permissions:
        entries = []
        for psid, ssp in sorted(app_permissions.items()):
            entry: dict[str, Any] = {"psid": psid}
            if ssp is not None:
                entry["ssp"] = ("bitmapSsp", bytes(ssp))
            entries.append(entry)
        tbs["appPermissions"] = entries
    if cert_issue_permissions:
        tbs["certIssuePermissions"] = list(cert_issue_permissions)
    tbs_octets = _oer.encode("ToBeSignedCertificate", tbs)
    if issuer is None:
        if self_key is None:
            raise ValueError("a self-signed certificate needs self_key")
        r, s = sign_1609(self_key, tbs_octets, b"", deterministic=deterministic)
        issuer_id: tuple[str, Any] = ("self", "sha256")
    else:
        r, s = sign_1609(issuer.private_key, tbs_octets, issuer.certificate.coer, deterministic=deterministic)
        issuer_id = ("sha256AndDigest", issuer.certificate.hashed_id8)
    value = {
        "version": 3,
        "type": "explicit",
        "issuer": issuer_id,
        "toBeSigned": tbs,
        "signature": ("ecdsaNistP256Signature", {"rSig": ("x-only", r), "sSig": s}),
    }
    coer = _oer.encode("Certificate", value)
    cert = Certificate.from_bytes(coer)
    if cert.tbs_octets != tbs_octets:  # the slicing and the encoder must agree
        raise AssertionError("toBeSigned slicing disagrees with the encoder")
    return cert
