"""The catalog: stable IDs that follow the spec, every rule named exists,
and the oracle's answers make sense family by family (hand-checked here, so
that a broken oracle cannot silently define a broken suite)."""

from __future__ import annotations

import re
from collections import Counter

import pytest

from conformance.cases import FAMILIES, catalog, coverage
from conformance.cases.families import scenario_traces
from v2vproto.spec_rules import load_rules

CASES = {c.id: c for c in catalog()}


def rx_answers(case_id: str, role: str = "test") -> list[dict]:
    return [s.expected for s in CASES[case_id].steps if s.op == "rx" and s.role == role]


@pytest.mark.rule("IUT-021")
def test_ids_follow_the_spec_and_name_their_first_rule():
    rules = load_rules()
    assert len(CASES) == len(catalog()) >= 120
    for case in CASES.values():
        m = re.fullmatch(r"([A-Z]{2,4}-\d{3})-([a-z]+)", case.id)
        assert m, case.id
        assert m.group(1) == case.rules[0], f"{case.id} does not name its first rule {case.rules[0]}"
        for rid in case.rules:
            assert rid in rules, f"{case.id} names {rid}, which is not in spec/"
        assert case.description and case.steps and case.family in FAMILIES
        assert all(s.expected is not None for s in case.steps)


def test_families_are_all_populated():
    counts = Counter(c.family for c in CASES.values())
    assert set(counts) == set(FAMILIES)
    assert all(n >= 4 for n in counts.values()), counts


def test_the_catalog_is_deterministic():
    from conformance.cases import oracle_answers

    for cid in ("SEC-030-a", "LIF-006-a", "TRC-042-g"):
        case = CASES[cid]
        assert oracle_answers(case) == case.steps


@pytest.mark.rule("TRU-005", "SEC-011", "RCV-008")
def test_tampered_frames_are_rejected_and_leave_no_belief():
    for cid in ("TRU-005-a", "TRU-005-b", "TRU-005-c", "TRU-005-d", "TRU-005-e", "DEG-007-a"):
        (answer,) = rx_answers(cid)
        assert (answer["verdict"], answer["reason"]) == ("REJECT", "CRYPTO_VERIFICATION_FAILURE"), cid
        belief = [s.expected for s in CASES[cid].steps if s.op == "query"]
        assert all(not (b.get("neighbors") or b.get("transactions")) for b in belief), cid
    (answer,) = rx_answers("SEC-030-a")
    assert answer["verdict"] == "ACCEPT" and answer["reason"] == "OK"


@pytest.mark.rule("RPL-001", "RPL-002")
def test_replays_are_rejected_after_an_accepted_original():
    for cid in ("RPL-001-a", "RPL-001-b", "RPL-001-c", "RPL-001-d", "RPL-001-e", "RPL-002-b"):
        assert all(a["verdict"] == "ACCEPT" for a in rx_answers(cid, "preamble")), cid
        assert rx_answers(cid)[-1]["reason"] == "REPLAYED_SPDU", cid
    assert rx_answers("RPL-002-a") == [{**rx_answers("RPL-002-a")[0], "verdict": "ACCEPT", "reason": "OK"}]


@pytest.mark.rule("SEQ-001", "SEQ-003")
def test_wrap_around_and_reorder():
    assert [a["reason"] for a in rx_answers("SEQ-001-a")] == ["OK"]
    assert [a["reason"] for a in rx_answers("SEQ-001-b")] == ["OK", "OK"]
    assert [a["reason"] for a in rx_answers("SEQ-001-c")] == ["OUT_OF_ORDER_BEACON"]
    assert [a["reason"] for a in rx_answers("SEQ-003-a")] == ["OUT_OF_ORDER_BEACON"]
    (q,) = [s.expected for s in CASES["SEQ-003-a"].steps if s.op == "query"]
    assert [n["sequence"] for n in q["neighbors"]] == [2]


