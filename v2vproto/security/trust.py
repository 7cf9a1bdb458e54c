"""Trust store, chain validation and frame verification [PKI-020]..[PKI-028], [SEC-030]..[SEC-034].

:class:`TrustStore` holds trust anchors (self-signed root certificates whose
self-signature was checked when added) and a bounded cache of other
certificates by HashedId8.  :meth:`TrustStore.validate_chain` builds the chain
from a certificate up to an anchor by issuer digest and checks every link
(signature, validity nesting, permission subset, chain length); the structural
result is cached per certificate, so a repeated validation costs a dict lookup
and a time comparison.  :meth:`TrustStore.verify_frame` is the whole receive
check of one envelope.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

from ..reasons import Reason
from .certificates import Certificate
from .crypto import hashed_id8
from .envelope import SignedFrame, parse_envelope, verify_signature
from .errors import SecurityError
from .pki import load_manifest
from .time import time64_to_time32

__all__ = ["DEFAULT_MAX_CHAIN_LENGTH", "ChainResult", "TrustStore", "Verdict"]

#: Certificates in a chain, end entity and anchor included [PKI-025].
DEFAULT_MAX_CHAIN_LENGTH = 3


@dataclass(frozen=True)
class ChainResult:
    """The outcome of a chain validation."""

    ok: bool
    reason: Reason
    rule: str
    chain: tuple[Certificate, ...] = ()
    detail: str = ""


@dataclass(frozen=True)
class Verdict:
    """The outcome of verifying one frame."""

    ok: bool
    reason: Reason
    rule: str
    detail: str = ""
    frame: SignedFrame | None = None
    certificate: Certificate | None = None


_OK = "PKI-020"


class TrustStore:
    """Anchors, a bounded certificate cache, and cached chain results."""

    def __init__(
        self, *, max_chain_length: int = DEFAULT_MAX_CHAIN_LENGTH, cache_size: int = 4096, cache_octets: int = 16 << 20
    ) -> None:
        if max_chain_length < 1:
            raise ValueError("max_chain_length must be >= 1")
        self.max_chain_length = max_chain_length
        self.cache_size = cache_size
        #: the cache is bounded in octets of certificates too [SEC-007]
        self.cache_octets = cache_octets
        self._cached_octets = 0
        self._anchors: dict[bytes, Certificate] = {}
        self._cache: OrderedDict[bytes, Certificate] = OrderedDict()
        self._results: dict[bytes, ChainResult] = {}

    # -- contents --------------------------------------------------------------

    def add_anchor(self, cert: Certificate) -> None:
        """Trust a self-signed root; its self-signature must verify [PKI-021]."""
        if not cert.is_self_signed:
            raise SecurityError(Reason.CHAIN_ENDED_AT_UNTRUSTED_ROOT, "a trust anchor must be self-signed", "PKI-021")
        if not cert.verify_signed_by(None):
            raise SecurityError(Reason.CRYPTO_VERIFICATION_FAILURE, "anchor self-signature does not verify", "PKI-021")
        self._anchors[cert.hashed_id8] = cert
        self._results.clear()

    def add_certificate(self, cert: Certificate) -> Certificate:
        """Cache a certificate by HashedId8 (LRU-bounded); returns the cached one."""
        key = cert.hashed_id8
        if key in self._anchors:
            return self._anchors[key]
        existing = self._cache.get(key)
        if existing is not None:
            self._cache.move_to_end(key)
            return existing
        self._cache[key] = cert
        self._cached_octets += len(cert.coer)
        while len(self._cache) > self.cache_size or self._cached_octets > self.cache_octets:
            old, evicted = self._cache.popitem(last=False)
            self._cached_octets -= len(evicted.coer)
            self._results.pop(old, None)
        return cert

    def certificate_from_bytes(
        self, coer: bytes, *, digest: bytes | None = None, decoded: Certificate | None = None
    ) -> Certificate:
        """The certificate with these octets: the cached one when known, else a
        fresh decode that is *not* cached.  Only :meth:`validate_chain` caches,
        once a chain validates, so a flood of junk certificates cannot evict
        real ones from the bounded cache [PKI-020].

        ``digest`` is the octets' HashedId8 when the caller computed it already
        (:func:`~.envelope.parse_envelope` does, for a frame's signer): the
        certificate is then found without hashing it again.  A wrong digest
        only costs a decode: the cached certificate must have these octets.
        ``decoded`` is the certificate the envelope parse read from these octets
        (:attr:`~.envelope.SignedFrame.certificates`): it is used instead of a
        second decode [SEC-030]."""
        if digest is None:
            digest = hashed_id8(coer) if decoded is None else decoded.hashed_id8
        cached = self.lookup(digest)
        if cached is not None and cached.coer == coer:
            return cached
        if decoded is not None and decoded.coer == coer:
            return decoded
        return Certificate.from_bytes(coer)

    def lookup(self, hashed_id8: bytes) -> Certificate | None:
        """The anchor or cached certificate with this HashedId8."""
        cert = self._anchors.get(hashed_id8)
        if cert is not None:
            return cert
        cert = self._cache.get(hashed_id8)
        if cert is not None:
            self._cache.move_to_end(hashed_id8)
        return cert

    @property
    def anchors(self) -> tuple[Certificate, ...]:
        return tuple(self._anchors.values())

    def __len__(self) -> int:
        return len(self._anchors) + len(self._cache)

    # -- chains ----------------------------------------------------------------

    def validate_chain(self, cert: Certificate, at_time32: int, candidates: tuple[Certificate, ...] = ()) -> ChainResult:
        """Validate ``cert``'s chain at ``at_time32``, a Time32 (TAI seconds):
        callers convert a frame's Time64 ``generationTime`` with
        :func:`~v2vproto.security.time.time64_to_time32` [TIM-004].

        ``candidates`` are issuer certificates that arrived with the frame; they
        may complete the chain.  A chain that validates is cached whole, so
        the next frame from the same signer costs a dict lookup."""
        result = self._results.get(cert.hashed_id8)
        # a cached result is a validated chain, never empty; certificates compare by identity
        if result is None or result.chain[0] is not cert:
            result = self._structural(cert, {c.hashed_id8: c for c in candidates})
            if result.ok:
                # Only a validated chain is remembered, so both the certificate
                # cache and the result cache stay bounded under a flood of junk.
                for member in result.chain:
                    self.add_certificate(member)
                self._results[cert.hashed_id8] = result
        if not result.ok:
            return result
        # validity is nested along the chain, so the end entity's window rules
        start, end = cert.validity
        if at_time32 < start:
            return ChainResult(False, Reason.CERTIFICATE_NOT_YET_VALID, "PKI-024", result.chain, "before validity start")
        if at_time32 > end:
            return ChainResult(False, Reason.CERTIFICATE_EXPIRED, "PKI-024", result.chain, "after validity end")
        return result

    def _structural(self, cert: Certificate, candidates: dict[bytes, Certificate]) -> ChainResult:
        chain = [cert]
        current = cert
        while current.hashed_id8 not in self._anchors:
            if current.is_self_signed:
                return ChainResult(
                    False, Reason.CHAIN_ENDED_AT_UNTRUSTED_ROOT, "PKI-021", tuple(chain), "self-signed, not an anchor"
                )
            if len(chain) >= self.max_chain_length:
                return ChainResult(
                    False,
                    Reason.CHAIN_WAS_TOO_LONG,
                    "PKI-025",
                    tuple(chain),
                    f"no anchor within {self.max_chain_length} certificates",
                )
            assert current.issuer_digest is not None
            issuer = self.lookup(current.issuer_digest) or candidates.get(current.issuer_digest)
            if issuer is None:
                return ChainResult(
                    False,
                    Reason.CERTIFICATE_NOT_FOUND,
                    "PKI-020",
                    tuple(chain),
                    f"issuer {current.issuer_digest.hex()} unknown",
                )
            chain.append(issuer)
            current = issuer
        for depth in range(len(chain) - 1):
            child, parent = chain[depth], chain[depth + 1]
            if not parent.is_ca:
                return ChainResult(
                    False, Reason.INCONSISTENT_CHAIN_PERMISSIONS, "PKI-022", tuple(chain), "issuer is not a CA"
                )
            if not child.verify_signed_by(parent):
                return ChainResult(
                    False,
                    Reason.CRYPTO_VERIFICATION_FAILURE,
                    "PKI-023",
                    tuple(chain),
                    f"signature of {child.hashed_id8.hex()} does not verify",
                )
            if child.validity[0] < parent.validity[0] or child.validity[1] > parent.validity[1]:
                return ChainResult(
                    False,
                    Reason.INCONSISTENT_CHAIN_VALIDITY,
                    "PKI-024",
                    tuple(chain),
                    f"validity of {child.hashed_id8.hex()} is not within its issuer's",
                )
            below = depth + 1  # certificates below `parent`, end entity included
            problem = _permission_problem(child, parent, below, not chain[0].is_ca)
            if problem:
                return ChainResult(False, Reason.INCONSISTENT_CHAIN_PERMISSIONS, "PKI-022", tuple(chain), problem)
        return ChainResult(True, Reason.OK, _OK, tuple(chain))

    # -- frames ----------------------------------------------------------------

    def verify_frame(self, frame: bytes | SignedFrame, *, require_psid: int | None = None) -> Verdict:
        """Parse (if needed) and verify one frame: signer resolution, chain at
        the generation time, PSID permission, header consistency, signature."""
        try:
            parsed = frame if isinstance(frame, SignedFrame) else parse_envelope(frame)
        except SecurityError as exc:
            return Verdict(False, exc.reason, exc.rule, exc.detail)
        if parsed.generation_time is None:
            return Verdict(False, Reason.INVALID_INPUT, "SEC-005", "generationTime is absent", parsed)
        if parsed.expiry_time is not None and parsed.expiry_time <= parsed.generation_time:
            return Verdict(
                False, Reason.EXPIRY_TIME_BEFORE_GENERATION_TIME, "SEC-005", "expiryTime not after generationTime", parsed
            )
        if require_psid is not None and parsed.psid != require_psid:
            return Verdict(False, Reason.UNAUTHORIZED_PSID, "SEC-040", f"PSID {parsed.psid} is not ours", parsed)
        if parsed.signer_kind == "self":
            return Verdict(False, Reason.CERTIFICATE_NOT_FOUND, "SEC-023", "self-signed frames are not accepted", parsed)
        if parsed.signer_kind == "certificate":
            try:
                extras = tuple(
                    self.certificate_from_bytes(extra, decoded=read)
                    for extra, read in zip(parsed.extra_certificates, parsed.certificates[1:])
                )
                cert: Certificate | None = self.certificate_from_bytes(
                    parsed.signer_certificate or b"", digest=parsed.signer_digest, decoded=parsed.certificates[0]
                )
            except SecurityError as exc:
                return Verdict(False, exc.reason, exc.rule, exc.detail, parsed)
        else:
            extras = ()
            assert parsed.signer_digest is not None
            cert = self.lookup(parsed.signer_digest)
            if cert is None:
                return Verdict(
                    False,
                    Reason.CERTIFICATE_NOT_FOUND,
                    "SEC-031",
                    f"no certificate with HashedId8 {parsed.signer_digest.hex()}",
                    parsed,
                )
        assert cert is not None
        chain = self.validate_chain(cert, time64_to_time32(parsed.generation_time), extras)
        if not chain.ok:
            return Verdict(False, chain.reason, chain.rule, chain.detail, parsed, cert)
        if parsed.psid not in cert.psid_ssps:
            return Verdict(
                False, Reason.UNAUTHORIZED_PSID, "SEC-032", f"certificate does not grant PSID {parsed.psid}", parsed, cert
            )
        if not verify_signature(parsed, cert.public_key, cert.coer, signer_cert_hash=cert.sha256):
            return Verdict(False, Reason.CRYPTO_VERIFICATION_FAILURE, "SEC-010", "signature does not verify", parsed, cert)
        return Verdict(True, Reason.OK, "SEC-030", "", parsed, cert)

    # -- loading ---------------------------------------------------------------

    @classmethod
    def from_pki_dir(cls, path: str | Path, **kwargs: int) -> TrustStore:
        """A store trusting the root of a ``v2v pki init`` directory and caching
        every other certificate it lists."""
        base = Path(path)
        manifest = load_manifest(base)
        store = cls(**kwargs)
        store.add_anchor(Certificate.from_bytes((base / manifest["root"]["certificate"]).read_bytes()))
        for entry in [*manifest.get("cas", []), *manifest.get("aircraft", [])]:
            store.add_certificate(Certificate.from_bytes((base / entry["certificate"]).read_bytes()))
        return store


def _permission_problem(child: Certificate, parent: Certificate, below: int, end_entity: bool) -> str:
    """Why ``child`` is not within ``parent``'s issuing permissions ('' if it is)."""
    perms = parent.issue_permissions
    for psid, ssp in child.psid_ssps.items():
        grant = next((g for g in perms if g.covers_psid(psid) and g.app), None)
        if grant is None:
            return f"issuer may not grant PSID {psid}"
        if not grant.permits_ssp(psid, ssp):
            return f"SSP {ssp.hex() if ssp else None} for PSID {psid} exceeds the issuer's range"
    for sub in child.issue_permissions:
        if not any(g.contains(sub) for g in perms):
            return "issuing permissions exceed the issuer's"
    # 1609.2 chain length: minChainLength <= below <= minChainLength + chainLengthRange
    # (a range of -1 means no upper bound); the lower bound binds end entities only
    for g in perms:
        high = None if g.chain_length_range == -1 else g.min_chain_length + g.chain_length_range
        if high is not None and below > high:
            return f"{below} certificate(s) below an issuer that allows at most {high}"
        if end_entity and below < g.min_chain_length:
            return f"{below} certificate(s) below an issuer that requires at least {g.min_chain_length}"
    return ""
