"""Belief [BEL-001]..[BEL-005] and the send side [TX-001]..[TX-007],
[MSG-010], [MSG-012]."""

from __future__ import annotations

import pytest

from v2vproto.codec import decode_pdu
from v2vproto.messages import example_beacon, example_parameters
from v2vproto.reasons import Outcome, Reason
from v2vproto.security.envelope import parse_envelope
from v2vproto.station import LocalProtocolError, NeighborExpired, TxState
from tests.conftest import MS, T0


def state():
    _, body = example_beacon()
    body["authority"]["validUntil"] = T0 // MS + 600_000
    return body


@pytest.mark.rule("BEL-001")
def test_the_neighbor_table_holds_the_latest_state_and_its_age(station, frames):
    station.receive(frames.beacon(1002, at=T0, seq=1), T0 + 20 * MS)
    e = station.neighbor(1002)
    assert e.generation_time == T0 and e.last_heard == T0 + 20 * MS and e.age(T0 + 50 * MS) == 50 * MS
    assert e.intent["horizonMs"] == 10_000 and e.position == (473_977_000, 85_456_000, 52_000)


@pytest.mark.rule("BEL-002")
def test_silent_neighbors_expire(station, frames):
    station.receive(frames.beacon(1002), T0)
    assert station.next_timer() == T0 + 3000 * MS
    assert station.handle_timer(T0 + 2999 * MS) == []
    assert station.handle_timer(T0 + 3000 * MS) == [NeighborExpired(1002, T0)]
    assert station.neighbors() == {}


@pytest.mark.rule("BEL-003")
def test_the_least_recently_heard_neighbor_is_evicted(make_station, frames):
    station = make_station(max_neighbors=2)
    for i, sid in enumerate((1002, 1003, 1004)):
        v = station.receive(frames.beacon(sid, at=T0 + i * MS), T0 + i * MS)
    assert NeighborExpired(1002, T0) in v.events and set(station.neighbors()) == {1003, 1004}