@pytest.mark.rule("RLV-001", "RLV-002", "DEG-001", "DEG-003", "DEG-006")
def test_freshness_and_degrade_answers():
    assert rx_answers("RLV-001-a")[0]["verdict"] == "ACCEPT"
    for cid in ("RLV-001-b", "RLV-001-c"):
        assert rx_answers(cid)[0]["reason"] == "GENERATION_TIME_TOO_FAR_IN_FUTURE"
    assert rx_answers("RLV-002-b")[0]["reason"] == "GENERATION_TIME_TOO_FAR_IN_PAST"
    late = rx_answers("DEG-001-a")[0]
    assert (late["verdict"], late["reason"]) == ("DEGRADE", "DEGRADED_PAST_DEADLINE")
    spoof = rx_answers("DEG-003-a")[0]
    assert (spoof["verdict"], spoof["authority"]) == ("DEGRADE", "none")
    assert rx_answers("DEG-006-a")[0]["reason"] == "DEGRADED_SPOOFING_SUSPECTED"


@pytest.mark.rule("LIF-003", "LIF-006", "GEN-005")
def test_lifecycle_answers():
    assert rx_answers("LIF-003-a")[0]["reason"] == "NOT_A_PARTICIPANT"
    ticks = [s.expected["expired"] for s in CASES["LIF-006-a"].steps if s.op == "tick"]
    assert ticks[0] == [] and [e["kind"] for e in ticks[1]] == ["transaction"]
    states = [s.expected["transactions"][0]["state"] for s in CASES["LIF-006-a"].steps if s.op == "query"]
    assert states == ["committed", "expired"]


@pytest.mark.rule("TX-001", "TX-004", "TX-007")
def test_refused_transmits_are_expected_refusals():
    for cid in ("TX-001-a", "TX-004-b", "TX-007-b", "TX-007-c"):
        last = CASES[cid].steps[-1].expected
        assert last["ok"] is False and last["error"]["code"] == "BAD_REQUEST", cid


@pytest.mark.rule("TRC-042", "GEN-002")
def test_scenario_oracle_agrees_with_the_trace_labels():
    """The scenario cases' expected verdicts are the outcome classes the
    traces' ground-truth labels allow (spec/traces.md TRC-030..TRC-042)."""
    kinds: Counter[str] = Counter()
    for cid, fault, _density, _n, frames, _env in scenario_traces():
        steps = CASES[cid].steps
        assert len(steps) == len(frames)
        for (_t, _frame, label), step in zip(frames, steps):
            kinds[label.kind] += 1
            assert step.expected["verdict"] in label.outcomes, (cid, label, step.expected)
    assert {"genuine", "spoof", "replay", "reorder"} <= set(kinds)


def test_coverage_lists_uncovered_rules_and_no_unknown_ones():
    cov = coverage()
    assert cov["unknown"] == []
    assert "ABL-001" in cov["uncovered"]  # the authentication-disabled baseline has no case
    station = [r for r in cov["uncovered"] if r.split("-")[0] in ("RCV", "RLV", "SEQ", "LIF", "DEG", "BEL", "TX") and cov["rules"][r]["binds"] == "implementation"]
    assert station == [], f"receive/transmit rules without a case: {station}"
    assert cov["rules"]["RPL-001"]["cases"][:1] == ["RPL-001-a"]


@pytest.mark.rule("TRU-004", "SEC-032", "SEC-030", "PKI-012", "PKI-022")
def test_psid_permission_and_ssp_format_cases_are_reached_past_the_chain():
    """The tickets of TRU-004 / SEC-032 / PKI-012 are within their CA's
    permissions (the wide PKI's), so the oracle refuses them for the PSID or
    the SSP, not the chain; under the default CA the same tickets are refused
    by the chain (why the wide PKI exists)."""
    from conformance.cases.env import LONG_SSP_ID, MULTI_PSID_ID, NO_PSID_ID, OTHER_PSIDS_ID, T0, V2_SSP_ID, environment
    from v2vproto.reasons import Reason
    from v2vproto.security import TrustStore
    from v2vproto.security.pki import issue_ticket
    from v2vproto.security.time import time64_to_time32

    env = environment()
    at = time64_to_time32(T0)  # validate_chain takes a Time32 [TIM-004]
    store = TrustStore()
    for pki in (env.main, env.wide):
        store.add_anchor(pki.root.certificate)
        store.add_certificate(pki.aa.certificate)
    for sid in (NO_PSID_ID, OTHER_PSIDS_ID, MULTI_PSID_ID, V2_SSP_ID, LONG_SSP_ID):
        cert = env.credentials[sid].certificate
        assert store.validate_chain(cert, at).ok, sid
        narrow = issue_ticket(env.main, sid, cert.psid_ssps).certificate
        assert store.validate_chain(narrow, at).reason is Reason.INCONSISTENT_CHAIN_PERMISSIONS, sid
    assert env.main.psid not in env.credentials[NO_PSID_ID].certificate.psid_ssps
    assert env.main.psid not in env.credentials[OTHER_PSIDS_ID].certificate.psid_ssps

    for cid in ("TRU-004-a", "SEC-032-a", "SEC-030-c"):
        (answer,) = rx_answers(cid)
        assert (answer["verdict"], answer["reason"]) == ("REJECT", "UNAUTHORIZED_PSID"), cid
        assert all(not s.expected.get("neighbors") for s in CASES[cid].steps if s.op == "query"), cid
    (answer,) = rx_answers("TRU-004-b")
    assert (answer["verdict"], answer["reason"]) == ("ACCEPT", "OK")
    for cid in ("PKI-012-a", "PKI-012-b"):
        beacon, propose = rx_answers(cid)
        assert beacon["verdict"] == "ACCEPT", cid  # the chain validates; beacons need no SSP bit
        assert (propose["verdict"], propose["reason"]) == ("REJECT", "FUNCTION_NOT_PERMITTED_BY_SSP"), cid
        (q,) = [s.expected for s in CASES[cid].steps if s.op == "query"]
        assert q["transactions"] == [], cid
    uncovered = coverage()["uncovered"]
    assert not {"TRU-004", "SEC-032", "PKI-012"} & set(uncovered)


