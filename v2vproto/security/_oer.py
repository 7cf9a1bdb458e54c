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

__all__ = ["decode_prefix", "encode"]


def decode_prefix(type_name: str, data: bytes) -> tuple[Any, int]:
    """Decode one ``type_name`` from the start of ``data``: (value, octets used)."""
    codec = security()
    spec = codec.spec
    compiled = spec._types.get(type_name)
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
    return security().encode(type_name, value)