@pytest.mark.rule("BEL-004", "MSG-015")
def test_entries_carry_trust_degrade_and_capped_authority(station, frames):
    def full(b):
        b["authority"].update(level="full", validUntil=T0 // MS + 100)
        b["intent"]["confidence"] = 20

    station.receive(frames.beacon(1002, mutate=full), T0)
    e = station.neighbor(1002)
    assert e.authenticated and e.degrade_causes == (Reason.DEGRADED_LOW_CONFIDENCE,)
    assert e.authority == "limited" and e.authority_at(T0 + 100 * MS) == "limited"
    assert e.authority_at(T0 + 101 * MS) == "none"


@pytest.mark.rule("BEL-005")
def test_the_transaction_table_is_queryable(station, frames):
    station.receive(frames.coordination("propose", participants=(1001, 1002, 1003)), T0)
    station.receive(frames.coordination("commit", sender=1003, participants=(1001, 1002, 1003), at=T0 + MS), T0 + MS)
    t = station.transaction((1001, 7))
    assert (t.state, t.function, t.participants, t.committed, t.resource) == (TxState.PROPOSED, "yieldPass", (1001, 1002, 1003), {1003}, ("crossing", 12))
    assert t.not_before == T0 and t.not_after == T0 + 5001 * MS


@pytest.mark.rule("TX-001", "MSG-010")
def test_beacons_are_rate_bounded(make_station, pki):
    tx = make_station(credential=pki.aircraft[1001])
    tx.build_beacon(state(), T0)
    with pytest.raises(LocalProtocolError) as info:
        tx.build_beacon(state(), T0 + 49 * MS)
    assert (info.value.reason, info.value.rule) == (Reason.BEACON_RATE_EXCEEDED, "TX-001")
    tx.build_beacon(state(), T0 + 100 * MS)  # nominal 10 Hz


@pytest.mark.rule("TX-002", "MSG-012", "TX-003", "MSG-013", "MSG-011")
def test_counters_identity_and_time_of_sent_messages(make_station, pki):
    tx = make_station(credential=pki.aircraft[1001])
    rx = make_station()
    seqs = []
    for i in range(3):
        now = T0 + i * 100 * MS + 123
        frame = tx.build_beacon(state(), now)
        sf = parse_envelope(frame)
        kind, body = decode_pdu(sf.payload)
        assert body["stationId"] == 1001 and body["generationTime"] == sf.generation_time // 1000 and sf.generation_time == now
        seqs.append(body["sequenceNumber"])
        assert rx.receive(frame, now).outcome is Outcome.ACCEPT
    key, frame = tx.propose("yieldPass", [1002], example_parameters("yieldPass"), 5000, T0 + 300 * MS)
    _, c = decode_pdu(parse_envelope(frame).payload)
    assert seqs == [0, 1, 2] and c["sequenceNumber"] == 0  # separate counters, +1 each
    tx._beacon_seq = 65535
    last = tx.build_beacon(state(), T0 + 400 * MS)
    assert decode_pdu(parse_envelope(last).payload)[1]["sequenceNumber"] == 65535
    assert decode_pdu(parse_envelope(tx.build_beacon(state(), T0 + 500 * MS)).payload)[1]["sequenceNumber"] == 0
    with pytest.raises(LocalProtocolError) as info:
        make_station().build_beacon(state(), T0)
    assert info.value.reason is Reason.NO_CREDENTIAL


@pytest.mark.rule("TX-004")
def test_proposal_validity_is_bounded(make_station, pki):
    tx = make_station(credential=pki.aircraft[1001])
    with pytest.raises(LocalProtocolError) as info:
        tx.propose("yieldPass", [1002], example_parameters("yieldPass"), 30_001, T0)
    assert info.value.reason is Reason.COMMITMENT_VALIDITY_TOO_LONG
    key, frame = tx.propose("yieldPass", [1002], example_parameters("yieldPass"), 30_000, T0)
    _, body = decode_pdu(parse_envelope(frame).payload)
    assert body["validity"] == {"notBefore": T0 // MS, "notAfter": T0 // MS + 30_000}


@pytest.mark.rule("TX-005")
def test_the_certificate_is_included_once_per_period(make_station, pki):
    tx = make_station(credential=pki.aircraft[1001])
    kinds = [parse_envelope(tx.build_beacon(state(), T0 + i * 100 * MS)).signer_kind for i in range(12)]
    assert kinds == ["certificate"] + ["digest"] * 9 + ["certificate", "digest"]
    tx.request_certificate()
    assert parse_envelope(tx.build_beacon(state(), T0 + 1200 * MS)).signer_kind == "certificate"


@pytest.mark.rule("TX-006")
def test_transaction_ids_are_never_reused(make_station, pki):
    tx = make_station(credential=pki.aircraft[1001])
    keys = [tx.propose("yieldPass", [1002], example_parameters("yieldPass"), 1000, T0 + i * MS)[0] for i in range(5)]
    assert len(set(keys)) == 5 and [k[1] for k in keys] == [0, 1, 2, 3, 4]


@pytest.mark.rule("TX-007", "LIF-004")
def test_two_stations_run_a_transaction_end_to_end(make_station, pki):
    a = make_station(credential=pki.aircraft[1001])
    b = make_station(credential=pki.aircraft[1002])
    key, propose = a.propose("yieldPass", [1002], example_parameters("yieldPass"), 5000, T0, resource=("crossing", 3))
    assert b.receive(propose, T0 + 5 * MS).outcome is Outcome.ACCEPT
    commit = b.commit(key, T0 + 10 * MS)
    assert a.receive(commit, T0 + 15 * MS).outcome is Outcome.ACCEPT
    assert a.authoritative(key, T0 + 20 * MS) and b.authoritative(key, T0 + 20 * MS)
    with pytest.raises(LocalProtocolError) as info:
        b.commit(key, T0 + 30 * MS)  # a second commit: the same table refuses it
    assert info.value.reason is Reason.INVALID_LIFECYCLE_TRANSITION
    clear = a.clear(key, "completed", T0 + 40 * MS)
    assert b.receive(clear, T0 + 45 * MS).outcome is Outcome.ACCEPT
    assert a.transaction(key).state is b.transaction(key).state is TxState.CLEARED
    with pytest.raises(LocalProtocolError) as info:
        a.abort(key, "other", T0 + 50 * MS)
    assert info.value.rule == "LIF-007"
    with pytest.raises(LocalProtocolError) as info:
        a.commit((1001, 99), T0 + 50 * MS)
    assert info.value.reason is Reason.UNKNOWN_TRANSACTION
