"""Security known-answer vectors (conformance/vectors/security/)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from v2vproto.security import DETERMINISTIC_SIGNING, Certificate, TrustStore, parse_envelope

from .test_security_independent import independent_verify, independent_verify_certificate

ROOT = Path(__file__).resolve().parent.parent
VEC = ROOT / "conformance" / "vectors" / "security"


def hexfile(name: str) -> bytes:
    return bytes.fromhex((VEC / name).read_text().strip())


def _regen_module():
    spec = importlib.util.spec_from_file_location("regen_security_vectors", ROOT / "tools" / "regen_security_vectors.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.rule("PKI-030", "SEC-012")
@pytest.mark.skipif(not DETERMINISTIC_SIGNING, reason="this OpenSSL has no RFC 6979 ECDSA")
def test_vectors_regenerate_byte_for_byte():
    mod = _regen_module()
    for name, content in mod.build().items():
        assert (VEC / name).read_text() == mod.render(content), f"{name} differs: run python tools/regen_security_vectors.py"


@pytest.mark.rule("PKI-001", "SEC-030", "PKI-020")
def test_vectors_verify_with_the_project_verifier():
    meta = json.loads((VEC / "vectors.json").read_text())
    store = TrustStore()
    store.add_anchor(Certificate.from_bytes(hexfile("root.cert.hex")))
    store.add_certificate(Certificate.from_bytes(hexfile("aa.cert.hex")))
    ticket = Certificate.from_bytes(hexfile("ticket-1001.cert.hex"))
    assert ticket.hashed_id8.hex() == meta["hashed_id8"]["ticket-1001"] and ticket.station_id == 1001
    cert_frame = hexfile("beacon-certificate.frame.hex")
    assert store.verify_frame(cert_frame).ok  # teaches the store the ticket
    digest_frame = hexfile("beacon-digest.frame.hex")
    v = store.verify_frame(digest_frame)
    assert v.ok, v
    p = parse_envelope(digest_frame)
    assert p.tbs_octets.hex() == meta["beacon-digest"]["tbs_octets"]
    assert p.generation_time == meta["generation_time64"] and p.psid == meta["psid"]
    assert p.payload == bytes.fromhex((ROOT / "conformance" / "vectors" / "app" / "beacon.hex").read_text().strip())


@pytest.mark.rule("SEC-010", "SEC-014", "PKI-002")
def test_vectors_verify_with_the_independent_verifier():
    root, aa, ticket = hexfile("root.cert.hex"), hexfile("aa.cert.hex"), hexfile("ticket-1001.cert.hex")
    assert independent_verify_certificate(root, None)
    assert independent_verify_certificate(aa, root)
    assert independent_verify_certificate(ticket, aa)
    assert independent_verify(hexfile("beacon-digest.frame.hex"), [ticket])
    assert independent_verify(hexfile("beacon-certificate.frame.hex"), [])
