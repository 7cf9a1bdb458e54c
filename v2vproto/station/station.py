"""The sans-IO reference station: the oracle implementations are judged against.

``ReferenceStation`` does no I/O and reads no clock.  Every call takes
``now``, a Time64 (TAI microseconds since 2004-01-01); every instant it
returns is a Time64 too.  Inside the station time never runs backwards: the
station's clock is the largest ``now`` it was given [RCV-010].

Receive side: :meth:`ReferenceStation.receive` classifies one frame and
returns a :class:`~.verdict.Verdict`; it never raises [RCV-002].  The checks
are one ordered table of named checks, :data:`~.checks.RECEIVE_CHECKS`
(see :mod:`.checks`), run in the order of [RCV-001] (cheap checks first, so
a replayed, stale, future-dated or malformed frame never costs a signature
verify [RCV-006])::

    parse envelope -> PSID -> peek payload header (+ MSG-013 time check)
    -> relevance (future, max age, header expiry) -> replay (check only)
    -> signer resolution, chain, validity at generation time, PSID permission
    -> signature verify over the received tbsData (then the chain is cached)
    -> full payload decode -> semantics (check_message, payload expiry,
       station binding, SSP) -> sequence -> lifecycle -> degrade
    -> record replay key, update belief, events

A check that fails raises :class:`~v2vproto.errors.RuleError` (reason, rule,
detail), turned into the REJECT verdict at this one boundary.
:meth:`ReferenceStation.check_frame` runs the checks of chosen scopes only
(``v2v verify``: everything that needs no receive time and no station memory).

Timers: :meth:`handle_timer` expires proposals, commitments and silent
neighbors; :meth:`next_timer` says when it next needs to run.  ``receive``
fires the timers due at its ``now`` first, and its verdict's events begin with
theirs.

Send side: :meth:`build_beacon`, :meth:`propose`, :meth:`commit`,
:meth:`abort`, :meth:`clear` return signed frames (bytes) and apply the same
lifecycle table locally; a step the table forbids raises
:class:`LocalProtocolError` (a :class:`~v2vproto.errors.RuleError`) carrying
the same reason code [TX-007].
"""

from __future__ import annotations

from collections.abc import Iterable
from types import MethodType
from typing import TYPE_CHECKING, Any

from ..codec import encode_pdu
from ..errors import RuleError
from ..reasons import Outcome, Reason
from ..security.certificates import Credential
from ..security.envelope import CertificateMemo, SignedFrame, sign_data
from ..security.signer import SignerInclusionPolicy
from ..security.trust import TrustStore
from .checks import ENVELOPE, PAYLOAD, RECEIVE_CHECKS, RECEIVER, TRUST, Check, Frame, role_of, select_checks
from .config import DEFAULT_CONFIG, StationConfig
from .hazard import HazardEntry, HazardTable
from .lifecycle import TERMINAL, LifecycleError, Role, TxInput, TxState, input_for, transition
from .neighbors import NeighborEntry, NeighborTable
from .replay import ReplayCache
from .sequence import SEQ_MODULUS, SequenceTracker
from .transactions import Transaction, TransactionInfo, TransactionTable
from .verdict import (
    Event,
    InteractionAborted,
    InteractionCleared,
    InteractionCommitted,
    InteractionExpired,
    InteractionProposed,
    NeighborExpired,
    ResponderCommitted,
    TxKey,
    Verdict,
)

if TYPE_CHECKING:
    from ..perf.verify_memo import VerifyMemo

__all__ = ["LocalProtocolError", "ReferenceStation"]

_REJECT = Outcome.REJECT


class LocalProtocolError(RuleError):
    """The station's own send-side step breaks a rule: ``(reason, rule, detail)``."""


#: The scopes ``v2v verify`` runs: every check that needs no receive time and no station memory.
FRAME_SCOPES = (ENVELOPE, PAYLOAD, TRUST)


