"""Bounded cost for the unauthenticated [SEC-007], [SEC-008], [PKI-005].

Rejecting a hostile frame of up to 16,383 octets costs no more CPU than the
signature verifications the checks before the rejection need, plus parsing
worth one verification.  Measured as operation counts (verifications done)
and as best-of-N process CPU time against an ECDSA verification measured in
the same run (with its key decompressed, as a carried certificate's is), so a
loaded machine slows both sides alike.  Each worst input is fed to a fresh
station, so no cache or memo helps it.
"""

from __future__ import annotations

import copy
import gc
import time
from collections.abc import Callable
from functools import cache

import pytest

from conformance.cases.env import OPERATOR, T0, environment
from v2vproto import codec
from v2vproto.reasons import Reason
from v2vproto.security import Certificate, TrustStore, certificates, envelope
from v2vproto.security.certificates import LazyPublicKey
from v2vproto.security.crypto import compress_point, hashed_id8, private_key_from_seed, sign_1609, verify_1609
from v2vproto.station import ReferenceStation, StationConfig
from v2vproto.station.verdict import Outcome

MAX_FRAME = 16_383
#: best-of-N repetitions, and the margin over the spec's allowance: none, for
#: every input (the costliest, four full certificates under an issuer nobody
#: knows, measures about 0.7 of its allowance; a loaded machine slows the
#: verify it is measured against as much)
REPEAT = 9
MARGIN = 1.0


@cache
def env():
    return environment()


def _sec():
    return codec.security()


def _attacker_key(label: str):
    return private_key_from_seed("hostile", label)


def _cert_octets(*, issuer: tuple[str, object], tbs: dict, signer_key, signer_octets: bytes) -> bytes:
    """asn1tools' COER of a certificate (validly signed over its toBeSigned)."""
    tbs_octets = _sec().encode("ToBeSignedCertificate", tbs)
    r, s = sign_1609(signer_key, tbs_octets, signer_octets)
    value = {"version": 3, "type": "explicit", "issuer": issuer, "toBeSigned": tbs, "signature": ("ecdsaNistP256Signature", {"rSig": ("x-only", r), "sSig": s})}
    return _sec().encode("Certificate", value)


def _tbs_template(key, sid: int = 1002) -> dict:
    tbs = copy.deepcopy(env().credentials[OPERATOR].certificate.value["toBeSigned"])
    tbs["id"] = ("binaryId", sid.to_bytes(4, "big"))
    tbs["verifyKeyIndicator"] = ("verificationKey", ("ecdsaNistP256", compress_point(key.public_key())))
    return tbs


def _frame(key, certs: list[bytes], *, payload: bytes | None = None, trailing: bytes = b"") -> bytes:
    t = T0
    pdu = codec.encode_pdu(env().beacon_value(OPERATOR, t, 1)) if payload is None else payload
    tbs = _sec().encode("ToBeSignedData", {"payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", pdu)}}, "headerInfo": {"psid": env().main.psid, "generationTime": t}})
    r, s = sign_1609(key, tbs, certs[0])
    return b"\x03\x81\x00" + tbs + b"\x81\x01" + bytes([len(certs)]) + b"".join(certs) + b"\x80\x80" + r + s + trailing