@pytest.mark.rule("ENC-007", "ENC-004", "PKI-025")
def test_undecodable_payloads_and_an_overlong_chain_are_rejected():
    """The payloads of ENC-007-a/-b and ENC-004-a are authentic frames whose
    only fault is their UPER; PKI-025-a's chain is valid but for its length.
    Their answers are the oracle's; here they are checked by hand."""
    import copy

    from conformance.cases.env import DEEP_CHAIN_ID, OPERATOR, T0, environment
    from conformance.cases.families import LATER_OPERATING_STATE, UNKNOWN_MESSAGE_ALTERNATIVE, WIDE_WAYPOINTS, _edited_module, _uper_pdu
    from v2vproto import codec
    from v2vproto.codec import DecodeError
    from v2vproto.reasons import Reason
    from v2vproto.security import TrustStore
    from v2vproto.security.time import time64_to_time32

    for cid in ("ENC-007-a", "ENC-007-b", "ENC-004-a"):
        (answer,) = rx_answers(cid)
        assert (answer["verdict"], answer["reason"]) == ("REJECT", "INVALID_PAYLOAD"), cid
        assert all(not s.expected.get("neighbors") for s in CASES[cid].steps if s.op == "query"), cid
    assert rx_answers("ENC-007-a", "check")[0]["verdict"] == "ACCEPT"  # the receiver goes on

    # the crafted encodings are what they say: the edited modules encode a
    # valid beacon byte for byte as the real one does, and the real codec
    # refuses the crafted payloads
    env = environment()
    value = env.beacon_value(OPERATOR, T0, 1)
    for edit in (WIDE_WAYPOINTS, LATER_OPERATING_STATE):
        assert _uper_pdu(_edited_module(*edit), value) == codec.encode_pdu(value)
    kind, body = copy.deepcopy(value)
    body["intent"]["waypoints"] = body["intent"]["waypoints"] * 4  # 8 waypoints: the bound
    assert _uper_pdu(_edited_module(*WIDE_WAYPOINTS), (kind, body)) == codec.encode_pdu((kind, body))
    for payload in (UNKNOWN_MESSAGE_ALTERNATIVE,):
        with pytest.raises(DecodeError):
            codec.decode_pdu(payload)

    (answer,) = rx_answers("PKI-025-a")
    assert (answer["verdict"], answer["reason"]) == ("REJECT", "CHAIN_WAS_TOO_LONG")
    ticket = env.credentials[DEEP_CHAIN_ID].certificate
    at = time64_to_time32(T0)
    for length, reason in ((3, Reason.CHAIN_WAS_TOO_LONG), (4, Reason.OK)):
        store = TrustStore(max_chain_length=length)
        store.add_anchor(env.deep_root.certificate)
        for ca in env.deep_cas:
            store.add_certificate(ca.certificate)
        result = store.validate_chain(ticket, at)
        assert result.reason is reason, length  # only the length is wrong with it
    assert not {"ENC-007", "ENC-004", "PKI-025"} & set(coverage()["uncovered"])
