"""The receive pipeline [RCV-001]..[RCV-010], the payload peek and the
reject-versus-degrade principle [GEN-001]..[GEN-003]."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from v2vproto import messages
from v2vproto.codec import decode_pdu, encode_pdu
from v2vproto.reasons import Outcome, Reason
from v2vproto.station import ReferenceStation, StationConfig, peek_payload, rewrite_header
from tests.conftest import MS, T0, tamper_signature

HYP = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@st.composite
def pdus(draw):
    sender, gen, seq = draw(st.integers(0, 2**32 - 1)), draw(st.integers(0, 2**42 - 70_000)), draw(st.integers(0, 65535))
    if draw(st.booleans()):
        msg = messages.example_beacon(stationId=sender, generationTime=gen, sequenceNumber=seq)
    else:
        lifecycle = draw(st.sampled_from(messages.LIFECYCLES))
        msg = messages.example_coordination(lifecycle, draw(st.sampled_from(messages.FUNCTIONS)), sender=sender, generationTime=gen, sequenceNumber=seq)
        for optional in ("resource", "parameters", "abortReason", "clearOutcome"):
            if optional in msg[1] and draw(st.booleans()):
                del msg[1][optional]
    return encode_pdu(msg)


@pytest.mark.rule("RCV-005")
@settings(max_examples=60, deadline=None)
@given(pdus())
def test_peek_equals_the_full_decode(pdu):
    kind, body = decode_pdu(pdu)
    hdr = peek_payload(pdu)
    assert (hdr.kind, hdr.sender, hdr.generation_time_ms, hdr.sequence) == (
        kind,
        body["stationId" if kind == "beacon" else "sender"],
        body["generationTime"],
        body["sequenceNumber"],
    )


@pytest.mark.rule("RCV-005")
@settings(max_examples=40, deadline=None)
@given(pdus(), st.integers(0, 2**32 - 1), st.integers(0, 2**42 - 1), st.integers(0, 65535))
def test_rewriting_the_header_changes_only_those_fields(pdu, sender, gen, seq):
    kind, body = decode_pdu(pdu)
    kind2, body2 = decode_pdu(rewrite_header(pdu, sender=sender, generation_time_ms=gen, sequence=seq))
    body.update({"stationId" if kind == "beacon" else "sender": sender, "generationTime": gen, "sequenceNumber": seq})
    assert (kind2, body2) == (kind, body)


@pytest.mark.rule("RCV-005")
def test_a_payload_whose_header_cannot_be_read_is_invalid(station, frames):
    cred = frames.credential(1001)
    for payload, reason in [(b"\x02" + bytes(20), Reason.UNSUPPORTED_PROTOCOL_VERSION), (b"\x01\x00\x00", Reason.INVALID_PAYLOAD), (b"\x01\x80" + bytes(20), Reason.INVALID_PAYLOAD)]:
        v = station.receive(frames.sign(payload, credential=cred), T0)
        assert (v.outcome, v.reason) == (Outcome.REJECT, reason)


@pytest.mark.rule("RCV-007")
def test_a_payload_that_fails_full_decode_is_invalid_after_the_verify(station, frames):
    pdu = encode_pdu(messages.example_beacon())
    v = station.receive(frames.sign(pdu + b"\x00", credential=frames.credential(1001)), T0)
    assert (v.reason, v.rule) == (Reason.INVALID_PAYLOAD, "ENC-003")
    def swap(b):
        b["intent"]["waypoints"].reverse()
    v = station.receive(frames.beacon(mutate=swap), T0)
    assert (v.reason, v.rule) == (Reason.INCONSISTENT_PAYLOAD, "MSG-014")


@pytest.mark.rule("RCV-001", "RCV-006")
def test_cheap_checks_come_first_and_cost_no_verify(station, frames):
    cases = {
        "malformed": b"\x03\x81\x00\x40",
        "psid": frames.beacon(psid=0x20),
        "future": frames.beacon(at=T0 + 10**6),
        "stale": frames.beacon(at=T0 - 2 * 10**6),
        "expired": frames.beacon(at=T0 - 10, expiry=T0 - 5),
        "unknown signer": frames.beacon(1005, credential=__import__("v2vproto.security.pki", fromlist=["build_pki"]).build_pki(seed="x", station_ids=[1005], start=T0 // 10**6 - 10).aircraft[1005]),
    }
    for name, frame in cases.items():
        v = station.receive(frame, T0)
        assert v.outcome is Outcome.REJECT, name
    assert station.verify_count == 0
    # a stale forgery is rejected as stale, not as a bad signature
    v = station.receive(tamper_signature(frames.beacon(at=T0 - 2 * 10**6)), T0)
    assert v.reason is Reason.GENERATION_TIME_TOO_FAR_IN_PAST


@pytest.mark.rule("RCV-002", "GEN-002")
@HYP
@given(data=st.binary(max_size=300))
def test_garbage_never_raises_and_gets_one_verdict(station, data):
    v = station.receive(data, T0)
    assert v.outcome is Outcome.REJECT and isinstance(v.reason, Reason) and v.rule


@pytest.mark.rule("RCV-002", "GEN-002")
@HYP
@given(pos=st.integers(0, 10_000), bit=st.integers(0, 7))
def test_a_flipped_bit_anywhere_is_classified_never_raised(station, frames, pos, bit):
    frame = bytearray(frames.beacon(seq=1))
    frame[pos % len(frame)] ^= 1 << bit
    v = station.receive(bytes(frame), T0)
    # authentication on: a frame whose signature no longer covers it is never accepted or degraded
    assert v.outcome is Outcome.REJECT and isinstance(v.reason, Reason)


@pytest.mark.rule("RCV-003")
def test_another_psid_is_rejected(station, frames):
    v = station.receive(frames.beacon(psid=0x20), T0)
    assert (v.reason, v.rule) == (Reason.UNAUTHORIZED_PSID, "RCV-003")


@pytest.mark.rule("RCV-004")
def test_a_header_without_generation_time_is_rejected(station, frames):
    from v2vproto.security import _oer
    from v2vproto.security.crypto import sign_1609

    cred = frames.credential(1001)
    tbs = _oer.encode("ToBeSignedData", {"payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", encode_pdu(messages.example_beacon()))}}, "headerInfo": {"psid": 0x4040}})
    r, s = sign_1609(cred.private_key, tbs, cred.certificate.coer)
    v = station.receive(b"\x03\x81\x00" + tbs + b"\x80" + cred.hashed_id8 + b"\x80\x80" + r + s, T0)
    assert (v.reason, v.rule) == (Reason.INVALID_INPUT, "RCV-004")


@pytest.mark.rule("RCV-008", "GEN-003")
def test_a_rejected_frame_changes_no_belief(station, frames):
    assert station.receive(frames.coordination("propose"), T0).accepted
    before = (station.neighbors(), station.transactions(), station.memory())
    for frame in [tamper_signature(frames.beacon(1002)), tamper_signature(frames.coordination("commit", sender=1002, at=T0 + MS))]:
        assert station.receive(frame, T0 + MS).outcome is Outcome.REJECT
    assert (station.neighbors(), station.transactions(), station.memory()) == before
    # an authentic frame refused by the lifecycle leaves its replay key, nothing
    # else [RPL-002]: no belief (its verified chain is remembered by the trust store [PKI-020])
    clear = frames.coordination("clear", sender=1002, at=T0 + MS)
    assert station.receive(clear, T0 + MS).reason is Reason.INVALID_LIFECYCLE_TRANSITION
    mem = station.memory()
    assert (station.neighbors(), station.transactions()) == before[:2]
    kept = {"replay_entries", "replay_senders", "trust_chains", "trust_certificates", "trust_certificate_octets", "trust_links"}
    assert {k: v for k, v in mem.items() if k not in kept} == {k: v for k, v in before[2].items() if k not in kept}
    assert mem["replay_entries"] == before[2]["replay_entries"] + 1
    assert mem["trust_chains"] == before[2]["trust_chains"] + 1


@pytest.mark.rule("RCV-009")
def test_receive_fires_due_timers_first(station, frames):
    assert station.receive(frames.coordination("propose"), T0).accepted
    v = station.receive(frames.beacon(at=T0 + 1000 * MS), T0 + 1000 * MS)
    assert type(v.events[0]).__name__ == "InteractionExpired" and type(v.events[-1]).__name__ == "NeighborUpdated"


@pytest.mark.rule("RCV-010")
def test_station_time_never_runs_backwards(station, frames):
    assert station.receive(frames.beacon(at=T0 + 2000 * MS), T0 + 2000 * MS).accepted
    v = station.receive(frames.beacon(1002, at=T0), T0)  # "now" in the past: the station's clock is T0 + 2 s
    assert v.reason is Reason.GENERATION_TIME_TOO_FAR_IN_PAST


@pytest.mark.rule("GEN-001")
def test_both_channels_arrive_through_one_receive(station, frames):
    b = station.receive(frames.beacon(1002), T0)
    c = station.receive(frames.coordination("propose"), T0)
    assert (b.kind, c.kind) == ("beacon", "coordination") and b.accepted and c.accepted


@pytest.mark.rule("GEN-003")
def test_authentication_failures_are_rejected_before_control_use(station, frames):
    v = station.receive(tamper_signature(frames.coordination("propose")), T0)
    assert v.outcome is Outcome.REJECT and station.transactions() == {} and v.events == ()
