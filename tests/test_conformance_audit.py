"""The audit family (conformance/cases/audit.py): each case pins an order of
checks the spec states (station.md RCV-001 steps 4 and 10, LIF-001, SEQ-003,
SEQ-004), so the reference passes it and an implementation that takes the
other order fails it, through the public runner."""

from __future__ import annotations

from typing import Any

import pytest

from conformance.adapter import LocalIut
from conformance.cases import catalog, configure_for, tx_checker
from conformance.faulty import _station_iut
from conformance.iut import ReferenceIut
from conformance.model import Verdict
from conformance.runner import run_cases, select_cases
from v2vproto.errors import RuleError
from v2vproto.reasons import Reason
from v2vproto.security.envelope import parse_envelope
from v2vproto.station import ReferenceStation
from v2vproto.station.checks import RECEIVE_CHECKS, Check, Frame, check_names, plan_transition, replace_check
from v2vproto.station.lifecycle import TxState
from v2vproto.station.sequence import SequenceTracker

AUDIT = [c for c in catalog() if c.family == "audit"]


def _moved(name: str, after: str) -> tuple[Check, ...]:
    """The receive checks with ``name`` moved to just after ``after``."""
    checks = [c for c in RECEIVE_CHECKS if c.name != name]
    moving = next(c for c in RECEIVE_CHECKS if c.name == name)
    checks.insert(check_names(checks).index(after) + 1, moving)
    return tuple(checks)


def _expired_first(st: ReferenceStation, f: Frame, now: int) -> None:
    # the other order: TRANSACTION_EXPIRED before NOT_A_PARTICIPANT
    if f.kind == "coordination":
        tx = st._tx.get((f.body["initiator"], f.body["transactionId"]))  # type: ignore[index]
        if tx is not None and tx.state is TxState.EXPIRED:
            raise RuleError(Reason.TRANSACTION_EXPIRED, "LIF-006", "expired")
        f.plan = plan = plan_transition(st, f.body, f.sender)  # type: ignore[arg-type]
        f.tx = plan[0]


def _terms_first(st: ReferenceStation, f: Frame, now: int) -> None:
    # the other order: the proposal's terms [LIF-010] before the table
    if f.kind == "coordination":
        body = f.body
        tx = st._tx.get((body["initiator"], body["transactionId"]))  # type: ignore[index]
        if tx is not None and (window := body["validity"]) and (window["notAfter"] + 1) * 1000 != tx.not_after:
            raise RuleError(Reason.INCONSISTENT_PAYLOAD, "LIF-010", "terms differ")
        f.plan = plan = plan_transition(st, body, f.sender)  # type: ignore[arg-type]
        f.tx = plan[0]


