"""The signed envelope: building, parsing, signature computation (spec/security.md)."""

from __future__ import annotations

import hashlib
import shutil
import struct
import subprocess
from functools import cache

import pytest
from cryptography.hazmat.primitives.asymmetric import ec
from hypothesis import given, settings
from hypothesis import strategies as st

from v2vproto.codec import security
from v2vproto.reasons import Reason
from v2vproto.security import (
    DEFAULT_PSID,
    DEFAULT_PSID_PENCODED,
    EnvelopeError,
    Location,
    TrustStore,
    encode_psid_p,
    hashed_id3,
    hashed_id8,
    parse_envelope,
    sign_data,
    verify_signature,
)
from v2vproto.security.pki import build_pki

T0 = 700_000_000  # Time32 start of the test PKI (2026-03-08)
GEN = (T0 + 86_400) * 1_000_000  # a day later, Time64
PAYLOAD = bytes.fromhex("0100112233445566778899")


@cache
def pki():
    return build_pki(n_aircraft=3, start=T0)


def cred(sid: int = 1001):
    return pki().aircraft[sid]


@cache
def store() -> TrustStore:
    s = TrustStore()
    s.add_anchor(pki().root.certificate)
    s.add_certificate(pki().aa.certificate)
    for c in pki().aircraft.values():
        s.add_certificate(c.certificate)
    return s


def frame(signer: str = "digest", **kw) -> bytes:
    return sign_data(PAYLOAD, credential=cred(), generation_time=GEN, signer=signer, **kw)


# -- round trip ----------------------------------------------------------------


@pytest.mark.rule("SEC-001", "SEC-002", "SEC-010", "SEC-030")
@pytest.mark.parametrize("signer", ["digest", "certificate"])
def test_sign_parse_verify_round_trip(signer):
    f = frame(signer, expiry_time=GEN + 5_000_000, generation_location=(123_456_789, -45_678_901, 4095))
    p = parse_envelope(f)
    assert p.payload == PAYLOAD
    assert p.psid == DEFAULT_PSID
    assert p.generation_time == GEN and p.expiry_time == GEN + 5_000_000
    assert p.generation_location == Location(123_456_789, -45_678_901, 4095)
    assert p.signer_kind == signer
    assert p.signer_digest == cred().hashed_id8
    assert (p.signer_certificate == cred().certificate.coer) == (signer == "certificate")
    assert verify_signature(p, cred().certificate.public_key, cred().certificate.coer)
    verdict = store().verify_frame(f)
    assert verdict.ok and verdict.reason == Reason.OK


@pytest.mark.rule("SEC-001", "SEC-002")
@pytest.mark.parametrize("signer", ["digest", "certificate", "self"])
def test_frame_is_the_standard_encoding_of_the_decoded_value(signer):
    """Our hand-assembled frame equals asn1tools' COER of the same value, and
    the codec decodes it to the profile's structure."""
    f = frame(signer, generation_location=(1, 2, 3))
    value = security().spec.decode("Ieee1609Dot2Data", f)
    assert security().encode("Ieee1609Dot2Data", value) == f
    sd = value["content"][1]
    assert value["protocolVersion"] == 3 and value["content"][0] == "signedData"
    assert sd["hashId"] == "sha256"
    assert sd["tbsData"]["payload"]["data"] == {"protocolVersion": 3, "content": ("unsecuredData", PAYLOAD)}
    assert sd["signer"][0] == signer
    assert sd["signature"][0] == "ecdsaNistP256Signature"
    assert sd["signature"][1]["rSig"][0] == "x-only"
    assert f.startswith(bytes.fromhex("038100400380") + bytes([len(PAYLOAD)]) + PAYLOAD)


