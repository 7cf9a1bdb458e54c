"""The sans-IO reference station: the oracle implementations are judged against.

``ReferenceStation`` does no I/O and reads no clock.  Every call takes
``now``, a Time64 (TAI microseconds since 2004-01-01); every instant it
returns is a Time64 too.  Inside the station time never runs backwards: the
station's clock is the largest ``now`` it was given [RCV-010].

Receive side: :meth:`ReferenceStation.receive` classifies one frame and
returns a :class:`~.verdict.Verdict`; it never raises [RCV-002].  The pipeline
runs in the order of [RCV-001] (cheap checks first, so a replayed, stale,
future-dated or malformed frame never costs a signature verify [RCV-006])::

    parse envelope -> PSID -> peek payload header (+ MSG-013 time check)
    -> relevance (future, max age, header expiry) -> replay (check only)
    -> signer resolution, chain, validity at generation time, PSID permission
    -> signature verify over the received tbsData
    -> full payload decode -> semantics (check_message, payload expiry,
       station binding, SSP) -> sequence -> lifecycle -> degrade
    -> record replay key, update belief, events

Timers: :meth:`handle_timer` expires proposals, commitments and silent
neighbors; :meth:`next_timer` says when it next needs to run.  ``receive``
fires the timers due at its ``now`` first, and its verdict's events begin with
theirs.

Send side: :meth:`build_beacon`, :meth:`propose`, :meth:`commit`,
:meth:`abort`, :meth:`clear` return signed frames (bytes) and apply the same
lifecycle table locally; a step the table forbids raises
:class:`LocalProtocolError` carrying the same reason code [TX-007].
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..codec import DecodeError, encode_pdu, decode_pdu
from ..reasons import Outcome, Reason
from ..security.certificates import Certificate, Credential
from ..security.envelope import CertificateMemo, EnvelopeError, SignedFrame, parse_envelope, sign_data, verify_signature
from ..security.errors import SecurityError
from ..security.signer import SignerInclusionPolicy
from ..security.ssp import ssp_permits
from ..security.time import time64_to_time32
from ..security.trust import TrustStore
from ..semantics import check_message
from .config import DEFAULT_CONFIG, StationConfig
from .degrade import CAUSE_RULE, degrade_causes, reduced_authority
from .hazard import HazardEntry, HazardTable
from .lifecycle import TERMINAL, LifecycleError, Role, TxInput, TxState, input_for, transition
from .neighbors import NeighborEntry, NeighborTable
from .peek import PeekError, peek_fields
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
    NeighborUpdated,
    ResponderCommitted,
    TxKey,
    Verdict,
)

if TYPE_CHECKING:
    from ..perf.verify_memo import VerifyMemo

__all__ = ["LocalProtocolError", "ReferenceStation"]

_REJECT = Outcome.REJECT


class LocalProtocolError(Exception):
    """The station's own send-side step breaks a rule: ``reason``, ``rule``, ``detail``."""

    def __init__(self, reason: Reason, rule: str, detail: str) -> None:
        self.reason = reason
        self.rule = rule
        self.detail = detail
        super().__init__(f"{reason.name}: {detail} [{rule}]")


class _Reject(Exception):
    """Internal: one check failed (translated into a REJECT verdict at the boundary)."""

    def __init__(self, reason: Reason, rule: str, detail: str = "") -> None:
        self.reason = reason
        self.rule = rule
        self.detail = detail


class _Frame:
    """What is known about the frame being classified (for the verdict)."""

    __slots__ = ("kind", "sender", "signer", "gen", "seq", "tx", "authenticated")

    def __init__(self) -> None:
        self.kind: str | None = None
        self.sender: int | None = None
        self.signer: bytes | None = None
        self.gen: int | None = None
        self.seq: int | None = None
        self.tx: TxKey | None = None
        self.authenticated = False


