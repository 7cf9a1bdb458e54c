"""Byte-level mutations of valid encodings, as a Hypothesis strategy.

``mutated(codec, type)`` draws a valid value from the schema walker, encodes
it and applies one to three mutations: a bit flip, truncation, appended
octets, an overwritten octet with a length-ish value (0x00, 0x01, 0x7F, 0x80,
0x81, 0x82, 0xFF -- what breaks PER/OER length determinants and counts), an
inserted or deleted octet, or a splice of two encodings.  The atheris harness
and the corpus reuse the same operators.
"""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

from fuzz.strategies import values_for

LENGTHISH = (0x00, 0x01, 0x02, 0x7F, 0x80, 0x81, 0x82, 0x83, 0xFE, 0xFF)


def _flip(data: bytearray, draw: Any) -> None:
    if data:
        bit = draw(st.integers(0, len(data) * 8 - 1))
        data[bit // 8] ^= 0x80 >> (bit % 8)


def _truncate(data: bytearray, draw: Any) -> None:
    if data:
        del data[draw(st.integers(0, len(data) - 1)) :]


def _append(data: bytearray, draw: Any) -> None:
    data.extend(draw(st.binary(min_size=1, max_size=8)))


def _lengthish(data: bytearray, draw: Any) -> None:
    if data:
        data[draw(st.integers(0, len(data) - 1))] = draw(st.sampled_from(LENGTHISH))


def _insert(data: bytearray, draw: Any) -> None:
    data.insert(draw(st.integers(0, len(data))), draw(st.sampled_from(LENGTHISH)))


def _delete(data: bytearray, draw: Any) -> None:
    if data:
        del data[draw(st.integers(0, len(data) - 1))]


OPERATORS = {
    "flip": _flip,
    "truncate": _truncate,
    "append": _append,
    "lengthish": _lengthish,
    "insert": _insert,
    "delete": _delete,
}


@st.composite
def mutated(draw: Any, codec: Any, type_name: str) -> bytes:
    """A valid encoding of ``type_name`` with one to three mutations applied."""
    values = values_for(codec, type_name)
    data = bytearray(codec.encode(type_name, draw(values)))
    if draw(st.integers(0, 5)) == 0:  # splice: a prefix of one, a suffix of another
        other = codec.encode(type_name, draw(values))
        data = data[: draw(st.integers(0, len(data)))] + other[draw(st.integers(0, len(other))) :]
    for _ in range(draw(st.integers(1, 3))):
        OPERATORS[draw(st.sampled_from(sorted(OPERATORS)))](data, draw)
    return bytes(data)
