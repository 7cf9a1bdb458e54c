"""Cases that pin the orders the spec now states, found by the audit of the
stated expectations (:mod:`.expected`) against the spec on 2026-12-16.

Each older case's stated answer depended on an order of checks the spec did
not write down; the spec now says it (spec/station.md RCV-001 steps 4 and 10,
LIF-001, SEQ-003; security.md SEC-003), and these cases test each order where two rules both
apply, so an implementation that picks the other order fails.  Every step
states its answer from the spec (``expect=``), not from the oracle.

IDs take the last letters of the alphabet (``-z``, ``-y``) so that they
cannot collide with the next free letters other families take.
"""

from __future__ import annotations

from collections.abc import Iterator

from ..model import Case
from .env import MS, OPERATOR, PEER, PEER2, S, T0, Environment
from .families import RX_ALL, _case, pre, query, rx, tick

__all__ = ["audit_family"]


def audit_family(env: Environment) -> Iterator[Case]:
    F = "audit"
    t = T0
    pair = (OPERATOR, PEER)
    lifecycle = RX_ALL + ("query.transactions", "timers")

    # SEC-003: the envelope is judged front to back; the version octet first
    good = env.beacon(OPERATOR, t, 1)
    yield _case(
        "SEC-003-z",
        F,
        ("SEC-003", "SEC-004", "SEC-002"),
        "the envelope is judged front to back: a protocolVersion other than 3 is UNSUPPORTED_PROTOCOL_VERSION whatever content tag follows it, outer or inner",
        [
            rx(b"\x02\x80" + good[2:], t, "outer protocolVersion 2, then the content tag unsecuredData", expect="REJECT UNSUPPORTED_PROTOCOL_VERSION"),
            rx(good[:4] + b"\x02\x81" + good[6:], t, "inner protocolVersion 2, then an inner content other than unsecuredData", expect="REJECT UNSUPPORTED_PROTOCOL_VERSION"),
            query("neighbors", t, expect="neighbors: none"),
        ],
    )

    # RCV-001 step 4: RLV-004 before RLV-003 on the header
    header = {"psid": env.main.psid, "generationTime": t, "expiryTime": t - 1 * MS}
    yield _case(
        "RLV-004-z",
        F,
        ("RLV-004", "RLV-003", "RCV-001"),
        "a header expiryTime before generationTime that has also passed is EXPIRY_TIME_BEFORE_GENERATION_TIME (RLV-004 comes before RLV-003)",
        [
            rx(env.sign_header(env.beacon_value(OPERATOR, t, 1), OPERATOR, header), t, "expiryTime 1 ms before generationTime, received at generationTime", expect="REJECT EXPIRY_TIME_BEFORE_GENERATION_TIME"),
            query("neighbors", t, expect="neighbors: none"),
        ],
    )

    # LIF-001: an outsider is NOT_A_PARTICIPANT whatever the transaction's state
    yield _case(
        "LIF-003-z",
        F,
        ("LIF-003", "LIF-006", "LIF-001"),
        "an outsider's ABORT of an expired transaction is NOT_A_PARTICIPANT (LIF-003 comes before LIF-006), and the transaction stays expired",
        [
            pre(env.coordination("propose", OPERATOR, t, 1, participants=pair), t, "PROPOSE 1002 -> 1003", expect="ACCEPT OK"),
            tick(t + 1100 * MS, "the proposal times out", "preamble", expect="expired: transaction 1002/7"),
            rx(
                env.coordination("abort", PEER2, t + 1200 * MS, 1, initiator=OPERATOR, participants=(OPERATOR, PEER, PEER2), signer="certificate"),
                t + 1200 * MS,
                "ABORT by 1004, listing itself as a participant",
                expect="REJECT NOT_A_PARTICIPANT",
            ),
            query("transactions", t + 1200 * MS, expect="transactions: 1002/7 expired"),
        ],
        lifecycle,
    )

    # LIF-001: the table first, the proposal's terms (LIF-010) only for a step it allows
    yield _case(
        "LIF-010-z",
        F,
        ("LIF-010", "LIF-004", "LIF-001"),
        "a committed responder's second COMMIT, with other terms, is INVALID_LIFECYCLE_TRANSITION: the terms are checked only for a step the table allows",
        [
            pre(env.coordination("propose", OPERATOR, t, 1, participants=pair), t, "PROPOSE 1002 -> 1003, 5 s window", expect="ACCEPT OK"),
            pre(env.coordination("commit", PEER, t + 100 * MS, 1, initiator=OPERATOR, participants=pair), t + 100 * MS, "COMMIT by 1003", expect="ACCEPT OK"),
            rx(env.coordination("commit", PEER, t + 200 * MS, 2, initiator=OPERATOR, participants=pair, validity_ms=9_000), t + 200 * MS, "a second COMMIT by 1003, with a 9 s window", expect="REJECT INVALID_LIFECYCLE_TRANSITION"),
            query("transactions", t + 200 * MS, expect="transactions: 1002/7 committed"),
        ],
        lifecycle,
    )

    # SEQ-003 / SEQ-004: the beacon sequence memory outlives the neighbor entry
    yield _case(
        "SEQ-004-z",
        F,
        ("SEQ-004", "SEQ-003", "BEL-002"),
        "after the neighbor entry expired (3 s) but within the sequence memory (10 s), an older beacon is OUT_OF_ORDER_BEACON and brings no entry back",
        [
            pre(env.beacon(OPERATOR, t, 500), t, "beacon seq 500", expect="ACCEPT OK"),
            tick(t + 5 * S, "5 s of silence: the neighbor expires", "preamble", expect="expired: neighbor 1002"),
            rx(env.beacon(OPERATOR, t + 5 * S, 3), t + 5 * S, "beacon seq 3, generated now", expect="ACCEPT OUT_OF_ORDER_BEACON"),
            query("neighbors", t + 5 * S, expect="neighbors: none"),
        ],
        ("rx.beacon", "timers", "query.neighbors"),
    )

    # SEQ-004 for coordination messages; a rejected frame changes no sequence state [RCV-008]
    def propose(at: int, seq: int, txid: int) -> bytes:
        return env.coordination("propose", OPERATOR, at, seq, txid=txid, participants=pair, not_before=at)

    yield _case(
        "SEQ-004-y",
        F,
        ("SEQ-004", "SEQ-002", "RCV-008"),
        "coordination sequence memory: an older number is SEQUENCE_REGRESSION within 10 s of the last accepted message, and accepted after 10 s of silence (a rejected message is no end of silence)",
        [
            pre(propose(t, 500, 7), t, "PROPOSE seq 500", expect="ACCEPT OK"),
            rx(propose(t + 5 * S, 3, 8), t + 5 * S, "PROPOSE seq 3, 5 s later", expect="REJECT SEQUENCE_REGRESSION"),
            rx(propose(t + 11 * S, 4, 9), t + 11 * S, "PROPOSE seq 4, 11 s after the last accepted", expect="ACCEPT OK"),
            query("transactions", t + 11 * S, expect="transactions: 1002/7 expired; 1002/9 proposed"),
        ],
        lifecycle,
    )

    # RCV-001 step 10 / RPL-002: the replay key is recorded at binding, before the SSP
    ssp_refused = env.coordination("propose", PEER, t, 1, function="priority", participants=(PEER, OPERATOR))
    yield _case(
        "RPL-002-z",
        F,
        ("RPL-002", "TRU-007", "RCV-001"),
        "a PROPOSE refused by the SSP is authentic and its sender's: its copy is REPLAYED_SPDU",
        [
            pre(ssp_refused, t, "PRIORITY PROPOSE of basic 1003", expect="REJECT FUNCTION_NOT_PERMITTED_BY_SSP"),
            rx(ssp_refused, t + 50 * MS, "the same frame again", expect="REJECT REPLAYED_SPDU"),
            query("transactions", t + 50 * MS, expect="transactions: none"),
        ],
        RX_ALL + ("query.transactions",),
    )
