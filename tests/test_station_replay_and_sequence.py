"""Replay [RPL-001]..[RPL-004] and sequence numbers [SEQ-001]..[SEQ-004]."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2vproto.reasons import Outcome, Reason
from v2vproto.station import NeighborUpdated, seq_newer
from v2vproto.station.replay import ReplayCache
from tests.conftest import MS, T0, tamper_signature


@pytest.mark.rule("RPL-001")
def test_an_exact_retransmission_is_rejected(station, frames):
    frame = frames.beacon()
    assert station.receive(frame, T0).outcome is Outcome.ACCEPT
    v = station.receive(frame, T0 + 10 * MS)
    assert (v.reason, v.rule) == (Reason.REPLAYED_SPDU, "RPL-001")


@pytest.mark.rule("RPL-001")
def test_reuse_of_signer_time_and_sequence_with_other_content_is_rejected(station, frames):
    assert station.receive(frames.beacon(seq=5), T0).accepted
    other = frames.beacon(seq=5, signer="certificate", mutate=lambda b: b["kinematics"].update(heading=10))
    v = station.receive(other, T0 + MS)
    assert (v.reason, v.rule) == (Reason.REPLAYED_SPDU, "RPL-001")


@pytest.mark.rule("RPL-002", "RCV-006")
def test_replay_is_checked_before_the_verify_and_a_forgery_never_recorded(station, frames):
    genuine = frames.beacon(seq=9)
    forged = tamper_signature(genuine)
    v = station.receive(forged, T0)
    assert v.reason is Reason.CRYPTO_VERIFICATION_FAILURE
    assert station.receive(genuine, T0).outcome is Outcome.ACCEPT  # the forgery did not poison the cache
    before = station.verify_count
    assert station.receive(genuine, T0 + MS).reason is Reason.REPLAYED_SPDU
    assert station.verify_count == before  # a replay never costs a verify


@pytest.mark.rule("RPL-002", "LIF-001")
def test_a_refused_authentic_frame_is_a_replay_once_its_state_changes(station, frames):
    # a COMMIT that overtook its PROPOSE is refused; its copy, arriving after
    # the PROPOSE, must not be accepted as the responder's commitment
    commit = frames.coordination("commit", sender=1002, initiator=1001, at=T0 + 5 * MS)
    assert station.receive(commit, T0 + 6 * MS).reason is Reason.UNKNOWN_TRANSACTION
    assert station.receive(frames.coordination("propose", at=T0), T0 + 8 * MS).accepted
    v = station.receive(commit, T0 + 9 * MS)
    assert (v.outcome, v.reason, v.rule) == (Outcome.REJECT, Reason.REPLAYED_SPDU, "RPL-001")
    assert station.transactions()[(1001, 7)].state.name == "PROPOSED"
    # a fresh COMMIT (new generation time and sequence) is what commits
    assert station.receive(frames.coordination("commit", sender=1002, initiator=1001, at=T0 + 10 * MS), T0 + 11 * MS).accepted


@pytest.mark.rule("RPL-002", "TRU-006")
def test_a_frame_signed_for_another_station_records_no_key(station, frames):
    # station 1001's credential signing a beacon that claims to be 1002's:
    # refused at the binding, and it must not make 1002's real frame a replay
    genuine = frames.beacon(1002, seq=4)
    claim = frames.beacon(1002, seq=4, credential=frames.credential(1001))
    assert station.receive(claim, T0).reason is Reason.STATION_CERTIFICATE_MISMATCH
    assert station.receive(genuine, T0 + MS).accepted


@pytest.mark.rule("RPL-003")
def test_replay_memory_is_bounded_in_time_and_covers_the_maximum_age(make_station, frames):
    with pytest.raises(ValueError, match="RPL-003"):
        make_station(replay_window_ms=500)
    station = make_station(tactical_deadline_ms=5000)
    frame = frames.beacon(at=T0)
    assert station.receive(frame, T0).accepted
    # still remembered at the edge of relevance...
    assert station.receive(frame, T0 + 1000 * MS).reason is Reason.REPLAYED_SPDU
    # ...and forgotten after the window (relevance rejects it anyway)
    station.handle_timer(T0 + 5000 * MS)
    assert station.memory()["replay_entries"] == 0
    assert station.receive(frame, T0 + 5000 * MS).reason is Reason.GENERATION_TIME_TOO_FAR_IN_PAST


@pytest.mark.rule("RPL-004")
def test_per_sender_bound_raises_a_floor_instead_of_forgetting():
    cache = ReplayCache(window_us=2_000_000, per_sender=8, max_senders=2)
    for i in range(20):
        cache.record(1, "beacon", T0 + i, i, T0)
    assert len(cache) <= 8
    assert cache.check(1, "beacon", T0 + 3, 3) == "RPL-004"  # dropped, but below the floor
    assert cache.check(1, "beacon", T0 + 19, 19) == "RPL-001"
    assert cache.check(1, "beacon", T0 + 100, 100) is None
    # sender bound: a third sender evicts the least recent, raising the global floor
    cache.record(2, "beacon", T0 + 50, 0, T0)
    cache.record(3, "beacon", T0 + 60, 0, T0)
    assert cache.sender_count == 2
    assert cache.check(1, "beacon", T0 + 19, 19) == "RPL-004"
    assert cache.check(4, "beacon", T0 + 5, 0) == "RPL-004"
    assert cache.check(4, "beacon", T0 + 1000, 0) is None


@pytest.mark.rule("SEQ-001")
@given(a=st.integers(0, 65535), d=st.integers(1, 32767))
def test_serial_arithmetic_wraps_at_half_range(a, d):
    b = (a + d) % 65536
    assert seq_newer(b, a) and not seq_newer(a, b)
    assert not seq_newer(a, a)
    assert not seq_newer((a + 32768) % 65536, a) and not seq_newer(a, (a + 32768) % 65536)


@pytest.mark.rule("SEQ-002")
def test_coordination_out_of_order_is_rejected_and_gaps_are_allowed(station, frames):
    assert station.receive(frames.coordination("propose", txid=1, seq=10), T0).accepted
    v = station.receive(frames.coordination("propose", txid=2, seq=9, at=T0 + MS), T0 + MS)
    assert (v.outcome, v.reason, v.rule) == (Outcome.REJECT, Reason.SEQUENCE_REGRESSION, "SEQ-002")
    assert 2 not in {k[1] for k in station.transactions()}
    assert station.receive(frames.coordination("propose", txid=3, seq=15, at=T0 + 2 * MS), T0 + 2 * MS).accepted


@pytest.mark.rule("SEQ-002", "SEQ-001")
def test_coordination_sequence_wraps_around(station, frames):
    assert station.receive(frames.coordination("propose", txid=1, seq=65535), T0).accepted
    assert station.receive(frames.coordination("propose", txid=2, seq=0, at=T0 + MS), T0 + MS).accepted


@pytest.mark.rule("SEQ-003")
def test_an_older_beacon_after_a_newer_one_is_accepted_but_not_used(station, frames):
    old = frames.beacon(seq=1, at=T0)
    new = frames.beacon(seq=2, at=T0 + 100 * MS)
    assert station.receive(new, T0 + 100 * MS).outcome is Outcome.ACCEPT
    v = station.receive(old, T0 + 110 * MS)
    assert (v.outcome, v.reason, v.rule) == (Outcome.ACCEPT, Reason.OUT_OF_ORDER_BEACON, "SEQ-003")
    assert v.authority_factor == 0.0 and not any(isinstance(e, NeighborUpdated) for e in v.events)
    assert station.neighbor(1001).sequence == 2
    assert station.receive(old, T0 + 120 * MS).reason is Reason.REPLAYED_SPDU  # counted against replay


@pytest.mark.rule("SEQ-004")
def test_sequence_memory_is_forgotten_after_silence(make_station, frames):
    station = make_station(sequence_memory_ms=3000)
    assert station.receive(frames.coordination("propose", txid=1, seq=500), T0).accepted
    later = T0 + 4000 * MS
    station.handle_timer(later)
    frame = frames.coordination("propose", txid=2, seq=3, at=later, window=(later // MS, later // MS + 1000))
    assert station.receive(frame, later).accepted
    assert station.memory()["sequence_entries"] <= 1


@pytest.mark.rule("RPL-004", "SEQ-004", "BEL-003", "RPL-003")
def test_memory_stays_bounded_over_a_long_trace():
    """20k frames from 300 senders: every structure stays under its bound
    (auth off: this measures memory, not crypto; frames are made from one
    encoded template by rewriting the header fields)."""
    from v2vproto import messages
    from v2vproto.codec import encode_pdu
    from v2vproto.station import ReferenceStation, StationConfig, rewrite_header

    cfg = StationConfig(authenticate=False, max_senders=64, max_neighbors=64, replay_per_sender=16)
    station = ReferenceStation(cfg)
    _, body = messages.example_beacon()
    body["authority"]["validUntil"] = T0 // MS + 3_600_000
    template = encode_pdu(("beacon", body))
    fake_signature = b"\x80\x80" + bytes(31) + b"\x01" + bytes(31) + b"\x01"
    peak: dict[str, int] = {}
    accepted = 0
    for i in range(20_000):
        sender = 2000 + (i * 7) % 300
        now = T0 + i * 2 * MS
        payload = rewrite_header(template, sender=sender, generation_time_ms=now // MS, sequence=i % 65536)
        tbs = bytes((0x40, 3, 0x80, len(payload))) + payload + b"\x40\x02\x40\x40" + now.to_bytes(8, "big")
        frame = b"\x03\x81\x00" + tbs + b"\x80" + bytes(8) + fake_signature
        v = station.receive(frame, now)
        accepted += v.accepted
        assert v.accepted or v.reason is Reason.REPLAYED_SPDU, v
        if i % 97 == 0:
            for k, n in station.memory().items():
                peak[k] = max(peak.get(k, 0), n)
    assert accepted > 19_000
    assert peak["replay_senders"] <= 64 and peak["replay_entries"] <= 64 * 16
    assert peak["neighbors"] <= 64 and peak["sequence_entries"] <= 2 * 64
