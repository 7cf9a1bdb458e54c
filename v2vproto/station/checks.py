"""The receive pipeline as data: one ordered table of named checks [RCV-001].

Everything that decides a receive verdict lives here (h11's "Rule 1", aioquic's
dispatch table).  :data:`RECEIVE_CHECKS` is the table: each :class:`Check`
has a name, the rule it is named after, the step of [RCV-001] it belongs to,
its *scope* and the function that runs it.  A check function takes the
station, the frame being classified (:class:`Frame`) and ``now``; it returns
None to let the next check run, raises :class:`~v2vproto.errors.RuleError`
(reason, rule, detail) to REJECT, or returns a
:class:`~v2vproto.station.verdict.Verdict` that ends the pipeline (an
out-of-order beacon, and the final ``commit`` stage).

Scopes say what a check needs, so every tool runs the same checks in the same
order and only skips what it cannot judge:

* ``envelope`` -- the envelope alone;
* ``payload`` -- the application payload (a ``V2vPdu``);
* ``trust`` -- the trust store: signer, chain, validity, permission, signature;
* ``receiver`` -- a receive time or the station's memory (relevance, replay,
  sequence, lifecycle, degrade, belief).

:class:`~v2vproto.station.ReferenceStation` runs the whole table (``v2v
decode --trust`` and ``v2v trace replay`` run the station); ``v2v verify``
runs every check that is not ``receiver``-scoped and
:meth:`~v2vproto.security.TrustStore.verify_frame` the ``envelope`` and
``trust`` ones (the envelope-and-trust prefix): one frame, one verdict, one
rule, whichever tool asks.

The order keeps the cheap checks first: nothing before ``signature`` verifies a
signature or decodes the payload, so a malformed, foreign, future-dated,
stale, expired, replayed or unknown-signer frame never costs a verify
[RCV-006].  Nothing enters or refreshes the trust store's certificate and
chain caches before the frame's own signature has verified ([PKI-020]: the
``signature`` check remembers the chain, the checks before only read).

A faulty implementation replaces one named check (:func:`replace_check`)
rather than overriding the station's internals.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..codec import DecodeError, decode_pdu
from ..errors import RuleError
from ..reasons import Outcome, Reason
from ..security.envelope import parse_envelope, verify_signature
from ..security.errors import SecurityError
from ..security.ssp import ssp_permits
from ..semantics import check_message
from .degrade import CAUSE_RULE, degrade_causes, reduced_authority
from .lifecycle import Role, TxState, input_for, transition
from .neighbors import NeighborEntry
from .peek import peek_fields
from .verdict import NeighborExpired, NeighborUpdated, TxKey

if TYPE_CHECKING:
    from ..security.certificates import Certificate
    from ..security.trust import ChainResult
    from .station import ReferenceStation
    from .transactions import Transaction
    from .verdict import Verdict

__all__ = [
    "ENVELOPE",
    "PAYLOAD",
    "RECEIVE_CHECKS",
    "RECEIVER",
    "TRUST",
    "Check",
    "Frame",
    "check_names",
    "plan_transition",
    "replace_check",
    "role_of",
    "select_checks",
]

ENVELOPE = "envelope"
PAYLOAD = "payload"
TRUST = "trust"
RECEIVER = "receiver"
SCOPES = (ENVELOPE, PAYLOAD, TRUST, RECEIVER)

#: A check: (station, frame, now) -> None to go on, a Verdict to stop; raises RuleError to REJECT.
CheckFn = Callable[["ReferenceStation", "Frame", int], "Verdict | None"]


@dataclass(frozen=True, slots=True)
class Check:
    """One named check of the receive pipeline."""

    name: str
    #: the rule the check is named after (a failure names the precise rule it breaks)
    rule: str
    #: the step of [RCV-001]
    step: int
    scope: str
    run: CheckFn
    doc: str = ""


class Frame:
    """What the checks learn about the frame being classified (the verdict's
    fields, and what later checks read)."""

    __slots__ = (
        "kind", "sender", "signer", "gen", "seq", "tx", "authenticated",
        "data", "sf", "hdr_ms", "age", "cert", "chain", "body", "plan", "causes", "events",
    )  # fmt: skip

    def __init__(self, data: bytes, events: list[Any]) -> None:
        self.data = data
        # read by the verdict, whatever check decides it
        self.kind: str | None = None
        self.sender: int | None = None
        self.signer: bytes | None = None
        self.gen: int | None = None
        self.seq: int | None = None
        self.tx: TxKey | None = None
        self.authenticated = False
        # read by checks that may run without the check that sets them
        self.cert: Certificate | None = None
        self.chain: ChainResult | None = None
        self.plan: tuple[Any, ...] | None = None
        self.events = events
        # set by the check named beside each before any later check reads it:
        # sf (envelope), hdr_ms (payload-header), age (max-age), body (decode),
        # causes (degrade)


# ---------------------------------------------------------------------------
# (1) envelope, (2) PSID, (3) payload header
# ---------------------------------------------------------------------------


def _parse_envelope(st: ReferenceStation, f: Frame, now: int) -> None:
    # the strict canonical parse, with the station's own certificate memo [SEC-001]
    sf = parse_envelope(f.data, st._cert_memo)
    f.sf = sf
    f.signer = sf.signer_digest


def _psid(st: ReferenceStation, f: Frame, now: int) -> None:
    psid = f.sf.psid
    if psid != st._psid:
        raise RuleError(Reason.UNAUTHORIZED_PSID, "RCV-003", f"PSID {psid} is not the protocol's ({st._psid})")


def _generation_time(st: ReferenceStation, f: Frame, now: int) -> None:
    gen = f.sf.generation_time
    if gen is None:
        raise RuleError(Reason.INVALID_INPUT, "RCV-004", "the header carries no generationTime")
    f.gen = gen


def _payload_header(st: ReferenceStation, f: Frame, now: int) -> None:
    # PeekError is a RuleError: INVALID_PAYLOAD / UNSUPPORTED_PROTOCOL_VERSION [RCV-005], [ENC-005]
    f.kind, f.sender, f.hdr_ms, f.seq = peek_fields(f.sf.payload)


def _payload_time(st: ReferenceStation, f: Frame, now: int) -> None:
    if f.hdr_ms != f.gen // 1000:  # type: ignore[operator]
        raise RuleError(
            Reason.INCONSISTENT_PAYLOAD, "MSG-013", f"payload generationTime {f.hdr_ms} ms != header {f.gen} µs // 1000"
        )


# ---------------------------------------------------------------------------
# (4) relevance, (5) replay
# ---------------------------------------------------------------------------


def _future(st: ReferenceStation, f: Frame, now: int) -> None:
    ahead = f.gen - now  # type: ignore[operator]
    if ahead > st._future_tolerance:
        raise RuleError(Reason.GENERATION_TIME_TOO_FAR_IN_FUTURE, "RLV-001", f"{ahead} µs ahead")


def _max_age(st: ReferenceStation, f: Frame, now: int) -> None:
    f.age = age = now - f.gen  # type: ignore[operator]
    if age > st._max_age[f.kind]:
        raise RuleError(Reason.GENERATION_TIME_TOO_FAR_IN_PAST, "RLV-002", f"{age} µs old")


def _header_expiry_order(st: ReferenceStation, f: Frame, now: int) -> None:
    exp = f.sf.expiry_time
    if exp is not None and exp <= f.gen:  # type: ignore[operator]
        raise RuleError(Reason.EXPIRY_TIME_BEFORE_GENERATION_TIME, "RLV-004", "header expiryTime not after generationTime")


def _header_expiry(st: ReferenceStation, f: Frame, now: int) -> None:
    exp = f.sf.expiry_time
    if exp is not None and now > exp:
        raise RuleError(Reason.EXPIRY_TIME_IN_PAST, "RLV-003", f"header expiryTime passed {now - exp} µs ago")


def _replay(st: ReferenceStation, f: Frame, now: int) -> None:
    rule = st._replay.check(f.sender, f.kind, f.gen, f.seq)  # type: ignore[arg-type]
    if rule is not None:  # RPL-001, RPL-002, RPL-004
        raise RuleError(Reason.REPLAYED_SPDU, rule, "seen before")


# ---------------------------------------------------------------------------
# (6) signer and chain, (7) validity and PSID permission, (8) signature
# ---------------------------------------------------------------------------


def _signer(st: ReferenceStation, f: Frame, now: int) -> None:
    sf = f.sf
    store = st.trust_store
    kind = sf.signer_kind
    if kind == "digest":
        # a read: nothing is refreshed before the signature verifies [PKI-020]
        cert = store.lookup(sf.signer_digest)
        if cert is None:
            raise RuleError(Reason.CERTIFICATE_NOT_FOUND, "TRU-001", f"no certificate {sf.signer_digest.hex()}")
        f.cert = cert
        return
    if kind == "self":
        raise RuleError(Reason.CERTIFICATE_NOT_FOUND, "TRU-001", "a self-signed frame names no certificate")
    try:
        # the envelope parse hashed the signer certificate already; neither
        # decode is cached here (only a frame whose signature verifies is)
        # (a SignedFrame built by hand may carry no read certificates: they are read here)
        read = sf.certificates[0] if sf.certificates else None
        f.cert = store.certificate_from_bytes(sf.signer_certificate or b"", digest=sf.signer_digest, decoded=read)
    except SecurityError as exc:
        raise RuleError(exc.reason, "TRU-001", f"{exc.detail} [{exc.rule}]") from None


def _chain(st: ReferenceStation, f: Frame, now: int) -> None:
    store = st.trust_store
    sf = f.sf
    extras: tuple[Certificate, ...] = ()
    if sf.extra_certificates:  # usually none
        read = sf.certificates[1:]
        if tuple([c.coer for c in read]) == sf.extra_certificates:
            # the parse read them: a cached twin is what the chain's own
            # look-up (the store before the carried certificates) finds [PKI-020]
            extras = read
        else:
            try:
                extras = tuple(
                    store.certificate_from_bytes(extra, decoded=r)
                    for extra, r in zip(sf.extra_certificates, read or (None,) * len(sf.extra_certificates))
                )
            except SecurityError as exc:
                raise RuleError(exc.reason, "TRU-001", f"{exc.detail} [{exc.rule}]") from None
    chain = store.chain_for(f.cert, extras)  # type: ignore[arg-type]
    if not chain.ok:
        raise RuleError(chain.reason, "TRU-002", f"{chain.detail} [{chain.rule}]")
    f.chain = chain


def _validity(st: ReferenceStation, f: Frame, now: int) -> None:
    # validity is nested along the chain, so the end entity's window rules [PKI-024], [TIM-004]
    start, end = f.cert.validity  # type: ignore[union-attr]
    at = f.gen // 1_000_000  # type: ignore[operator]  # time64_to_time32, inlined (once per frame)
    if at < start:
        raise RuleError(Reason.CERTIFICATE_NOT_YET_VALID, "TRU-003", "before validity start [PKI-024]")
    if at > end:
        raise RuleError(Reason.CERTIFICATE_EXPIRED, "TRU-003", "after validity end [PKI-024]")


def _psid_permission(st: ReferenceStation, f: Frame, now: int) -> None:
    if f.sf.psid not in f.cert.psid_ssps:  # type: ignore[union-attr]
        raise RuleError(Reason.UNAUTHORIZED_PSID, "TRU-004", "the certificate does not grant the PSID")


def _signature(st: ReferenceStation, f: Frame, now: int) -> None:
    cert = f.cert
    st.verify_count += 1
    chain = f.chain
    memo = st.verify_memo  # signature results shared by a replay's receivers (v2vproto.perf.verify_memo)
    if memo is not None:
        ok = memo.verify(f.sf, cert)
    else:
        ok = verify_signature(f.sf, cert.public_key, cert.coer, signer_cert_hash=chain.signer_hash if chain is not None else cert.sha256)  # type: ignore[union-attr]
    if not ok:
        raise RuleError(Reason.CRYPTO_VERIFICATION_FAILURE, "TRU-005", "signature does not verify")
    f.authenticated = True
    # only now may the chain enter (or refresh) the caches [PKI-020]
    if chain is not None:
        st.trust_store.remember(chain)


# ---------------------------------------------------------------------------
# (9) decode, (10) semantics
# ---------------------------------------------------------------------------


def _decode(st: ReferenceStation, f: Frame, now: int) -> None:
    try:
        mkind, body = decode_pdu(f.sf.payload)
    except DecodeError as exc:
        raise RuleError(Reason.INVALID_PAYLOAD, exc.rule, str(exc)) from None
    kind = f.kind
    if mkind != kind or body["sequenceNumber"] != f.seq or body["stationId" if kind == "beacon" else "sender"] != f.sender:
        raise RuleError(Reason.INVALID_PAYLOAD, "RCV-005", "payload header disagrees with its decode")
    f.body = body


def _semantics(st: ReferenceStation, f: Frame, now: int) -> None:
    violation = check_message((f.kind, f.body))  # type: ignore[arg-type]
    if violation is not None:  # MSG-014, MSG-015, MSG-030..MSG-035
        raise RuleError(Reason.INCONSISTENT_PAYLOAD, violation.rule, str(violation))


def _payload_validity_order(st: ReferenceStation, f: Frame, now: int) -> None:
    if f.kind == "coordination" and f.body["validity"]["notAfter"] <= f.body["generationTime"]:
        raise RuleError(Reason.EXPIRY_TIME_BEFORE_GENERATION_TIME, "RLV-004", "validity.notAfter not after generationTime")


def _payload_expiry(st: ReferenceStation, f: Frame, now: int) -> None:
    body = f.body
    if f.kind == "beacon":
        if now // 1000 > body["generationTime"] + body["validityMs"]:
            raise RuleError(Reason.EXPIRY_TIME_IN_PAST, "RLV-005", "beacon validityMs passed")
    elif now // 1000 > body["validity"]["notAfter"]:
        raise RuleError(Reason.EXPIRY_TIME_IN_PAST, "RLV-005", "validity.notAfter passed")


def _binding(st: ReferenceStation, f: Frame, now: int) -> None:
    cert = f.cert
    if cert is not None and cert.station_id != f.sender:
        raise RuleError(
            Reason.STATION_CERTIFICATE_MISMATCH, "TRU-006", f"station {f.sender} is not the certificate's ({cert.station_id})"
        )


def _record_replay_key(st: ReferenceStation, f: Frame, now: int) -> None:
    # authentic and its sender's: a copy is a replay from now on, whatever the
    # verdict the later checks give [RPL-002], [RCV-008]
    if f.authenticated:
        st._replay.record(f.sender, f.kind, f.gen, f.seq, now)  # type: ignore[arg-type]


def _hazard_relay(st: ReferenceStation, f: Frame, now: int) -> Verdict | None:
    # a relayed hazard is judged by its own rules, [HAZ-004] in place of
    # TRU-007 and [HAZ-003]..[HAZ-011] for the rest (station/hazard.py)
    if f.kind == "coordination" and f.body.get("hazardRelay") is not None:
        return st._hazards.receive_relay(st, f.body, f.cert, f, f.events, f.age, now)
    return None


def _ssp(st: ReferenceStation, f: Frame, now: int) -> None:
    cert = f.cert
    if cert is not None and f.kind == "coordination":
        function = f.body["function"]
        if not ssp_permits(cert.psid_ssps.get(f.sf.psid), function):
            raise RuleError(Reason.FUNCTION_NOT_PERMITTED_BY_SSP, "TRU-007", f"SSP does not grant {function}")


# ---------------------------------------------------------------------------
# (11) sequence, (12) lifecycle, (13) degrade, (14) commit
# ---------------------------------------------------------------------------


def _sequence(st: ReferenceStation, f: Frame, now: int) -> Verdict | None:
    seqs = st._seq
    if f.kind == "coordination":
        if not seqs.coordination_in_order(f.sender, f.seq):  # type: ignore[arg-type]
            last = seqs.last(f.sender, "coordination")  # type: ignore[arg-type]
            raise RuleError(Reason.SEQUENCE_REGRESSION, "SEQ-002", f"sequence {f.seq} is not after {last[0] if last else None}")
        return None
    if seqs.beacon_is_newer(f.sender, f.seq, f.gen):  # type: ignore[arg-type]
        return None
    if not f.authenticated:  # the ablation records here what _record_replay_key would have
        st._replay.record(f.sender, f.kind, f.gen, f.seq, now)  # type: ignore[arg-type]
    return st._verdict(
        Outcome.ACCEPT,
        Reason.OUT_OF_ORDER_BEACON,
        "SEQ-003",
        f,
        f.events,
        detail="older than the neighbor's belief: not used to update it",
    )


def role_of(tx: Transaction | None, initiator: int, participants: tuple[int, ...], who: int) -> Role:
    """``who``'s role in a transaction (``participants`` are the message's
    when the station holds no transaction yet) [LIF-003]."""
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


def plan_transition(
    st: ReferenceStation,
    body: dict[str, Any],
    sender: int,
    role: Callable[[Any, int, tuple[int, ...], int], Role] = role_of,
) -> tuple[Any, ...]:
    """Check a coordination message against the lifecycle table; nothing
    changes yet: (key, transaction or None, input, next state)."""
    key = (body["initiator"], body["transactionId"])
    inp = input_for(body["lifecycle"])
    tx = st._tx.get(key)
    state = TxState.NONE if tx is None else tx.state
    nxt = transition(state, inp, role(tx, key[0], tuple(body["participants"]), sender))  # LifecycleError: LIF-*
    window = body["validity"]
    if tx is None:
        if window["notAfter"] - window["notBefore"] > st.config.max_commitment_validity_ms:
            raise RuleError(Reason.COMMITMENT_VALIDITY_TOO_LONG, "LIF-011", "validity window too long")
        if not st._tx.has_room():
            raise RuleError(Reason.TRANSACTION_TABLE_FULL, "LIF-012", "transaction table full")
    elif (
        body["function"] != tx.function
        or tuple(body["participants"]) != tx.participants
        or body.get("resource") != tx.resource
        or window["notBefore"] * 1000 != tx.not_before
        or (window["notAfter"] + 1) * 1000 != tx.not_after
    ):
        raise RuleError(Reason.INCONSISTENT_PAYLOAD, "LIF-010", "terms differ from the proposal's")
    return key, tx, inp, nxt


def _lifecycle(st: ReferenceStation, f: Frame, now: int) -> None:
    if f.kind == "coordination":
        f.plan = plan = plan_transition(st, f.body, f.sender)  # type: ignore[arg-type]
        f.tx = plan[0]


def _degrade(st: ReferenceStation, f: Frame, now: int) -> None:
    f.causes = degrade_causes(st.config, f.kind, f.body, f.age)  # type: ignore[arg-type]


def _commit(st: ReferenceStation, f: Frame, now: int) -> Verdict:
    """Record the replay key (unauthenticated ablation only), the sequence and
    the belief, emit the events, and give the verdict [RPL-002], [BEL-001]."""
    causes = f.causes
    if causes:
        cap, factor = reduced_authority(st.config, causes)
    else:
        cap, factor = "full", 1.0
    sender, kind, gen = f.sender, f.kind, f.gen
    if not f.authenticated:
        st._replay.record(sender, kind, gen, f.seq, now)  # type: ignore[arg-type]
    st._seq.record(sender, kind, f.seq, gen, now)  # type: ignore[arg-type]
    events = f.events
    plan = f.plan
    if plan is None:
        entry = NeighborEntry.from_beacon(
            f.body,
            generation_time=gen,  # type: ignore[arg-type]
            now=now,
            authenticated=f.authenticated,
            degrade_causes=causes,
            cap=cap,
            factor=factor,
        )
        evicted = st._neighbors.update(entry)
        if evicted:
            for old in evicted:
                events.append(NeighborExpired(old.station_id, old.last_heard))
        events.append(NeighborUpdated(sender, gen, causes))  # type: ignore[arg-type]
    else:
        events.append(st._apply(plan, sender, f.body, gen, degraded=bool(causes), now=now))  # type: ignore[arg-type]
        st._hazards.learn_origin(f.body, sender, gen, now, events)  # type: ignore[arg-type]  # [HAZ-012]
    if causes:
        return st._verdict(
            Outcome.DEGRADE, causes[0], CAUSE_RULE[causes[0]], f, events, causes=causes, authority=cap, factor=factor
        )
    return st._verdict(Outcome.ACCEPT, Reason.OK, "RCV-001", f, events, authority="full", factor=1.0)


#: The receive pipeline, in the order of [RCV-001].
RECEIVE_CHECKS: tuple[Check, ...] = (
    Check("envelope", "SEC-002", 1, ENVELOPE, _parse_envelope, "parse the envelope once: one canonical form of the profile [SEC-001]..[SEC-005], [SEC-021]"),
    Check("psid", "RCV-003", 2, ENVELOPE, _psid, "the envelope's PSID is the protocol's"),
    Check("generation-time", "RCV-004", 2, ENVELOPE, _generation_time, "the header carries generationTime"),
    Check("payload-header", "RCV-005", 3, PAYLOAD, _payload_header, "peek at the payload header: class, sender, time, sequence [ENC-005]"),
    Check("payload-time", "MSG-013", 3, PAYLOAD, _payload_time, "the payload's generationTime is the header's // 1000"),
    Check("future", "RLV-001", 4, RECEIVER, _future, "not generated beyond the future tolerance"),
    Check("max-age", "RLV-002", 4, RECEIVER, _max_age, "not older than the class's maximum age"),
    Check("header-expiry-order", "RLV-004", 4, ENVELOPE, _header_expiry_order, "a header expiryTime is after generationTime"),
    Check("header-expiry", "RLV-003", 4, RECEIVER, _header_expiry, "a header expiryTime has not passed"),
    Check("replay", "RPL-001", 5, RECEIVER, _replay, "not seen before (check only) [RPL-002], [RPL-004]"),
    Check("signer", "TRU-001", 6, TRUST, _signer, "the signer resolves to a certificate (cache read only)"),
    Check("chain", "TRU-002", 6, TRUST, _chain, "the certificate chains to a trust anchor [PKI-020]..[PKI-025]"),
    Check("validity", "TRU-003", 7, TRUST, _validity, "the certificate is valid at the generation time"),
    Check("psid-permission", "TRU-004", 7, TRUST, _psid_permission, "the certificate grants the PSID"),
    Check("signature", "TRU-005", 8, TRUST, _signature, "the signature verifies over the received tbsData; then the chain is remembered"),
    Check("decode", "RCV-007", 9, PAYLOAD, _decode, "full payload decode, agreeing with the peek [ENC-002]..[ENC-005]"),
    Check("semantics", "MSG-014", 10, PAYLOAD, _semantics, "cross-field message rules [MSG-014], [MSG-015], [MSG-030]..[MSG-035]"),
    Check("payload-validity-order", "RLV-004", 10, PAYLOAD, _payload_validity_order, "validity.notAfter is after generationTime"),
    Check("payload-expiry", "RLV-005", 10, RECEIVER, _payload_expiry, "the payload's validity has not passed"),
    Check("binding", "TRU-006", 10, PAYLOAD, _binding, "the sender is the certificate's station"),
    Check("replay-record", "RPL-002", 10, RECEIVER, _record_replay_key, "an authentic frame's replay key is recorded, whatever follows"),
    Check("hazard-relay", "HAZ-011", 10, RECEIVER, _hazard_relay, "a relayed hazard: its own rules in place of the rest [HAZ-003]..[HAZ-011]"),
    Check("ssp", "TRU-007", 10, PAYLOAD, _ssp, "the SSP grants the coordination function"),
    Check("sequence", "SEQ-002", 11, RECEIVER, _sequence, "coordination sequence in order; an older beacon is OUT_OF_ORDER [SEQ-003]"),
    Check("lifecycle", "LIF-001", 12, RECEIVER, _lifecycle, "the transition table allows the step [LIF-*]"),
    Check("degrade", "DEG-001", 13, RECEIVER, _degrade, "authentic but late, low integrity or low confidence [DEG-001]..[DEG-006]"),
    Check("commit", "RCV-001", 14, RECEIVER, _commit, "record sequence and belief, emit events, give the verdict"),
)


def check_names(checks: Iterable[Check] = RECEIVE_CHECKS) -> tuple[str, ...]:
    return tuple(c.name for c in checks)


def replace_check(checks: tuple[Check, ...], name: str, run: CheckFn) -> tuple[Check, ...]:
    """``checks`` with the check ``name`` running ``run`` instead (same place,
    rule and scope); a name not in the table is a KeyError."""
    if name not in check_names(checks):
        raise KeyError(f"no receive check named {name!r} (one of {', '.join(check_names(checks))})")
    return tuple(Check(c.name, c.rule, c.step, c.scope, run, c.doc) if c.name == name else c for c in checks)


def select_checks(checks: Iterable[Check], scopes: Iterable[str], *, skip: Iterable[str] = ()) -> tuple[Check, ...]:
    """The checks of these scopes, in table order, without those named in ``skip``."""
    wanted, skipped = frozenset(scopes), frozenset(skip)
    unknown = wanted - set(SCOPES)
    if unknown:
        raise ValueError(f"unknown scope(s) {sorted(unknown)}")
    return tuple(c for c in checks if c.scope in wanted and c.name not in skipped)
