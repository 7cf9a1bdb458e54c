"""Prefix decoding for the canonical OER security codec.

asn1tools implements ``decode_with_length`` only for BER/DER, so
:meth:`v2vproto.codec.Codec.decode_prefix` cannot report how many octets an
OER value used.  The security layer needs exactly that (to slice the received
``tbsData`` and certificates out of a frame), so this module drives the
compiled OER type with asn1tools' own bit decoder and counts what it read.
Errors are the codec's typed :class:`~v2vproto.codec.DecodeError`.
"""

from __future__ import annotations

from typing import Any

from asn1tools.codecs import oer as _oer

from ..codec import DecodeError, security

__all__ = ["decode_prefix", "encode", "spec"]

_patched = False


def _fix_bit_string_defaults(root: Any) -> None:
    """asn1tools turns ``EndEntityType DEFAULT {app}`` into a 1-bit value
    although EndEntityType is SIZE (8), so a decoded default then fails the
    type's own constraint.  Set the default to the 8-bit value {app} =
    '10000000'B everywhere it occurs in the compiled types."""
    seen: set[int] = set()
    stack = [root]
    while stack:
        obj = stack.pop()
        if id(obj) in seen or not hasattr(obj, "__dict__"):
            continue
        seen.add(id(obj))
        if getattr(obj, "name", None) == "eeType" and getattr(obj, "default", None) == (b"\x80", 1):
            obj.default = (b"\x80", 8)
        for attr in vars(obj).values():
            if isinstance(attr, (list, tuple)):
                stack.extend(attr)
            elif isinstance(attr, dict):
                stack.extend(attr.values())
            elif hasattr(attr, "__dict__") and type(attr).__module__.startswith("asn1tools"):
                stack.append(attr)


def spec() -> Any:
    """The compiled OER security specification (with the default fix applied)."""
    global _patched
    compiled = security().spec
    if not _patched:
        for compiled_type in compiled._types.values():
            _fix_bit_string_defaults(compiled_type._type)
        _patched = True
    return compiled


def decode_prefix(type_name: str, data: bytes) -> tuple[Any, int]:
    """Decode one ``type_name`` from the start of ``data``: (value, octets used)."""
    compiled = spec()._types.get(type_name)
    if compiled is None:
        raise DecodeError("unknown ASN.1 type", type_name=type_name, rule="ENC-001")
    if not data:
        raise DecodeError("empty input", type_name=type_name, rule="ENC-002")
    decoder = _oer.Decoder(bytearray(data))
    try:
        value = compiled._type.decode(decoder)
        compiled.check_constraints(value)
    except _oer.ErrorWithLocation as exc:
        exc.add_location(compiled._type)
        location = getattr(exc, "location_str", "") or type_name
        raise DecodeError(getattr(exc, "message", str(exc)), type_name=type_name, path=location, rule="ENC-002") from None
    except Exception as exc:  # asn1tools raises several unrelated types
        raise DecodeError(str(exc) or type(exc).__name__, type_name=type_name, rule="ENC-002") from None
    return value, decoder.number_of_read_bits() // 8


def encode(type_name: str, value: Any) -> bytes:
    """Canonical OER of ``value`` (the codec's checked encode)."""
    spec()
    return security().encode(type_name, value)
