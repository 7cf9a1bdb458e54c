"""One rule-error type, ``RuleError(reason, rule, detail)``, for envelope,
certificate, trust, PKI, payload-peek, lifecycle and send-side refusals; and
the receive pipeline as a table of named checks [RCV-001], [RCV-002]."""

from __future__ import annotations

import pickle

import pytest

from v2vproto.errors import RuleError
from v2vproto.reasons import Outcome, Reason
from v2vproto.security import CertificateError, EnvelopeError, PkiError, SecurityError, parse_envelope
from v2vproto.security.certificates import Certificate
from v2vproto.station import LifecycleError, LocalProtocolError, PeekError, ReferenceStation, StationConfig, peek_payload
from v2vproto.station.checks import RECEIVE_CHECKS, SCOPES, check_names, replace_check, select_checks
from v2vproto.station.lifecycle import Role, TxInput, TxState, transition

from .conftest import T0

SUBCLASSES = [SecurityError, EnvelopeError, CertificateError, PkiError, LocalProtocolError, LifecycleError, PeekError]


@pytest.mark.rule("RCV-002")
@pytest.mark.parametrize("cls", SUBCLASSES, ids=lambda c: c.__name__)
def test_every_rule_error_is_built_reason_rule_detail(cls):
    exc = cls(Reason.INVALID_INPUT, "SEC-002", "frame too short")
    assert isinstance(exc, RuleError)
    assert (exc.reason, exc.rule, exc.detail) == (Reason.INVALID_INPUT, "SEC-002", "frame too short")
    assert str(exc) == "INVALID_INPUT: frame too short [SEC-002]"
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is cls and (back.reason, back.rule, back.detail) == (exc.reason, exc.rule, exc.detail)
    with pytest.raises(TypeError, match="not a rule ID"):  # the old (reason, detail, rule) order
        cls(Reason.INVALID_INPUT, "frame too short", "SEC-002")


@pytest.mark.rule("SEC-002", "PKI-001", "RCV-005", "LIF-002")
def test_the_layers_raise_rule_errors():
    with pytest.raises(RuleError) as e:
        parse_envelope(b"\x03\x81")
    assert (e.value.reason, e.value.rule) == (Reason.INVALID_INPUT, "SEC-002")
    with pytest.raises(RuleError) as e:
        Certificate.from_bytes(b"\x80\x00")
    assert (e.value.reason, e.value.rule) == (Reason.INVALID_CERTIFICATE, "PKI-001")
    with pytest.raises(RuleError) as e:
        peek_payload(b"")
    assert e.value.rule == "ENC-002"
    with pytest.raises(RuleError) as e:
        transition(TxState.NONE, TxInput.COMMIT, Role.RESPONDER)
    assert (e.value.reason, e.value.rule) == (Reason.UNKNOWN_TRANSACTION, "LIF-002")


@pytest.mark.rule("RCV-001")
def test_the_table_holds_every_step_in_order_each_named_with_its_rule():
    from v2vproto.spec_rules import load_rules

    rules = load_rules()
    names = check_names()
    assert len(set(names)) == len(names)
    assert [c.step for c in RECEIVE_CHECKS] == sorted(c.step for c in RECEIVE_CHECKS)
    assert {c.step for c in RECEIVE_CHECKS} == set(range(1, 15))
    assert all(c.rule in rules and c.scope in SCOPES for c in RECEIVE_CHECKS)
    # cheap checks first [RCV-006]: nothing before the signature decodes or verifies
    assert names.index("replay") < names.index("signer") < names.index("signature") < names.index("decode")
    assert names[-1] == "commit"
    assert [c.name for c in select_checks(RECEIVE_CHECKS, ["envelope", "trust"])] == [
        "envelope", "psid", "generation-time", "header-expiry-order", "signer", "chain", "validity", "psid-permission", "signature",
    ]  # fmt: skip
    with pytest.raises(ValueError):
        select_checks(RECEIVE_CHECKS, ["nowhere"])


@pytest.mark.rule("RCV-001", "TRU-006")
def test_a_replaced_check_runs_in_its_place(trust_store, frames):
    with pytest.raises(KeyError, match="no receive check named"):
        replace_check(RECEIVE_CHECKS, "no-such-check", lambda st, f, now: None)
    lax = ReferenceStation(StationConfig(), trust_store, checks=replace_check(RECEIVE_CHECKS, "binding", lambda st, f, now: None))
    strict = ReferenceStation(StationConfig(), trust_store)
    spoof = frames.beacon(1002, credential=frames.credential(1001))
    assert strict.receive(spoof, T0).reason is Reason.STATION_CERTIFICATE_MISMATCH
    assert lax.receive(spoof, T0).outcome is Outcome.ACCEPT
    assert [c.run for c in lax.checks if c.name != "binding"] == [c.run for c in RECEIVE_CHECKS if c.name != "binding"]


@pytest.mark.rule("RCV-002")
def test_a_table_without_its_commit_check_still_gives_a_verdict(trust_store, frames):
    st = ReferenceStation(StationConfig(), trust_store, checks=[c for c in RECEIVE_CHECKS if c.name != "commit"])
    v = st.receive(frames.beacon(), T0)
    assert (v.outcome, v.rule) == (Outcome.REJECT, "RCV-002")
