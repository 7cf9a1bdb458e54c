"""Service specific permissions (SSP) of the v2vproto PSID [PKI-010].

The SSP is a 1609.2 ``BitmapSsp`` of two octets:

* octet 0: SSP format version, :data:`SSP_VERSION` (1);
* octet 1: a bitmap whose bit *i* (bit 0 = most significant bit) grants the
  coordination function with ``TacticalFunction`` enumeration index *i*:
  yieldPass, admission, sequencing, rejoin, release, priority, contingency,
  hazardClear.

Beacons need no SSP bit: holding the PSID permits beaconing.

A certificate may carry an ``opaque`` SSP instead; its octets are kept as
:class:`OpaqueSsp` and grant nothing, whatever they hold [PKI-010].
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "ALL_FUNCTIONS",
    "OpaqueSsp",
    "BASIC_FUNCTIONS",
    "FUNCTIONS",
    "OPERATOR_FUNCTIONS",
    "SSP_VERSION",
    "make_ssp",
    "make_ssp_range",
    "ssp_functions",
    "ssp_permits",
]

SSP_VERSION = 1

#: TacticalFunction in enumeration order (asn1/V2V-Tactical.asn).
FUNCTIONS: tuple[str, ...] = (
    "yieldPass",
    "admission",
    "sequencing",
    "rejoin",
    "release",
    "priority",
    "contingency",
    "hazardClear",
)
ALL_FUNCTIONS = frozenset(FUNCTIONS)
#: Functions reserved to authorized operators [PKI-011].
OPERATOR_FUNCTIONS = frozenset({"priority", "contingency"})
#: What every ticket of the test PKI may assert.
BASIC_FUNCTIONS = ALL_FUNCTIONS - OPERATOR_FUNCTIONS


#: Function name -> its SSP bit (a dict: ssp_permits runs once per coordination frame).
_BITS = {name: 0x80 >> index for index, name in enumerate(FUNCTIONS)}


def _bit(name: str) -> int:
    try:
        return _BITS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown coordination function {name!r}") from None


def make_ssp(functions: Iterable[str]) -> bytes:
    """The SSP octets granting ``functions``."""
    bitmap = 0
    for name in functions:
        bitmap |= _bit(name)
    return bytes((SSP_VERSION, bitmap))


class OpaqueSsp(bytes):
    """The octets of an ``opaque`` ServiceSpecificPermissions: not a
    ``bitmapSsp``, so never read as one [PKI-010]."""

    __slots__ = ()

    def __repr__(self) -> str:
        return f"OpaqueSsp({bytes(self)!r})"


def _bitmap(ssp: bytes | None) -> int:
    """The function bitmap of an SSP; 0 (nothing) for a missing SSP, an opaque
    one [PKI-010], or one of another length or version [PKI-012]."""
    if not ssp or len(ssp) != 2 or ssp[0] != SSP_VERSION or isinstance(ssp, OpaqueSsp):
        return 0
    return ssp[1]


def ssp_functions(ssp: bytes | None) -> frozenset[str]:
    """The functions an SSP grants (empty for a missing or unknown-version SSP)."""
    bitmap = _bitmap(ssp)
    return frozenset(name for name in FUNCTIONS if bitmap & _bit(name))


def ssp_permits(ssp: bytes | None, function_name: str) -> bool:
    """Whether an SSP grants the coordination function ``function_name``."""
    return bool(_bitmap(ssp) & _bit(function_name))


def make_ssp_range(allowed: Iterable[str]) -> tuple[bytes, bytes]:
    """A BitmapSspRange (sspValue, sspBitmask) letting a CA issue any subset of
    ``allowed`` and nothing else: the version octet is fixed, and every function
    outside ``allowed`` is fixed to 0."""
    allowed_bits = 0
    for name in allowed:
        allowed_bits |= _bit(name)
    return bytes((SSP_VERSION, 0)), bytes((0xFF, 0xFF & ~allowed_bits))
