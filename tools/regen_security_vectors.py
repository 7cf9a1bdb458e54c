#!/usr/bin/env python3
"""Regenerate the security known-answer vectors in conformance/vectors/security/.

Everything is deterministic: keys come from the test-PKI seed [PKI-030], and
signatures are RFC 6979 deterministic ECDSA [SEC-012], so running this again
gives the same bytes (tests/test_security_vectors.py checks that, and that the
vectors verify).  See conformance/vectors/security/README.md for the contents.

    python tools/regen_security_vectors.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from v2vproto.security import DETERMINISTIC_SIGNING, parse_envelope, sign_data  # noqa: E402
from v2vproto.security.pki import DEFAULT_SEED, build_pki  # noqa: E402
from v2vproto.security.time import iso_to_time64, time64_to_iso  # noqa: E402

TARGET = ROOT / "conformance" / "vectors" / "security"
START = iso_to_time64("2026-01-01T00:00:00Z") // 1_000_000  # Time32 694310405
GENERATION_TIME = iso_to_time64("2026-03-01T12:00:00Z")
EXPIRY_TIME = GENERATION_TIME + 1_000_000
STATION = 1001


def build() -> dict[str, bytes | dict]:
    """Every vector file's content, by file name."""
    pki = build_pki(n_aircraft=2, start=START, seed=DEFAULT_SEED)
    ticket = pki.aircraft[STATION]
    payload = bytes.fromhex((ROOT / "conformance" / "vectors" / "app" / "beacon.hex").read_text().strip())
    digest_frame = sign_data(payload, credential=ticket, generation_time=GENERATION_TIME, signer="digest")
    cert_frame = sign_data(
        payload, credential=ticket, generation_time=GENERATION_TIME, expiry_time=EXPIRY_TIME, signer="certificate"
    )
    files: dict[str, bytes | dict] = {
        "root.cert.hex": pki.root.certificate.coer,
        "aa.cert.hex": pki.aa.certificate.coer,
        "ticket-1001.cert.hex": ticket.certificate.coer,
        "beacon-digest.frame.hex": digest_frame,
        "beacon-certificate.frame.hex": cert_frame,
    }
    d = parse_envelope(digest_frame)
    files["vectors.json"] = {
        "made_by": "python tools/regen_security_vectors.py",
        "deterministic_signing": DETERMINISTIC_SIGNING,
        "seed": DEFAULT_SEED,
        "validity_start_time32": START,
        "generation_time64": GENERATION_TIME,
        "generation_time_iso": time64_to_iso(GENERATION_TIME),
        "expiry_time64_certificate_frame": EXPIRY_TIME,
        "psid": d.psid,
        "station_id": STATION,
        "payload": "conformance/vectors/app/beacon.hex (UPER V2vPdu)",
        "hashed_id8": {
            "root": pki.root.hashed_id8.hex(),
            "aa": pki.aa.hashed_id8.hex(),
            "ticket-1001": ticket.hashed_id8.hex(),
        },
        "ticket_private_scalar_hex": format(ticket.private_key.private_numbers().private_value, "064x"),
        "ticket_ssp": ticket.certificate.psid_ssps[d.psid].hex(),
        "beacon-digest": {"tbs_octets": d.tbs_octets.hex(), "r": d.signature.r.hex(), "s": d.signature.s.hex()},
    }
    return files


def render(content: bytes | dict) -> str:
    if isinstance(content, dict):
        return json.dumps(content, indent=2) + "\n"
    return content.hex() + "\n"


def main() -> int:
    if not DETERMINISTIC_SIGNING:
        print("warning: no deterministic ECDSA here; signed frames will differ from any earlier run", file=sys.stderr)
    TARGET.mkdir(parents=True, exist_ok=True)
    for name, content in build().items():
        (TARGET / name).write_text(render(content))
        print(f"{name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
