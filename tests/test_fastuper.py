"""The generated UPER fast path agrees with asn1tools, the reference codec.

Invariant: for every input, the fast path either returns exactly what
asn1tools returns (decode: the same value, including dict key order and
tuple/str/bool forms; encode: the same octets) or steps aside, and the codec
then raises the same DecodeError / EncodeError (reason, field path, rule) as
with the fast path switched off.  Values come from the schema-derived
strategies in ``fuzz/strategies.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzz.strategies import type_names, values_for
from v2vproto import _fastuper, codec
from v2vproto.codec import DecodeError, EncodeError

VECTORS = Path(__file__).resolve().parent.parent / "conformance" / "vectors" / "app"
APP = codec.application()
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def reference(fn, *args):
    """Run ``fn`` with the fast path off: (value, None) or (None, error)."""
    APP.fast = False
    try:
        return fn(*args), None
    except (DecodeError, EncodeError) as exc:
        return None, exc
    finally:
        APP.fast = True


def fast(fn, *args):
    APP.fast = True
    try:
        return fn(*args), None
    except (DecodeError, EncodeError) as exc:
        return None, exc


def same_error(a, b) -> bool:
    return (type(a), a.reason, a.detail, a.path, a.rule, a.type_name) == (type(b), b.reason, b.detail, b.path, b.rule, b.type_name)


def deep_same(a, b) -> bool:
    """Equal and of the same Python forms (dict key order, bool vs int, tuple vs list)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(deep_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(deep_same(x, y) for x, y in zip(a, b))
    return a == b


def fast_decoder(type_name):
    return APP._fast_path(APP._fast_dec, type_name, _fastuper.build_decoder)


# -- which types get a fast path ------------------------------------------------


def test_every_application_type_has_a_fast_path():
    """V2V-Tactical uses only constructs the generator specialises, except
    HazardRelay (an OCTET STRING), which is reachable only through an extension
    addition of CoordinationMessage: the fast path falls back on it anyway."""
    missing = [t for t in type_names(APP) if fast_decoder(t) is None]
    assert missing == ["HazardRelay"]


def test_unsupported_constructs_get_no_fast_path():
    """The 1609.2 types (OCTET STRING, OER) are not UPER; a UPER IA5String type is unsupported."""
    import asn1tools

    spec = asn1tools.compile_string(
        "M DEFINITIONS AUTOMATIC TAGS ::= BEGIN S ::= SEQUENCE { a IA5String, b INTEGER } END", "uper"
    )
    with pytest.raises(_fastuper.Unsupported):
        _fastuper.build_decoder(spec._types["S"])
    with pytest.raises(_fastuper.Unsupported):
        _fastuper.build_encoder(spec._types["S"])
    assert codec.security().fast is False


# -- known-answer vectors ---------------------------------------------------------


@pytest.mark.parametrize("name", ["beacon", "propose", "commit", "abort", "clear"])
def test_vectors_decode_and_encode_identically(name):
    data = bytes.fromhex((VECTORS / f"{name}.hex").read_text().strip())
    ref, err = reference(APP.decode, "V2vPdu", data)
    assert err is None
    assert fast_decoder("V2vPdu")(data) is not None  # the fast path itself accepts it
    got, _ = fast(APP.decode, "V2vPdu", data)
    assert deep_same(got, ref)
    assert APP._fast_path(APP._fast_enc, "V2vPdu", _fastuper.build_encoder)(ref) == data


# -- differential: valid values --------------------------------------------------


@pytest.mark.parametrize("type_name", ["V2vPdu", "TacticalBeacon", "CoordinationMessage", "FunctionParameters", "HazardZone"])
@SETTINGS
@given(data=st.data())
def test_fast_equals_asn1tools_on_valid_values(type_name, data):
    value = data.draw(values_for(APP, type_name))
    encoded, err = reference(APP.encode, type_name, value)
    assert err is None, err
    # encode: the fast encoder gives the same octets (or declines)
    fast_enc = APP._fast_path(APP._fast_enc, type_name, _fastuper.build_encoder)
    try:
        assert fast_enc(value) == encoded
    except _fastuper.Fallback:
        pass
    # decode: identical value, key order and forms
    ref, err = reference(APP.decode, type_name, encoded)
    assert err is None, err
    got, err = fast(APP.decode, type_name, encoded)
    assert err is None, err
    assert deep_same(got, ref)


def test_values_without_extensions_take_the_fast_path():
    """The example beacon is decoded by the generated function, not by fallback."""
    data = bytes.fromhex((VECTORS / "beacon.hex").read_text().strip())
    assert deep_same(fast_decoder("V2vPdu")(data), reference(APP.decode, "V2vPdu", data)[0])


# -- differential: mutated bytes ---------------------------------------------------


@st.composite
def mutated(draw, type_name):
    value = draw(values_for(APP, type_name))
    APP.fast = False
    try:
        data = bytearray(APP.encode(type_name, value))
    finally:
        APP.fast = True
    how = draw(st.sampled_from(["flip", "truncate", "append", "pad", "set-ext"]))
    if how == "flip":
        for _ in range(draw(st.integers(1, 4))):
            bit = draw(st.integers(0, len(data) * 8 - 1))
            data[bit // 8] ^= 0x80 >> (bit % 8)
    elif how == "truncate":
        data = data[: draw(st.integers(0, len(data) - 1))]
    elif how == "append":
        data += draw(st.binary(min_size=1, max_size=3))
    elif how == "pad":
        data[-1] |= 1  # may hit the last value bit or a padding bit
    else:
        data[min(1, len(data) - 1)] |= 0x80  # an extension bit, for V2vPdu
    return bytes(data)


@pytest.mark.parametrize("type_name", ["V2vPdu", "TacticalBeacon", "CoordinationMessage"])
@SETTINGS
@given(data=st.data())
def test_mutated_bytes_decode_or_fail_exactly_as_asn1tools(type_name, data):
    blob = data.draw(mutated(type_name))
    ref, ref_err = reference(APP.decode, type_name, blob)
    got, got_err = fast(APP.decode, type_name, blob)
    if ref_err is None:
        assert got_err is None and deep_same(got, ref)
    else:
        assert got_err is not None and same_error(got_err, ref_err)


@pytest.mark.parametrize(
    "blob",
    [b"\x01", b"\x01\x00", b"", b"\x01" + b"\xff" * 200],
    ids=["version-only", "short", "empty", "garbage"],
)
def test_irregular_inputs_fail_exactly_as_asn1tools(blob):
    _, ref_err = reference(APP.decode, "V2vPdu", blob)
    _, got_err = fast(APP.decode, "V2vPdu", blob)
    assert ref_err is not None and got_err is not None and same_error(got_err, ref_err)


def test_trailing_bytes_and_padding_stay_errors():
    """ENC-003: the fast path does not accept what the reference refuses."""
    data = bytes.fromhex((VECTORS / "beacon.hex").read_text().strip())
    decode = fast_decoder("V2vPdu")
    for bad in (data + b"\x00", data[:-1] + bytes([data[-1] | 1])):
        with pytest.raises(_fastuper.Fallback):
            decode(bad)
        _, err = fast(APP.decode, "V2vPdu", bad)
        assert err is not None and err.rule == "ENC-003"


# -- differential: invalid values on encode ---------------------------------------


@pytest.mark.parametrize(
    "change",
    [
        lambda b: b.__setitem__("sequenceNumber", 70000),
        lambda b: b.__setitem__("sequenceNumber", True),
        lambda b: b.__setitem__("operatingState", "unknownState"),
        lambda b: b.pop("kinematics"),
        lambda b: b.__setitem__("extra", 1),
        lambda b: b["kinematics"]["position"].__setitem__("latitude", -900000001),
        lambda b: b["awareness"].__setitem__("sensorHealth", (b"\x01", 8)),
        lambda b: b["intent"].__setitem__("waypoints", b["intent"]["waypoints"] * 5),
    ],
    ids=["range", "bool-int", "enum", "missing", "unknown-key", "negative-range", "bitstring", "size"],
)
def test_invalid_values_encode_or_fail_exactly_as_asn1tools(change):
    data = bytes.fromhex((VECTORS / "beacon.hex").read_text().strip())
    pdu, _ = reference(APP.decode, "V2vPdu", data)
    change(pdu["message"][1])
    ref, ref_err = reference(APP.encode, "V2vPdu", pdu)
    got, got_err = fast(APP.encode, "V2vPdu", pdu)
    if ref_err is None:
        assert got == ref
    else:
        assert got_err is not None and same_error(got_err, ref_err)
