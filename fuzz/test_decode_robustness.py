"""Decoding hostile bytes: only ``DecodeError`` (or success), never a hang.

Arbitrary bytes and mutations of valid encodings (fuzz/mutations.py) go to
every named type's decoder and to ``decode_pdu``.  Whatever they are, the
decoder either returns a value or raises the codec's typed
:class:`v2vproto.codec.DecodeError` [ENC-002, ENC-003] -- no other exception
escapes, no call runs past the hard timeout.  A value that does decode is a
valid one: it encodes again -- unless it holds an unknown extension value,
which the application codec refuses [ENC-007] but the security codec's
asn1tools path still decodes to ``None`` (ENUMERATED) or ``(None, None)``
(CHOICE), and which therefore cannot be encoded again; that form alone is
accepted here.  For
the application codec the generated UPER
fast path must agree with the asn1tools reference on every input (same
value, or both errors).
"""

from __future__ import annotations

from typing import Any, Callable

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from fuzz.mutations import mutated
from fuzz.profiles import fuzz_settings, hard_timeout
from fuzz.strategies import Unsupported, type_names, values_for
from fuzz.targets import codecs, reference_application
from v2vproto.codec import DecodeError, EncodeError, decode_pdu

PROTOCOL_CODECS = ("application", "security")


def _outcome(decode: Callable[[bytes], Any], data: bytes, what: str) -> tuple[str, Any]:
    """("ok", value) or ("error", DecodeError); anything else fails the test."""
    with hard_timeout(what=what):
        try:
            return "ok", decode(data)
        except DecodeError as exc:
            assert exc.rule.startswith(("ENC-", "SEC-")), exc.rule
            return "error", exc


def holds_unknown_extension(value: Any) -> bool:
    """Does a decoded value carry asn1tools' marker for an unknown extension
    value (``None`` for an ENUMERATED, ``(None, None)`` for a CHOICE)?"""
    if value is None or value == (None, None):
        return True
    if isinstance(value, dict):
        return any(holds_unknown_extension(v) for v in value.values())
    if isinstance(value, list):
        return any(holds_unknown_extension(v) for v in value)
    if isinstance(value, tuple) and len(value) == 2 and isinstance(value[0], str):
        return holds_unknown_extension(value[1])
    return False


def _check_bytes(label: str, type_name: str, data: bytes) -> None:
    codec = codecs()[label]
    kind, value = _outcome(lambda d: codec.decode(type_name, d), data, f"{label} decode of {type_name}")
    if kind == "ok":
        try:
            codec.encode(type_name, value)
        except EncodeError as exc:
            if not (holds_unknown_extension(value) and exc.rule == "ENC-007"):
                pytest.fail(f"decoded {data.hex()} to a value that does not encode again: {exc}")
    if label == "application":
        ref = reference_application()
        ref_kind, ref_value = _outcome(lambda d: ref.decode(type_name, d), data, "reference decode")
        assert kind == ref_kind, f"fast path says {kind}, asn1tools says {ref_kind} for {data.hex()}"
        if kind == "ok":
            assert value == ref_value


def _types(labels: tuple[str, ...]) -> list:
    return [
        pytest.param(label, name, id=f"{label}:{name}")
        for label in labels
        for name in type_names(codecs()[label])
    ]


@pytest.mark.rule("ENC-002", "ENC-003")
@pytest.mark.parametrize(("label", "type_name"), _types(PROTOCOL_CODECS))
def test_arbitrary_bytes_decode_or_decode_error(label: str, type_name: str) -> None:
    @fuzz_settings(6)
    @given(st.binary(max_size=96))
    def check(data: bytes) -> None:
        _check_bytes(label, type_name, data)

    check()


@pytest.mark.rule("ENC-002", "ENC-003")
@pytest.mark.parametrize(("label", "type_name"), _types(PROTOCOL_CODECS))
def test_mutated_encodings_decode_or_decode_error(label: str, type_name: str) -> None:
    codec = codecs()[label]
    try:
        values_for(codec, type_name)
    except Unsupported as exc:
        pytest.skip(f"not generated: {exc}")

    @fuzz_settings(8)
    @given(mutated(codec, type_name))
    def check(data: bytes) -> None:
        _check_bytes(label, type_name, data)

    check()


@pytest.mark.rule("ENC-002", "ENC-003", "ENC-005")
@fuzz_settings(300)
@given(st.binary(max_size=256) | mutated(codecs()["application"], "V2vPdu"))
@example(b"")
@example(b"\x00")
@example(b"\x02\x00")  # protocol version 2
def test_decode_pdu_raises_only_decode_error(data: bytes) -> None:
    kind, message = _outcome(decode_pdu, data, "decode_pdu")
    if kind == "ok":
        name, body = message
        # A V2vMessage alternative this version does not know (a newer
        # station's message) decodes to (None, None) -- see the report.
        assert (isinstance(name, str) and isinstance(body, dict)) or message == (None, None)
