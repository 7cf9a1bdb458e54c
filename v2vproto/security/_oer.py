"""The canonical OER security codec, as the security modules use it.

A thin layer over :func:`v2vproto.codec.security`: the codec itself decodes
OER prefixes (counting the octets its decoder read) and pads named-bit
BIT STRING defaults that asn1tools compiles too short (1609.2's
``eeType EndEntityType DEFAULT {app}``).  Errors are the codec's typed
:class:`~v2vproto.codec.DecodeError` / :class:`~v2vproto.codec.EncodeError`.
"""

from __future__ import annotations

from typing import Any

from ..codec import security

__all__ = ["decode_prefix", "encode", "spec"]


def spec() -> Any:
    """The compiled OER security specification."""
    return security().spec


def decode_prefix(type_name: str, data: bytes) -> tuple[Any, int]:
    """Decode one ``type_name`` from the start of ``data``: (value, octets used)."""
    return security().decode_prefix(type_name, data)


def encode(type_name: str, value: Any) -> bytes:
    """Canonical OER of ``value`` (the codec's checked encode)."""
    return security().encode(type_name, value)
