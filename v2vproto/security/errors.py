"""The security layer's typed errors: :class:`~v2vproto.errors.RuleError`
subclasses, each carrying a :class:`~v2vproto.reasons.Reason`, the spec rule
it enforces and a human-readable detail, constructed as
``(reason, rule, detail)``."""

from __future__ import annotations

from ..errors import RuleError

__all__ = ["CertificateError", "EnvelopeError", "SecurityError"]


class SecurityError(RuleError):
    """A security-layer failure: ``reason`` (registry code), ``rule``, ``detail``."""


class EnvelopeError(SecurityError):
    """A frame is not a well-formed envelope of the profile (parsing only)."""


class CertificateError(SecurityError):
    """A certificate does not decode or breaks the certificate profile."""