def _content_tag_first(st: ReferenceStation, f: Frame, now: int) -> None:
    # the other order: the content tags judged before the versions
    data = f.data
    if len(data) >= 6 and (data[1] != 0x81 or data[5] != 0x80):
        raise RuleError(Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-004", "content is not signedData / unsecuredData")
    f.sf = sf = parse_envelope(data, st._cert_memo)
    f.signer = sf.signer_digest


class _ForgetsWithNeighbor(ReferenceStation):
    """The other reading of SEQ-003: no neighbor entry, no beacon sequence memory."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        station = self

        class _Tracker(SequenceTracker):
            def beacon_is_newer(self, sender: int, seq: int, generation_time: int) -> bool:
                if sender not in station.neighbors():
                    return True
                return super().beacon_is_newer(sender, seq, generation_time)

        self._seq = _Tracker(self.config.us.sequence_memory, self.config.max_senders)


class _NeverForgets(ReferenceStation):
    """A sequence memory that is never forgotten [SEQ-004]."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)

        class _Tracker(SequenceTracker):
            def purge(self, now: int) -> None:
                return None

        self._seq = _Tracker(self.config.us.sequence_memory, self.config.max_senders)


OTHER_ORDER = {
    "SEC-003-z": _station_iut(ReferenceStation, "content-tag-first", replace_check(RECEIVE_CHECKS, "envelope", _content_tag_first)),
    "RLV-004-z": _station_iut(ReferenceStation, "rlv003-first", _moved("header-expiry-order", after="header-expiry")),
    "LIF-003-z": _station_iut(ReferenceStation, "expired-first", replace_check(RECEIVE_CHECKS, "lifecycle", _expired_first)),
    "LIF-010-z": _station_iut(ReferenceStation, "terms-first", replace_check(RECEIVE_CHECKS, "lifecycle", _terms_first)),
    "SEQ-004-z": _station_iut(_ForgetsWithNeighbor, "forgets-with-neighbor"),
    "SEQ-004-y": _station_iut(_NeverForgets, "never-forgets"),
    "RPL-002-z": _station_iut(ReferenceStation, "records-after-ssp", _moved("replay-record", after="ssp")),
}


def _run(cases: list[Any], factory: Any, strict: bool = True) -> dict[str, Any]:
    run = run_cases(cases, LocalIut(factory), configure=configure_for, tx_checker=tx_checker, strict=strict)
    return {r.case_id: r for r in run.results}


def test_every_audit_case_states_its_answers_and_has_an_other_order():
    assert sorted(c.id for c in AUDIT) == sorted(OTHER_ORDER)
    for case in AUDIT:
        assert all(s.expect for s in case.steps), case.id  # stated on the step, from the spec


@pytest.mark.rule("RCV-001", "LIF-001", "SEQ-003", "SEQ-004", "RPL-002")
def test_the_reference_passes_the_audit_cases():
    results = _run(AUDIT, ReferenceIut)
    assert {cid: r.verdict for cid, r in results.items()} == {c.id: Verdict.PASS for c in AUDIT}


@pytest.mark.rule("RCV-001", "RLV-004", "LIF-001", "LIF-003", "LIF-010", "SEQ-003", "SEQ-004", "RPL-002")
@pytest.mark.parametrize("cid", sorted(OTHER_ORDER))
def test_the_other_order_fails_its_case(cid: str):
    (case,) = select_cases(catalog(), [cid])
    result = _run([case], OTHER_ORDER[cid])[cid]
    assert result.verdict is Verdict.FAIL, (cid, result.verdict, result.message)


#: spec/traces.md TRC-042: the reason each fault family's frame gets, as the
#: spec's table writes it (None: the verdict class only, as TRC-032 says)
TRC_042 = {
    ("spoof", "forged"): "CRYPTO_VERIFICATION_FAILURE",
    ("spoof", "unknown-signer"): "CERTIFICATE_NOT_FOUND",
    ("spoof", "wrong-id"): "STATION_CERTIFICATE_MISMATCH",
    ("spoof", "no-ssp"): "FUNCTION_NOT_PERMITTED_BY_SSP",
    ("replay", "fresh"): "REPLAYED_SPDU",
    ("replay", "old"): "GENERATION_TIME_TOO_FAR_IN_PAST",
    ("replay", "refreshed"): "CRYPTO_VERIFICATION_FAILURE",
    ("duplicate", None): "REPLAYED_SPDU",
    ("tamper", "payload"): "CRYPTO_VERIFICATION_FAILURE",
    ("tamper", "signature"): "CRYPTO_VERIFICATION_FAILURE",
    ("stale", None): "GENERATION_TIME_TOO_FAR_IN_PAST",
    ("future", None): "GENERATION_TIME_TOO_FAR_IN_FUTURE",
}


@pytest.mark.rule("TRC-042")
def test_scenario_steps_state_the_reason_the_spec_table_gives():
    """The scenario cases' stated answers (conformance/cases/expected.py) give
    each faulty frame the reason of the TRC-042 table, not only its verdict
    class; a coordination replay or duplicate is any REJECT (the table's
    "coordination: REJECT")."""
    from conformance.cases.families import scenario_traces

    by_id = {c.id: c for c in catalog()}
    seen = set()
    for cid, _fault, _density, _n, frames, _env in scenario_traces():
        for (_t, _frame, label), step in zip(frames, by_id[cid].steps, strict=True):
            verdict, _, reason = step.expect.partition(" ")
            if label.kind in ("genuine", "reorder"):
                assert verdict in ("ACCEPT", "DEGRADE"), (cid, label, step.expect)
                continue
            key = (label.kind, label.variant)
            assert key in TRC_042, key
            seen.add(key)
            assert verdict == "REJECT", (cid, label, step.expect)
            if label.message == "coordination" and label.kind in ("replay", "duplicate"):
                continue
            assert reason.split()[0] == TRC_042[key], (cid, label, step.expect)
    assert {("spoof", "forged"), ("replay", "fresh"), ("duplicate", None)} <= seen


def _spec_degrade(kind: str, body: dict[str, Any], age_us: int) -> str:
    """The stated answer DEG-001..DEG-006 give an authentic, valid frame with
    the default thresholds (spec/station.md, "Configurable values"), written
    here from the spec, not from v2vproto/station/degrade.py."""
    causes = []  # (reason, cap), most severe first [DEG-006]
    if kind == "beacon":
        nav, kin, aw = body["navIntegrity"], body["kinematics"], body["awareness"]
        flags, _nbits = nav["integrityFlags"]
        if nav["spoofingSuspected"]:
            causes.append(("DEGRADED_SPOOFING_SUSPECTED", "none"))
        if (
            nav["gnssStatus"] in ("noFix", "fix2d")
            or nav["jammingDetected"]
            or (flags and flags[0] & 0x40)  # integrityAlert, bit 1
            or nav["horizontalProtectionLevel"] > 500
            or nav["verticalProtectionLevel"] > 750
        ):
            causes.append(("DEGRADED_LOW_INTEGRITY", "advisory"))
    if age_us > 250_000:
        causes.append(("DEGRADED_PAST_DEADLINE", "advisory"))
    if kind == "beacon":
        if kin["horizontalAccuracy"] > 300 or kin["verticalAccuracy"] > 450 or kin["speedAccuracy"] > 500:
            causes.append(("DEGRADED_LOW_ACCURACY", "limited"))
        if aw["ownTrackQuality"] < 50 or ("intent" in body and body["intent"]["confidence"] < 50):
            causes.append(("DEGRADED_LOW_CONFIDENCE", "limited"))
    if not causes:
        return "ACCEPT OK"
    order = ["none", "advisory", "limited", "full"]
    return f"DEGRADE {causes[0][0]} {min((c for _, c in causes), key=order.index)}"


@pytest.mark.rule("DEG-001", "DEG-002", "DEG-003", "DEG-004", "DEG-005", "DEG-006")
def test_every_stated_accept_or_degrade_is_what_the_degrade_rules_give():
    """Every received frame a case states ACCEPT OK or DEGRADE (default
    thresholds) gets the reason and authority the degrade rules give it,
    computed here from the frame's own fields and age."""
    import base64

    from v2vproto import codec

    checked = 0
    for case in catalog():
        if case.parameters or "parameters" in (case.environment or {}) or case.family == "wsmp":  # other thresholds; WSM packets
            continue
        clock = 0
        for step in case.steps:
            if "time" in step.fields:
                clock = max(clock, step.fields["time"])  # station time never runs backwards [RCV-010]
            if step.op != "rx" or not step.expect.startswith(("ACCEPT OK", "DEGRADE")):
                continue
            sf = parse_envelope(base64.b64decode(step.fields["frame"]))
            kind, body = codec.decode_pdu(sf.payload)
            if "hazardRelay" in body and body["hazardRelay"]:
                kind = "relay"  # the relay's own age only [HAZ-011]
            assert step.expect == _spec_degrade(kind, body, clock - sf.generation_time), (case.id, step.note)
            checked += 1
    assert checked > 1000  # 1,344 at the audit


#: reasons of the receive steps before relevance (RCV-001 steps 1 to 3)
_BEFORE_RELEVANCE = {"INVALID_INPUT", "UNSUPPORTED_PROTOCOL_VERSION", "UNSUPPORTED_CONTENT_TYPE", "UNAUTHORIZED_PSID", "INVALID_PAYLOAD", "INCONSISTENT_PAYLOAD"}


@pytest.mark.rule("RLV-001", "RLV-002", "RCV-001", "RCV-010")
def test_every_stated_answer_agrees_with_the_header_age():
    """A received frame generated beyond the future tolerance, or older than
    its class's maximum age (default values), is stated REJECT with that
    reason unless a check before relevance refused it; and a frame stated
    too far in the future or the past is so.  Ages are measured here from
    the envelope's generationTime and the station clock [RCV-010]."""
    import base64

    from v2vproto import codec

    max_age = {"beacon": 1_000_000, "coordination": 2_000_000}
    checked = 0
    for case in catalog():
        if case.parameters or "parameters" in (case.environment or {}) or case.family == "wsmp":
            continue
        clock = 0
        for step in case.steps:
            if "time" in step.fields:
                clock = max(clock, step.fields["time"])
            if step.op != "rx":
                continue
            try:
                sf = parse_envelope(base64.b64decode(step.fields["frame"]))
                kind, body = codec.decode_pdu(sf.payload)
            except Exception:  # an envelope or payload made not to parse: judged by other tests
                continue
            reason = step.expect.split()[1] if step.expect.startswith("REJECT") else None
            if reason in _BEFORE_RELEVANCE:
                continue
            age = clock - sf.generation_time
            future, past = age < -100_000, age > max_age[kind]
            if future:
                assert reason == "GENERATION_TIME_TOO_FAR_IN_FUTURE", (case.id, step.note, step.expect)
            elif past and not body.get("hazardRelay"):
                assert reason == "GENERATION_TIME_TOO_FAR_IN_PAST", (case.id, step.note, step.expect)
            if reason == "GENERATION_TIME_TOO_FAR_IN_FUTURE" and not body.get("hazardRelay"):  # a relay's origin may be, [HAZ-008]
                assert future, (case.id, step.note)
            if reason == "GENERATION_TIME_TOO_FAR_IN_PAST" and not body.get("hazardRelay"):
                assert past, (case.id, step.note)
            checked += 1
    assert checked > 1000