def _fill(n_elements: int, octets: int) -> list[dict]:
    """appPermissions of ``n_elements`` PsidSsp with opaque SSPs of ``octets`` in all."""
    each = max(0, octets // max(n_elements, 1) - 8)
    return [{"psid": 0x4040 + i, "ssp": ("opaque", bytes([i]) * each)} for i in range(n_elements)]


def worst_inputs() -> dict[str, bytes]:
    e = env()
    key = _attacker_key("ticket")
    fake_ca_key = _attacker_key("ca")
    out: dict[str, bytes] = {}
    # the frame: a ticket with ~2,700 PsidSsp entries (16,370 octets)
    tbs = _tbs_template(key)
    tbs["appPermissions"] = [{"psid": 0x100 + i, "ssp": ("bitmapSsp", b"\x01")} for i in range(2_000)]
    big = _cert_octets(issuer=("sha256AndDigest", e.main.aa.hashed_id8), tbs=tbs, signer_key=key, signer_octets=e.main.aa.certificate.coer)
    out["many-psidssp"] = _frame(key, [big])
    # four certificates sharing the frame's element budget (4 each), filling
    # the frame; the frame breaks at its last octet (everything is read first)
    quarter = (MAX_FRAME - 300) // 4
    certs = []
    for i in range(4):
        tbs = _tbs_template(key, 2000 + i)
        tbs["appPermissions"] = _fill(4, quarter - 200)
        certs.append(_cert_octets(issuer=("sha256AndDigest", bytes(8)), tbs=tbs, signer_key=key, signer_octets=b""))
    out["four-full-certificates-trailing"] = _frame(key, certs, trailing=b"\x00")
    over = certs[:3]
    tbs = _tbs_template(key, 2010)
    tbs["appPermissions"] = _fill(5, quarter - 200)
    over.append(_cert_octets(issuer=("sha256AndDigest", bytes(8)), tbs=tbs, signer_key=key, signer_octets=b""))
    out["four-certificates-over-the-frame-budget"] = _frame(key, over)
    # the same, well formed: the chain then fails (an issuer nobody knows)
    out["four-full-certificates-unknown-issuer"] = _frame(key, certs)
    # a chain to the real root through a fake CA the attacker signed himself:
    # the ticket's signature by the fake CA verifies, its permissions are
    # checked against 4 groups, then the fake CA fails against the root
    groups = [{"subjectPermissions": ("explicit", [])} for _ in range(3)]
    groups.append({"subjectPermissions": ("explicit", [{"psid": 0x4040 + i} for i in range(5)])})
    ca_tbs = copy.deepcopy(e.main.aa.certificate.value["toBeSigned"])
    ca_tbs["certIssuePermissions"] = groups
    ca_tbs["verifyKeyIndicator"] = ("verificationKey", ("ecdsaNistP256", compress_point(fake_ca_key.public_key())))
    fake_ca = _cert_octets(issuer=("sha256AndDigest", e.main.root.hashed_id8), tbs=ca_tbs, signer_key=fake_ca_key, signer_octets=e.main.root.certificate.coer)
    tbs = _tbs_template(key)
    tbs["appPermissions"] = [{"psid": 0x4040 + i} for i in range(4)]
    ticket = _cert_octets(issuer=("sha256AndDigest", hashed_id8(fake_ca)), tbs=tbs, signer_key=fake_ca_key, signer_octets=fake_ca)
    out["fake-ca-chain"] = _frame(key, [ticket, fake_ca], payload=codec.encode_pdu(e.beacon_value(1002, T0, 1)))
    # a genuine ticket (known) on a frame with a forged signature
    genuine = e.credentials[OPERATOR].certificate.coer
    out["forged-signature"] = _frame(key, [genuine])
    # a header extension carrying a long inline p2pcd request
    hdr = {"psid": e.main.psid, "generationTime": T0, "inlineP2pcdRequest": [bytes(3)] * 5_000}
    tbs_octets = _sec().encode("ToBeSignedData", {"payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", b"\x01")}}, "headerInfo": hdr})
    out["long-p2pcd-request"] = b"\x03\x81\x00" + tbs_octets + b"\x80" + bytes(8) + b"\x80\x80" + bytes(64)
    for name, frame in out.items():
        assert len(frame) <= MAX_FRAME, (name, len(frame))
    return out


def _store() -> TrustStore:
    s = TrustStore()
    s.add_anchor(env().main.root.certificate)
    s.add_certificate(env().main.aa.certificate)
    s.add_certificate(env().credentials[OPERATOR].certificate)
    return s


def _cpu(fn: Callable[[], object], setup: Callable[[], object] | None = None) -> float:
    """Best-of-N process CPU time of ``fn`` (with a fresh ``setup()`` result
    each time), the garbage collector off while timing (as timeit does: a
    collection of the whole test session's objects is nobody's cost)."""
    best = float("inf")
    for _ in range(REPEAT):
        arg = setup() if setup else None
        gc.disable()
        try:
            t0 = time.process_time()
            fn(arg) if setup else fn()
            best = min(best, time.process_time() - t0)
        finally:
            gc.enable()
    return best


def _verify_unit() -> float:
    """One verification with a freshly decompressed key (best of N, seconds)."""
    cred = env().credentials[OPERATOR]
    cert = cred.certificate
    tbs = b"\x01" * 100
    r, s = sign_1609(cred.private_key, tbs, cert.coer)
    point = cert.value["toBeSigned"]["verifyKeyIndicator"][1][1]

    def once():
        for _ in range(20):
            assert verify_1609(LazyPublicKey(*point), tbs, cert.coer, r, s)

    return _cpu(once) / 20


@pytest.fixture
def verify_counter(monkeypatch):
    calls = []

    def counting(*args, **kwargs):
        calls.append(1)
        return verify_1609(*args, **kwargs)

    monkeypatch.setattr(envelope, "verify_1609", counting)
    monkeypatch.setattr(certificates, "verify_1609", counting)
    return calls