@pytest.mark.rule("SEC-002", "SEC-011")
@settings(max_examples=60, deadline=None)
@given(
    payload=st.binary(min_size=0, max_size=300),
    psid=st.integers(0, 2**32 - 1),
    expiry=st.one_of(st.none(), st.integers(1, 10**9)),
    loc=st.one_of(st.none(), st.tuples(st.integers(-900000000, 900000001), st.integers(-1799999999, 1800000001), st.integers(0, 65535))),
    signer=st.sampled_from(["digest", "certificate", "self"]),
)
def test_structural_parse_agrees_with_the_codec(payload, psid, expiry, loc, signer):
    f = sign_data(
        payload,
        credential=cred(),
        generation_time=GEN,
        psid=psid,
        expiry_time=None if expiry is None else GEN + expiry,
        generation_location=loc,
        signer=signer,
    )
    p = parse_envelope(f)
    value = security().spec.decode("Ieee1609Dot2Data", f)["content"][1]
    header = value["tbsData"]["headerInfo"]
    assert p.payload == payload and p.psid == header["psid"] == psid
    assert p.expiry_time == header.get("expiryTime")
    assert (p.generation_location is None) == (loc is None)
    assert p.tbs_octets == security().encode("ToBeSignedData", value["tbsData"])
    assert p.signature.r == value["signature"][1]["rSig"][1] and p.signature.s == value["signature"][1]["sSig"]


@pytest.mark.rule("SEC-002")
def test_a_header_outside_the_fast_path_still_parses_through_the_codec():
    tbs = {
        "payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", PAYLOAD)}},
        "headerInfo": {"psid": DEFAULT_PSID, "generationTime": GEN, "p2pcdLearningRequest": b"\x01\x02\x03"},
    }
    value = {
        "protocolVersion": 3,
        "content": (
            "signedData",
            {
                "hashId": "sha256",
                "tbsData": tbs,
                "signer": ("digest", b"\x00" * 8),
                "signature": ("ecdsaNistP256Signature", {"rSig": ("x-only", b"\x01" * 32), "sSig": b"\x02" * 32}),
            },
        ),
    }
    f = security().encode("Ieee1609Dot2Data", value)
    p = parse_envelope(f)
    assert p.payload == PAYLOAD and p.generation_time == GEN
    assert p.tbs_octets == security().encode("ToBeSignedData", tbs)


# -- tampering ------------------------------------------------------------------


@pytest.mark.rule("SEC-011", "SEC-010")
@pytest.mark.parametrize("signer", ["digest", "certificate"])
def test_every_single_bit_flip_in_tbs_or_signature_fails(signer):
    f = frame(signer)
    p = parse_envelope(f)
    key, coer = cred().certificate.public_key, cred().certificate.coer
    tbs_start, tbs_end = 3, 3 + len(p.tbs_octets)
    sig_start = len(f) - 64  # r and s
    positions = list(range(tbs_start, tbs_end)) + list(range(sig_start, len(f)))
    for byte in positions:
        for bit in range(8):
            bad = bytearray(f)
            bad[byte] ^= 1 << bit
            try:
                q = parse_envelope(bytes(bad))
            except EnvelopeError:
                continue  # the flip broke the structure: rejected before crypto
            assert not verify_signature(q, key, coer), f"flip at byte {byte} bit {bit} verified"
            assert not store().verify_frame(bytes(bad)).ok


@pytest.mark.rule("SEC-010")
def test_a_wrong_key_or_wrong_signer_input_fails():
    p = parse_envelope(frame())
    other = cred(1002).certificate
    assert not verify_signature(p, other.public_key, cred().certificate.coer)
    assert not verify_signature(p, cred().certificate.public_key, other.coer)
    assert not verify_signature(p, cred().certificate.public_key, b"")
    assert verify_signature(p, cred().certificate.public_key, cred().certificate.coer)


@pytest.mark.rule("SEC-010", "SEC-023")
def test_self_signed_frames_use_the_empty_signer_input_and_are_refused_on_air():
    f = frame("self")
    p = parse_envelope(f)
    assert p.signer_kind == "self" and p.signer_digest is None
    assert verify_signature(p, cred().certificate.public_key, b"")
    assert not verify_signature(p, cred().certificate.public_key, cred().certificate.coer)
    v = store().verify_frame(f)
    assert not v.ok and v.reason == Reason.CERTIFICATE_NOT_FOUND and v.rule == "TRU-001"