class ReferenceStation:
    """A reference v2vproto station (sans-IO)."""

    def __init__(
        self,
        config: StationConfig = DEFAULT_CONFIG,
        trust_store: TrustStore | None = None,
        credential: Credential | None = None,
        *,
        checks: Iterable[Check] = RECEIVE_CHECKS,
        verify_memo: VerifyMemo | None = None,
    ) -> None:
        """``checks`` is the receive pipeline (default :data:`~.checks.RECEIVE_CHECKS`;
        a faulty implementation replaces one named check, see
        :func:`~.checks.replace_check`).  Without authentication
        (``config.authenticate`` false, the ablation [ABL-001]) the ``trust``
        checks are left out."""
        if config.authenticate and trust_store is None:
            raise ValueError("an authenticating station needs a trust store (or StationConfig(authenticate=False))")
        self.config = config
        self.trust_store = trust_store
        self.credential = credential
        us = config.us
        self._clock: int | None = None
        self._replay = ReplayCache(us.replay_window, config.replay_per_sender, config.max_senders)
        self._seq = SequenceTracker(us.sequence_memory, config.max_senders)
        self._neighbors = NeighborTable(us.neighbor_expiry, config.max_neighbors)
        self._tx = TransactionTable(us.transaction_retention, config.max_transactions)
        #: this station's memo of certificates read from frames (bounded in
        #: entries and octets; parse results only, never trust) [SEC-031]
        self._cert_memo = CertificateMemo()
        self._hazards = HazardTable()  # hazard context and relays [HAZ-001]
        self._last_purge: int | None = None
        self._purge_interval = us.replay_window // 4
        # config-derived values the receive path reads on every frame
        self._psid = config.psid
        self._future_tolerance = us.future_tolerance
        self._max_age = {"beacon": us.max_age_beacon, "coordination": us.max_age_coordination}
        self._pending: list[Event] = []
        #: the receive pipeline, and the checks it runs bound to this station (iterated once per frame)
        self.checks: tuple[Check, ...] = tuple(checks)
        self._runs = self._bind(self.checks if config.authenticate else [c for c in self.checks if c.scope != TRUST])
        self._scoped: dict[tuple[frozenset[str], bool], tuple[Any, ...]] = {}
        self._no_events: list[Event] = []  # a frame's events until the timers gave theirs (never appended to)
        #: signature verifications performed (for the cost rule [RCV-006]); a
        #: result shared through ``verify_memo`` counts as this station's own
        self.verify_count = 0
        #: optional: signature results shared with the other receivers of a
        #: replay (v2vproto.perf.verify_memo); None (the oracle) verifies itself
        self.verify_memo = verify_memo
        # send side
        self._beacon_seq = 0
        self._coord_seq = 0
        self._last_beacon_at: int | None = None
        self._next_txid = 0
        self._signer_policy = SignerInclusionPolicy(config.certificate_period_ms)

    # ======================================================================
    # queries
    # ======================================================================

    @property
    def station_id(self) -> int | None:
        return None if self.credential is None else self.credential.station_id

    def neighbors(self) -> dict[int, NeighborEntry]:
        """The neighbor table [BEL-001]: station ID -> latest usable state."""
        return self._neighbors.snapshot()

    def neighbor(self, station_id: int) -> NeighborEntry | None:
        return self._neighbors.get(station_id)

    def transactions(self) -> dict[TxKey, TransactionInfo]:
        """The transaction table [BEL-005]: key -> snapshot."""
        return self._tx.snapshot()

    def transaction(self, key: TxKey) -> TransactionInfo | None:
        tx = self._tx.get(key)
        return None if tx is None else tx.info()

    def hazards(self) -> dict[tuple[int, int], HazardEntry]:
        """The hazard table [HAZ-001]: (originator, zone) -> newest revision known."""
        return self._hazards.snapshot()

    def authoritative(self, key: TxKey, now: int) -> bool:
        """Whether a valid, unexpired commitment ``key`` holds at ``now`` [GEN-005]."""
        tx = self._tx.get(key)
        return tx is not None and tx.info().authoritative(now)

    def memory(self) -> dict[str, int]:
        """Sizes of the bounded structures (entries; the trust store's also in octets)."""
        sizes = {
            "replay_entries": len(self._replay),
            "replay_senders": self._replay.sender_count,
            "sequence_entries": len(self._seq),
            "neighbors": len(self._neighbors),
            "transactions": len(self._tx),
        }
        if self.trust_store is not None:
            sizes.update({f"trust_{k}": v for k, v in self.trust_store.memory().items()})
        return sizes

    # ======================================================================
    # time
    # ======================================================================

    def _tick(self, now: int) -> int:
        if type(now) is not int:
            now = int(now)
        clock = self._clock
        if clock is None or now > clock:
            self._clock = clock = now
        return clock

    def next_timer(self) -> int | None:
        """The earliest Time64 at which :meth:`handle_timer` has work, or None."""
        times = [t for t in (self._tx.next_deadline(), self._neighbors.next_deadline()) if t is not None]
        return min(times) if times else None

    def handle_timer(self, now: int) -> list[Event]:
        """Fire every timer due at ``now``: proposal timeouts [LIF-005], commitment
        ends [LIF-006], silent neighbors [BEL-002]."""
        return self._fire(self._tick(now))

    def _fire(self, now: int) -> list[Event]:
        events = self._pending
        self._pending = []
        # Fast paths (receive runs this on every frame): the heap's top is the
        # earliest deadline held (a stale one only makes it earlier), and the
        # table's first neighbor the first to expire, so when neither is due
        # there is nothing to fire -- exactly what due() / expire() would find.
        txs = self._tx
        heap = txs._heap
        if heap and heap[0][0] <= now:
            for tx in txs.due(now):
                if tx.state in TERMINAL or tx.deadline > now:
                    continue
                prev = tx.state
                tx.state = transition(prev, TxInput.TIMEOUT if prev is TxState.PROPOSED else TxInput.VALIDITY_END, Role.TIMER)
                tx.end = "expired"
                txs.ended(tx, now)
                events.append(InteractionExpired(tx.key, prev.value))
        nbs = self._neighbors
        first = nbs.first()
        if first is not None and first.last_heard + nbs.expiry_us <= now:
            for entry in nbs.expire(now):
                events.append(NeighborExpired(entry.station_id, entry.last_heard))
        last_purge = self._last_purge
        if last_purge is None or now - last_purge >= self._purge_interval:
            self._replay.purge(now)
            self._seq.purge(now)
            self._tx.purge(now)
            self._last_purge = now
        return events

    # ======================================================================
    # receive
    # ======================================================================

    def _bind(self, checks: Iterable[Check]) -> tuple[Any, ...]:
        return tuple(MethodType(c.run, self) for c in checks)

    def receive(self, frame: bytes, now: int) -> Verdict:
        """Classify one received frame at ``now`` (Time64 µs) [GEN-002], [RCV-001]."""
        f = Frame(frame, self._no_events)
        try:
            now = self._tick(now)
            f.events = self._fire(now)
            for run in self._runs:
                verdict = run(f, now)
                if verdict is not None:
                    return verdict
            detail = "the receive checks gave no verdict (the table ends without its commit check)"
            return self._verdict(_REJECT, Reason.INVALID_INPUT, "RCV-002", f, f.events, detail=detail)
        except RuleError as rej:
            return self._verdict(_REJECT, rej.reason, rej.rule, f, f.events, detail=rej.detail)
        except Exception as exc:  # RCV-002: bad input never raises out of receive
            detail = f"internal error: {type(exc).__name__}: {exc}"
            return self._verdict(_REJECT, Reason.INVALID_INPUT, "RCV-002", f, f.events, detail=detail)

    def check_frame(self, frame: bytes | SignedFrame, scopes: Iterable[str] = FRAME_SCOPES) -> tuple[Verdict, Frame]:
        """Run only the checks of ``scopes`` (in table order) over one frame:
        its verdict (ACCEPT, reason OK, rule RCV-001 when every one passes) and
        what the checks learnt (the :class:`~.checks.Frame`: parsed envelope,
        certificate).  The ``receiver`` scope (receive time, station memory)
        is never run here, so this changes no belief; a verified chain is
        remembered by the trust store as on receive.  ``v2v verify`` runs
        :data:`FRAME_SCOPES`.  A frame the caller parsed already (a
        :class:`~v2vproto.security.envelope.SignedFrame`) is not parsed again:
        the ``envelope`` check is the caller's."""
        parsed = isinstance(frame, SignedFrame)
        key = (frozenset(scopes) - {RECEIVER}, parsed)
        runs = self._scoped.get(key)
        if runs is None:
            chosen = select_checks(self.checks, key[0], skip=("envelope",) if parsed else ())
            runs = self._scoped[key] = self._bind(chosen if self.config.authenticate else [c for c in chosen if c.scope != TRUST])
        if isinstance(frame, SignedFrame):
            f = Frame(frame.frame, [])
            f.sf = frame
            f.signer = frame.signer_digest
        else:
            f = Frame(frame, [])
        try:
            for run in runs:
                run(f, 0)
        except RuleError as rej:
            return self._verdict(_REJECT, rej.reason, rej.rule, f, [], detail=rej.detail), f
        except Exception as exc:  # RCV-002, as for receive
            detail = f"internal error: {type(exc).__name__}: {exc}"
            return self._verdict(_REJECT, Reason.INVALID_INPUT, "RCV-002", f, [], detail=detail), f
        return self._verdict(Outcome.ACCEPT, Reason.OK, "RCV-001", f, [], authority="full", factor=1.0), f

    def _verdict(
        self,
        outcome: Outcome,
        reason: Reason,
        rule: str,
        info: Frame,
        events: list[Event],
        *,
        causes: tuple[Reason, ...] = (),
        authority: str = "none",
        factor: float = 0.0,
        detail: str = "",
    ) -> Verdict:
        # positional, in Verdict's field order (once per frame)
        return Verdict(
            outcome,
            reason,
            rule,
            tuple(events),
            info.kind,
            info.sender,
            info.signer,
            info.gen,
            info.seq,
            info.tx,
            causes,
            authority,
            factor,
            info.authenticated,
            detail,
        )

    # ======================================================================
    # lifecycle
    # ======================================================================

    #: a station's role in a transaction [LIF-003] (see :func:`~.checks.role_of`)
    _role = staticmethod(role_of)

    def _apply(self, plan: tuple[Any, ...], by: int, body: dict[str, Any], gen: int, *, degraded: bool, now: int) -> Event:
        key, tx, inp, nxt = plan
        if inp is TxInput.PROPOSE:
            window = body["validity"]
            tx = self._new_transaction(
                key,
                body["function"],
                tuple(body["participants"]),
                body.get("resource"),
                window["notBefore"],
                window["notAfter"],
                body.get("parameters"),
                gen,
            )
            tx.degraded = degraded
            self._tx.add(tx)
            return InteractionProposed(key, tx.function, tx.participants)
        tx.degraded = tx.degraded or degraded
        return self._step(tx, inp, nxt, by, body, now)

    def _new_transaction(
        self,
        key: TxKey,
        function: str,
        participants: tuple[int, ...],
        resource: Any,
        not_before_ms: int,
        not_after_ms: int,
        parameters: Any,
        gen: int,
    ) -> Transaction:
        not_after = (not_after_ms + 1) * 1000  # the window is inclusive, in ms
        return Transaction(
            key=key,
            state=TxState.PROPOSED,
            function=function,
            participants=participants,
            resource=resource,
            not_before=not_before_ms * 1000,
            not_after=not_after,
            parameters=parameters,
            deadline=min(gen + self.config.us.proposal_timeout, not_after),  # LIF-005
        )

    def _step(self, tx: Transaction, inp: TxInput, nxt: TxState, by: int, body: dict[str, Any], now: int) -> Event:
        """Apply a checked COMMIT / ABORT / CLEAR to ``tx``."""
        tx.state = nxt
        if inp is TxInput.COMMIT:
            tx.committed.add(by)
            if nxt is TxState.COMMITTED:
                tx.deadline = tx.not_after  # LIF-006
                self._tx.schedule(tx)
                return InteractionCommitted(tx.key, by, tx.not_after)
            return ResponderCommitted(tx.key, by)
        self._tx.ended(tx, now)
        if inp is TxInput.ABORT:
            tx.end = body.get("abortReason", "other")
            return InteractionAborted(tx.key, by, tx.end)
        tx.end = body.get("clearOutcome", "completed")
        return InteractionCleared(tx.key, by, tx.end)

    # ======================================================================
    # send
    # ======================================================================

    def _own(self) -> tuple[Credential, int]:
        cred = self.credential
        if cred is None or cred.station_id is None:
            raise LocalProtocolError(Reason.NO_CREDENTIAL, "TX-003", "the station has no credential bound to a station ID")
        return cred, cred.station_id

    def _sign(self, payload: bytes, now: int, cred: Credential) -> bytes:
        signer = self._signer_policy.choose(now // 1000)  # TX-005
        return sign_data(payload, credential=cred, generation_time=now, psid=self.config.psid, signer=signer)

    def request_certificate(self) -> None:
        """Make the next frame carry the full certificate (e.g. a new neighbor) [TX-005]."""
        self._signer_policy.request_certificate()

    def build_beacon(self, state: dict[str, Any], now: int) -> bytes:
        """A signed beacon of ``state`` (a TacticalBeacon without, or overriding,
        stationId / generationTime / sequenceNumber) generated at ``now``
        [TX-001]..[TX-003], [TX-005].  ``validityMs`` defaults to the config's."""
        cred, sid = self._own()
        now = self._tick(now)
        last = self._last_beacon_at
        if last is not None and now - last < self.config.us.beacon_min_interval:
            raise LocalProtocolError(
                Reason.BEACON_RATE_EXCEEDED, "TX-001", f"{(now - last) // 1000} ms after the last beacon"
            )
        body = dict(state)
        body.setdefault("validityMs", self.config.beacon_validity_ms)
        body["stationId"] = sid
        body["generationTime"] = now // 1000  # MSG-013
        body["sequenceNumber"] = self._beacon_seq  # MSG-012
        frame = self._sign(encode_pdu(("beacon", body)), now, cred)
        self._beacon_seq = (self._beacon_seq + 1) % SEQ_MODULUS
        self._last_beacon_at = now
        return frame

    def _coordination(self, lifecycle: str, tx: Transaction, now: int, cred: Credential, sid: int, **extra: Any) -> bytes:
        body: dict[str, Any] = {
            "sender": sid,
            "generationTime": now // 1000,
            "sequenceNumber": self._coord_seq,
            "initiator": tx.key[0],
            "transactionId": tx.key[1],
            "lifecycle": lifecycle,
            "function": tx.function,
            "participants": list(tx.participants),
            "validity": {"notBefore": tx.not_before // 1000, "notAfter": tx.not_after // 1000 - 1},
        }
        if tx.resource is not None:
            body["resource"] = tx.resource
        if lifecycle in ("propose", "commit") and tx.parameters is not None:
            body["parameters"] = tx.parameters
        body.update(extra)
        frame = self._sign(encode_pdu(("coordination", body)), now, cred)
        self._coord_seq = (self._coord_seq + 1) % SEQ_MODULUS  # MSG-012
        return frame

    def _local_fire(self, now: int) -> int:
        now = self._tick(now)
        self._pending = self._fire(now)  # delivered by the next receive / handle_timer
        return now

    def propose(
        self,
        function: str,
        participants: Any,
        params: Any,
        validity: int,
        now: int,
        resource: Any = None,
    ) -> tuple[TxKey, bytes]:
        """Start a transaction: (its key, the signed PROPOSE).

        ``participants`` are station IDs (this station is added when absent);
        ``params`` the FunctionParameters value, either ``(function, {...})`` or
        the parameters dict; ``validity`` the window length in ms from ``now``
        (at most ``max_commitment_validity_ms`` [TX-004]); ``resource`` a
        ResourceRef such as ``("crossing", 12)``.  Transaction IDs count up
        from 0 and are never reused [TX-006].
        """
        cred, sid = self._own()
        now = self._local_fire(now)
        if not 1 <= validity <= self.config.max_commitment_validity_ms:
            raise LocalProtocolError(Reason.COMMITMENT_VALIDITY_TOO_LONG, "TX-004", f"validity {validity} ms")
        people = tuple(participants)
        if sid not in people:
            people = (sid, *people)
        if self._next_txid >= 1 << 32:
            raise LocalProtocolError(Reason.TRANSACTION_ID_REUSED, "TX-006", "transaction IDs exhausted")
        key = (sid, self._next_txid)
        try:
            transition(TxState.NONE, TxInput.PROPOSE, Role.INITIATOR)
        except LifecycleError as exc:  # pragma: no cover - the table allows it
            raise LocalProtocolError(exc.reason, exc.rule, exc.detail) from None
        if not self._tx.has_room():
            raise LocalProtocolError(Reason.TRANSACTION_TABLE_FULL, "LIF-012", "transaction table full")
        parameters = params if isinstance(params, tuple) else (function, params)
        gen_ms = now // 1000
        tx = self._new_transaction(key, function, people, resource, gen_ms, gen_ms + validity, parameters, now)
        frame = self._coordination("propose", tx, now, cred, sid)
        self._next_txid += 1
        self._tx.add(tx)
        return key, frame

    def _local_step(self, key: TxKey, lifecycle: str, now: int, **extra: Any) -> bytes:
        cred, sid = self._own()
        now = self._local_fire(now)
        tx = self._tx.get(key)
        if tx is None:
            raise LocalProtocolError(Reason.UNKNOWN_TRANSACTION, "LIF-002", f"no transaction {key}")
        inp = input_for(lifecycle)
        role = self._role(tx, key[0], (), sid)
        state = tx.state
        try:
            nxt = transition(state, inp, role)
        except LifecycleError as exc:
            raise LocalProtocolError(exc.reason, exc.rule, exc.detail) from None
        frame = self._coordination(lifecycle, tx, now, cred, sid, **extra)
        self._step(tx, inp, nxt, sid, extra, now)
        return frame

    def commit(self, tx_key: TxKey, now: int) -> bytes:
        """This station's COMMIT to a proposal it is a responder of [LIF-004]."""
        return self._local_step(tx_key, "commit", now)

    def abort(self, tx_key: TxKey, reason: str, now: int) -> bytes:
        """ABORT ``tx_key`` with an AbortReason (e.g. "conflictDetected")."""
        return self._local_step(tx_key, "abort", now, abortReason=reason)

    def clear(self, tx_key: TxKey, outcome: str, now: int) -> bytes:
        """CLEAR a commitment with a ClearOutcome (e.g. "completed")."""
        return self._local_step(tx_key, "clear", now, clearOutcome=outcome)
