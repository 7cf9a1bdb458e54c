"""Relevance rules [RLV-001]..[RLV-005] and the MSG-013 time binding."""

from __future__ import annotations

import pytest

from v2vproto.reasons import Outcome, Reason
from tests.conftest import MS, T0


@pytest.mark.rule("RLV-001")
def test_a_frame_generated_beyond_the_future_tolerance_is_rejected(station, frames):
    assert station.receive(frames.beacon(at=T0 + 100 * MS), T0).outcome is Outcome.ACCEPT  # at the tolerance
    v = station.receive(frames.beacon(at=T0 + 100 * MS + 1000), T0)
    assert (v.outcome, v.reason, v.rule) == (Outcome.REJECT, Reason.GENERATION_TIME_TOO_FAR_IN_FUTURE, "RLV-001")


@pytest.mark.rule("RLV-002")
@pytest.mark.parametrize("kind,max_age_ms", [("beacon", 1000), ("coordination", 2000)])
def test_a_frame_older_than_its_class_maximum_age_is_rejected(make_station, frames, kind, max_age_ms):
    build = frames.beacon if kind == "beacon" else (lambda **kw: frames.coordination("propose", **kw))
    station = make_station(tactical_deadline_ms=60_000)  # keep degrade out of the way
    frame = build(at=T0)
    ok = station.receive(frame, T0 + max_age_ms * MS)
    assert ok.accepted, ok
    station = make_station()
    v = station.receive(build(at=T0), T0 + max_age_ms * MS + 1)
    assert (v.reason, v.rule) == (Reason.GENERATION_TIME_TOO_FAR_IN_PAST, "RLV-002")


@pytest.mark.rule("RLV-003")
def test_a_passed_header_expiry_is_rejected(make_station, frames):
    v = make_station().receive(frames.beacon(at=T0, expiry=T0 + 50 * MS), T0 + 60 * MS)
    assert (v.reason, v.rule) == (Reason.EXPIRY_TIME_IN_PAST, "RLV-003")
    assert make_station().receive(frames.beacon(at=T0 + 1, expiry=T0 + 50 * MS), T0 + 50 * MS).outcome is Outcome.ACCEPT


@pytest.mark.rule("RLV-004")
def test_a_validity_window_ending_at_generation_is_rejected(station, frames):
    v = station.receive(frames.coordination("propose", window=(T0 // MS - 10, T0 // MS)), T0)
    assert (v.reason, v.rule) == (Reason.EXPIRY_TIME_BEFORE_GENERATION_TIME, "RLV-004")


@pytest.mark.rule("RLV-004")
def test_a_header_expiry_not_after_generation_is_rejected(station, frames):
    from v2vproto.codec import encode_pdu
    from v2vproto.security.envelope import sign_data

    # sign_data refuses expiry <= generation, so build the frame through the
    # slow-path header: expiry == generation is forged by re-signing by hand
    from v2vproto.security import _oer
    from v2vproto.security.crypto import sign_1609

    cred = frames.credential(1001)
    payload = encode_pdu(("beacon", frames.beacon_body(1001, T0)))
    tbs = _oer.encode(
        "ToBeSignedData",
        {
            "payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", payload)}},
            "headerInfo": {"psid": 0x4040, "generationTime": T0, "expiryTime": T0},
        },
    )
    r, s = sign_1609(cred.private_key, tbs, cred.certificate.coer)
    frame = b"\x03\x81\x00" + tbs + b"\x80" + cred.certificate.hashed_id8 + b"\x80\x80" + r + s
    assert sign_data  # the envelope module is the normal way; this frame is deliberately out of profile
    v = station.receive(frame, T0)
    assert (v.reason, v.rule) == (Reason.EXPIRY_TIME_BEFORE_GENERATION_TIME, "RLV-004")


@pytest.mark.rule("RLV-005")
def test_a_beacon_past_its_validity_ms_is_rejected(make_station, frames):
    station = make_station(tactical_deadline_ms=1000)
    frame = frames.beacon(at=T0, mutate=lambda b: b.update(validityMs=200))
    v = station.receive(frame, T0 + 201 * MS)
    assert (v.reason, v.rule) == (Reason.EXPIRY_TIME_IN_PAST, "RLV-005")
    assert make_station(tactical_deadline_ms=1000).receive(frame, T0 + 200 * MS).accepted


@pytest.mark.rule("RLV-005")
def test_a_coordination_message_past_not_after_is_rejected(station, frames):
    v = station.receive(frames.coordination("propose", window=(T0 // MS, T0 // MS + 100)), T0 + 101 * MS)
    assert (v.reason, v.rule) == (Reason.EXPIRY_TIME_IN_PAST, "RLV-005")


@pytest.mark.rule("MSG-013")
def test_payload_generation_time_must_equal_the_header_time_in_ms(station, frames):
    ok = frames.beacon(at=T0 + 999)  # header µs 999 after the ms: payload ms still T0 // 1000
    assert station.receive(ok, T0 + 999).outcome is Outcome.ACCEPT
    station.verify_count = 0
    bad = frames.beacon(at=T0, header_time=T0 + 1000)
    v = station.receive(bad, T0 + 1000)
    assert (v.outcome, v.reason, v.rule) == (Outcome.REJECT, Reason.INCONSISTENT_PAYLOAD, "MSG-013")
    assert station.verify_count == 0  # checked on the peek, before the verify
