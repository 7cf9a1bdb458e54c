"""Relayed hazards on the receive side (spec/hazards.md), through the
reference station's public API with the conformance suite's frame kit."""

from __future__ import annotations

from typing import Any

import pytest

from conformance.cases.env import MS, NO_FUNCTION_ID, OPERATOR, PEER, PEER2, S, T0, environment
from conformance.cases.families import flip
from conformance.iut import ReferenceIut
from v2vproto import codec
from v2vproto.reasons import Outcome, Reason
from v2vproto.station.hazard import HazardUpdated

ZONE = ("zone", 41)


def _zone(radius: int) -> tuple[str, dict[str, Any]]:
    return ("circle", {"center": {"latitude": 473_977_000, "longitude": 85_456_000}, "radiusM": radius, "floor": 0, "ceiling": 15_000})


def _params(function: str, radius: int) -> tuple[str, dict[str, Any]]:
    if function == "contingency":
        return ("contingency", {"kind": "propulsionFailure", "hazardZone": _zone(radius)})
    return ("hazardClear", {"hazardZone": _zone(radius)})


def origin(t: int, seq: int, *, sender: int = OPERATOR, function: str = "contingency", radius: int = 150, txid: int = 20, signer_id: int | None = None) -> bytes:
    env = environment()
    value = env.coordination_value("propose", sender, t, seq, txid=txid, function=function, participants=(sender,), resource=ZONE,
                                   parameters=_params(function, radius), validity_ms=30_000, not_before=t)
    return env.sign(value, sender if signer_id is None else signer_id, t)


def relay(of: bytes, by: int, t: int, seq: int, *, function: str = "contingency", radius: int = 150, originator: int = OPERATOR) -> bytes:
    env = environment()
    value = env.coordination_value("propose", by, t, seq, txid=300, function=function, participants=(by,), resource=ZONE,
                                   parameters=_params(function, radius), validity_ms=5_000, not_before=t)
    value[1]["hazardRelay"] = {"originator": originator, "originFrame": of}
    return env.sign(value, by, t)


def station() -> Any:
    """A reference station configured as the suite's IUT (1001)."""
    from conformance.cases import configure_for_receiver  # noqa: F401  (builds the environment)
    from conformance.cases.env import IUT_ID

    env = environment()
    iut = ReferenceIut()
    answer = iut.handle({"id": 1, "op": "configure", **env.configure({})})
    assert answer["ok"], answer
    st = iut.station
    assert st.station_id == IUT_ID
    return st


@pytest.mark.rule("HAZ-011", "HAZ-003", "HAZ-005")
def test_a_fresh_relay_of_an_authentic_origin_is_accepted_and_learnt() -> None:
    st = station()
    v = st.receive(relay(origin(T0, 1), PEER, T0 + 800 * MS, 1), T0 + 800 * MS)
    assert (v.outcome, v.reason, v.rule) == (Outcome.ACCEPT, Reason.OK, "HAZ-011")
    ev = [e for e in v.events if isinstance(e, HazardUpdated)]
    assert ev == [HazardUpdated(OPERATOR, 41, "active", T0, PEER)]
    assert st.hazards()[(OPERATOR, 41)].origin_time == T0
    assert st.verify_count == 2  # the relay's and its origin's signatures


@pytest.mark.rule("HAZ-009", "HAZ-012")
def test_a_relay_of_a_revision_heard_directly_is_a_duplicate() -> None:
    st = station()
    appear = origin(T0, 1)
    assert st.receive(appear, T0).outcome is Outcome.ACCEPT
    v = st.receive(relay(appear, PEER, T0 + 500 * MS, 1), T0 + 500 * MS)
    assert (v.reason, v.rule) == (Reason.REPLAYED_SPDU, "HAZ-009")


@pytest.mark.rule("HAZ-010", "RCV-008", "HAZ-001")
def test_a_late_relay_of_the_appearance_cannot_undo_the_clear() -> None:
    st = station()
    clear = origin(T0 + 4 * S, 3, function="hazardClear", txid=22)
    assert st.receive(clear, T0 + 4 * S).outcome is Outcome.ACCEPT
    before = st.hazards()
    v = st.receive(relay(origin(T0, 1), PEER, T0 + 4500 * MS, 1), T0 + 4500 * MS)
    assert (v.outcome, v.reason, v.rule) == (Outcome.REJECT, Reason.SEQUENCE_REGRESSION, "HAZ-010")
    assert st.hazards() == before and before[(OPERATOR, 41)].state == "cleared"
    assert st.verify_count == 2  # the clear and the relay itself: the origin is refused before its verify