class ReferenceStation:
    """A reference v2vproto station (sans-IO)."""

    def __init__(
        self,
        config: StationConfig = DEFAULT_CONFIG,
        trust_store: TrustStore | None = None,
        credential: Credential | None = None,
        *,
        verify_memo: VerifyMemo | None = None,
    ) -> None:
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
        """Sizes of the bounded structures (entries)."""
        return {
            "replay_entries": len(self._replay),
            "replay_senders": self._replay.sender_count,
            "sequence_entries": len(self._seq),
            "neighbors": len(self._neighbors),
            "transactions": len(self._tx),
        }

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

    def receive(self, frame: bytes, now: int) -> Verdict:
        """Classify one received frame at ``now`` (Time64 µs) [GEN-002], [RCV-001]."""
        info = _Frame()
        events: list[Event] = []
        try:
            now = self._tick(now)
            events = self._fire(now)
            return self._receive(frame, now, info, events)
        except _Reject as rej:
            return self._verdict(_REJECT, rej.reason, rej.rule, info, events, detail=rej.detail)
        except Exception as exc:  # RCV-002: bad input never raises out of receive
            detail = f"internal error: {type(exc).__name__}: {exc}"
            return self._verdict(_REJECT, Reason.INVALID_INPUT, "RCV-002", info, events, detail=detail)

    def _verdict(
        self,
        outcome: Outcome,
        reason: Reason,
        rule: str,
        info: _Frame,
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

    def _receive(self, frame: bytes, now: int, info: _Frame, events: list[Event]) -> Verdict:
        cfg = self.config
        # -- parse the envelope, once [RCV-001]
        try:
            sf = self._parse_envelope(frame)
        except EnvelopeError as exc:
            raise _Reject(exc.reason, exc.rule, exc.detail) from None
        info.signer = sf.signer_digest
        # -- PSID [RCV-003]
        if sf.psid != self._psid:
            raise _Reject(Reason.UNAUTHORIZED_PSID, "RCV-003", f"PSID {sf.psid} is not the protocol's ({cfg.psid})")
        gen = sf.generation_time
        if gen is None:  # RCV-004
            raise _Reject(Reason.INVALID_INPUT, "RCV-004", "the header carries no generationTime")
        info.gen = gen
        # -- peek at the payload header [RCV-005]
        try:
            kind, sender, hdr_gen_ms, seq = peek_fields(sf.payload)
        except PeekError as exc:
            raise _Reject(exc.reason, exc.rule, exc.detail) from None
        info.kind, info.sender, info.seq = kind, sender, seq
        if hdr_gen_ms != gen // 1000:  # MSG-013, checked before the verify
            raise _Reject(
                Reason.INCONSISTENT_PAYLOAD,
                "MSG-013",
                f"payload generationTime {hdr_gen_ms} ms != header {gen} µs // 1000",
            )
        # -- relevance [RLV-001]..[RLV-004]
        if gen > now + self._future_tolerance:
            raise _Reject(Reason.GENERATION_TIME_TOO_FAR_IN_FUTURE, "RLV-001", f"{gen - now} µs ahead")
        age = now - gen
        if age > self._max_age[kind]:
            raise _Reject(Reason.GENERATION_TIME_TOO_FAR_IN_PAST, "RLV-002", f"{age} µs old")
        exp = sf.expiry_time
        if exp is not None:
            if exp <= gen:
                raise _Reject(Reason.EXPIRY_TIME_BEFORE_GENERATION_TIME, "RLV-004", "header expiryTime not after generationTime")
            if now > exp:
                raise _Reject(Reason.EXPIRY_TIME_IN_PAST, "RLV-003", f"header expiryTime passed {now - exp} µs ago")
        # -- replay, checked only [RPL-001], [RPL-002], [RPL-004]
        replay_rule = self._replay.check(sender, kind, gen, seq)
        if replay_rule is not None:
            raise _Reject(Reason.REPLAYED_SPDU, replay_rule, "seen before")
        # -- trust and signature [TRU-001]..[TRU-005]
        cert: Certificate | None = None
        if cfg.authenticate:
            cert = self._authenticate(sf)
            info.authenticated = True
        # -- full decode, once, after the verify [RCV-007]
        try:
            mkind, body = decode_pdu(sf.payload)
        except DecodeError as exc:
            raise _Reject(Reason.INVALID_PAYLOAD, exc.rule, str(exc)) from None
        if mkind != kind or body["sequenceNumber"] != seq or body["stationId" if kind == "beacon" else "sender"] != sender:
            raise _Reject(Reason.INVALID_PAYLOAD, "RCV-005", "payload header disagrees with its decode")
        violation = check_message((mkind, body))
        if violation is not None:
            raise _Reject(Reason.INCONSISTENT_PAYLOAD, violation.rule, str(violation))
        gen_ms = body["generationTime"]
        now_ms = now // 1000
        # -- payload expiry [RLV-004], [RLV-005]
        if kind == "beacon":
            if now_ms > gen_ms + body["validityMs"]:
                raise _Reject(Reason.EXPIRY_TIME_IN_PAST, "RLV-005", "beacon validityMs passed")
        else:
            not_after = body["validity"]["notAfter"]
            if not_after <= gen_ms:
                raise _Reject(Reason.EXPIRY_TIME_BEFORE_GENERATION_TIME, "RLV-004", "validity.notAfter not after generationTime")
            if now_ms > not_after:
                raise _Reject(Reason.EXPIRY_TIME_IN_PAST, "RLV-005", "validity.notAfter passed")
        # -- binding and permissions [TRU-006], [TRU-007]
        if cert is not None:
            if cert.station_id != sender:
                raise _Reject(
                    Reason.STATION_CERTIFICATE_MISMATCH,
                    "TRU-006",
                    f"station {sender} is not the certificate's ({cert.station_id})",
                )
            # authentic and its sender's: a copy is a replay from now on, whatever
            # the verdict [RPL-002]
            self._replay.record(sender, kind, gen, seq, now)
        # -- a relayed hazard is judged by its own rules, [HAZ-004] in place of TRU-007 (station/hazard.py)
        if kind == "coordination" and body.get("hazardRelay") is not None:
            return self._hazards.receive_relay(self, body, cert, info, events, age, now)
        if cert is not None:
            if kind == "coordination" and not ssp_permits(cert.psid_ssps.get(cfg.psid), body["function"]):
                raise _Reject(Reason.FUNCTION_NOT_PERMITTED_BY_SSP, "TRU-007", f"SSP does not grant {body['function']}")
        # -- sequence [SEQ-002], [SEQ-003] and lifecycle [LIF-*]
        plan: tuple[Any, ...] | None = None
        if kind == "coordination":
            if not self._seq.coordination_in_order(sender, seq):
                last = self._seq.last(sender, kind)
                raise _Reject(Reason.SEQUENCE_REGRESSION, "SEQ-002", f"sequence {seq} is not after {last[0] if last else None}")
            plan = self._plan(body, sender, gen)
            info.tx = plan[0]
        elif not self._seq.beacon_is_newer(sender, seq, gen):
            if cert is None:
                self._replay.record(sender, kind, gen, seq, now)
            return self._verdict(
                Outcome.ACCEPT,
                Reason.OUT_OF_ORDER_BEACON,
                "SEQ-003",
                info,
                events,
                detail="older than the neighbor's belief: not used to update it",
            )
        # -- degrade [DEG-001]..[DEG-006]
        causes = degrade_causes(cfg, kind, body, age)
        if causes:
            cap, factor = reduced_authority(cfg, causes)
        else:
            cap, factor = "full", 1.0
        # -- commit: replay key (unauthenticated ablation only), sequence, belief [RPL-002], [BEL-001]
        if cert is None:
            self._replay.record(sender, kind, gen, seq, now)
        self._seq.record(sender, kind, seq, gen, now)
        if plan is None:
            entry = NeighborEntry.from_beacon(
                body,
                generation_time=gen,
                now=now,
                authenticated=info.authenticated,
                degrade_causes=causes,
                cap=cap,
                factor=factor,
            )
            evicted = self._neighbors.update(entry)
            if evicted:
                for old in evicted:
                    events.append(NeighborExpired(old.station_id, old.last_heard))
            events.append(NeighborUpdated(sender, gen, causes))
        else:
            events.append(self._apply(plan, sender, body, gen, degraded=bool(causes), now=now))
            self._hazards.learn_origin(body, sender, gen, now, events)  # [HAZ-012]
        if causes:
            return self._verdict(
                Outcome.DEGRADE,
                causes[0],
                CAUSE_RULE[causes[0]],
                info,
                events,
                causes=causes,
                authority=cap,
                factor=factor,
            )
        return self._verdict(Outcome.ACCEPT, Reason.OK, "RCV-001", info, events, authority="full", factor=1.0)

    def _parse_envelope(self, frame: bytes) -> SignedFrame:
        """The strict envelope parse with this station's certificate memo [RCV-001], [SEC-001]."""
        return parse_envelope(frame, self._cert_memo)

    def _authenticate(self, sf: SignedFrame) -> Certificate:
        """Signer resolution, chain, validity, PSID permission, signature [TRU-001]..[TRU-005]."""
        store = self.trust_store
        assert store is not None
        if sf.signer_kind == "self":
            raise _Reject(Reason.CERTIFICATE_NOT_FOUND, "TRU-001", "a self-signed frame names no certificate")
        if sf.signer_kind == "certificate":
            try:
                extras: tuple[Certificate, ...] = ()
                if sf.extra_certificates:  # usually none: skip building the generator
                    extras = tuple(
                        store.certificate_from_bytes(extra, decoded=read)
                        for extra, read in zip(sf.extra_certificates, sf.certificates[1:])
                    )
                # the envelope parse read and hashed the signer certificate already
                cert = store.certificate_from_bytes(
                    sf.signer_certificate or b"", digest=sf.signer_digest, decoded=sf.certificates[0]
                )
            except SecurityError as exc:
                raise _Reject(exc.reason, "TRU-001", f"{exc.detail} [{exc.rule}]") from None
        else:
            extras = ()
            assert sf.signer_digest is not None
            found = store.lookup(sf.signer_digest)
            if found is None:
                raise _Reject(Reason.CERTIFICATE_NOT_FOUND, "TRU-001", f"no certificate {sf.signer_digest.hex()}")
            cert = found
        assert sf.generation_time is not None
        chain = store.validate_chain(cert, time64_to_time32(sf.generation_time), extras)
        if not chain.ok:
            rule = "TRU-003" if chain.reason in (Reason.CERTIFICATE_NOT_YET_VALID, Reason.CERTIFICATE_EXPIRED) else "TRU-002"
            raise _Reject(chain.reason, rule, f"{chain.detail} [{chain.rule}]")
        if self.config.psid not in cert.psid_ssps:
            raise _Reject(Reason.UNAUTHORIZED_PSID, "TRU-004", "the certificate does not grant the PSID")
        self.verify_count += 1
        memo = self.verify_memo
        if not (
            verify_signature(sf, cert.public_key, cert.coer, signer_cert_hash=cert.sha256) if memo is None else memo.verify(sf, cert)
        ):
            raise _Reject(Reason.CRYPTO_VERIFICATION_FAILURE, "TRU-005", "signature does not verify")
        return cert

    # ======================================================================
    # lifecycle
    # ======================================================================

    @staticmethod
    def _role(tx: Transaction | None, initiator: int, participants: tuple[int, ...], who: int) -> Role:
        if who == initiator:
            return Role.INITIATOR
        if tx is not None:
            participants = tx.participants
        if who not in participants:
            return Role.OUTSIDER
        committed = tx.committed if tx is not None else set()
        if who in committed:
            return Role.COMMITTED_RESPONDER
        outstanding = {p for p in participants if p != initiator and p not in committed}
        return Role.FINAL_RESPONDER if outstanding == {who} else Role.RESPONDER

    def _plan(self, body: dict[str, Any], sender: int, gen: int) -> tuple[Any, ...]:
        """Check a coordination message against the table; nothing changes yet."""
        key = (body["initiator"], body["transactionId"])
        inp = input_for(body["lifecycle"])
        tx = self._tx.get(key)
        state = TxState.NONE if tx is None else tx.state
        role = self._role(tx, key[0], tuple(body["participants"]), sender)
        try:
            nxt = transition(state, inp, role)
        except LifecycleError as exc:
            raise _Reject(exc.reason, exc.rule, exc.detail) from None
        window = body["validity"]
        if tx is None:
            if window["notAfter"] - window["notBefore"] > self.config.max_commitment_validity_ms:
                raise _Reject(Reason.COMMITMENT_VALIDITY_TOO_LONG, "LIF-011", "validity window too long")
            if not self._tx.has_room():
                raise _Reject(Reason.TRANSACTION_TABLE_FULL, "LIF-012", "transaction table full")
        elif (
            body["function"] != tx.function
            or tuple(body["participants"]) != tx.participants
            or body.get("resource") != tx.resource
            or window["notBefore"] * 1000 != tx.not_before
            or (window["notAfter"] + 1) * 1000 != tx.not_after
        ):
            raise _Reject(Reason.INCONSISTENT_PAYLOAD, "LIF-010", "terms differ from the proposal's")
        return key, tx, inp, nxt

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