@pytest.mark.rule("SEC-010")
def test_signature_is_ecdsa_over_the_64_octet_concatenation():
    """Recompute by hand with cryptography's prehash-free API."""
    from cryptography.hazmat.primitives import hashes
    from cryptography.hazmat.primitives.asymmetric.utils import encode_dss_signature

    p = parse_envelope(frame())
    msg = hashlib.sha256(p.tbs_octets).digest() + hashlib.sha256(cred().certificate.coer).digest()
    assert len(msg) == 64
    der = encode_dss_signature(int.from_bytes(p.signature.r, "big"), int.from_bytes(p.signature.s, "big"))
    cred().certificate.public_key.verify(der, msg, ec.ECDSA(hashes.SHA256()))


@pytest.mark.rule("SEC-012")
def test_signing_is_deterministic_and_r_is_x_only():
    assert frame() == frame()
    assert parse_envelope(frame()).signature.form == "x-only"


@pytest.mark.rule("SEC-012")
@pytest.mark.parametrize("tag", [0x81, 0x82, 0x83])
def test_rsig_other_than_x_only_is_rejected(tag):
    """One encoding of a signature: rSig x-only.  A compressed form carrying the
    same x (it would verify) is a second encoding, so it is refused."""
    f = bytearray(frame())
    f[-65] = tag
    e = _err(bytes(f))
    assert e.reason == Reason.INVALID_INPUT and e.rule == "SEC-012"
    uncompressed = frame()[:-65] + b"\x84" + frame()[-64:-32] + bytes(32) + frame()[-32:]
    e = _err(uncompressed)
    assert e.reason == Reason.INVALID_INPUT and e.rule == "SEC-012"


@pytest.mark.rule("SEC-013")
def test_hashed_ids_are_the_low_order_octets_of_sha256():
    empty = bytes.fromhex("e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855")
    assert hashed_id8(b"") == empty[-8:] == bytes.fromhex("a495991b7852b855")
    assert hashed_id3(b"") == bytes.fromhex("52b855")
    coer = cred().certificate.coer
    assert cred().hashed_id8 == hashlib.sha256(coer).digest()[-8:]


# -- malformed input ----------------------------------------------------------------


def _err(data: bytes) -> EnvelopeError:
    with pytest.raises(EnvelopeError) as info:
        parse_envelope(data)
    return info.value


@pytest.mark.rule("SEC-002")
@pytest.mark.parametrize("signer", ["digest", "certificate"])
def test_trailing_and_truncated_frames_are_invalid_input(signer):
    f = frame(signer)
    for extra in (b"\x00", b"\xff\xff", bytes(16)):
        e = _err(f + extra)
        assert e.reason == Reason.INVALID_INPUT and e.rule == "SEC-002"
    # ending after the certificate list's count and before the certificate's
    # last octet is INVALID_CERTIFICATE, anywhere else INVALID_INPUT [SEC-002]
    cert = parse_envelope(f).signer_certificate if signer == "certificate" else None
    inside = range(f.index(cert), f.index(cert) + len(cert)) if cert else range(0)
    for cut in range(0, len(f)):
        e = _err(f[:cut])
        assert e.reason == (Reason.INVALID_CERTIFICATE if cut in inside else Reason.INVALID_INPUT), cut


@pytest.mark.rule("SEC-002")
@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_garbage_only_raises_envelope_error(data):
    try:
        parse_envelope(data)
    except EnvelopeError:
        pass


@pytest.mark.rule("SEC-002")
@settings(max_examples=300, deadline=None)
@given(st.data())
def test_mutated_frames_only_raise_envelope_error(data):
    f = bytearray(frame(data.draw(st.sampled_from(["digest", "certificate"]))))
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(f) - 1))
        f[i] = data.draw(st.integers(0, 255))
    try:
        parse_envelope(bytes(f))
    except EnvelopeError:
        pass


