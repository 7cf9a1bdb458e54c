"""Lifecycle rules [LIF-001]..[LIF-012] and short-lived commitments [GEN-005]."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2vproto.reasons import Outcome, Reason
from v2vproto.station import (
    TERMINAL,
    TRANSITIONS,
    InteractionAborted,
    InteractionCleared,
    InteractionCommitted,
    InteractionExpired,
    InteractionProposed,
    LifecycleError,
    ResponderCommitted,
    Role,
    TxInput,
    TxState,
    transition,
)
from tests.conftest import MS, T0

KEY = (1001, 7)


def run(station, frames, steps, start=T0):
    """Feed (lifecycle, sender) steps 1 ms apart; returns the verdicts."""
    out = []
    for i, (lifecycle, sender, *extra) in enumerate(steps):
        at = start + i * MS
        kw = extra[0] if extra else {}
        kw.setdefault("initiator", 1001)
        out.append(station.receive(frames.coordination(lifecycle, sender=sender, at=at, **kw), at))
    return out


@pytest.mark.rule("LIF-001", "LIF-007")
@settings(max_examples=200, deadline=None)
@given(state=st.sampled_from(list(TxState)), inp=st.sampled_from(list(TxInput)), role=st.sampled_from(list(Role)))
def test_every_state_input_pair_moves_legally_or_is_refused(state, inp, role):
    key = (state, (inp, role))
    if key in TRANSITIONS:
        nxt = transition(state, inp, role)
        assert nxt in TxState and nxt is not TxState.NONE
        assert state not in TERMINAL
    else:
        with pytest.raises(LifecycleError) as info:
            transition(state, inp, role)
        assert info.value.reason in (
            Reason.INVALID_LIFECYCLE_TRANSITION,
            Reason.UNKNOWN_TRANSACTION,
            Reason.NOT_A_PARTICIPANT,
            Reason.TRANSACTION_ID_REUSED,
            Reason.TRANSACTION_EXPIRED,
        )
    if state in TERMINAL:  # terminal states absorb
        assert key not in TRANSITIONS


@pytest.mark.rule("LIF-001", "LIF-004")
def test_propose_commit_clear(station, frames):
    v = run(station, frames, [("propose", 1001), ("commit", 1002), ("clear", 1001, {"seq": None})])
    assert [x.outcome for x in v] == [Outcome.ACCEPT] * 3
    assert isinstance(v[0].events[-1], InteractionProposed)
    assert isinstance(v[1].events[-1], InteractionCommitted)
    assert isinstance(v[2].events[-1], InteractionCleared)
    assert station.transaction(KEY).state is TxState.CLEARED


@pytest.mark.rule("LIF-004")
def test_commitment_needs_every_responder(station, frames):
    parts = {"participants": (1001, 1002, 1003)}
    v = run(station, frames, [("propose", 1001, dict(parts)), ("commit", 1002, dict(parts)), ("commit", 1002, dict(parts)), ("commit", 1003, dict(parts))])
    assert isinstance(v[1].events[-1], ResponderCommitted) and station.transaction(KEY) is not None
    assert (v[2].reason, v[2].rule) == (Reason.INVALID_LIFECYCLE_TRANSITION, "LIF-001")  # second commit of 1002
    assert isinstance(v[3].events[-1], InteractionCommitted)


@pytest.mark.rule("LIF-004")
def test_the_initiator_does_not_commit(station, frames):
    v = run(station, frames, [("propose", 1001), ("commit", 1001)])
    assert v[1].reason is Reason.INVALID_LIFECYCLE_TRANSITION


@pytest.mark.rule("LIF-004")
@pytest.mark.parametrize("state_steps", [[("propose", 1001)], [("propose", 1001), ("commit", 1002)]])
@pytest.mark.parametrize("aborter", [1001, 1002])
def test_abort_from_proposed_or_committed(station, frames, state_steps, aborter):
    v = run(station, frames, state_steps + [("abort", aborter)])
    assert v[-1].outcome is Outcome.ACCEPT and isinstance(v[-1].events[-1], InteractionAborted)
    assert station.transaction(KEY).state is TxState.ABORTED


@pytest.mark.rule("LIF-004")
def test_clear_only_from_committed(station, frames):
    v = run(station, frames, [("propose", 1001), ("clear", 1001)])
    assert v[1].reason is Reason.INVALID_LIFECYCLE_TRANSITION


@pytest.mark.rule("LIF-002")
def test_a_message_for_an_unknown_transaction_is_rejected(station, frames):
    v = run(station, frames, [("commit", 1002)])
    assert (v[0].reason, v[0].rule) == (Reason.UNKNOWN_TRANSACTION, "LIF-002")


@pytest.mark.rule("LIF-003")
def test_only_participants_commit_abort_or_clear(station, frames):
    v = run(station, frames, [("propose", 1001)])
    outsider = station.receive(frames.coordination("abort", sender=1003, initiator=1001, participants=(1001, 1002, 1003), at=T0 + MS), T0 + MS)
    assert (outsider.reason, outsider.rule) == (Reason.NOT_A_PARTICIPANT, "LIF-003")
    assert station.transaction(KEY).state is TxState.PROPOSED and v[0].accepted


@pytest.mark.rule("LIF-005")
def test_an_unanswered_proposal_times_out(station, frames):
    run(station, frames, [("propose", 1001)])
    assert station.next_timer() == T0 + 1000 * MS
    assert station.handle_timer(T0 + 999 * MS) == []
    events = station.handle_timer(T0 + 1000 * MS)
    assert events == [InteractionExpired(KEY, "PROPOSED")]
    assert station.transaction(KEY).state is TxState.EXPIRED


@pytest.mark.rule("LIF-006", "GEN-005")
def test_a_commitment_expires_at_the_end_of_its_window(station, frames):
    window = {"window": (T0 // MS, T0 // MS + 3000)}
    run(station, frames, [("propose", 1001, dict(window)), ("commit", 1002, dict(window))])
    assert station.authoritative(KEY, T0 + 3000 * MS)
    assert station.next_timer() == T0 + 3001 * MS
    assert not station.authoritative(KEY, T0 + 3001 * MS)  # even before the timer ran
    assert station.handle_timer(T0 + 3001 * MS) == [InteractionExpired(KEY, "COMMITTED")]
    late = station.receive(frames.coordination("clear", sender=1001, at=T0 + 2500 * MS, **window), T0 + 3001 * MS)
    assert late.outcome is Outcome.REJECT


@pytest.mark.rule("LIF-006", "GEN-005")
def test_a_message_for_an_expired_transaction_is_rejected(station, frames):
    run(station, frames, [("propose", 1001)])
    station.handle_timer(T0 + 1000 * MS)
    v = station.receive(frames.coordination("commit", sender=1002, at=T0 + 1000 * MS), T0 + 1000 * MS)
    assert (v.reason, v.rule) == (Reason.TRANSACTION_EXPIRED, "LIF-006")
    assert not station.authoritative(KEY, T0 + 1000 * MS)


@pytest.mark.rule("GEN-005")
def test_a_lost_commit_is_no_agreement(station, frames):
    run(station, frames, [("propose", 1001)])
    assert not station.authoritative(KEY, T0 + 10 * MS)


@pytest.mark.rule("LIF-007")
def test_terminal_states_absorb(station, frames):
    run(station, frames, [("propose", 1001), ("abort", 1001)])
    before = station.transaction(KEY)
    for lifecycle, sender in [("commit", 1002), ("abort", 1002), ("clear", 1001)]:
        v = station.receive(frames.coordination(lifecycle, sender=sender, at=T0 + 5 * MS), T0 + 5 * MS)
        assert (v.reason, v.rule) == (Reason.INVALID_LIFECYCLE_TRANSITION, "LIF-007")
    assert station.transaction(KEY) == before


@pytest.mark.rule("LIF-008")
def test_a_transaction_id_is_never_reused(station, frames):
    run(station, frames, [("propose", 1001), ("abort", 1001)])
    v = station.receive(frames.coordination("propose", at=T0 + 5 * MS), T0 + 5 * MS)
    assert (v.reason, v.rule) == (Reason.TRANSACTION_ID_REUSED, "LIF-008")


@pytest.mark.rule("LIF-009")
def test_concurrent_transactions_are_independent(station, frames):
    run(station, frames, [("propose", 1001, {"txid": 1}), ("propose", 1001, {"txid": 2}), ("propose", 1003, {"txid": 1, "initiator": 1003, "participants": (1003, 1002)})])
    run(station, frames, [("abort", 1002, {"txid": 1})], start=T0 + 10 * MS)
    states = {k: t.state for k, t in station.transactions().items()}
    assert states == {(1001, 1): TxState.ABORTED, (1001, 2): TxState.PROPOSED, (1003, 1): TxState.PROPOSED}


@pytest.mark.rule("LIF-010")
def test_later_messages_must_carry_the_proposal_terms(station, frames):
    run(station, frames, [("propose", 1001)])
    v = station.receive(frames.coordination("commit", sender=1002, function="admission", at=T0 + MS, mutate=lambda b: b.pop("parameters")), T0 + MS)
    assert (v.reason, v.rule) == (Reason.INCONSISTENT_PAYLOAD, "LIF-010")
    v = station.receive(frames.coordination("commit", sender=1002, window=(T0 // MS, T0 // MS + 4000), at=T0 + 2 * MS), T0 + 2 * MS)
    assert v.rule == "LIF-010" and station.transaction(KEY).state is TxState.PROPOSED


@pytest.mark.rule("LIF-011")
def test_a_validity_window_longer_than_the_bound_is_rejected(station, frames):
    v = station.receive(frames.coordination("propose", window=(T0 // MS, T0 // MS + 30_001)), T0)
    assert (v.reason, v.rule) == (Reason.COMMITMENT_VALIDITY_TOO_LONG, "LIF-011")


@pytest.mark.rule("LIF-012")
def test_the_transaction_table_is_bounded(make_station, frames):
    station = make_station(max_transactions=2)
    run(station, frames, [("propose", 1001, {"txid": 1}), ("propose", 1001, {"txid": 2}), ("propose", 1001, {"txid": 3})])
    assert len(station.transactions()) == 2
    v = station.receive(frames.coordination("propose", txid=4, at=T0 + 5 * MS), T0 + 5 * MS)
    assert (v.reason, v.rule) == (Reason.TRANSACTION_TABLE_FULL, "LIF-012")
    run(station, frames, [("abort", 1001, {"txid": 1})], start=T0 + 6 * MS)
    assert station.receive(frames.coordination("propose", txid=5, at=T0 + 7 * MS), T0 + 7 * MS).accepted
    assert set(station.transactions()) == {(1001, 2), (1001, 5)}


@pytest.mark.rule("LIF-005", "RLV-002")
def test_a_proposal_older_than_its_timeout_is_kept_and_expires_at_the_next_timer(station, frames):
    # The coordination maximum age (2 s) is longer than the proposal timeout (1 s), so
    # that an ABORT or CLEAR of a long commitment still gets through; a PROPOSE aged
    # between the two passes relevance, is recorded (its key is known [LIF-008]) and
    # expires at the next timer, so a late COMMIT is TRANSACTION_EXPIRED.
    at = T0 + 1500 * MS
    v = station.receive(frames.coordination("propose", sender=1001, at=T0), at)
    assert v.accepted and isinstance(v.events[-1], InteractionProposed)
    assert station.next_timer() == T0 + 1000 * MS  # already due
    assert station.handle_timer(at) == [InteractionExpired(KEY, "PROPOSED")]
    late = station.receive(frames.coordination("commit", sender=1002, at=T0 + MS), at + MS)
    assert (late.reason, late.rule) == (Reason.TRANSACTION_EXPIRED, "LIF-006")
