"""The certificate cache cannot be forged or flooded [PKI-020], [TRU-001], [RCV-006].

Nothing enters or refreshes the trust store's certificate and chain caches on
behalf of a frame whose own signature has not verified.  A flood of
certificates attached to badly signed frames -- 10,000 distinct re-encodings
of a genuine ticket (an ``uncompressedP256`` rSig with an arbitrary y, whose
issuer signature still verifies) and 5,000 genuine public tickets of the same
CA with forged frame signatures, more than the cache holds -- leaves a real
neighbour's ticket cached: its digest-signed beacon is still ACCEPTed, and the
station holds exactly what it held before the flood.
"""

from __future__ import annotations

import os

import pytest

from v2vproto.codec import encode_pdu
from v2vproto import messages
from v2vproto.reasons import Outcome, Reason
from v2vproto.security.certificates import Certificate, Credential, issue_certificate
from v2vproto.security.crypto import private_key_from_seed
from v2vproto.security.envelope import parse_envelope, sign_data
from v2vproto.security.pki import build_pki
from v2vproto.security.ssp import BASIC_FUNCTIONS, make_ssp
from v2vproto.security.trust import DEFAULT_CACHE_SIZE, TrustStore
from v2vproto.station import ReferenceStation, StationConfig

from .conftest import MS, PKI_START, T0

REENCODED = 10_000
GENUINE = 5_000