@pytest.mark.rule("SEC-008", "PKI-005")
@pytest.mark.parametrize("name", list(worst_inputs()))
def test_rejecting_a_worst_input_costs_its_verifies_plus_one(name, verify_counter):
    frame = worst_inputs()[name]
    station = ReferenceStation(StationConfig(psid=env().main.psid), _store(), env().credentials[1001])
    verify_counter.clear()  # the anchor's self-signature, checked when added
    verdict = station.receive(frame, T0)
    assert verdict.outcome is Outcome.REJECT, verdict
    needed = len(verify_counter)
    # the spec's ceiling on verifications: one per carried certificate and one for the frame
    assert needed <= 5
    unit = _verify_unit()
    stations = lambda: ReferenceStation(StationConfig(psid=env().main.psid), _store(), env().credentials[1001])  # noqa: E731
    cost = _cpu(lambda st: st.receive(frame, T0), stations)
    assert cost <= (needed + 1) * unit * MARGIN, f"{name}: {cost * 1e6:.0f} µs for {needed} verifies, unit {unit * 1e6:.0f} µs ({len(frame)} octets, {verdict.reason.name})"


@pytest.mark.rule("SEC-008", "PKI-005")
def test_the_worst_inputs_are_rejected_for_the_right_reasons():
    expected = {
        "many-psidssp": (Reason.INVALID_CERTIFICATE, "PKI-005"),
        "four-full-certificates-trailing": (Reason.INVALID_INPUT, "SEC-002"),
        "four-full-certificates-unknown-issuer": (Reason.CERTIFICATE_NOT_FOUND, None),
        "four-certificates-over-the-frame-budget": (Reason.INVALID_CERTIFICATE, "PKI-005"),
        "fake-ca-chain": (Reason.CRYPTO_VERIFICATION_FAILURE, None),
        "forged-signature": (Reason.CRYPTO_VERIFICATION_FAILURE, None),
        "long-p2pcd-request": (Reason.INVALID_INPUT, "SEC-006"),
    }
    for name, frame in worst_inputs().items():
        station = ReferenceStation(StationConfig(psid=env().main.psid), _store(), env().credentials[1001])
        v = station.receive(frame, T0)
        reason, rule = expected[name]
        assert v.reason is reason and (rule is None or v.rule == rule), (name, v)


@pytest.mark.rule("SEC-008")
def test_parsing_is_linear_and_reads_each_certificate_once(monkeypatch):
    """Double the input, at most double the work: the reader's reads are counted."""
    from v2vproto.security import _coer

    reads = []
    real = _coer.read_certificate
    monkeypatch.setattr(certificates._coer, "read_certificate", lambda *a: reads.append(1) or real(*a))
    frame = worst_inputs()["four-full-certificates-unknown-issuer"]
    sf = envelope.parse_envelope(frame)
    assert len(reads) == 4 and len(sf.certificates) == 4
    reads.clear()
    station = ReferenceStation(StationConfig(psid=env().main.psid), _store(), env().credentials[1001])
    assert station.receive(frame, T0).reason is Reason.CERTIFICATE_NOT_FOUND
    assert len(reads) == 4  # parse and trust: each carried certificate read once, no second decode


@pytest.mark.rule("SEC-008", "PKI-020")
def test_certificates_nobody_looks_at_are_read_and_hashed_not_interpreted(monkeypatch):
    """Four certificates under an issuer nobody knows: each is read once and
    hashed once (the issuer is looked for among them), none is interpreted
    (permissions, validity, key), and none fills the certificate memo, which
    is looked up for one-certificate frames only [SEC-007]."""
    station = ReferenceStation(StationConfig(psid=env().main.psid), _store(), env().credentials[1001])
    interpreted = []
    real = certificates._interpret
    monkeypatch.setattr(certificates, "_interpret", lambda value: interpreted.append(1) or real(value))
    v = station.receive(worst_inputs()["four-full-certificates-unknown-issuer"], T0)
    assert (v.reason, v.rule) == (Reason.CERTIFICATE_NOT_FOUND, "TRU-002")
    assert interpreted == [] and len(station._cert_memo) == 0
    # a genuine certificate-signed beacon is accepted (the store's own copy of the
    # ticket is used) and memoised
    v = station.receive(env().beacon(OPERATOR, T0, 1, signer="certificate"), T0)
    assert v.outcome is Outcome.ACCEPT and len(station._cert_memo) == 1


