"""Signer inclusion policy for the send side [SEC-022].

A sender includes its full certificate in the envelope at least once every
``certificate_period_ms`` (default 1000 ms) and whenever asked (``force``, e.g.
a new neighbour or a peer's request), and the 8-octet HashedId8 otherwise.
"""

from __future__ import annotations

__all__ = ["SignerInclusionPolicy"]


class SignerInclusionPolicy:
    """Choose ``"certificate"`` or ``"digest"`` for each outgoing frame."""

    def __init__(self, certificate_period_ms: int = 1000) -> None:
        if certificate_period_ms < 0:
            raise ValueError("certificate_period_ms must be >= 0")
        self.certificate_period_ms = certificate_period_ms
        self._last_certificate_ms: int | None = None

    def choose(self, now_ms: int, force: bool = False) -> str:
        """The signer kind for a frame sent at ``now_ms`` (monotonic milliseconds)."""
        last = self._last_certificate_ms
        if force or last is None or now_ms - last >= self.certificate_period_ms or now_ms < last:
            self._last_certificate_ms = now_ms
            return "certificate"
        return "digest"

    def request_certificate(self) -> None:
        """Make the next frame carry the certificate (e.g. a peer asked for it)."""
        self._last_certificate_ms = None
