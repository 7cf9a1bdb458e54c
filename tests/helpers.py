"""Shared helpers for the tests: h11-style input feeding and schema walking."""

from __future__ import annotations

from collections.abc import Iterator
from functools import cache
from typing import Any

import asn1tools

from v2vproto._resources import resource_path

#: Garbage appended after a valid PDU: every one must make it invalid.
TRAILERS = [b"\x00", b"\xff", b"\x00\x00\x00\x00", bytes(range(16))]


def with_trailers(data: bytes) -> Iterator[tuple[str, bytes]]:
    """The input whole, then with each kind of trailing garbage (h11's ``tr``)."""
    yield "whole", data
    for trailer in TRAILERS:
        yield f"+{trailer[:4].hex()}", data + trailer


@cache
def parsed_module(filename: str) -> dict[str, Any]:
    """The asn1tools parse tree of one module file: {type name: descriptor}."""
    tree = asn1tools.parse_files([str(resource_path("asn1", filename))])
    (module,) = tree.values()
    return module["types"]


def types_of_kind(filename: str, kind: str) -> dict[str, Any]:
    return {name: t for name, t in parsed_module(filename).items() if t["type"] == kind}
