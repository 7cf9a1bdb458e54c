#!/usr/bin/env python3
"""Regenerate the application known-answer vectors in conformance/vectors/app/.

Each vector is a pair: ``NAME.json`` (the V2vPdu in X.697 JER, the value it
encodes) and ``NAME.hex`` (its UPER encoding, one line of hex).  The values are
the built-in examples of v2vproto.messages.  The encoding was produced by
asn1tools' UPER codec; tests check both directions, so a codec change that
alters the bytes fails until the vectors are deliberately regenerated.

    python tools/regen_app_vectors.py
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from v2vproto import codec, messages  # noqa: E402

VECTORS = ["beacon", "propose", "commit", "abort", "clear"]


def main(argv: list[str] | None = None) -> int:
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args(argv)
    target = ROOT / "conformance" / "vectors" / "app"
    target.mkdir(parents=True, exist_ok=True)
    named = messages.examples()
    for name in VECTORS:
        value = {"protocolVersion": codec.PROTOCOL_VERSION, "message": named[name]}
        data = codec.application().encode("V2vPdu", value)
        (target / f"{name}.json").write_text(json.dumps(codec.to_json("V2vPdu", value), indent=2) + "\n")
        (target / f"{name}.hex").write_text(data.hex() + "\n")
        print(f"{name}: {len(data)} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
