"""The codecs and types that every fuzz property runs over.

``CODECS`` maps a label to a codec: the protocol's two (application UPER,
security COER) and the walker's construct zoo (``fuzz/schemas/``) under both
encodings.  ``DECODE_TARGETS`` names what the decoder fuzzing feeds bytes to;
the corpus folders ``fuzz/corpus/<target>/`` use the same names.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any, Callable

from v2vproto import codec as v2v_codec
from v2vproto.codec import Codec

HERE = Path(__file__).resolve().parent
SCHEMAS = HERE / "schemas"
CORPUS = HERE / "corpus"

_ZOO = (SCHEMAS / "Fuzz-Zoo-Base.asn", SCHEMAS / "Fuzz-Zoo.asn")
# Information object classes / open types: asn1tools compiles them for UPER only.
_ZOO_CLASSES = SCHEMAS / "Fuzz-Zoo-Classes.asn"


@cache
def codecs() -> dict[str, Codec]:
    return {
        "application": v2v_codec.application(),
        "security": v2v_codec.security(),
        "zoo-uper": Codec(tuple(str(p) for p in (*_ZOO, _ZOO_CLASSES)), "uper"),
        "zoo-oer": Codec(tuple(str(p) for p in _ZOO), "oer"),
    }


@cache
def reference_application() -> Codec:
    """The application codec without the generated fast path (asn1tools only)."""
    ref = Codec(v2v_codec.APPLICATION_MODULES, "uper")
    ref.fast = False
    return ref


def decode_targets() -> dict[str, Callable[[bytes], Any]]:
    """Every decoder entry point fed with fuzzed bytes, by corpus name."""
    targets: dict[str, Callable[[bytes], Any]] = {"decode_pdu": v2v_codec.decode_pdu}
    app = v2v_codec.application()
    sec = v2v_codec.security()
    targets["application.V2vPdu"] = lambda data: app.decode("V2vPdu", data)
    for name in ("Ieee1609Dot2Data", "Certificate"):
        if name in sec.types:
            targets[f"security.{name}"] = lambda data, n=name: sec.decode(n, data)
    return targets
