"""Trust store, chain validation and frame verification [PKI-020]..[PKI-028], [SEC-030]..[SEC-034].

:class:`TrustStore` holds trust anchors (self-signed root certificates whose
self-signature was checked when added) and a cache of other certificates by
the HashedId8 of their (canonical) encoding, bounded in entries and in
octets.  :meth:`TrustStore.chain_for` builds the chain from a certificate up
to an anchor by issuer digest and checks every link (signature, validity
nesting, permission subset, chain length); the structural result of a
remembered chain is cached per certificate, so a repeated validation costs a
dict lookup.

The caches are unforgeable [PKI-020]: on the receive path nothing enters or
refreshes them on behalf of a frame whose own signature has not verified.
Lookups only read; :meth:`TrustStore.remember` is called by the receive
pipeline's ``signature`` check once the frame verified, and only then are the
chain's certificates cached (or moved to the young end of the LRU order).  A
flood of junk, re-encoded or genuine-but-replayed certificates attached to
badly signed frames therefore never evicts a certificate a verified frame put
there.  A cache hit for a carried certificate needs the very same octets, not
only the same HashedId8.

:meth:`TrustStore.verify_frame` runs the envelope-and-trust checks of the
station's receive pipeline (:mod:`v2vproto.station.checks`), so it gives the
verdict, reason and rule the station gives.
"""

from __future__ import annotations

from collections import OrderedDict
import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..reasons import Reason
from .certificates import Certificate
from .crypto import hashed_id8
from .envelope import SignedFrame
from .errors import SecurityError
from .pki import load_manifest

__all__ = ["DEFAULT_CACHE_OCTETS", "DEFAULT_CACHE_SIZE", "DEFAULT_MAX_CHAIN_LENGTH", "ChainResult", "TrustStore", "Verdict"]

#: Certificates in a chain, end entity and anchor included [PKI-025].
DEFAULT_MAX_CHAIN_LENGTH = 3
#: Certificates the cache holds (anchors aside), and their octets at most [PKI-020], [SEC-007].
DEFAULT_CACHE_SIZE = 4096
DEFAULT_CACHE_OCTETS = 16 << 20


