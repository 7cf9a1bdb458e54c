"""Reading a payload's header without decoding it [RCV-005].

Both V2vMessage alternatives begin with StationId (32 bits), TimestampMs
(42 bits) and SequenceNumber (16 bits), so in the UPER ``V2vPdu`` they sit at
fixed bit offsets: after the 8-bit protocolVersion, the V2vMessage extension
bit, the 1-bit choice index and the chosen SEQUENCE's extension bit -- and,
for a CoordinationMessage, its 4-bit preamble of OPTIONAL members (resource,
parameters, abortReason, clearOutcome).  So the header starts at bit 11 for a
beacon and at bit 15 for a coordination message.

:func:`peek_payload` reads it with one integer conversion; the station uses it
(as :func:`peek_fields`, the same as a tuple) for the relevance and replay
checks that come before the signature verify.
A test checks with hypothesis that the peek equals the full decode.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..codec import PROTOCOL_VERSION
from ..errors import RuleError
from ..reasons import Reason

__all__ = ["PayloadHeader", "PeekError", "peek_fields", "peek_payload", "rewrite_header"]

_HEADER_BITS = 32 + 42 + 16
_START = {"beacon": 11, "coordination": 15}
_NEED_BYTES = {k: (v + _HEADER_BITS + 7) // 8 for k, v in _START.items()}
_WINDOW = 14  # bytes read: enough for both classes
_WINDOW_BITS = _WINDOW * 8
# per class: (bytes the header needs, right shift that puts the header's last bit at bit 0 of the window)
_BEACON = (_NEED_BYTES["beacon"], _WINDOW_BITS - _START["beacon"] - _HEADER_BITS)
_COORDINATION = (_NEED_BYTES["coordination"], _WINDOW_BITS - _START["coordination"] - _HEADER_BITS)


@dataclass(frozen=True, slots=True)
class PayloadHeader:
    kind: str  # "beacon" | "coordination"
    sender: int  # stationId (beacon) / sender (coordination)
    generation_time_ms: int
    sequence: int


class PeekError(RuleError):
    """The payload header cannot be read: ``(reason, rule, detail)`` [RCV-005]."""


def peek_payload(payload: bytes) -> PayloadHeader:
    """The (kind, sender, generation time, sequence) of a UPER V2vPdu."""
    return PayloadHeader(*peek_fields(payload))


def peek_fields(payload: bytes) -> tuple[str, int, int, int]:
    """:func:`peek_payload` as a plain tuple (kind, sender, generation time ms,
    sequence): the station's receive path reads the header of every frame and
    skips building the frozen dataclass."""
    if not payload:
        raise PeekError(Reason.INVALID_PAYLOAD, "ENC-002", "empty payload")
    if payload[0] != PROTOCOL_VERSION:
        raise PeekError(Reason.UNSUPPORTED_PROTOCOL_VERSION, "ENC-005", f"protocolVersion {payload[0]}")
    if len(payload) < 2:
        raise PeekError(Reason.INVALID_PAYLOAD, "RCV-005", "payload ends before the message header")
    second = payload[1]
    if second & 0x80:
        raise PeekError(Reason.INVALID_PAYLOAD, "RCV-005", "V2vMessage extension alternative unknown to version 1")
    if second & 0x40:
        kind = "coordination"
        need, shift = _COORDINATION
    else:
        kind = "beacon"
        need, shift = _BEACON
    if len(payload) < need:
        raise PeekError(Reason.INVALID_PAYLOAD, "RCV-005", "payload ends inside the message header")
    v = int.from_bytes(payload[:_WINDOW].ljust(_WINDOW, b"\x00"), "big")
    seq = (v >> shift) & 0xFFFF
    gen = (v >> (shift + 16)) & ((1 << 42) - 1)
    sender = (v >> (shift + 58)) & 0xFFFF_FFFF
    return kind, sender, gen, seq


def rewrite_header(payload: bytes, *, sender: int, generation_time_ms: int, sequence: int) -> bytes:
    """``payload`` with its header fields replaced in place (same length).

    For generators that make many frames from one encoded template (traces,
    load tests): the result decodes to the template with those three fields
    changed.
    """
    kind = peek_payload(payload).kind
    if not (0 <= sender < 1 << 32 and 0 <= generation_time_ms < 1 << 42 and 0 <= sequence < 1 << 16):
        raise ValueError("header field out of range")
    width = max(len(payload), _WINDOW)
    v = int.from_bytes(payload.ljust(width, b"\x00"), "big")
    shift = width * 8 - _START[kind] - _HEADER_BITS
    mask = ((1 << _HEADER_BITS) - 1) << shift
    field = (sender << 58) | (generation_time_ms << 16) | sequence
    v = (v & ~mask) | (field << shift)
    return v.to_bytes(width, "big")[: len(payload)]
