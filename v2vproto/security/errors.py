"""The security layer's typed errors: each carries a :class:`~v2vproto.reasons.Reason`,
a human-readable detail and the spec rule it enforces."""

from __future__ import annotations

from ..reasons import Reason

__all__ = ["CertificateError", "EnvelopeError", "SecurityError"]


class SecurityError(Exception):
    """A security-layer failure: ``reason`` (registry code), ``detail``, ``rule``."""

    def __init__(self, reason: Reason, detail: str, rule: str) -> None:
        self.reason = reason
        self.detail = detail
        self.rule = rule
        super().__init__(str(self))

    def __str__(self) -> str:
        return f"{self.reason.name}: {self.detail} [{self.rule}]"


class EnvelopeError(SecurityError):
    """A frame is not a well-formed envelope of the profile (parsing only)."""


class CertificateError(SecurityError):
    """A certificate does not decode or breaks the certificate profile."""