@pytest.mark.rule("HAZ-005")
def test_a_forged_origin_is_refused_with_its_reason() -> None:
    st = station()
    appear = origin(T0, 1)
    v = st.receive(relay(flip(appear, len(appear) - 5), PEER, T0 + 800 * MS, 1), T0 + 800 * MS)
    assert (v.reason, v.rule) == (Reason.CRYPTO_VERIFICATION_FAILURE, "HAZ-005")
    v = st.receive(relay(origin(T0, 2, signer_id=PEER), PEER, T0 + 900 * MS, 2), T0 + 900 * MS)
    assert (v.reason, v.rule) == (Reason.STATION_CERTIFICATE_MISMATCH, "HAZ-005")
    assert st.hazards() == {}


@pytest.mark.rule("HAZ-006", "HAZ-004", "HAZ-002")
def test_permissions_of_originator_and_relayer() -> None:
    st = station()
    env = environment()
    st.receive(env.beacon(PEER2, T0 - 10 * MS, 1, signer="certificate"), T0 - 10 * MS)  # 1004 introduces its ticket
    v = st.receive(relay(origin(T0, 1, sender=PEER2), PEER, T0 + 800 * MS, 1, originator=PEER2), T0 + 800 * MS)
    assert (v.reason, v.rule) == (Reason.FUNCTION_NOT_PERMITTED_BY_SSP, "HAZ-006")
    v = st.receive(relay(origin(T0, 1), NO_FUNCTION_ID, T0 + 800 * MS, 1), T0 + 800 * MS)
    assert (v.reason, v.rule) == (Reason.FUNCTION_NOT_PERMITTED_BY_SSP, "HAZ-004")


@pytest.mark.rule("HAZ-007", "HAZ-008")
def test_misstated_and_stale_origins() -> None:
    st = station()
    v = st.receive(relay(origin(T0, 1), PEER, T0 + 800 * MS, 1, radius=900), T0 + 800 * MS)
    assert (v.reason, v.rule) == (Reason.INCONSISTENT_PAYLOAD, "HAZ-007")
    old = origin(T0 - 31 * S, 1)
    v = st.receive(relay(old, PEER, T0, 2), T0)
    assert v.outcome is Outcome.REJECT and v.rule == "HAZ-008"


@pytest.mark.rule("HAZ-003")
def test_the_extension_addition_leaves_root_encodings_unchanged() -> None:
    kind, body = environment().coordination_value("propose", OPERATOR, T0, 1, function="contingency", resource=ZONE, parameters=_params("contingency", 150))
    plain = codec.encode_pdu((kind, body))
    with_relay = codec.encode_pdu((kind, {**body, "hazardRelay": {"originator": OPERATOR, "originFrame": b"\x03"}}))
    assert plain[0] == with_relay[0] and len(with_relay) > len(plain)
    assert "hazardRelay" not in codec.decode_pdu(plain)[1]
    assert codec.decode_pdu(with_relay)[1]["hazardRelay"] == {"originator": OPERATOR, "originFrame": b"\x03"}


@pytest.mark.rule("HAZ-009", "HAZ-010", "HAZ-006")
def test_the_hazard_faulty_iuts_are_caught_through_the_runner() -> None:
    from conformance.adapter import LocalIut
    from conformance.cases import catalog, configure_for, tx_checker
    from conformance.faulty import FAULTS
    from conformance.model import Verdict
    from conformance.runner import run_cases, select_cases

    cases = select_cases(catalog(), ["HAZ-*", "CTX-*"])
    for name, expected in (("accepts-stale-relays", {"HAZ-009-a", "HAZ-010-b", "CTX-004-a"}), ("relay-origin-unchecked", {"HAZ-006-a"})):
        run = run_cases(cases, LocalIut(FAULTS[name].factory), configure=configure_for, tx_checker=tx_checker)
        failed = {r.case_id for r in run.results if r.verdict is Verdict.FAIL}
        assert expected <= failed, name
    run = run_cases(cases, LocalIut(ReferenceIut), configure=configure_for, tx_checker=tx_checker)
    assert all(r.verdict is Verdict.PASS for r in run.results)
