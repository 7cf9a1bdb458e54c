"""A verifier written only from spec/security.md (SEC-010, SEC-013, SEC-014,
PKI-001) with plain ``cryptography`` and byte slicing: no project code is
used to verify, only to produce the frames under test."""

from __future__ import annotations

import hashlib

import pytest
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.asymmetric.utils import encode_dss_signature

# -- the independent verifier ------------------------------------------------------------


def _oer_length(buf: bytes, i: int) -> tuple[int, int]:
    if buf[i] < 0x80:
        return buf[i], i + 1
    n = buf[i] & 0x7F
    return int.from_bytes(buf[i + 1 : i + 1 + n], "big"), i + 1 + n


def split_frame(frame: bytes) -> dict:
    """SEC-014: slice T, the signer and (r, s) out of a frame."""
    assert frame[:3] == b"\x03\x81\x00"
    i = 3
    assert frame[i : i + 3] == b"\x40\x03\x80"
    n, i = _oer_length(frame, i + 3)
    payload = frame[i : i + n]
    i += n
    h = frame[i]
    i += 1
    i += 1 + frame[i]  # psid
    i += 8 if h & 0x40 else 0
    i += 8 if h & 0x20 else 0
    i += 10 if h & 0x10 else 0
    tbs = frame[3:i]
    assert frame[-66:-64] == b"\x80\x80"
    r, s = frame[-64:-32], frame[-32:]
    tag = frame[i]
    if tag == 0x80:
        signer = ("digest", frame[i + 1 : i + 9])
        assert i + 9 == len(frame) - 66
    elif tag == 0x81:
        assert frame[i + 1 : i + 3] == b"\x01\x01"
        signer = ("certificate", frame[i + 3 : -66])
    else:
        raise AssertionError("signer not supported by this verifier")
    return {"tbs": tbs, "payload": payload, "signer": signer, "r": r, "s": s}


def key_of(cert: bytes) -> ec.EllipticCurvePublicKey:
    """PKI-001: the compressed key is the 35 octets before the 66-octet signature."""
    vki = cert[-101:-66]
    assert vki[:2] == b"\x80\x80" and vki[2] in (0x82, 0x83)
    return ec.EllipticCurvePublicKey.from_encoded_point(ec.SECP256R1(), bytes((vki[2] - 0x80,)) + vki[3:])


def independent_verify(frame: bytes, known_certs: list[bytes]) -> bool:
    parts = split_frame(frame)
    kind, value = parts["signer"]
    if kind == "digest":
        matches = [c for c in known_certs if hashlib.sha256(c).digest()[-8:] == value]  # SEC-013
        if not matches:
            return False
        cert = matches[0]
    else:
        cert = value
    message = hashlib.sha256(parts["tbs"]).digest() + hashlib.sha256(cert).digest()  # SEC-010
    der = encode_dss_signature(int.from_bytes(parts["r"], "big"), int.from_bytes(parts["s"], "big"))
    try:
        key_of(cert).verify(der, message, ec.ECDSA(hashes.SHA256()))
    except InvalidSignature:
        return False
    return True


def independent_verify_certificate(cert: bytes, issuer: bytes | None) -> bool:
    """PKI-002: a certificate's toBeSigned sits between the issuer field and the signature."""
    assert cert[:3] == b"\x80\x03\x00"  # signature present, version 3, explicit
    start = 3 + (2 if issuer is None else 9)
    tbs = cert[start:-66]
    message = hashlib.sha256(tbs).digest() + hashlib.sha256(issuer or b"").digest()
    der = encode_dss_signature(int.from_bytes(cert[-64:-32], "big"), int.from_bytes(cert[-32:], "big"))
    try:
        key_of(issuer or cert).verify(der, message, ec.ECDSA(hashes.SHA256()))
    except InvalidSignature:
        return False
    return True


# -- the frames under test (produced by the project) -------------------------------------


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    from v2vproto.security import init_pki, load_credential, sign_data

    d = tmp_path_factory.mktemp("pki")
    init_pki(d, n_aircraft=2, start=700_000_000)
    cred = load_credential(d, 1001)
    gen = 700_100_000 * 1_000_000
    frames = {
        "digest": sign_data(bytes(range(40)), credential=cred, generation_time=gen),
        "certificate": sign_data(bytes(range(200)), credential=cred, generation_time=gen, signer="certificate"),
        "full-header": sign_data(
            b"\x01" * 130, credential=cred, generation_time=gen, expiry_time=gen + 10, generation_location=(1, -2, 3)
        ),
    }
    return d, frames


@pytest.mark.rule("SEC-010", "SEC-013", "SEC-014", "PKI-001")
@pytest.mark.parametrize("name", ["digest", "certificate", "full-header"])
def test_independent_verifier_accepts_project_signatures(made, name):
    d, frames = made
    ticket = (d / "aircraft" / "1001.oer").read_bytes()
    assert independent_verify(frames[name], [ticket])


@pytest.mark.rule("SEC-010", "SEC-014")
@pytest.mark.parametrize("name", ["digest", "certificate"])
def test_independent_verifier_rejects_tampering(made, name):
    d, frames = made
    ticket = (d / "aircraft" / "1001.oer").read_bytes()
    other = (d / "aircraft" / "1002.oer").read_bytes()
    f = bytearray(frames[name])
    f[10] ^= 0x01  # inside the payload, part of T
    assert not independent_verify(bytes(f), [ticket])
    g = bytearray(frames[name])
    g[-1] ^= 0x01
    assert not independent_verify(bytes(g), [ticket])
    if name == "digest":
        assert not independent_verify(frames[name], [other])


@pytest.mark.rule("PKI-002", "PKI-001")
def test_independent_verifier_accepts_the_certificate_chain(made):
    d, _ = made
    root, aa, ticket = ((d / n).read_bytes() for n in ("root.oer", "aa.oer", "aircraft/1001.oer"))
    assert independent_verify_certificate(root, None)
    assert independent_verify_certificate(aa, root)
    assert independent_verify_certificate(ticket, aa)
    assert not independent_verify_certificate(ticket, root)
    assert aa[4:12] == hashlib.sha256(root).digest()[-8:]  # issuer digest link
    assert ticket[4:12] == hashlib.sha256(aa).digest()[-8:]
