"""Coverage-guided fuzzing of the decoders with atheris (libFuzzer).

Not run in CI and atheris is not a dependency; see fuzz/README.md::

    pip install atheris
    python fuzz/atheris_decode.py fuzz/corpus/decode_pdu -max_total_time=60

The first input octet picks the target (``decode_pdu``, the application
``V2vPdu`` decoder with the fast path, the asn1tools reference, or a security
decoder); the rest is the encoding.  Anything but ``DecodeError`` escaping,
or the fast path and asn1tools disagreeing, is a crash: libFuzzer writes the
input to ``crash-*``; add it (without the selector octet) to
``fuzz/corpus/<target>/`` so every pytest run replays it.
"""

from __future__ import annotations

import sys
from pathlib import Path

try:
    import atheris
except ImportError:  # pragma: no cover - depends on the environment
    sys.exit(
        "fuzz/atheris_decode.py needs atheris (coverage-guided fuzzing), which is not a v2vproto "
        "dependency: pip install atheris   (then see fuzz/README.md)"
    )

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

with atheris.instrument_imports(include=["v2vproto", "asn1tools"]):
    from v2vproto import codec as _codec
    from v2vproto.codec import DecodeError

_app = _codec.application()
_ref = _codec.Codec(_codec.APPLICATION_MODULES, "uper")
_ref.fast = False
_sec = _codec.security()
_TARGETS = [
    ("decode_pdu", _codec.decode_pdu),
    ("fast-vs-reference", None),
    ("security.Ieee1609Dot2Data", lambda d: _sec.decode("Ieee1609Dot2Data", d)),
    ("security.Certificate", lambda d: _sec.decode("Certificate", d)),
]


def _outcome(decode, data: bytes):
    try:
        return "ok", decode(data)
    except DecodeError:
        return "error", None


def test_one_input(raw: bytes) -> None:
    if not raw:
        return
    name, decode = _TARGETS[raw[0] % len(_TARGETS)]
    data = raw[1:]
    if decode is not None:
        _outcome(decode, data)
        return
    fast = _outcome(lambda d: _app.decode("V2vPdu", d), data)
    ref = _outcome(lambda d: _ref.decode("V2vPdu", d), data)
    if fast != ref:
        raise AssertionError(f"fast path {fast!r} != asn1tools {ref!r} for {data.hex()}")


def main() -> None:
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
