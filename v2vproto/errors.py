"""The one rule-error type: every refusal of the protocol carries ``(reason, rule, detail)``.

h2's ``errors.py`` and asn1tools' single error root are the model: one
exception type holds the verdict's reason code
(:class:`~v2vproto.reasons.Reason`), the spec rule ID it enforces
(``"TRU-005"``) and a human-readable detail, constructed in that one order
everywhere:

    raise RuleError(Reason.CRYPTO_VERIFICATION_FAILURE, "TRU-005", "signature does not verify")

The receive side raises it inside the checks of the pipeline
(:mod:`v2vproto.station.checks`) and turns it into a REJECT verdict at the
one receive boundary (``ReferenceStation.receive``); the send side raises it
out of the station's send calls (a step the lifecycle table forbids).  The
older names stay importable as subclasses with the same constructor:
:class:`~v2vproto.security.errors.SecurityError` (envelope, certificate,
trust, PKI), :class:`~v2vproto.station.LocalProtocolError` (send-side
refusals), :class:`~v2vproto.station.lifecycle.LifecycleError` (the
transition table), :class:`~v2vproto.station.peek.PeekError` (the payload
header peek), :class:`~v2vproto.codec.CodecError` with its
:class:`~v2vproto.codec.DecodeError` and :class:`~v2vproto.codec.EncodeError`
(the ASN.1 codec, adding the type and the field path) and
:class:`~v2vproto.wsmp.FramingError` (WSMP framing, adding the octet
offset).  Callers read the fields, never the text: ``str()`` of an error is
for people.
"""

from __future__ import annotations

from .reasons import Reason

__all__ = ["RuleError"]


class RuleError(Exception):
    """A protocol rule is broken: ``reason`` (registry code), ``rule`` (spec ID), ``detail``."""

    def __init__(self, reason: Reason, rule: str, detail: str = "") -> None:
        # A rule ID holds no space and a detail nearly always does, and the
        # reason is a registry code: this catches a call written in an older
        # argument order ((reason, detail, rule), or (detail, *, rule=...)).
        if reason.__class__ is not Reason:
            raise TypeError(f"RuleError(reason, rule, detail): {reason!r} is not a Reason")
        if " " in rule:
            raise TypeError(f"RuleError(reason, rule, detail): {rule!r} is not a rule ID")
        self.reason = reason
        self.rule = rule
        self.detail = detail
        # (BaseException.__new__ keeps the arguments as ``args`` already)

    def __str__(self) -> str:
        return f"{self.reason.name}: {self.detail} [{self.rule}]"

    def __reduce__(self) -> tuple[object, ...]:
        # subclasses keep the constructor, so pickling (process pools) round-trips
        return (type(self), (self.reason, self.rule, self.detail))