@pytest.mark.rule("SEC-003")
def test_protocol_version_must_be_3_outside_and_inside():
    f = bytearray(frame())
    f[0] = 2
    assert _err(bytes(f)).reason == Reason.UNSUPPORTED_PROTOCOL_VERSION
    g = bytearray(frame())
    g[4] = 4  # inner Ieee1609Dot2Data.protocolVersion
    e = _err(bytes(g))
    assert e.reason == Reason.UNSUPPORTED_PROTOCOL_VERSION and e.rule == "SEC-003"


@pytest.mark.rule("SEC-004")
def test_unsupported_content_hash_signer_and_signature_alternatives():
    unsecured = security().encode("Ieee1609Dot2Data", {"protocolVersion": 3, "content": ("unsecuredData", PAYLOAD)})
    assert _err(unsecured).reason == Reason.UNSUPPORTED_CONTENT_TYPE
    f = frame()
    bad_hash = f[:2] + b"\x01" + f[3:]
    assert _err(bad_hash).reason == Reason.UNSUPPORTED_CONTENT_TYPE
    p = parse_envelope(f)
    signer_at = 3 + len(p.tbs_octets)
    bad_signer = f[:signer_at] + b"\x83" + f[signer_at + 1 :]
    assert _err(bad_signer).reason == Reason.UNSUPPORTED_CONTENT_TYPE
    bad_sig = f[:-66] + b"\x81" + f[-65:]  # ecdsaBrainpoolP256r1Signature
    e = _err(bad_sig)
    assert e.reason == Reason.UNSUPPORTED_CONTENT_TYPE and e.rule == "SEC-004"


@pytest.mark.rule("SEC-002")
def test_payload_without_data_is_unsupported():
    tbs = {"payload": {"extDataHash": ("sha256HashedData", b"\x00" * 32)}, "headerInfo": {"psid": 1, "generationTime": GEN}}
    value = {
        "protocolVersion": 3,
        "content": (
            "signedData",
            {
                "hashId": "sha256",
                "tbsData": tbs,
                "signer": ("self", None),
                "signature": ("ecdsaNistP256Signature", {"rSig": ("x-only", b"\x01" * 32), "sSig": b"\x02" * 32}),
            },
        ),
    }
    assert _err(security().encode("Ieee1609Dot2Data", value)).reason == Reason.UNSUPPORTED_CONTENT_TYPE


@pytest.mark.rule("SEC-005")
def test_expiry_must_follow_generation():
    with pytest.raises(ValueError):
        frame(expiry_time=GEN)
    # a frame built by someone else with expiry == generation is rejected
    tbs = {
        "payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", PAYLOAD)}},
        "headerInfo": {"psid": DEFAULT_PSID, "generationTime": GEN, "expiryTime": GEN - 1},
    }
    from v2vproto.security.crypto import sign_1609

    tbs_octets = security().encode("ToBeSignedData", tbs)
    r, s = sign_1609(cred().private_key, tbs_octets, cred().certificate.coer)
    f = b"\x03\x81\x00" + tbs_octets + b"\x80" + cred().hashed_id8 + b"\x80\x80" + r + s
    v = store().verify_frame(f)
    assert v.reason == Reason.EXPIRY_TIME_BEFORE_GENERATION_TIME and v.rule == "RLV-004"
    # and one without generationTime is invalid input
    tbs["headerInfo"] = {"psid": DEFAULT_PSID}
    tbs_octets = security().encode("ToBeSignedData", tbs)
    r, s = sign_1609(cred().private_key, tbs_octets, cred().certificate.coer)
    f = b"\x03\x81\x00" + tbs_octets + b"\x80" + cred().hashed_id8 + b"\x80\x80" + r + s
    v = store().verify_frame(f)
    assert v.reason == Reason.INVALID_INPUT and v.rule == "RCV-004"