@pytest.mark.rule("SEC-008", "PKI-002")
def test_a_carried_certificate_is_copied_from_the_frame_once():
    """Each carried certificate's octets are sliced from the frame once (and
    hashed once); its toBeSigned octets, signature and HashedId3 are made from
    that copy only when a signature is checked with them, and are then the
    reader's slices, for a certificate under an issuer and a self-signed one."""
    from v2vproto.security import _coer

    frame = worst_inputs()["four-full-certificates-unknown-issuer"]
    sf = envelope.parse_envelope(frame)
    for cert in sf.certificates:
        assert not {"tbs_octets", "signature", "hashed_id3"} & vars(cert).keys()
    root = Certificate.from_bytes(env().main.root.certificate.coer)
    for octets, cert in [(frame, c) for c in sf.certificates] + [(root.coer, root)]:
        start = octets.index(cert.coer)
        value, tbs_start, tbs_end, stop, _ = _coer.read_certificate(octets, start, len(octets))
        assert stop - start == len(cert.coer)
        assert cert.tbs_octets == octets[tbs_start:tbs_end]
        sig = value["signature"][1]
        assert cert.signature == (sig["rSig"][1], sig["sSig"])
        assert cert.hashed_id3 == cert.sha256[-3:] and cert.hashed_id8 == cert.sha256[-8:]
    assert root.is_self_signed and root.verify_signed_by(None)


@pytest.mark.rule("SEC-008", "PKI-023", "RCV-006")
def test_a_fake_ca_under_the_real_root_costs_one_verify_its_own(verify_counter):
    """The chain's links are checked from the anchor down: the fake CA's
    signature by the root fails first, so the ticket it signed is never
    verified with its key (nor its permissions judged by it)."""
    station = ReferenceStation(StationConfig(psid=env().main.psid), _store(), env().credentials[1001])
    verify_counter.clear()
    v = station.receive(worst_inputs()["fake-ca-chain"], T0)
    assert (v.reason, v.rule) == (Reason.CRYPTO_VERIFICATION_FAILURE, "TRU-002") and "does not verify" in v.detail
    assert len(verify_counter) == 1


# -- caches that unauthenticated input reaches [SEC-007] ------------------------------------


@pytest.mark.rule("SEC-007")
def test_the_certificate_memo_is_per_station_and_bounded_in_entries_and_octets():
    assert not any(isinstance(v, dict) for k, v in vars(envelope).items() if k.startswith("_KNOWN")), "no module-global memo"
    key = _attacker_key("junk")
    a = ReferenceStation(StationConfig(psid=env().main.psid), _store(), env().credentials[1001])
    b = ReferenceStation(StationConfig(psid=env().main.psid), _store(), env().credentials[1001])
    memo = a._cert_memo
    assert memo is not b._cert_memo
    # 1,200 distinct well-formed junk certificates of ~10 KB each on badly signed frames
    for i in range(1_200):
        tbs = _tbs_template(key, 5000 + i)
        tbs["appPermissions"] = [{"psid": 0x4040, "ssp": ("opaque", i.to_bytes(4, "big") * 2_500)}]
        tbs_octets = _sec().encode("ToBeSignedCertificate", tbs)
        value = {"version": 3, "type": "explicit", "issuer": ("sha256AndDigest", bytes(8)), "toBeSigned": tbs, "signature": ("ecdsaNistP256Signature", {"rSig": ("x-only", bytes(32)), "sSig": bytes(32)})}
        cert = _sec().encode("Certificate", value)
        assert len(tbs_octets) > 10_000
        v = a.receive(_frame(key, [cert]), T0)
        assert v.outcome is Outcome.REJECT
        assert len(memo) <= memo.max_entries and memo.octets <= memo.max_octets
    assert memo.octets > memo.max_octets // 2 and len(memo) < 1_200  # it filled, and evicted by octets
    assert len(b._cert_memo) == 0
    # the memo's entries are parse results: the genuine ticket still works
    frame = env().beacon(OPERATOR, T0, 1, signer="certificate")
    assert a.receive(frame, T0).outcome is Outcome.ACCEPT


@pytest.mark.rule("SEC-007")
def test_memo_hits_skip_the_read():
    memo = envelope.CertificateMemo(max_entries=4, max_octets=10_000)
    frame = env().beacon(OPERATOR, T0, 1, signer="certificate")
    first = envelope.parse_envelope(frame, memo)
    second = envelope.parse_envelope(frame, memo)
    assert second.certificates[0] is first.certificates[0]
    assert isinstance(first.certificates[0], Certificate) and len(memo) == 1


@pytest.mark.rule("SEC-007", "PKI-020")
def test_the_trust_cache_is_bounded_in_octets_as_well_as_entries():
    e = env()
    certs = [c.certificate for c in e.credentials.values()] + [e.main.aa.certificate]
    size = max(len(c.coer) for c in certs)
    store = TrustStore(cache_size=1000, cache_octets=3 * size)
    for cert in certs:
        store.add_certificate(cert)
        assert store._cached_octets <= 3 * size and len(store) <= 3
    assert store.lookup(certs[-1].hashed_id8) is certs[-1]  # the newest stays
    assert store.lookup(certs[0].hashed_id8) is None  # the oldest went, by octets
