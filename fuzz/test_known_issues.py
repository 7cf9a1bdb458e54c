"""Minimal regressions for problems the fuzzing found outside ``fuzz/``.

Each is a strict xfail: it fails today for the stated reason and turns into
an XPASS failure once fixed upstream or in the codec, so the workaround in
fuzz/strategies.py (or the KNOWN entry in test_roundtrip.py) can then go.
"""

from __future__ import annotations

import asn1tools
import pytest

from fuzz.targets import SCHEMAS, codecs
from v2vproto.codec import Codec

KNOWN = str(SCHEMAS / "Fuzz-Known.asn")


def _raw(encoding: str):
    return asn1tools.compile_files([KNOWN], encoding)


@pytest.mark.parametrize("encoding", ["uper", "oer"])
@pytest.mark.xfail(strict=True, reason="asn1tools 0.169 decodes OID arc 2.40 as 3.0 (first subidentifier 120)")
def test_asn1tools_oid_arc_2_above_39(encoding: str) -> None:
    spec = _raw(encoding)
    assert spec.decode("Oid", spec.encode("Oid", "2.40")) == "2.40"


@pytest.mark.parametrize("encoding", ["uper", "oer"])
@pytest.mark.xfail(strict=True, reason="asn1tools 0.169 checks only the first range of a union constraint")
def test_asn1tools_union_constraint(encoding: str) -> None:
    _raw(encoding).encode("Union", 10, check_constraints=True)


@pytest.mark.xfail(
    strict=True,
    reason="asn1tools 0.169 OER: when a later mandatory addition is absent (an earlier version's value) "
    "the presence bitmap is not shifted, so the present addition is announced in the wrong position",
)
def test_asn1tools_oer_addition_bitmap_for_earlier_version() -> None:
    spec = _raw("oer")
    value = {"a": 1, "g": True}
    assert spec.decode("Versions", spec.encode("Versions", value)) == value


def test_uper_addition_bitmap_for_earlier_version_is_right() -> None:
    spec = _raw("uper")
    value = {"a": 1, "g": True}
    assert spec.decode("Versions", spec.encode("Versions", value)) == value


@pytest.mark.xfail(
    strict=True,
    reason="asn1tools 0.169 OER: with a multiple of 8 extension additions the unused-bits octet is 8 "
    "(X.696 allows 0..7) and the decoder then sees no additions",
)
def test_asn1tools_oer_eight_additions() -> None:
    spec = _raw("oer")
    value = {"a": 1, "b1": True}
    assert spec.decode("Eight", spec.encode("Eight", value)) == value


@pytest.mark.xfail(
    strict=True,
    reason="Codec.decode (asn1tools path, _decode_with_length) fails on a UPER open type: "
    "'cannot convert Decoder object to bytearray'; asn1tools' own decode works",
)
def test_codec_uper_open_type_decode() -> None:
    codec = codecs()["zoo-uper"]
    value = {"id": 1, "content": b"\x01"}
    assert codec.spec.decode("Ext", codec.encode("Ext", value)) == value  # asn1tools itself is fine
    assert codec.decode("Ext", codec.encode("Ext", value)) == value


@pytest.mark.rule("ENC-003")
def test_codec_uper_empty_pdu_without_fast_path() -> None:
    # asn1tools UPER encodes a PDU of no bits (NULL) as no octets; X.691 11.1
    # requires one zero octet, which the codec now writes (fixed; was an xfail).
    codec = Codec((KNOWN,), "uper")
    codec.fast = False
    assert codec.encode("Nothing", None) == b"\x00"
    assert codec.decode("Nothing", b"\x00") is None
