"""Foxglove's published JSON schemas, as shipped in ``schemas/`` (see its README).

Each channel of a Foxglove export names one of these schemas
(``foxglove.LocationFix`` ...) with the ``jsonschema`` schema encoding and
carries the file's octets verbatim as the schema data, so Foxglove (and any
MCAP reader) finds the published definition in the file itself [TRC-081].
"""

from __future__ import annotations

import hashlib
import json
from functools import cache
from pathlib import Path
from typing import Any

__all__ = ["SCHEMA_ENCODING", "SCHEMA_FILES", "MESSAGE_ENCODING", "schema_data", "schema_dict"]

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"

_DIR = Path(__file__).resolve().parent / "schemas"

#: schema name -> (file, SHA-256 of the published file)
SCHEMA_FILES: dict[str, tuple[str, str]] = {
    "foxglove.LocationFix": ("LocationFix.json", "95f0593820c44c7b573c0038ab17670b972a1843ce1e7267cae68fb622e801c2"),
    "foxglove.SceneUpdate": ("SceneUpdate.json", "d06db9b671fee79f44bade5853a76e4ac3dce1902b6f619a241c802b7d06d138"),
    "foxglove.FrameTransform": ("FrameTransform.json", "2e69a6dede05bd8f860ac8492cb482c01ced5038281b7e8909648dab2f203c7a"),
    "foxglove.Log": ("Log.json", "9602ec5df10d88c9da8b73b1979f9eeaa32802de744ba1f7887dfc3a09b4d932"),
}


@cache
def schema_data(name: str) -> bytes:
    """The published schema file of ``name``, verbatim (checked against its digest)."""
    try:
        filename, digest = SCHEMA_FILES[name]
    except KeyError:
        raise KeyError(f"no Foxglove schema {name!r} is shipped") from None
    data = (_DIR / filename).read_bytes()
    if hashlib.sha256(data).hexdigest() != digest:
        raise RuntimeError(f"the shipped Foxglove schema {filename} is not the published file (digest mismatch)")
    return data


@cache
def schema_dict(name: str) -> dict[str, Any]:
    """The schema of ``name`` as a JSON Schema document."""
    doc: dict[str, Any] = json.loads(schema_data(name))
    if doc.get("title") != name:
        raise RuntimeError(f"the shipped schema file for {name} is titled {doc.get('title')!r}")
    return doc
