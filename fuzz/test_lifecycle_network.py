"""The coordination lifecycle over a hostile network: a
``RuleBasedStateMachine`` runs a receiving reference station beside a small
model of spec/station.md and compares them after every step.

This is the stronger sibling of ``tests/test_station_stateful.py`` (which
delivers every frame at once, in order): here several senders (1001..1004)
PROPOSE, COMMIT, ABORT and CLEAR; every frame they generate is delivered at
once, **dropped** (never heard; the sender's sequence counter still moves on)
or **held** and delivered later (reordered, late: past the tactical deadline
it is DEGRADEd, past the maximum age it is stale); delivered frames are
**replayed**, signatures are **forged**, some steps state terms that differ
from the proposal's, some come from outsiders; time **advances** with or
without running the timers, and some frames arrive with a receive time
*earlier* than the station's clock (which never runs backwards [RCV-010]).

The model, written from the spec rather than from the station's code:

* per transaction (initiator, transactionId): its state (PROPOSED,
  COMMITTED, ABORTED, CLEARED, EXPIRED), participants, committed responders,
  validity window, whether any accepted frame of it was degraded, and its
  deadline (PROPOSED: min(generation + proposal timeout, end of window)
  [LIF-005]; COMMITTED: the end of the window [LIF-006]);
* per sender the last accepted coordination sequence number [SEQ-002];
* the keys of frames known authentic and their sender's, whatever their
  verdict (replays [RPL-001], [RPL-002]).

A frame's expected verdict follows the pipeline order of [RCV-001]: timers
due at the receive time fire first; then maximum age [RLV-002], replay,
signature [TRU-005], sender among participants [MSG-030], payload validity
[RLV-004], [RLV-005], sequence, the lifecycle table [LIF-001]..[LIF-010];
an accepted frame older than the tactical deadline is DEGRADE [DEG-001].
Outcome *and* reason are compared, and the verdict's events (expirations
first, then the lifecycle event).

Invariants: the transaction tables agree (state, committed set, degraded
flag, no extra entries); a terminal transaction never changes [LIF-007];
``next_timer`` is the model's earliest live deadline; a transaction is
authoritative exactly while COMMITTED inside its window [GEN-005]; memory is
bounded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pytest
from hypothesis import strategies as st
from hypothesis.stateful import Bundle, RuleBasedStateMachine, initialize, invariant, precondition, rule

from fuzz.profiles import fuzz_settings, hard_timeout
from fuzz.station_env import MS, SENDERS, T0, factory, make_station
from fuzz.test_station_verdicts import check_verdict
from tests.conftest import tamper_signature
from v2vproto.reasons import Outcome, Reason
from v2vproto.station import (
    InteractionAborted,
    InteractionCleared,
    InteractionCommitted,
    InteractionExpired,
    InteractionProposed,
    ResponderCommitted,
    StationConfig,
)

CFG = StationConfig()
MAX_AGE = CFG.max_age_coordination_ms * MS
DEADLINE = CFG.tactical_deadline_ms * MS
PROPOSAL_TIMEOUT = CFG.proposal_timeout_ms * MS
#: Keep a run inside the transaction retention, so no entry is purged [LIF-008].
MAX_ELAPSED = CFG.transaction_retention_ms * MS - 10_000 * MS
TERMINAL = ("ABORTED", "CLEARED", "EXPIRED")


@dataclass
class Sent:
    """A frame a sender put on air, and what the model needs to judge it."""

    frame: bytes
    sender: int
    lifecycle: str
    key: tuple[int, int]
    parts: tuple[int, ...]
    window: tuple[int, int]  # notBefore, notAfter (ms)
    gen: int  # µs
    seq: int
    forged: bool = False


@dataclass
class Tx:
    state: str
    parts: tuple[int, ...]
    window: tuple[int, int]
    deadline: int
    committed: set[int] = field(default_factory=set)
    degraded: bool = False

    @property
    def not_after(self) -> int:
        return (self.window[1] + 1) * MS


class LifecycleOverANetwork(RuleBasedStateMachine):
    held = Bundle("held")

    @initialize(starts=st.lists(st.sampled_from([0, 65533]), min_size=len(SENDERS), max_size=len(SENDERS)))
    def setup(self, starts: list[int]) -> None:
        self.station = make_station()
        self.frames = factory()
        self.now = T0  # the world's time; frames are generated at it
        self.clock = 0  # the largest time the station was given
        # each sender's coordination counter; some start just before the wrap [SEQ-001]
        self.seq = dict(zip(SENDERS, starts))
        self.proposals: dict[tuple[int, int], Sent] = {}  # what senders proposed (heard or not)
        self.tx: dict[tuple[int, int], Tx] = {}  # the model of the station's table
        self.last_seq: dict[int, int] = {}
        self.recorded: set[tuple[int, int, int]] = set()  # replay keys [RPL-002]
        self.delivered: list[Sent] = []
        self.terminal_seen: dict[tuple[int, int], Any] = {}

    # -- the model ---------------------------------------------------------------

    def _fire(self, now: int) -> list[tuple[int, int]]:
        """The model's timers due at ``now``, earliest deadline first."""
        due = sorted((t.deadline, k) for k, t in self.tx.items() if t.state not in TERMINAL and t.deadline <= now)
        for _, key in due:
            self.tx[key].state = "EXPIRED"
        return [k for _, k in due]

    def _expect(self, s: Sent, now: int) -> tuple[Reason, Any]:
        """The reason the station must give ``s`` at ``now`` and the apply
        function for an accepted frame (None for a rejection).  Sets
        ``self.bound`` when the frame gets as far as being known authentic
        and its sender's, which records its replay key [RPL-002]."""
        self.bound = False
        age = now - s.gen
        if -age > CFG.future_tolerance_ms * MS:
            return Reason.GENERATION_TIME_TOO_FAR_IN_FUTURE, None
        if age > MAX_AGE:
            return Reason.GENERATION_TIME_TOO_FAR_IN_PAST, None
        if (s.sender, s.gen, s.seq) in self.recorded:
            return Reason.REPLAYED_SPDU, None
        if s.forged:
            return Reason.CRYPTO_VERIFICATION_FAILURE, None
        if s.sender not in s.parts:
            return Reason.INCONSISTENT_PAYLOAD, None  # MSG-030
        if s.window[1] <= s.gen // MS:
            return Reason.EXPIRY_TIME_BEFORE_GENERATION_TIME, None
        if now // MS > s.window[1]:
            return Reason.EXPIRY_TIME_IN_PAST, None
        self.bound = True
        last = self.last_seq.get(s.sender)
        if last is not None and not 0 < (s.seq - last) % 65536 < 32768:  # SEQ-001
            return Reason.SEQUENCE_REGRESSION, None
        tx = self.tx.get(s.key)
        initiator = s.key[0]
        if s.lifecycle == "propose":
            if tx is not None:
                return Reason.TRANSACTION_ID_REUSED, None

            def propose() -> None:
                deadline = min(s.gen + PROPOSAL_TIMEOUT, (s.window[1] + 1) * MS)
                self.tx[s.key] = Tx("PROPOSED", s.parts, s.window, deadline, degraded=age > DEADLINE)
                self.proposals[s.key] = s  # the terms later steps restate

            return Reason.OK, propose
        if tx is None:
            return Reason.UNKNOWN_TRANSACTION, None
        if s.sender not in tx.parts:
            return Reason.NOT_A_PARTICIPANT, None
        if tx.state == "EXPIRED":
            return Reason.TRANSACTION_EXPIRED, None
        if tx.state in TERMINAL:
            return Reason.INVALID_LIFECYCLE_TRANSITION, None
        responders = set(tx.parts) - {initiator}
        if s.lifecycle == "commit":
            allowed = tx.state == "PROPOSED" and s.sender in responders and s.sender not in tx.committed
        elif s.lifecycle == "abort":
            allowed = True  # any participant, PROPOSED or COMMITTED
        else:
            allowed = tx.state == "COMMITTED"
        if not allowed:
            return Reason.INVALID_LIFECYCLE_TRANSITION, None
        if s.parts != tx.parts or s.window != tx.window:
            return Reason.INCONSISTENT_PAYLOAD, None  # LIF-010

        def step() -> None:
            tx.degraded = tx.degraded or age > DEADLINE
            if s.lifecycle == "commit":
                tx.committed.add(s.sender)
                if tx.committed >= responders:
                    tx.state = "COMMITTED"
                    tx.deadline = tx.not_after
            else:
                tx.state = "ABORTED" if s.lifecycle == "abort" else "CLEARED"

        return Reason.OK, step

    # -- sending and delivering ------------------------------------------------------

    def _make(self, lifecycle: str, sender: int, key: tuple[int, int], parts: tuple[int, ...], window: tuple[int, int]) -> Sent:
        seq = self.seq[sender]
        self.seq[sender] = (seq + 1) % 65536
        frame = self.frames.coordination(
            lifecycle, sender=sender, initiator=key[0], txid=key[1], participants=parts, at=self.now, window=window, seq=seq
        )
        return Sent(frame, sender, lifecycle, key, parts, window, self.now, seq)

    def _deliver(self, s: Sent, skew: int = 0) -> None:
        """Deliver ``s`` now, the receive time given ``skew`` µs early: the
        station's clock is the largest time it was given and never runs
        backwards [RCV-010], so a time before it means the clock's time (and a
        frame generated after it may be from the future [RLV-001])."""
        told = self.now - skew
        self.clock = now = max(self.clock, told)
        expired = self._fire(now)
        reason, apply = self._expect(s, now)
        frame = tamper_signature(s.frame) if s.forged else s.frame
        with hard_timeout(what="receive"):
            v = check_verdict(self.station.receive(frame, told))
        self.delivered.append(s)
        if self.bound:
            self.recorded.add((s.sender, s.gen, s.seq))
        age = now - s.gen
        if apply is None:
            assert v.outcome is Outcome.REJECT and v.reason is reason, (s.lifecycle, s.sender, s.key, reason, v)
            lifecycle_events: list[Any] = []
        else:
            want = Outcome.DEGRADE if age > DEADLINE else Outcome.ACCEPT
            assert v.outcome is want, (s.lifecycle, s.sender, s.key, want, v)
            if want is Outcome.DEGRADE:
                assert v.reason is Reason.DEGRADED_PAST_DEADLINE, v
            apply()
            self.last_seq[s.sender] = s.seq
            lifecycle_events = [v.events[-1]]
            self._check_event(v.events[-1], s)
        fired = [e.key for e in v.events if isinstance(e, InteractionExpired)]
        assert fired == expired, (fired, expired)
        assert list(v.events) == [e for e in v.events if isinstance(e, InteractionExpired)] + lifecycle_events, v.events

    def _check_event(self, event: Any, s: Sent) -> None:
        tx = self.tx[s.key]
        expected = {
            "propose": InteractionProposed,
            "abort": InteractionAborted,
            "clear": InteractionCleared,
            "commit": InteractionCommitted if tx.state == "COMMITTED" else ResponderCommitted,
        }[s.lifecycle]
        assert type(event) is expected and event.key == s.key, (event, s)
        if isinstance(event, InteractionCommitted):
            assert event.not_after == tx.not_after

    def _route(self, s: Sent, route: str, skew: int) -> Sent | None:
        if route == "deliver":
            self._deliver(s, skew)
        elif route == "hold":
            return s
        return None  # dropped: never heard

    _ROUTES = st.sampled_from(["deliver", "deliver", "deliver", "hold", "drop"])
    _SKEW = st.sampled_from([0, 0, 0, 300 * MS])

    # -- rules -------------------------------------------------------------------

    @rule(
        target=held,
        initiator=st.sampled_from(SENDERS),
        txid=st.integers(0, 3),
        others=st.sets(st.sampled_from(SENDERS), min_size=1, max_size=3),
        length=st.integers(200, 4000),
        route=_ROUTES,
        skew=_SKEW,
    )
    def propose(self, initiator, txid, others, length, route, skew):
        parts = (initiator, *sorted(others - {initiator})) if others - {initiator} else (initiator, SENDERS[(SENDERS.index(initiator) + 1) % len(SENDERS)])
        key = (initiator, txid)
        window = (self.now // MS, self.now // MS + length)
        s = self._make("propose", initiator, key, parts, window)
        self.proposals.setdefault(key, s)
        return self._route(s, route, skew)

    @precondition(lambda self: self.proposals)
    @rule(
        target=held,
        data=st.data(),
        sender=st.sampled_from(SENDERS),
        lifecycle=st.sampled_from(["commit", "commit", "abort", "clear"]),
        other_terms=st.integers(0, 9),
        route=_ROUTES,
        skew=_SKEW,
    )
    def step(self, data, sender, lifecycle, other_terms, route, skew):
        live = sorted(k for k, t in self.tx.items() if t.state not in TERMINAL)
        if live and data.draw(st.integers(0, 3)):  # mostly a transaction the station holds, by a participant
            key = data.draw(st.sampled_from(live))
            sender = data.draw(st.sampled_from(self.proposals[key].parts))
        else:
            key = data.draw(st.sampled_from(sorted(self.proposals)))
        p = self.proposals[key]
        parts, window = p.parts, p.window
        if sender not in parts and other_terms < 7:  # an outsider claims to be a participant
            parts = (*parts, sender)
        if other_terms == 9:  # terms that differ from the proposal's [LIF-010]
            window = (window[0], window[1] + 1)
        return self._route(self._make(lifecycle, sender, key, parts, window), route, skew)

    @precondition(lambda self: any(t.state not in TERMINAL for t in self.tx.values()))
    @rule(target=held, data=st.data(), finish=st.sampled_from(["commit", "commit", "commit", "abort", "clear"]), route=_ROUTES, skew=_SKEW)
    def respond(self, data, finish, route, skew):
        """What a well-behaved participant would send next: an outstanding
        responder's COMMIT, or an ABORT / CLEAR of a transaction in progress."""
        key = data.draw(st.sampled_from(sorted(k for k, t in self.tx.items() if t.state not in TERMINAL)))
        t, p = self.tx[key], self.proposals[key]
        outstanding = sorted(set(t.parts) - {key[0]} - t.committed)
        if finish == "commit" and outstanding:
            sender, lifecycle = data.draw(st.sampled_from(outstanding)), "commit"
        else:
            sender = data.draw(st.sampled_from(t.parts))
            lifecycle = "clear" if t.state == "COMMITTED" and finish == "clear" else "abort"
        return self._route(self._make(lifecycle, sender, key, p.parts, p.window), route, skew)

    @rule(s=held, skew=_SKEW)
    def deliver_held(self, s, skew):
        """A frame delivered late (and so out of order)."""
        if s is not None:
            self._deliver(s, skew)

    @precondition(lambda self: self.delivered)
    @rule(data=st.data(), forged=st.booleans())
    def replay(self, data, forged):
        """A frame heard before, again: as it was, or with a forged signature."""
        s = data.draw(st.sampled_from(self.delivered))
        self._deliver(Sent(**{**s.__dict__, "forged": forged or s.forged}))

    @precondition(lambda self: self.now - T0 < MAX_ELAPSED)
    @rule(dt=st.sampled_from([1, 100, 240, 260, 500, 999, 1000, 1001, 2001]) | st.integers(0, 1500), fire=st.booleans())
    def advance(self, dt, fire):
        self.now += dt * MS
        if fire:
            self.clock = self.now
            expired = self._fire(self.now)
            with hard_timeout(what="handle_timer"):
                events = self.station.handle_timer(self.now)
            assert [e.key for e in events if isinstance(e, InteractionExpired)] == expired, (events, expired)
            assert all(isinstance(e, InteractionExpired) for e in events), events

    # -- invariants -----------------------------------------------------------------

    @invariant()
    def tables_agree(self):
        if not hasattr(self, "station"):
            return
        actual = self.station.transactions()
        assert set(actual) == set(self.tx), (sorted(actual), sorted(self.tx))
        for key, m in self.tx.items():
            a = actual[key]
            assert (a.state.value, set(a.committed), a.degraded, a.participants) == (m.state, m.committed, m.degraded, m.parts), (key, a, m)
            assert a.not_after == m.not_after and a.not_before == m.window[0] * MS

    @invariant()
    def terminal_transactions_never_change(self):
        if not hasattr(self, "station"):
            return
        for key, info in self.station.transactions().items():
            if info.state.value in TERMINAL:
                assert self.terminal_seen.setdefault(key, info) == info, key

    @invariant()
    def next_timer_is_the_earliest_live_deadline(self):
        if not hasattr(self, "station"):
            return
        live = [t.deadline for t in self.tx.values() if t.state not in TERMINAL]
        assert self.station.next_timer() == (min(live) if live else None)

    @invariant()
    def authoritative_exactly_while_committed_in_window(self):
        if not hasattr(self, "station"):
            return
        for key, m in self.tx.items():
            want = m.state == "COMMITTED" and m.window[0] * MS <= self.now < m.not_after
            assert self.station.authoritative(key, self.now) == want, (key, m)

    @invariant()
    def memory_is_bounded(self):
        if not hasattr(self, "station"):
            return
        mem = self.station.memory()
        assert mem["transactions"] == len(self.tx)
        assert mem["replay_senders"] <= len(SENDERS) and mem["replay_entries"] <= len(self.recorded)
        assert mem["neighbors"] == 0


LifecycleOverANetwork.TestCase.settings = fuzz_settings(80, stateful_step_count=60, deadline=None)
TestLifecycleOverANetwork = pytest.mark.rule(
    "LIF-001", "LIF-002", "LIF-003", "LIF-004", "LIF-005", "LIF-006", "LIF-007", "LIF-010",
    "RPL-001", "SEQ-001", "SEQ-002", "RLV-002", "RLV-005", "DEG-001", "RCV-010", "GEN-005", "TRU-005", "MSG-030",
)(LifecycleOverANetwork.TestCase)
