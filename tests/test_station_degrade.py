"""Degrade rules [DEG-001]..[DEG-007], the reject/degrade principle [GEN-004]
and sentinels [MSG-002]."""

from __future__ import annotations

import pytest

from v2vproto.reasons import Outcome, Reason
from v2vproto.station import NeighborUpdated
from tests.conftest import MS, T0


def nav(**kw):
    return lambda b: b["navIntegrity"].update(kw)


def kin(**kw):
    return lambda b: b["kinematics"].update(kw)


@pytest.mark.rule("DEG-001", "GEN-004")
def test_a_frame_past_the_tactical_deadline_is_degraded_and_updates_belief(station, frames):
    v = station.receive(frames.beacon(at=T0), T0 + 251 * MS)
    assert (v.outcome, v.reason, v.rule) == (Outcome.DEGRADE, Reason.DEGRADED_PAST_DEADLINE, "DEG-001")
    assert v.authority == "advisory" and v.authority_factor == 0.5
    entry = station.neighbor(1001)
    assert entry.degraded and entry.degrade_causes == (Reason.DEGRADED_PAST_DEADLINE,)
    assert any(isinstance(e, NeighborUpdated) for e in v.events)
    assert station.receive(frames.beacon(at=T0 + 300 * MS), T0 + 550 * MS).outcome is Outcome.ACCEPT  # 250 ms: on time


@pytest.mark.rule("DEG-001")
def test_a_late_coordination_message_is_degraded_and_flags_the_transaction(station, frames):
    v = station.receive(frames.coordination("propose"), T0 + 300 * MS)
    assert (v.outcome, v.reason) == (Outcome.DEGRADE, Reason.DEGRADED_PAST_DEADLINE)
    assert station.transaction((1001, 7)).degraded


@pytest.mark.rule("DEG-002")
@pytest.mark.parametrize(
    "mutate",
    [
        nav(gnssStatus="noFix"),
        nav(gnssStatus="fix2d"),
        nav(jammingDetected=True),
        nav(integrityFlags=(b"\xc0", 8)),
        nav(horizontalProtectionLevel=501),
        nav(verticalProtectionLevel=10001),
    ],
    ids=["noFix", "fix2d", "jamming", "alert", "hpl", "vpl-unavailable"],
)
def test_low_navigation_integrity_is_degraded(station, frames, mutate):
    v = station.receive(frames.beacon(mutate=mutate), T0)
    assert (v.outcome, v.reason, v.rule) == (Outcome.DEGRADE, Reason.DEGRADED_LOW_INTEGRITY, "DEG-002")
    assert v.authority == "advisory" and v.authority_factor == 0.25


@pytest.mark.rule("DEG-003")
def test_suspected_spoofing_is_degraded_to_no_authority(station, frames):
    v = station.receive(frames.beacon(mutate=nav(spoofingSuspected=True)), T0)
    assert (v.outcome, v.reason, v.rule) == (Outcome.DEGRADE, Reason.DEGRADED_SPOOFING_SUSPECTED, "DEG-003")
    assert (v.authority, v.authority_factor) == ("none", 0.0)
    assert station.neighbor(1001).authority == "none"


@pytest.mark.rule("DEG-004")
@pytest.mark.parametrize("mutate", [lambda b: b["awareness"].update(ownTrackQuality=49), lambda b: b["intent"].update(confidence=10)])
def test_low_confidence_is_degraded(station, frames, mutate):
    v = station.receive(frames.beacon(mutate=mutate), T0)
    assert (v.reason, v.rule, v.authority) == (Reason.DEGRADED_LOW_CONFIDENCE, "DEG-004", "limited")


@pytest.mark.rule("DEG-005")
@pytest.mark.parametrize("mutate", [kin(horizontalAccuracy=301), kin(verticalAccuracy=451), kin(speedAccuracy=501)])
def test_low_accuracy_is_degraded(station, frames, mutate):
    v = station.receive(frames.beacon(mutate=mutate), T0)
    assert (v.reason, v.rule) == (Reason.DEGRADED_LOW_ACCURACY, "DEG-005")


@pytest.mark.rule("MSG-002", "DEG-005", "BEL-001")
@pytest.mark.parametrize("field,sentinel", [("horizontalAccuracy", 10001), ("verticalAccuracy", 10001), ("speedAccuracy", 1001)])
def test_an_unavailable_accuracy_is_low_accuracy_never_a_value(station, frames, field, sentinel):
    v = station.receive(frames.beacon(mutate=kin(**{field: sentinel})), T0)
    assert (v.outcome, v.reason) == (Outcome.DEGRADE, Reason.DEGRADED_LOW_ACCURACY)
    if field == "horizontalAccuracy":
        assert station.neighbor(1001).horizontal_accuracy is None


@pytest.mark.rule("MSG-002", "BEL-001")
def test_unavailable_kinematics_are_unknown_in_belief(station, frames):
    def unknown(b):
        b["kinematics"]["position"].update(latitude=900000001, altitude=800001)
        b["kinematics"]["velocity"].update(up=10001)
        b["kinematics"]["heading"] = 3600

    assert station.receive(frames.beacon(mutate=unknown), T0).accepted
    entry = station.neighbor(1001)
    assert entry.position[0] is None and entry.position[1] == 85_456_000 and entry.position[2] is None
    assert entry.velocity[2] is None and entry.heading is None


@pytest.mark.rule("DEG-006")
def test_several_causes_are_listed_most_severe_first_with_the_product_factor(station, frames):
    def many(b):
        b["navIntegrity"].update(spoofingSuspected=True, gnssStatus="fix2d")
        b["kinematics"]["horizontalAccuracy"] = 400

    v = station.receive(frames.beacon(mutate=many, at=T0), T0 + 260 * MS)
    assert v.degrade_causes == (
        Reason.DEGRADED_SPOOFING_SUSPECTED,
        Reason.DEGRADED_LOW_INTEGRITY,
        Reason.DEGRADED_PAST_DEADLINE,
        Reason.DEGRADED_LOW_ACCURACY,
    )
    assert v.reason is Reason.DEGRADED_SPOOFING_SUSPECTED and v.rule == "DEG-003"
    assert v.authority == "none" and v.authority_factor == 0.0


@pytest.mark.rule("DEG-006")
def test_accept_is_full_authority_and_reject_none(station, frames):
    v = station.receive(frames.beacon(), T0)
    assert (v.outcome, v.reason, v.authority, v.authority_factor) == (Outcome.ACCEPT, Reason.OK, "full", 1.0)
    r = station.receive(b"\x00", T0)
    assert (r.authority, r.authority_factor) == ("none", 0.0)


@pytest.mark.rule("DEG-007")
def test_a_frame_both_rejectable_and_degradable_is_rejected(station, frames):
    from tests.conftest import tamper_signature

    v = station.receive(tamper_signature(frames.beacon(mutate=nav(spoofingSuspected=True))), T0)
    assert v.outcome is Outcome.REJECT
    v = station.receive(frames.beacon(at=T0, mutate=nav(spoofingSuspected=True)), T0 + 1001 * MS)
    assert v.reason is Reason.GENERATION_TIME_TOO_FAR_IN_PAST