@dataclass(frozen=True, init=False)
class ChainResult:
    """The outcome of a chain validation.  A validated chain ends at its anchor;
    it also carries, computed once, the HashedId8s of the members the cache
    holds (all but the anchor) and the SHA-256 of the end entity's octets
    (the signer input of [SEC-010])."""

    ok: bool
    reason: Reason
    rule: str
    chain: tuple[Certificate, ...] = ()
    detail: str = ""
    cached_keys: tuple[bytes, ...] = field(init=False, repr=False, compare=False)
    signer_hash: bytes | None = field(init=False, repr=False, compare=False)

    def __init__(self, ok: bool, reason: Reason, rule: str, chain: tuple[Certificate, ...] = (), detail: str = "") -> None:
        # the dataclass's fields stored straight into the instance (its frozen
        # __init__ and __post_init__ would set each through object.__setattr__;
        # every rejected chain builds one)
        d = self.__dict__
        d["ok"] = ok
        d["reason"] = reason
        d["rule"] = rule
        d["chain"] = chain
        d["detail"] = detail
        if ok and chain:
            d["cached_keys"] = tuple([c.hashed_id8 for c in chain[:-1]])
            d["signer_hash"] = chain[0].sha256  # SHA-256 of its octets, computed when it was read
        else:
            d["cached_keys"] = ()
            d["signer_hash"] = None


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
        self,
        *,
        max_chain_length: int = DEFAULT_MAX_CHAIN_LENGTH,
        cache_size: int = DEFAULT_CACHE_SIZE,
        cache_octets: int = DEFAULT_CACHE_OCTETS,
    ) -> None:
        if max_chain_length < 1:
            raise ValueError("max_chain_length must be >= 1")
        if cache_size < 1 or cache_octets < 1:
            raise ValueError("cache_size and cache_octets must be >= 1")
        self.max_chain_length = max_chain_length
        self.cache_size = cache_size
        #: the cache is bounded in octets of certificates too [SEC-007]
        self.cache_octets = cache_octets
        self._anchors: dict[bytes, Certificate] = {}
        self._cache: OrderedDict[bytes, Certificate] = OrderedDict()
        self._cached_octets = 0
        self._results: dict[bytes, ChainResult] = {}
        #: child HashedId8 -> the issuer whose signature on it verified, for the
        #: certificates the cache holds (filled by remember, emptied by eviction)
        self._links: dict[bytes, Certificate] = {}
        self._verifiers: dict[int | None, Any] = {}

    # -- contents --------------------------------------------------------------

    def add_anchor(self, cert: Certificate) -> None:
        """Trust a self-signed root; its self-signature must verify [PKI-021]."""
        if not cert.is_self_signed:
            raise SecurityError(Reason.CHAIN_ENDED_AT_UNTRUSTED_ROOT, "PKI-021", "a trust anchor must be self-signed")
        if not cert.verify_signed_by(None):
            raise SecurityError(Reason.CRYPTO_VERIFICATION_FAILURE, "PKI-021", "anchor self-signature does not verify")
        self._anchors[cert.hashed_id8] = cert
        self._results.clear()
        self._links.clear()

    def add_certificate(self, cert: Certificate) -> Certificate:
        """Cache a certificate by HashedId8 (LRU-bounded in entries and
        octets); returns the cached one.  For certificates the caller trusts
        (a PKI directory, a configure request): the receive path caches only
        through :meth:`remember`."""
        key = cert.hashed_id8
        if key in self._anchors:
            return self._anchors[key]
        existing = self._cache.get(key)
        if existing is not None and existing.coer == cert.coer:
            self._cache.move_to_end(key)
            return existing
        if existing is not None:  # other octets under the same HashedId8: the newer ones
            self._evict(key)
        self._cache[key] = cert
        self._cached_octets += len(cert.coer)
        cache = self._cache
        while len(cache) > self.cache_size or (self._cached_octets > self.cache_octets and len(cache) > 1):
            self._evict(next(iter(cache)))
        return cert

    def _evict(self, key: bytes) -> None:
        old = self._cache.pop(key)
        self._cached_octets -= len(old.coer)
        self._results.pop(key, None)
        self._links.pop(key, None)

    def remember(self, result: ChainResult) -> None:
        """Cache (or refresh) a validated chain: called once a frame signed by
        its end entity has verified [PKI-020].  Every certificate of the
        chain but the anchor enters the certificate cache, or moves to its
        young end, and the chain is cached for its end entity."""
        if not result.ok:
            raise ValueError("only a validated chain is remembered")
        cache = self._cache
        end_entity = result.chain[0]
        if self._results.get(end_entity.hashed_id8) is result:  # the usual case: refresh only
            for key in result.cached_keys:
                if key in cache:
                    cache.move_to_end(key)
            return
        for member in result.chain:
            key = member.hashed_id8
            if key in cache and cache[key].coer == member.coer:
                cache.move_to_end(key)
            elif key not in self._anchors:
                self.add_certificate(member)
        chain = result.chain
        for child, parent in zip(chain, chain[1:]):
            if cache.get(child.hashed_id8) is child:  # the links of cached certificates verified
                self._links[child.hashed_id8] = parent
        if end_entity.hashed_id8 in cache:  # (a byte budget smaller than one chain may not hold it)
            self._results[end_entity.hashed_id8] = result

    def memory(self) -> dict[str, int]:
        """What the store holds: certificates cached and their octets, cached chains, anchors."""
        return {
            "certificates": len(self._cache),
            "certificate_octets": self._cached_octets,
            "chains": len(self._results),
            "links": len(self._links),
            "anchors": len(self._anchors),
        }

    def certificate_from_bytes(
        self, coer: bytes, *, digest: bytes | None = None, decoded: Certificate | None = None
    ) -> Certificate:
        """The certificate with these octets: the cached one when known (same
        HashedId8 *and* the same octets), else a fresh decode that is *not*
        cached.  Only :meth:`remember` caches, once a frame's signature
        verified, so a flood of junk certificates cannot evict real ones
        from the bounded cache [PKI-020].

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
        """The anchor or cached certificate with this HashedId8.  A read only:
        the LRU order moves when a verified frame is :meth:`remember`-ed."""
        cert = self._anchors.get(hashed_id8)
        if cert is not None:
            return cert
        return self._cache.get(hashed_id8)

    @property
    def anchors(self) -> tuple[Certificate, ...]:
        return tuple(self._anchors.values())

    def __len__(self) -> int:
        return len(self._anchors) + len(self._cache)

    # -- chains ----------------------------------------------------------------

    def validate_chain(
        self, cert: Certificate, at_time32: int, candidates: tuple[Certificate, ...] = (), *, remember: bool = True
    ) -> ChainResult:
        """Validate ``cert``'s chain at ``at_time32``, a Time32 (TAI seconds):
        callers convert a frame's Time64 ``generationTime`` with
        :func:`~v2vproto.security.time.time64_to_time32` [TIM-004].

        ``candidates`` are issuer certificates that arrived with the frame; they
        may complete the chain.  A chain that validates is cached whole
        (:meth:`remember`), so the next call for the same certificate costs a
        dict lookup: this is the API for certificates the caller holds; the
        receive path uses :meth:`chain_for` and remembers a chain only once
        the frame's signature verified (or passes ``remember=False`` and calls
        :meth:`remember` itself once it has)."""
        result = self.chain_for(cert, candidates)
        if not result.ok:
            return result
        if remember:
            self.remember(result)
        # validity is nested along the chain, so the end entity's window rules
        start, end = cert.validity
        if at_time32 < start:
            return ChainResult(False, Reason.CERTIFICATE_NOT_YET_VALID, "PKI-024", result.chain, "before validity start")
        if at_time32 > end:
            return ChainResult(False, Reason.CERTIFICATE_EXPIRED, "PKI-024", result.chain, "after validity end")
        return result

    def chain_for(self, cert: Certificate, candidates: tuple[Certificate, ...] = ()) -> ChainResult:
        """``cert``'s chain to an anchor, its links checked (not its validity at
        a time): the remembered chain when ``cert`` is the cached certificate,
        else built and checked afresh.  Caches nothing [PKI-020]."""
        result = self._results.get(cert.hashed_id8)
        # a cached result is a validated chain, never empty; certificates compare by identity
        if result is not None and result.chain[0] is cert:
            return result
        return self._structural(cert, {c.hashed_id8: c for c in candidates} if candidates else {})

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
        # links from the anchor down: an issuer is authenticated before its
        # permissions judge, or its key verifies, the certificate below it, so
        # a fake CA under a real root costs one verify, its own [SEC-008]
        for depth in range(len(chain) - 2, -1, -1):
            child, parent = chain[depth], chain[depth + 1]
            if not parent.is_ca:
                return ChainResult(
                    False, Reason.INCONSISTENT_CHAIN_PERMISSIONS, "PKI-022", tuple(chain), "issuer is not a CA"
                )
            # an issuer link a verified frame's chain checked already is not
            # verified again: a new ticket costs one verify, its own [RCV-006]
            known = self._links.get(child.hashed_id8) is parent and self._cache.get(child.hashed_id8) is child
            if not known and not child.verify_signed_by(parent):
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
        """Verify one frame with the envelope-and-trust checks of the receive
        pipeline (:data:`~v2vproto.station.checks.RECEIVE_CHECKS`, scopes
        ``envelope`` and ``trust``), in its order and with its rules: parse,
        PSID ([RCV-003], when ``require_psid`` is given; else the frame's own
        PSID must be granted), generationTime [RCV-004], expiryTime after it
        [RLV-004], signer [TRU-001], chain [TRU-002], validity at the
        generation time [TRU-003], PSID permission [TRU-004], signature
        [TRU-005].  A verified chain is remembered, as on receive."""
        # The station package sits above this one (it imports TrustStore), so
        # the shared table is imported where it is used.
        from ..station.checks import ENVELOPE, TRUST

        verifier = self._verifiers.get(require_psid)
        if verifier is None:
            verifier = self._verifiers[require_psid] = _verifier(self, require_psid)
        # a parsed frame is not parsed again (its certificates were read once [SEC-030])
        verdict, f = verifier.check_frame(frame, (ENVELOPE, TRUST))
        return Verdict(
            verdict.accepted,
            verdict.reason,
            verdict.rule,
            verdict.detail,
            getattr(f, "sf", None),
            f.cert,
        )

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


def _verifier(store: TrustStore, psid: int | None) -> Any:
    """A station that only checks frames (``check_frame``) against ``store``;
    without a PSID it leaves out the PSID check, so a frame's own PSID is the
    one its certificate must grant."""
    from ..station import ReferenceStation, StationConfig
    from ..station.checks import RECEIVE_CHECKS

    if psid is None:
        return ReferenceStation(StationConfig(), store, checks=[c for c in RECEIVE_CHECKS if c.name != "psid"])
    return ReferenceStation(StationConfig(psid=psid), store)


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
