"""Cross-field rules of spec/messages.md that the ASN.1 cannot express."""

from __future__ import annotations

import pytest

from v2vproto import messages
from v2vproto.semantics import check_message


@pytest.mark.parametrize("name", sorted(messages.examples()))
def test_every_example_is_consistent(name):
    assert check_message(messages.examples()[name]) is None


def _beacon_with(mutate):
    kind, body = messages.example_beacon()
    mutate(body)
    return (kind, body)


@pytest.mark.rule("MSG-014")
def test_waypoints_must_increase_and_stay_within_the_horizon():
    def swap(b):
        b["intent"]["waypoints"].reverse()

    def beyond(b):
        b["intent"]["horizonMs"] = 6000

    assert check_message(_beacon_with(swap)).rule == "MSG-014"
    v = check_message(_beacon_with(beyond))
    assert v.rule == "MSG-014" and "horizon" in v.detail


@pytest.mark.rule("MSG-014")
def test_cooperative_tracks_carry_station_id_and_others_do_not():
    def drop(b):
        del b["awareness"]["tracks"][0]["stationId"]

    def add(b):
        b["awareness"]["tracks"][1]["stationId"] = 5

    assert check_message(_beacon_with(drop)).path == "beacon.awareness.tracks[0]"
    assert check_message(_beacon_with(add)).path == "beacon.awareness.tracks[1]"


@pytest.mark.rule("MSG-015")
def test_authority_cannot_lapse_before_generation():
    def lapse(b):
        b["authority"]["validUntil"] = b["generationTime"] - 1

    assert check_message(_beacon_with(lapse)).rule == "MSG-015"


@pytest.mark.rule("MSG-030")
@pytest.mark.parametrize(
    "overrides,path",
    [
        ({"initiator": 9}, "coordination.initiator"),
        ({"sender": 9}, "coordination.sender"),
        ({"sender": 1002}, "coordination.sender"),  # a PROPOSE not from its initiator
    ],
)
def test_initiator_and_sender_are_participants(overrides, path):
    v = check_message(messages.example_coordination("propose", **overrides))
    assert v.rule == "MSG-030" and v.path == path


def test_a_commit_may_come_from_another_participant():
    assert check_message(messages.example_coordination("commit", sender=1002)) is None


@pytest.mark.rule("MSG-031")
def test_validity_window_is_ordered():
    t = messages.EXAMPLE_TIME_MS
    msg = messages.example_coordination(validity={"notBefore": t + 10, "notAfter": t})
    assert check_message(msg).rule == "MSG-031"


@pytest.mark.rule("MSG-032")
def test_parameters_match_the_function():
    msg = messages.example_coordination("propose", "admission", parameters=messages.example_parameters("yieldPass"))
    assert check_message(msg).rule == "MSG-032"


@pytest.mark.rule("MSG-035")
@pytest.mark.parametrize("lifecycle,field", [("propose", "parameters"), ("abort", "abortReason"), ("clear", "clearOutcome")])
def test_lifecycle_steps_carry_their_fields(lifecycle, field):
    kind, body = messages.example_coordination(lifecycle)
    del body[field]
    v = check_message((kind, body))
    assert v.rule == "MSG-035" and v.path == f"coordination.{field}"
