"""Verify once per transmission: a bounded memo of signature results.

A 1609.2 signature check [SEC-010] is a pure function of the signer's
certificate (its public key, and the certificate octets hashed into the
signing input), the received ``tbsData`` octets and the signature (r, s).
When the receivers of one trace replay receive the same transmitted frame,
the first to reach the verify computes it and the others take its result
from :class:`VerifyMemo`, keyed by exactly those inputs:
``(certificate COER, tbsData octets, r, s)``.  The certificate's COER
determines its public key and the signer half of the signing input, so two
frames share a result only when every input of the verify is equal octet for
octet; a frame whose signature or signed octets differ in one bit is a
different key and is verified on its own.

Only the verify is shared.  Every station still runs every other check
itself, in its own order, and counts the verify as its own
(``ReferenceStation.verify_count``); the memo is an optional collaborator of
the station (``ReferenceStation(..., verify_memo=memo)``), off unless given,
so the conformance oracle never uses it.

Memory is bounded in entries and in octets: when either bound would be
passed, the oldest entries go first (a replay runs in receive-time order,
and the copies of one transmission arrive within the link's latency spread,
so the recent entries are the useful ones).  With ``horizon_us`` (a replay
passes its stations' maximum age plus the future tolerance) an entry also
goes once a frame generated more than that after it reaches the memo: no
frame that old passes the relevance checks, which run before the verify, so
the memo holds a few seconds of transmissions, not a fixed count.
Evicting never changes a result, only whether it is computed again.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..security.envelope import verify_signature

if TYPE_CHECKING:
    from ..security.certificates import Certificate
    from ..security.envelope import SignedFrame

__all__ = ["DEFAULT_MAX_BYTES", "DEFAULT_MAX_ENTRIES", "VerifyMemo"]

#: default bounds: enough for several seconds of a 60-receiver paper-scale trace
DEFAULT_MAX_ENTRIES = 1 << 16
DEFAULT_MAX_BYTES = 32 << 20
#: what an entry costs beyond its octets: the key tuple, the dict slot and the
#: bytes objects' headers (CPython 3.11, 64-bit; rounded up)
ENTRY_OVERHEAD = 256


class VerifyMemo:
    """Signature results keyed by ``(certificate COER, tbsData, r, s)``.

    ``verify(frame, cert)`` returns what
    ``verify_signature(frame, cert.public_key, cert.coer, signer_cert_hash=cert.sha256)``
    returns, computing it only the first time those inputs are seen (while
    the entry is held).  ``hits`` and ``misses`` count the shared and the
    computed results; ``len(memo)`` and :attr:`bytes` are the entries and
    octets held (at most ``max_entries`` and ``max_bytes``)."""

    __slots__ = ("_results", "bytes", "evictions", "hits", "horizon_us", "max_bytes", "max_entries", "misses")

    def __init__(
        self, max_entries: int = DEFAULT_MAX_ENTRIES, max_bytes: int = DEFAULT_MAX_BYTES, *, horizon_us: int | None = None
    ) -> None:
        if max_entries < 1 or max_bytes < 1:
            raise ValueError("a verify memo needs room for at least one entry")
        if horizon_us is not None and horizon_us < 0:
            raise ValueError("the horizon must not be negative")
        self.max_entries = int(max_entries)
        self.max_bytes = int(max_bytes)
        self.horizon_us = horizon_us
        # insertion order is age order: the first key is the oldest
        self._results: dict[tuple[bytes, bytes, bytes, bytes], tuple[bool, int, int]] = {}
        self.bytes = 0
        self.hits = 0
        self.misses = 0
        self.evictions = 0

    def __len__(self) -> int:
        return len(self._results)

    def verify(self, frame: SignedFrame, cert: Certificate) -> bool:
        """The signature check of ``frame`` by ``cert`` [SEC-010], shared."""
        sig = frame.signature
        coer = cert.coer
        tbs = frame.tbs_octets
        key = (coer, tbs, sig.r, sig.s)
        results = self._results
        got = results.get(key)
        if got is not None:
            self.hits += 1
            return got[0]
        ok = verify_signature(frame, cert.public_key, coer, signer_cert_hash=cert.sha256)
        self.misses += 1
        cost = len(coer) + len(tbs) + len(sig.r) + len(sig.s) + ENTRY_OVERHEAD
        if cost > self.max_bytes:
            return ok  # larger than the whole memo: computed, not kept
        gen = frame.generation_time or 0
        horizon = self.horizon_us
        while results:
            oldest = next(iter(results))
            entry = results[oldest]
            if not (
                len(results) >= self.max_entries
                or self.bytes + cost > self.max_bytes
                or (horizon is not None and entry[2] < gen - horizon)
            ):
                break
            del results[oldest]
            self.bytes -= entry[1]
            self.evictions += 1
        results[key] = (ok, cost, gen)
        self.bytes += cost
        return ok

    def clear(self) -> None:
        self._results.clear()
        self.bytes = 0

    def stats(self) -> dict[str, int]:
        return {
            "hits": self.hits,
            "misses": self.misses,
            "evictions": self.evictions,
            "entries": len(self._results),
            "bytes": self.bytes,
            "maxEntries": self.max_entries,
            "maxBytes": self.max_bytes,
        }