@pytest.mark.rule("SEC-040")
def test_default_psid_is_provisional_two_octet_and_not_a_known_allocation():
    assert encode_psid_p(DEFAULT_PSID) == DEFAULT_PSID_PENCODED == bytes.fromhex("bfc0")
    assert 0x4020 <= DEFAULT_PSID <= 0x405F  # 1609.12 private-use range
    assert DEFAULT_PSID not in (0x20, 0x82)
    assert encode_psid_p(0x20) == b"\x20" and encode_psid_p(0x87) == bytes.fromhex("8007")
    assert encode_psid_p(0x4080) == bytes.fromhex("c00000")
    p = parse_envelope(frame())
    assert p.psid == DEFAULT_PSID


@pytest.mark.rule("SEC-040", "SEC-032")
def test_psid_is_configuration_and_must_be_granted():
    f = sign_data(PAYLOAD, credential=cred(), generation_time=GEN, psid=0x4041)
    assert parse_envelope(f).psid == 0x4041
    v = store().verify_frame(f)
    assert v.reason == Reason.UNAUTHORIZED_PSID and v.rule == "TRU-004"
    v = store().verify_frame(frame(), require_psid=0x4041)
    assert v.reason == Reason.UNAUTHORIZED_PSID


@pytest.mark.rule("SEC-031")
def test_unknown_digest_is_certificate_not_found_until_a_certificate_frame_arrives():
    s = TrustStore()
    s.add_anchor(pki().root.certificate)
    s.add_certificate(pki().aa.certificate)
    v = s.verify_frame(frame("digest"))
    assert v.reason == Reason.CERTIFICATE_NOT_FOUND and v.rule == "TRU-001"
    assert s.verify_frame(frame("certificate")).ok
    assert s.verify_frame(frame("digest")).ok  # now cached by HashedId8


@pytest.mark.rule("SEC-021")
def test_certificate_signer_with_issuer_chain_and_limits():
    s = TrustStore()
    s.add_anchor(pki().root.certificate)
    f = frame("certificate")
    p = parse_envelope(f)
    signer_at = 3 + len(p.tbs_octets)
    # carry [ticket, AA]: the AA becomes known from the frame itself
    two = f[:signer_at] + b"\x81\x01\x02" + cred().certificate.coer + pki().aa.certificate.coer + f[-66:]
    q = parse_envelope(two)
    assert q.extra_certificates == (pki().aa.certificate.coer,)
    assert s.verify_frame(two).ok
    five = f[:signer_at] + b"\x81\x01\x05" + cred().certificate.coer * 5 + f[-66:]
    assert _err(five).reason == Reason.CHAIN_WAS_TOO_LONG
    empty = f[:signer_at] + b"\x81\x01\x00" + f[-66:]
    assert _err(empty).rule == "SEC-021"


@pytest.mark.rule("SEC-001")
@pytest.mark.skipif(shutil.which("tshark") is None, reason="tshark not installed")
def test_wireshark_decodes_our_frames(tmp_path):
    frames = [frame("digest", expiry_time=GEN + 1000, generation_location=(1, 2, 3)), frame("certificate")]
    pcap = tmp_path / "sec.pcap"
    with pcap.open("wb") as fh:
        fh.write(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 147))  # DLT_USER0
        for f in frames:
            fh.write(struct.pack("<IIII", 0, 0, len(f), len(f)) + f)
    uat = 'uat:user_dlts:"User 0 (DLT=147)","ieee1609dot2.data","0","","0",""'
    out = subprocess.run(["tshark", "-r", str(pcap), "-o", uat, "-V"], capture_output=True, text=True, timeout=60).stdout
    assert "Malformed" not in out
    assert out.count("Ieee1609Dot2Data") == 2
    assert f"digest: {cred().hashed_id8.hex()}" in out
    assert "psid: Unknown (16448)" in out or "psid: 16448" in out
    assert f"unsecuredData: {PAYLOAD.hex()}" in out
    assert "binaryId: 000003e9" in out  # the ticket's station ID 1001
    assert "bitmapSsp: 01ff" in out
    assert "x-only: " + parse_envelope(frames[0]).signature.r.hex() in out