def _payload(sender: int, seq: int, at: int) -> bytes:
    _, body = messages.example_beacon(generationTime=at // MS)
    body.update(stationId=sender, sequenceNumber=seq)
    return encode_pdu(("beacon", body))


def _with_signer_certificate(template: bytes, cert: bytes, rs: bytes) -> bytes:
    """``template`` (a certificate-signed frame) carrying ``cert`` and the signature ``rs``."""
    tbs_end = 3 + len(parse_envelope(template).tbs_octets)
    return template[:tbs_end] + b"\x81\x01\x01" + cert + b"\x80\x80" + rs


def _reencoded(cert: bytes) -> bytes:
    """The same certificate with its x-only rSig re-tagged uncompressedP256 and a random y."""
    assert cert[-66:-64] == b"\x80\x80"
    return cert[:-66] + b"\x80\x84" + cert[-64:-32] + os.urandom(32) + cert[-32:]


def _tickets(pki, first: int, count: int) -> list[bytes]:
    """``count`` genuine tickets of ``pki``'s CA (one key, station IDs from
    ``first``): one encoded, the others by substituting the station ID in its
    toBeSigned octets and signing those with the CA's key."""
    from v2vproto.security.crypto import sign_1609

    marker = 0x7A7A7A7A
    key = private_key_from_seed("cache-flood", "many-tickets").public_key()
    model = issue_certificate(subject_key=key, issuer=pki.aa, start=PKI_START, duration=("years", 1), station_id=marker, app_permissions={0x4040: make_ssp(BASIC_FUNCTIONS)})
    coer, tbs = model.coer, model.tbs_octets
    head = coer[: coer.index(tbs)]
    out = []
    for sid in range(first, first + count):
        new_tbs = tbs.replace(marker.to_bytes(4, "big"), sid.to_bytes(4, "big"))
        r, s = sign_1609(pki.aa.private_key, new_tbs, pki.aa.certificate.coer)
        out.append(head + new_tbs + b"\x80\x80" + r + s)
    return out


class _CountVerifies:
    """Counts every ECDSA verify (frame and certificate signatures)."""

    def __init__(self, monkeypatch) -> None:
        import v2vproto.security.certificates as certificates
        import v2vproto.security.envelope as envelope

        self.count = 0
        real = envelope.verify_1609

        def counting(*args, **kwargs):
            self.count += 1
            return real(*args, **kwargs)

        monkeypatch.setattr(envelope, "verify_1609", counting)
        monkeypatch.setattr(certificates, "verify_1609", counting)


@pytest.fixture(scope="module")
def pki():
    return build_pki(station_ids=(1001, 1002), operators=[1001], start=PKI_START, seed="cache-flood")


def _station(pki) -> ReferenceStation:
    store = TrustStore()
    store.add_anchor(pki.root.certificate)
    store.add_certificate(pki.aa.certificate)
    return ReferenceStation(StationConfig(), store)


@pytest.mark.slow
@pytest.mark.rule("PKI-020", "TRU-001", "TRU-005", "SEC-031")
def test_a_flood_of_certificates_on_badly_signed_frames_evicts_nothing(pki, monkeypatch):
    station = _station(pki)
    neighbour = pki.aircraft[1002]
    # the neighbour's ticket enters the cache with its first certificate-signed beacon
    first = sign_data(_payload(1002, 1, T0), credential=neighbour, generation_time=T0, signer="certificate")
    assert station.receive(first, T0).outcome is Outcome.ACCEPT
    before = station.memory()
    assert before["trust_certificates"] == 2 and before["trust_chains"] == 1  # the AA and the ticket

    t = T0 + 10 * MS
    template = sign_data(_payload(1002, 2, t), credential=neighbour, generation_time=t, signer="certificate")
    forged_rs = os.urandom(64)
    tickets = _tickets(pki, 20_000, GENUINE)
    assert Certificate.from_bytes(tickets[-1]).station_id == 20_000 + GENUINE - 1
    verifies = _CountVerifies(monkeypatch)
    # 1. distinct re-encodings of the neighbour's own ticket (no key needed to make them)
    genuine_coer = neighbour.certificate.coer
    reasons: set[Reason] = set()
    for _ in range(REENCODED):
        v = station.receive(_with_signer_certificate(template, _reencoded(genuine_coer), forged_rs), t)
        assert v.outcome is Outcome.REJECT
        reasons.add(v.reason)
    # whether the parser refuses the form or the signature fails, none is authentic
    assert reasons <= {Reason.INVALID_INPUT, Reason.INVALID_CERTIFICATE, Reason.CRYPTO_VERIFICATION_FAILURE}
    # 2. genuine tickets of the same CA, public, attached to forged frames: their chains
    #    validate, their frames do not -- more of them than the cache holds
    assert GENUINE > DEFAULT_CACHE_SIZE
    for cert in tickets:
        v = station.receive(_with_signer_certificate(template, cert, forged_rs), t)
        assert (v.outcome, v.reason, v.rule) == (Outcome.REJECT, Reason.CRYPTO_VERIFICATION_FAILURE, "TRU-005")
    # bounded cost: at most one verify per carried certificate and one for the
    # frame (the CA's own link, verified once, is not checked again)
    assert verifies.count <= 2 * (REENCODED + GENUINE)
    # 3. the neighbour's digest-signed beacon is still heard, and nothing was added
    beacon = sign_data(_payload(1002, 3, t + 10 * MS), credential=neighbour, generation_time=t + 10 * MS)
    v = station.receive(beacon, t + 10 * MS)
    assert (v.outcome, v.reason) == (Outcome.ACCEPT, Reason.OK), v
    after = station.memory()
    trust = {k: v for k, v in after.items() if k.startswith("trust_")}
    assert trust == {k: v for k, v in before.items() if k.startswith("trust_")}
    assert after["trust_certificate_octets"] < 1024  # two certificates' worth, not the flood's


@pytest.mark.rule("PKI-020", "TRU-005")
def test_a_forged_frame_neither_adds_nor_refreshes_and_a_verified_one_does(pki):
    """The LRU order moves only for verified frames: a forged digest-signed frame
    naming an old entry does not save it from eviction."""
    store = TrustStore(cache_size=3)
    store.add_anchor(pki.root.certificate)
    store.add_certificate(pki.aa.certificate)
    station = ReferenceStation(StationConfig(), store)
    a, b = pki.aircraft[1001], pki.aircraft[1002]
    key = private_key_from_seed("cache-flood", "lru")
    c = Credential(issue_certificate(subject_key=key.public_key(), issuer=pki.aa, start=PKI_START, duration=("years", 1), station_id=1003, app_permissions={0x4040: make_ssp(BASIC_FUNCTIONS)}), key)
    for seq, cred in enumerate((a, b), 1):
        f = sign_data(_payload(cred.station_id, seq, T0), credential=cred, generation_time=T0, signer="certificate")
        assert station.receive(f, T0).accepted
    assert len(store) == 4  # root anchor + AA, 1001, 1002
    # a forged digest-signed frame of 1001 (the oldest ticket) does not refresh it ...
    forged = bytearray(sign_data(_payload(1001, 10, T0), credential=a, generation_time=T0))
    forged[-1] ^= 1
    assert station.receive(bytes(forged), T0).reason is Reason.CRYPTO_VERIFICATION_FAILURE
    # ... so a verified newcomer evicts it (the AA was refreshed by every verified frame)
    f = sign_data(_payload(1003, 1, T0), credential=c, generation_time=T0, signer="certificate")
    assert station.receive(f, T0).accepted
    assert store.lookup(a.hashed_id8) is None and store.lookup(b.hashed_id8) is not None
    # a verified digest-signed frame does refresh: 1002 now outlives 1003
    assert station.receive(sign_data(_payload(1002, 11, T0), credential=b, generation_time=T0), T0).accepted
    g = sign_data(_payload(1001, 12, T0), credential=a, generation_time=T0, signer="certificate")
    assert station.receive(g, T0).accepted
    assert store.lookup(c.hashed_id8) is None and store.lookup(b.hashed_id8) is not None


@pytest.mark.rule("PKI-020")
def test_the_cache_is_bounded_in_octets_and_a_hit_needs_the_same_octets(pki):
    store = TrustStore(cache_octets=3 * len(pki.aircraft[1001].certificate.coer))
    store.add_anchor(pki.root.certificate)
    for cred in (pki.aa, pki.aircraft[1001], pki.aircraft[1002]):
        store.add_certificate(cred.certificate)
    assert store.memory()["certificate_octets"] <= store.cache_octets
    genuine, other = pki.aircraft[1002].certificate, pki.aircraft[1001].certificate
    got = store.certificate_from_bytes(other.coer, digest=genuine.hashed_id8)  # a lying digest
    assert got is not genuine and got.coer == other.coer
