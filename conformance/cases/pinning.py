"""Cases that pin behaviour down (issue 15): every number of a rule tested at
it and on both sides of it, the instants a rule could wrongly be measured
from kept apart, each message class a rule applies to, each cause of a
verdict on its own.

Written as tables: each row is one case, and every step states its expected
answer (``expect=``, :mod:`.expect`), which the oracle must give.  IDs take
the next free ID of their rule (:class:`conformance.caseids.CaseIds`), in
the order written.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from ..caseids import CaseIds
from ..model import Case, Step
from .env import IUT_ID, MS, OPERATOR, PEER, PEER2, S, T0, Environment
from .families import RX_ALL, query, rx, tick, trigger

__all__ = ["coverage_family", "pinning_family"]

US = 1  # one microsecond, the finest instant a Time64 has

#: the first ID each rule's cases here take (the letters before are the
#: cases of conformance/cases/families.py)
_FIRST_FREE = {
    "RLV-001": "e", "RLV-002": "f", "RLV-003": "b", "RLV-004": "c", "RLV-005": "c",
    "DEG-001": "c", "DEG-002": "d", "DEG-004": "c", "DEG-005": "c", "DEG-006": "c",
    "BEL-002": "b", "LIF-005": "b", "LIF-006": "c", "LIF-011": "b", "TX-001": "c",
    "RPL-003": "a", "SEQ-004": "b", "RCV-010": "b", "TX-003": "c", "LIF-012": "b",
    "BEL-003": "b", "RPL-004": "b", "SEQ-003": "c", "SEQ-001": "e", "RPL-001": "f", "LIF-008": "b", "BEL-004": "b", "TRU-007": "e", "PKI-012": "c", "TX-004": "c",
}


def _ms(us: int) -> str:
    return f"{us / 1000:.3f}".rstrip("0").rstrip(".") + " ms"


def pinning_family(env: Environment) -> Iterator[Case]:
    F = "pinning"
    t = T0
    ids = CaseIds(_FIRST_FREE)
    B = ("rx.beacon",)
    BQ = ("rx.beacon", "query.neighbors")
    D = ("rx.beacon", "degrade", "query.neighbors")

    def case(rule: str, rules: tuple[str, ...], description: str, steps: list[Step], requires: tuple[str, ...] = B, parameters: dict[str, Any] | None = None) -> Case:
        return Case(ids(rule), F, (rule, *rules), description, tuple(steps), requires, parameters or {})

    # -- RLV-001: future tolerance 100 ms, measured on the envelope's µs ------------
    for ahead, verdict in ((100 * MS, "ACCEPT OK"), (100 * MS + US, "REJECT GENERATION_TIME_TOO_FAR_IN_FUTURE")):
        yield case(
            "RLV-001",
            ("RCV-004",),
            f"a beacon generated {_ms(ahead)} after the receive time is {verdict.split()[-1]} (tolerance 100 ms, to the µs of the envelope's generationTime)",
            [rx(env.beacon(OPERATOR, t + ahead, 1), t, f"generationTime receive time + {_ms(ahead)}", expect=verdict)],
        )
    for ahead, verdict in ((100 * MS, "ACCEPT OK"), (100 * MS + US, "REJECT GENERATION_TIME_TOO_FAR_IN_FUTURE")):
        yield case(
            "RLV-001",
            (),
            f"a PROPOSE generated {_ms(ahead)} after the receive time: {verdict} (coordination has the same tolerance)",
            [rx(env.coordination("propose", OPERATOR, t + ahead, 1), t, f"PROPOSE generated receive time + {_ms(ahead)}", expect=verdict)],
            RX_ALL,
        )

    # -- RLV-002: maximum age per class; DEG-001: the tactical deadline 250 ms -----------
    for age, verdict in (
        (1000 * MS, "DEGRADE DEGRADED_PAST_DEADLINE advisory"),
        (1000 * MS + US, "REJECT GENERATION_TIME_TOO_FAR_IN_PAST"),
    ):
        yield case(
            "RLV-002",
            ("DEG-001",),
            f"a beacon {_ms(age)} old: {verdict} (beacon maximum age 1000 ms)",
            [rx(env.beacon(OPERATOR, t, 1, validityMs=5000), t + age, f"received {_ms(age)} after generation", expect=verdict)],
        )
    for age, verdict in (
        (2000 * MS, "DEGRADE DEGRADED_PAST_DEADLINE advisory"),
        (2000 * MS + US, "REJECT GENERATION_TIME_TOO_FAR_IN_PAST"),
    ):
        yield case(
            "RLV-002",
            ("DEG-001",),
            f"a PROPOSE {_ms(age)} old: {verdict} (coordination maximum age 2000 ms)",
            [rx(env.coordination("propose", OPERATOR, t, 1), t + age, f"received {_ms(age)} after generation", expect=verdict)],
            RX_ALL,
        )
    for age, verdict in ((250 * MS, "ACCEPT OK"), (250 * MS + US, "DEGRADE DEGRADED_PAST_DEADLINE advisory")):
        yield case(
            "DEG-001",
            ("GEN-004",),
            f"a beacon {_ms(age)} old: {verdict} (the deadline is 250 ms, generation to receipt)",
            [rx(env.beacon(OPERATOR, t, 1), t + age, f"received {_ms(age)} after generation", expect=verdict), query("neighbors", t + age, expect=f"neighbors: 1002 seq 1 {'limited' if age == 250 * MS else 'advisory'}")],
            D,
        )
    yield case(
        "DEG-001",
        (),
        "a PROPOSE 250 ms + 1 µs old is DEGRADED_PAST_DEADLINE too (the deadline applies to coordination)",
        [rx(env.coordination("propose", OPERATOR, t, 1), t + 250 * MS + US, "received 250.001 ms after generation", expect="DEGRADE DEGRADED_PAST_DEADLINE advisory")],
        RX_ALL + ("degrade",),
    )

    # -- RLV-005: payload expiry, in ms of the receive time --------------------------------
    for late, verdict in ((300 * MS + 999 * US, "DEGRADE DEGRADED_PAST_DEADLINE advisory"), (301 * MS, "REJECT EXPIRY_TIME_IN_PAST")):
        yield case(
            "RLV-005",
            ("MSG-010",),
            f"a beacon of validityMs 300 received {_ms(late)} after generation: {verdict} (expired once the receive time in ms passes generation + validityMs)",
            [rx(env.beacon(OPERATOR, t, 1, validityMs=300), t + late, f"received {_ms(late)} after generation", expect=verdict)],
        )
    for late, verdict in ((500 * MS + 999 * US, "DEGRADE DEGRADED_PAST_DEADLINE advisory"), (501 * MS, "REJECT EXPIRY_TIME_IN_PAST")):
        yield case(
            "RLV-005",
            ("MSG-031",),
            f"a PROPOSE of a 500 ms window received {_ms(late)} after it starts: {verdict} (notAfter is inclusive, in ms)",
            [rx(env.coordination("propose", OPERATOR, t, 1, validity_ms=500), t + late, f"received {_ms(late)} after generation", expect=verdict)],
            RX_ALL,
        )

    # -- RLV-003 / RLV-004: the header's expiryTime ----------------------------------------
    signed = lambda exp: env.sign(env.beacon_value(OPERATOR, t, 1), OPERATOR, t, expiry_time=exp)  # noqa: E731
    for at, verdict in ((100 * MS, "ACCEPT OK"), (100 * MS + US, "REJECT EXPIRY_TIME_IN_PAST")):
        yield case(
            "RLV-003",
            (),
            f"a header expiryTime of generation + 100 ms, received at generation + {_ms(at)}: {verdict}",
            [rx(signed(t + 100 * MS), t + at, f"received {_ms(at)} after generation", expect=verdict)],
        )
    for window, verdict in ((0, "REJECT EXPIRY_TIME_BEFORE_GENERATION_TIME"), (1, "ACCEPT OK")):
        yield case(
            "RLV-004",
            ("MSG-031",),
            f"a PROPOSE whose window ends {window} ms after its generation time: {verdict} (notAfter must be after generationTime)",
            [rx(env.coordination("propose", OPERATOR, t, 1, not_before=t, validity_ms=window), t, f"validity [T0, T0 + {window} ms], received at once", expect=verdict)],
            RX_ALL,
        )
    yield case("RLV-004", ("SEC-005",), "a header expiryTime 1 µs after generationTime is valid: ACCEPT", [rx(signed(t + US), t, "expiryTime = generationTime + 1 µs, received at once", expect="ACCEPT OK")])

    # -- DEG-002, DEG-004, DEG-005: each bound at and past it, each cause alone -----------
    bounds = (
        ("DEG-002", "navIntegrity__horizontalProtectionLevel", 500, 501, "DEGRADED_LOW_INTEGRITY advisory", "HPL"),
        ("DEG-002", "navIntegrity__verticalProtectionLevel", 750, 751, "DEGRADED_LOW_INTEGRITY advisory", "VPL"),
        ("DEG-005", "kinematics__horizontalAccuracy", 300, 301, "DEGRADED_LOW_ACCURACY limited", "horizontal accuracy"),
        ("DEG-005", "kinematics__verticalAccuracy", 450, 451, "DEGRADED_LOW_ACCURACY limited", "vertical accuracy"),
        ("DEG-005", "kinematics__speedAccuracy", 500, 501, "DEGRADED_LOW_ACCURACY limited", "speed accuracy"),
        ("DEG-004", "awareness__ownTrackQuality", 50, 49, "DEGRADED_LOW_CONFIDENCE limited", "own-track quality"),
        ("DEG-004", "intent__confidence", 50, 49, "DEGRADED_LOW_CONFIDENCE limited", "intent confidence"),
    )
    for rule, path, ok, bad, degraded, label in bounds:
        yield case(
            rule,
            (),
            f"{label} {ok} is within the bound (ACCEPT), {bad} is past it (DEGRADE {degraded.split()[0]})",
            [
                rx(env.beacon(OPERATOR, t, 1, **{path: ok}), t, f"{label} {ok}", expect="ACCEPT OK"),
                rx(env.beacon(OPERATOR, t + 100 * MS, 2, **{path: bad}), t + 100 * MS, f"{label} {bad}", expect=f"DEGRADE {degraded}"),
                query("neighbors", t + 100 * MS, expect=f"neighbors: 1002 seq 2 {degraded.split()[-1]}"),
            ],
            D,
        )
    from v2vproto.station.neighbors import DISTANCE_UNAVAILABLE, SPEED_ACCURACY_UNAVAILABLE

    for path, value, label in (
        ("kinematics__verticalAccuracy", DISTANCE_UNAVAILABLE, "vertical accuracy"),
        ("kinematics__speedAccuracy", SPEED_ACCURACY_UNAVAILABLE, "speed accuracy"),
    ):
        yield case("DEG-005", ("MSG-002",), f"a {label} at its unavailable sentinel ({value}) is low accuracy", [rx(env.beacon(OPERATOR, t, 1, **{path: value}), t, f"{label} unavailable", expect="DEGRADE DEGRADED_LOW_ACCURACY limited")], D)
    # the sentinels are "unavailable", whatever the configured bounds: with
    # bounds far above them, only the sentinel itself makes the cause
    wide = {"max_horizontal_accuracy_dm": 20_000, "max_vertical_accuracy_dm": 20_000, "max_speed_accuracy_cms": 20_000}
    for path, value, label in (
        ("kinematics__horizontalAccuracy", DISTANCE_UNAVAILABLE, "horizontal accuracy"),
        ("kinematics__verticalAccuracy", DISTANCE_UNAVAILABLE, "vertical accuracy"),
        ("kinematics__speedAccuracy", SPEED_ACCURACY_UNAVAILABLE, "speed accuracy"),
    ):
        yield case(
            "DEG-005",
            ("MSG-002",),
            f"with accuracy bounds of 2 km, a {label} of {value - 1} is a value (ACCEPT) and {value} is unavailable (DEGRADE)",
            [
                rx(env.beacon(OPERATOR, t, 1, **{path: value - 1}), t, f"{label} {value - 1}", expect="ACCEPT OK"),
                rx(env.beacon(OPERATOR, t + 100 * MS, 2, **{path: value}), t + 100 * MS, f"{label} {value} (unavailable)", expect="DEGRADE DEGRADED_LOW_ACCURACY limited"),
            ],
            D,
            wide,
        )
    for status, verdict in (("noFix", "DEGRADE DEGRADED_LOW_INTEGRITY advisory"), ("differential", "ACCEPT OK"), ("rtkFixed", "ACCEPT OK")):
        yield case("DEG-002", (), f"gnssStatus {status}: {verdict}", [rx(env.beacon(OPERATOR, t, 1, navIntegrity__gnssStatus=status), t, f"gnssStatus {status}", expect=verdict)], D)
    for flags, verdict in ((b"\xc0", "DEGRADE DEGRADED_LOW_INTEGRITY advisory"), (b"\x40", "DEGRADE DEGRADED_LOW_INTEGRITY advisory"), (b"\xbf", "ACCEPT OK")):
        yield case("DEG-002", (), f"integrityFlags {flags.hex()}: the alert bit (0x40) {'set' if flags[0] & 0x40 else 'clear'}: {verdict}", [rx(env.beacon(OPERATOR, t, 1, navIntegrity__integrityFlags=(flags, 8)), t, f"integrityFlags {flags.hex()}", expect=verdict)], D)

    # -- DEG-006: the most severe cause is the reason, the lowest cap the authority -------
    pairs = (
        ({"navIntegrity__jammingDetected": True, "kinematics__horizontalAccuracy": 400}, 0, "DEGRADED_LOW_INTEGRITY advisory", "low integrity and low accuracy"),
        ({"kinematics__horizontalAccuracy": 400}, 400 * MS, "DEGRADED_PAST_DEADLINE advisory", "late and low accuracy"),
        ({"navIntegrity__jammingDetected": True}, 400 * MS, "DEGRADED_LOW_INTEGRITY advisory", "late and low integrity"),
        ({"intent__confidence": 30, "navIntegrity__spoofingSuspected": True}, 0, "DEGRADED_SPOOFING_SUSPECTED none", "spoofing suspected and low confidence"),
        ({"intent__confidence": 30}, 400 * MS, "DEGRADED_PAST_DEADLINE advisory", "late and low confidence"),
    )
    for overrides, late, degraded, label in pairs:
        yield case(
            "DEG-006",
            (),
            f"{label}: DEGRADE {degraded}",
            [rx(env.beacon(OPERATOR, t, 1, **overrides), t + late, label, expect=f"DEGRADE {degraded}"), query("neighbors", t + late, expect=f"neighbors: 1002 seq 1 {degraded.split()[-1]}")],
            D,
        )

    # -- BEL-002: a neighbor expires 3 s after it was last heard (receipt, not generation) -
    yield case(
        "BEL-002",
        ("BEL-001",),
        "a neighbor expires 3000 ms after its last receipt, not its generation: heard at +200 ms, still there at 3199.999 ms, gone at 3200 ms",
        [
            rx(env.beacon(OPERATOR, t, 1), t + 200 * MS, "beacon generated at T0, received 200 ms later", expect="ACCEPT OK"),
            tick(t + 3000 * MS, "3 s after generation", expect="expired: none"),
            tick(t + 3200 * MS - US, "1 µs before 3 s after receipt", expect="expired: none"),
            query("neighbors", t + 3200 * MS - US, "authority lapsed at validUntil (BEL-004), the entry stays", expect="neighbors: 1002 seq 1 none"),
            tick(t + 3200 * MS, "3 s after receipt", expect="expired: neighbor 1002"),
            query("neighbors", t + 3200 * MS, expect="neighbors: none"),
        ],
        ("rx.beacon", "query.neighbors", "timers"),
    )
    yield case(
        "BEL-002",
        (),
        "each beacon renews the neighbor: a second one 2 s later keeps it 3 s past that",
        [
            rx(env.beacon(OPERATOR, t, 1), t, "beacon seq 1", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 2 * S, 2), t + 2 * S, "beacon seq 2, 2 s later", expect="ACCEPT OK"),
            tick(t + 4 * S, "4 s", expect="expired: none"),
            tick(t + 5 * S, "5 s: 3 s after the second", expect="expired: neighbor 1002"),
        ],
        ("rx.beacon", "timers"),
    )

    yield case(
        "BEL-002",
        ("BEL-003",),
        "of two neighbors heard 1 s apart, only the one due expires: the other stays",
        [
            rx(env.beacon(OPERATOR, t, 1), t, "1002 at T0", expect="ACCEPT OK"),
            rx(env.beacon(PEER, t + 1 * S, 1), t + 1 * S, "1003 at T0 + 1 s", expect="ACCEPT OK"),
            tick(t + 3 * S, "3 s after 1002", expect="expired: neighbor 1002"),
            query("neighbors", t + 3 * S, expect="neighbors: 1003 seq 1 limited"),
            tick(t + 4 * S - US, "1 µs before 1003 is due", expect="expired: none"),
            tick(t + 4 * S, "3 s after 1003", expect="expired: neighbor 1003"),
        ],
        ("rx.beacon", "query.neighbors", "timers"),
    )
    # BEL-004 / MSG-015: authority.validUntil is inclusive, in ms
    yield case(
        "BEL-004",
        ("MSG-015",),
        "a claim valid until T0 + 100 ms holds through 100.999 ms and lapses at 101 ms",
        [
            rx(env.beacon(OPERATOR, t, 1, authority__validUntil=t // MS + 100), t, "authority.validUntil = T0 + 100 ms", expect="ACCEPT OK"),
            query("neighbors", t + 101 * MS - US, expect="neighbors: 1002 seq 1 limited"),
            query("neighbors", t + 101 * MS, expect="neighbors: 1002 seq 1 none"),
        ],
        BQ,
    )

    # -- LIF-005: the proposal timeout counts from generation, bounded by the window -------
    P = lambda t_, seq=1, **kw: env.coordination("propose", OPERATOR, t_, seq, **{"participants": (OPERATOR, PEER), **kw})  # noqa: E731
    by = lambda lc, who, t_, seq, **kw: env.coordination(lc, who, t_, seq, initiator=OPERATOR, **{"participants": (OPERATOR, PEER), **kw})  # noqa: E731
    TR = RX_ALL + ("query.transactions", "timers")
    yield case(
        "LIF-005",
        (),
        "a proposal generated at T0 and received 200 ms later times out 1000 ms after its generation, not its receipt",
        [
            rx(P(t), t + 200 * MS, "PROPOSE generated at T0, received at +200 ms", expect="ACCEPT OK"),
            tick(t + 1000 * MS - US, "1 µs before the timeout", expect="expired: none"),
            tick(t + 1000 * MS, "1000 ms after generation", expect="expired: transaction 1002/7"),
            query("transactions", t + 1000 * MS, expect="transactions: 1002/7 expired"),
        ],
        TR,
    )
    yield case(
        "LIF-005",
        ("LIF-006",),
        "a proposal whose window (inclusive, in ms) ends before the timeout expires at the window's end: 500 ms window, gone at 501 ms",
        [
            rx(P(t, validity_ms=500), t, "PROPOSE with a 500 ms window", expect="ACCEPT OK"),
            tick(t + 501 * MS - US, "500.999 ms", expect="expired: none"),
            tick(t + 501 * MS, "501 ms", expect="expired: transaction 1002/7"),
        ],
        TR,
    )
    yield case(
        "LIF-006",
        (),
        "a commitment of a 3000 ms window ends at 3001 ms (the window is inclusive, in ms)",
        [
            rx(P(t, validity_ms=3000), t, "PROPOSE with a 3 s window", expect="ACCEPT OK"),
            rx(by("commit", PEER, t + 100 * MS, 1, validity_ms=3000), t + 100 * MS, "COMMIT by 1003", expect="ACCEPT OK"),
            tick(t + 3001 * MS - US, "3000.999 ms", expect="expired: none"),
            query("transactions", t + 3001 * MS - US, expect="transactions: 1002/7 committed"),
            tick(t + 3001 * MS, "3001 ms", expect="expired: transaction 1002/7"),
            query("transactions", t + 3001 * MS, expect="transactions: 1002/7 expired"),
        ],
        TR,
    )
    # -- LIF-011: the commitment bound, at and past it --------------------------------------
    for window, verdict in ((30_000, "ACCEPT OK"), (30_001, "REJECT COMMITMENT_VALIDITY_TOO_LONG")):
        yield case("LIF-011", (), f"a PROPOSE with a {window} ms window: {verdict} (bound 30000 ms)", [rx(P(t, validity_ms=window), t, f"PROPOSE with a {window} ms window", expect=verdict)], RX_ALL)

    # -- TX-001: the beacon minimum interval, 50 ms ---------------------------------------
    from .families import _own_state

    def beacon(t_: int, note: str, expect: str, role: str = "test") -> Step:
        return trigger("beacon", t_, note, ("count", "encoding", "signature", "identity", "sequence"), role, expect=expect, state=_own_state(env, t_))

    yield case("TX-001", (), "a beacon 50 ms after the last is emitted; 49.999 ms after is refused", [beacon(t, "beacon", "frames 1", "preamble"), Step("trigger", {"time": t + 50 * MS - US, "action": "beacon", "state": _own_state(env, t + 50 * MS - US)}, "test", "49.999 ms later", expect="refused BAD_REQUEST"), beacon(t + 50 * MS, "50 ms after the first", "frames 1")], ("tx.beacon",))

    # -- TX-004: the commitment bound on the transmit side, at and past both ends ----------
    from v2vproto import codec as _codec

    params = _codec.to_json("FunctionParameters", ("yieldPass", {"yielder": PEER, "passer": IUT_ID, "crossingPoint": {"latitude": 473_977_000, "longitude": 85_456_000, "altitude": 52_000}}))
    for duration, verdict in ((0, "refused BAD_REQUEST"), (1, "frames 1"), (30_000, "frames 1"), (30_001, "refused BAD_REQUEST")):
        yield case(
            "TX-004",
            ("LIF-011",),
            f"a proposal of a {duration} ms window: {verdict} (1..30000 ms)",
            [Step("trigger", {"time": t, "action": "propose", "function": "yieldPass", "participants": [IUT_ID, PEER], "parameters": params, "durationMs": duration}, "test", f"propose {duration} ms", tx_checks=("count", "encoding", "validity") if verdict.startswith("frames") else (), expect=verdict)],
            ("tx.coordination", "rx.coordination"),
        )

    # -- RPL-003: the replay window must cover both maximum ages ----------------------------
    from ..iut import config_parameters

    bad = env.configure({**config_parameters(), "replay_window_ms": 1999})
    yield case("RPL-003", (), "a configuration whose replay window (1999 ms) is shorter than the coordination maximum age (2000 ms) is refused", [Step("configure", bad, "test", "configure replay_window_ms 1999", expect="refused BAD_REQUEST")], ())

    # -- SEQ-004: the sequence memory, 10 s of silence ---------------------------------------
    # (when after 10 s the entry goes is the implementation's: the spec says
    # "after", so only the side before the bound is pinned)
    for silent, verdict in ((10 * S - 100 * MS, "ACCEPT OUT_OF_ORDER_BEACON"),):
        yield case(
            "SEQ-004",
            (),
            f"a sender silent {_ms(silent)} (sequence memory 10000 ms) is still remembered: a lower sequence number is {verdict.split()[-1]}",
            [
                rx(env.beacon(OPERATOR, t, 500), t, "beacon seq 500", expect="ACCEPT OK"),
                rx(env.beacon(PEER, t + silent, 1), t + silent, "another station's beacon moves the clock", expect="ACCEPT OK"),
                rx(env.beacon(OPERATOR, t + silent, 3), t + silent, "beacon seq 3 of 1002", expect=verdict),
            ],
            B,
        )

    # SEQ-004 counts the silence from the last receipt: exactly 10 s of it is
    # not yet "after" 10 s, and a frame generated early but heard late is
    # remembered from when it was heard
    yield case(
        "SEQ-004",
        (),
        "a sender silent exactly 10000 ms (the sequence memory) is still remembered: a lower sequence number is OUT_OF_ORDER_BEACON",
        [
            rx(env.beacon(OPERATOR, t, 500), t, "beacon seq 500", expect="ACCEPT OK"),
            rx(env.beacon(PEER, t + 10 * S, 1), t + 10 * S, "another station's beacon, 10 s later", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 10 * S, 3), t + 10 * S, "beacon seq 3 of 1002", expect="ACCEPT OUT_OF_ORDER_BEACON"),
        ],
    )
    yield case(
        "SEQ-004",
        (),
        "the sequence memory counts from receipt: a beacon generated at T0 and heard at +500 ms is remembered at +10.2 s",
        [
            rx(env.beacon(OPERATOR, t, 500), t + 500 * MS, "beacon seq 500, heard 500 ms after generation", expect="DEGRADE DEGRADED_PAST_DEADLINE advisory"),
            rx(env.beacon(PEER, t + 10_200 * MS, 1), t + 10_200 * MS, "another station's beacon at +10.2 s", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 10_200 * MS, 3), t + 10_200 * MS, "beacon seq 3 of 1002", expect="ACCEPT OUT_OF_ORDER_BEACON"),
        ],
    )
    # SEQ-003: newer means newer in sequence AND in generation time
    yield case(
        "SEQ-003",
        ("BEL-001",),
        "a beacon newer in sequence but of the same generation time does not update belief: OUT_OF_ORDER_BEACON",
        [
            rx(env.beacon(OPERATOR, t, 1), t, "beacon seq 1 at T0", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t, 2), t + 10 * MS, "beacon seq 2, also generated at T0", expect="ACCEPT OUT_OF_ORDER_BEACON"),
            query("neighbors", t + 10 * MS, expect="neighbors: 1002 seq 1 limited"),
        ],
        BQ,
    )
    # SEQ-001: serial order over 16 bits, the half range exactly
    for first, second, verdict in ((100, 100 + 20_000, "ACCEPT OK"), (100, 100 + 32_767, "ACCEPT OK"), (100, 100 + 40_000, "ACCEPT OUT_OF_ORDER_BEACON"), (40_000, 100, "ACCEPT OK")):
        yield case(
            "SEQ-001",
            ("SEQ-003",),
            f"beacon sequence {first} then {second} ({(second - first) % 65536} ahead in 16-bit serial order): {verdict.split()[-1]}",
            [
                rx(env.beacon(OPERATOR, t, first), t, f"beacon seq {first}", expect="ACCEPT OK"),
                rx(env.beacon(OPERATOR, t + 100 * MS, second), t + 100 * MS, f"beacon seq {second}", expect=verdict),
                query("neighbors", t + 100 * MS, "the belief is the newer beacon's", expect=f"neighbors: 1002 seq {second if verdict.endswith('OK') else first} limited"),
            ],
            BQ,
        )

    # -- RPL-004 / RPL-003: the replay memory's bounds -----------------------------------------
    per4 = {"replay_per_sender": 4}
    bs = [env.beacon(OPERATOR, t + i * 10 * MS, i + 1, validityMs=5000) for i in range(5)]
    yield case(
        "RPL-004",
        (),
        "with 4 replay keys per sender, 4 keys fit: an unseen older frame is not a replay (OUT_OF_ORDER_BEACON), a seen one is",
        [rx(b, t + i * 10 * MS, f"beacon seq {i + 1}", expect="ACCEPT OK") for i, b in enumerate(bs[:4])]
        + [
            rx(env.beacon(OPERATOR, t - 5 * MS, 9, validityMs=5000), t + 40 * MS, "an unseen beacon generated before all of them", expect="ACCEPT OUT_OF_ORDER_BEACON"),
            rx(bs[0], t + 50 * MS, "beacon seq 1 again", expect="REJECT REPLAYED_SPDU"),
        ],
        B,
        per4,
    )
    yield case(
        "RPL-004",
        (),
        "with 4 keys per sender, the fifth drops the two oldest and raises the floor to the second: unseen frames at or below it are refused, above it not",
        [rx(b, t + i * 10 * MS, f"beacon seq {i + 1}", expect="ACCEPT OK") for i, b in enumerate(bs)]
        + [
            rx(env.beacon(OPERATOR, t + 10 * MS, 20, validityMs=5000), t + 50 * MS, "unseen, generated at the floor (T0 + 10 ms)", expect="REJECT REPLAYED_SPDU"),
            rx(env.beacon(OPERATOR, t + 11 * MS, 21, validityMs=5000), t + 51 * MS, "unseen, generated 1 ms above the floor", expect="ACCEPT OUT_OF_ORDER_BEACON"),
            rx(bs[2], t + 52 * MS, "beacon seq 3 again (kept)", expect="REJECT REPLAYED_SPDU"),
            rx(bs[4], t + 53 * MS, "beacon seq 5 again (kept)", expect="REJECT REPLAYED_SPDU"),
        ],
        B,
        per4,
    )
    two = {"max_senders": 2}
    yield case(
        "RPL-004",
        ("SEQ-004",),
        "with memory for 2 senders, two senders fit: an unseen frame of the first, as old as its last, is not a replay",
        [
            rx(env.beacon(OPERATOR, t, 1), t, "1002 seq 1", expect="ACCEPT OK"),
            rx(env.beacon(PEER, t + 10 * MS, 1), t + 10 * MS, "1003 seq 1", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t, 5), t + 20 * MS, "1002 seq 5, generated at T0 too (unseen)", expect="ACCEPT OUT_OF_ORDER_BEACON"),
        ],
        B,
        two,
    )
    yield case(
        "RPL-004",
        (),
        "with memory for 2 senders, a third evicts the least recently heard; an unseen frame of the evicted sender no newer than its last is refused (floor)",
        [
            rx(env.beacon(OPERATOR, t, 1), t, "1002 seq 1", expect="ACCEPT OK"),
            rx(env.beacon(PEER, t + 10 * MS, 1), t + 10 * MS, "1003 seq 1", expect="ACCEPT OK"),
            rx(env.beacon(PEER2, t + 20 * MS, 1, signer="certificate"), t + 20 * MS, "1004 seq 1: 1002 is evicted", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t, 5), t + 30 * MS, "1002 seq 5, generated at T0 (unseen, at the floor)", expect="REJECT REPLAYED_SPDU"),
            rx(env.beacon(PEER2, t + 20 * MS, 7), t + 40 * MS, "1004 seq 7 at 1004's last time (unseen; 1004 is remembered)", expect="ACCEPT OUT_OF_ORDER_BEACON"),
        ],
        B,
        two,
    )
    yield case(
        "RPL-004",
        ("RPL-003",),
        "an evicted sender's floor outlives a purge inside the window: its unseen frame at the floor is still refused 700 ms later",
        [
            rx(env.beacon(OPERATOR, t, 1), t, "1002 seq 1", expect="ACCEPT OK"),
            rx(env.beacon(PEER, t + 10 * MS, 1), t + 10 * MS, "1003 seq 1", expect="ACCEPT OK"),
            rx(env.beacon(PEER2, t + 20 * MS, 1, signer="certificate"), t + 20 * MS, "1004 seq 1: 1002 is evicted", expect="ACCEPT OK"),
            rx(env.beacon(PEER, t + 600 * MS, 2), t + 600 * MS, "1003 seq 2, 600 ms later (the memory is purged)", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t, 5), t + 700 * MS, "1002 seq 5, generated at T0 (unseen, at the floor)", expect="REJECT REPLAYED_SPDU"),
        ],
        B,
        two,
    )
    # a shrink that the window alone brings back to the bound raises no floor
    yield case(
        "RPL-004",
        ("RPL-003",),
        "with 4 keys per sender, a fifth key when one of them is older than the window drops that one only: no floor, an unseen frame is not a replay",
        [
            rx(env.beacon(OPERATOR, t, 1, validityMs=5000), t, "1002 seq 1 at T0", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 1900 * MS, 2), t + 1900 * MS, "seq 2 at +1.9 s (the memory is purged: seq 1 is kept)", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 1950 * MS, 3), t + 1950 * MS, "seq 3", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 1990 * MS, 4), t + 1990 * MS, "seq 4", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 2050 * MS, 5), t + 2050 * MS, "seq 5 at +2.05 s: seq 1 is out of the window", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 1900 * MS, 9), t + 2060 * MS, "seq 9 generated at +1.9 s (unseen)", expect="ACCEPT OUT_OF_ORDER_BEACON"),
        ],
        B,
        per4,
    )
    yield case(
        "SEQ-004",
        ("RPL-004",),
        "with memory for 2 senders (4 sequence entries), a fifth entry evicts the least recently heard one, not the newest",
        [
            rx(env.beacon(OPERATOR, t, 9), t, "1002 beacon seq 9", expect="ACCEPT OK"),
            rx(env.beacon(PEER, t + 10 * MS, 9), t + 10 * MS, "1003 beacon seq 9", expect="ACCEPT OK"),
            rx(P(t + 20 * MS, 1), t + 20 * MS, "1002 PROPOSE seq 1", expect="ACCEPT OK"),
            rx(env.coordination("propose", PEER, t + 30 * MS, 1, participants=(PEER, IUT_ID), txid=9), t + 30 * MS, "1003 PROPOSE seq 1", expect="ACCEPT OK"),
            rx(env.beacon(PEER2, t + 40 * MS, 9, signer="certificate"), t + 40 * MS, "1004 beacon seq 9: the fifth entry", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 50 * MS, 3), t + 50 * MS, "1002 beacon seq 3: its entry was evicted, so it starts afresh", expect="ACCEPT OK"),
            rx(env.beacon(PEER2, t + 60 * MS, 3), t + 60 * MS, "1004 beacon seq 3: still remembered", expect="ACCEPT OUT_OF_ORDER_BEACON"),
        ],
        RX_ALL,
        two,
    )
    yield case(
        "SEQ-004",
        ("RPL-004",),
        "with memory for 2 senders, sequence memory holds both classes of both: an older beacon of the first is still OUT_OF_ORDER_BEACON",
        [
            rx(env.beacon(OPERATOR, t, 9), t, "1002 beacon seq 9", expect="ACCEPT OK"),
            rx(env.beacon(PEER, t + 10 * MS, 9), t + 10 * MS, "1003 beacon seq 9", expect="ACCEPT OK"),
            rx(P(t + 20 * MS, 1), t + 20 * MS, "1002 PROPOSE seq 1", expect="ACCEPT OK"),
            rx(env.coordination("propose", PEER, t + 30 * MS, 1, participants=(PEER, IUT_ID), txid=9), t + 30 * MS, "1003 PROPOSE seq 1", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 40 * MS, 3), t + 40 * MS, "1002 beacon seq 3", expect="ACCEPT OUT_OF_ORDER_BEACON"),
        ],
        RX_ALL,
        two,
    )
    # RPL-003: the memory covers the whole window; a key exactly window-old is
    # still held when the memory is purged
    C = lambda t_, seq, txid: env.coordination("propose", OPERATOR, t_, seq, txid=txid, participants=(OPERATOR, PEER), validity_ms=5000)  # noqa: E731
    pa = C(t, 1, 7)
    yield case(
        "RPL-003",
        ("RPL-001",),
        "a PROPOSE replayed exactly 2000 ms later (its maximum age) is REPLAYED_SPDU: the purge at that instant keeps a key as old as the window",
        [rx(pa, t, "PROPOSE txid 7 at T0", expect="ACCEPT OK"), rx(pa, t + 2 * S, "the same frame 2000 ms later", expect="REJECT REPLAYED_SPDU")],
        RX_ALL,
    )
    pb, pc = C(t, 2, 8), C(t + 500 * MS, 3, 9)
    yield case(
        "RPL-003",
        ("RPL-001",),
        "with keys older than, exactly as old as and younger than the window, the purge drops only the older: the one exactly window-old is still a replay",
        [
            rx(C(t - 1 * MS, 1, 7), t - 1 * MS, "PROPOSE txid 7 at T0 - 1 ms", expect="ACCEPT OK"),
            rx(pb, t, "PROPOSE txid 8 at T0", expect="ACCEPT OK"),
            rx(pc, t + 500 * MS, "PROPOSE txid 9 at T0 + 500 ms", expect="ACCEPT OK"),
            rx(pb, t + 2 * S, "txid 8 again, 2000 ms after it", expect="REJECT REPLAYED_SPDU"),
        ],
        RX_ALL,
    )
    # a frame generated at the very origin of Time64 (2004-01-01) is no replay
    # of anything: the signer's ticket is not valid then
    yield Case(
        ids("RPL-001"),
        F,
        ("RPL-001", "TRU-003", "RCV-010"),
        "at Time64 0 (2004-01-01T00:00:00) a fresh beacon is judged by its ticket (not yet valid), never as a replay",
        (rx(env.beacon(OPERATOR, 0, 1), 0, "beacon generated and received at Time64 0", expect="REJECT CERTIFICATE_NOT_YET_VALID"),),
        B,
    )

    # -- LIF-012 / LIF-008: the transaction table's bound and retention ----------------------
    A = lambda t_, seq, txid: env.coordination("abort", OPERATOR, t_, seq, txid=txid, participants=(OPERATOR, PEER))  # noqa: E731
    QT = RX_ALL + ("query.transactions",)
    yield case(
        "LIF-012",
        ("LIF-008",),
        "with room for one transaction, a terminal one makes room: PROPOSE, ABORT, another PROPOSE is accepted and replaces it",
        [
            rx(P(t, 1, txid=7), t, "PROPOSE txid 7", expect="ACCEPT OK"),
            rx(A(t + 10 * MS, 2, 7), t + 10 * MS, "ABORT txid 7 by its initiator", expect="ACCEPT OK"),
            rx(P(t + 20 * MS, 3, txid=8), t + 20 * MS, "PROPOSE txid 8", expect="ACCEPT OK"),
            query("transactions", t + 20 * MS, expect="transactions: 1002/8 proposed"),
            tick(t + 1100 * MS, "past both proposals' timeouts: only the one held expires", expect="expired: transaction 1002/8"),
        ],
        QT + ("timers",),
        {"max_transactions": 1},
    )
    yield case(
        "LIF-012",
        ("LIF-008",),
        "with room left, a terminal transaction is kept (retained), not evicted",
        [
            rx(P(t, 1, txid=7), t, "PROPOSE txid 7", expect="ACCEPT OK"),
            rx(A(t + 10 * MS, 2, 7), t + 10 * MS, "ABORT txid 7", expect="ACCEPT OK"),
            rx(P(t + 20 * MS, 3, txid=8), t + 20 * MS, "PROPOSE txid 8", expect="ACCEPT OK"),
            query("transactions", t + 20 * MS, expect="transactions: 1002/7 aborted; 1002/8 proposed"),
        ],
        QT,
        {"max_transactions": 3},
    )
    yield case(
        "LIF-012",
        ("LIF-008",),
        "with room for two, the oldest terminal transaction makes room, not the newest",
        [
            rx(P(t, 1, txid=7), t, "PROPOSE txid 7", expect="ACCEPT OK"),
            rx(A(t + 10 * MS, 2, 7), t + 10 * MS, "ABORT txid 7", expect="ACCEPT OK"),
            rx(P(t + 20 * MS, 3, txid=8), t + 20 * MS, "PROPOSE txid 8", expect="ACCEPT OK"),
            rx(A(t + 30 * MS, 4, 8), t + 30 * MS, "ABORT txid 8", expect="ACCEPT OK"),
            rx(P(t + 40 * MS, 5, txid=9), t + 40 * MS, "PROPOSE txid 9", expect="ACCEPT OK"),
            query("transactions", t + 40 * MS, expect="transactions: 1002/8 aborted; 1002/9 proposed"),
        ],
        QT,
        {"max_transactions": 2},
    )
    for at, listed, again in (
        (60_000 * MS - US, "transactions: 1002/7 aborted", "REJECT TRANSACTION_ID_REUSED"),
        (60_000 * MS, "transactions: none", "ACCEPT OK"),
    ):
        ended = t + 100 * MS
        yield case(
            "LIF-008",
            ("LIF-012",),
            f"a transaction ended at T0 + 100 ms is retained {_ms(at)} later {'(its ID still taken)' if again.startswith('REJECT') else '... no longer: retention 60000 ms (its ID free again)'}",
            [
                rx(P(t, 1, txid=7), t, "PROPOSE txid 7", expect="ACCEPT OK"),
                rx(A(ended, 2, 7), ended, "ABORT txid 7", expect="ACCEPT OK"),
                tick(ended + at, f"{_ms(at)} after it ended", expect="expired: none"),
                query("transactions", ended + at, expect=listed),
                rx(P(ended + at, 3, txid=7, not_before=ended + at), ended + at, "PROPOSE txid 7 again", expect=again),
            ],
            QT + ("timers",),
        )

    # -- TRU-007 / PKI-012: each function bit on its own -----------------------------------
    from .env import HAZARD_ONLY_ID, V2_SSP_ID

    H = lambda fn, t_, seq, txid: env.coordination("propose", HAZARD_ONLY_ID, t_, seq, function=fn, txid=txid, participants=(HAZARD_ONLY_ID, IUT_ID))  # noqa: E731
    yield case(
        "TRU-007",
        ("PKI-010",),
        "a ticket whose SSP grants hazardClear only (01 01) may propose hazardClear and not yieldPass (the first bit)",
        [
            rx(H("yieldPass", t, 1, 1), t, "yieldPass PROPOSE of 1015", expect="REJECT FUNCTION_NOT_PERMITTED_BY_SSP"),
            rx(H("hazardClear", t + 10 * MS, 2, 2), t + 10 * MS, "hazardClear PROPOSE of 1015", expect="ACCEPT OK"),
            query("transactions", t + 10 * MS, expect="transactions: 1015/2 proposed"),
        ],
        QT,
    )
    yield case(
        "PKI-012",
        ("TRU-007",),
        "an SSP of another version grants no function, not even the last bit's: hazardClear of 1012 (SSP 02 FF) is refused",
        [rx(env.coordination("propose", V2_SSP_ID, t, 1, function="hazardClear", participants=(V2_SSP_ID, IUT_ID)), t, "hazardClear PROPOSE of 1012", expect="REJECT FUNCTION_NOT_PERMITTED_BY_SSP")],
        RX_ALL,
    )

    # -- interactions: two classes from one sender, two transactions ------------------------
    yield case(
        "SEQ-004",
        ("SEQ-002", "SEQ-003"),
        "beacon and coordination sequence numbers are separate counters: a PROPOSE seq 1 after beacon seq 9 is in order",
        [rx(env.beacon(OPERATOR, t, 9), t, "beacon seq 9", expect="ACCEPT OK"), rx(P(t + 10 * MS, 1), t + 10 * MS, "PROPOSE seq 1", expect="ACCEPT OK"), rx(env.beacon(OPERATOR, t + 20 * MS, 10), t + 20 * MS, "beacon seq 10", expect="ACCEPT OK")],
        RX_ALL,
    )
    yield case(
        "RLV-002",
        ("RPL-001",),
        "a beacon and a PROPOSE of one sender with the same generation time and sequence number are not replays of each other",
        [rx(env.beacon(OPERATOR, t, 1), t, "beacon seq 1 at T0", expect="ACCEPT OK"), rx(P(t, 1), t, "PROPOSE seq 1 at T0", expect="ACCEPT OK")],
        RX_ALL,
    )
    yield case(
        "LIF-006",
        ("LIF-009",),
        "two transactions expire each at its own end: a 1 s window and a 3 s window",
        [
            rx(P(t, 1, txid=7, validity_ms=3000), t, "PROPOSE txid 7, 3 s window", expect="ACCEPT OK"),
            rx(by("commit", PEER, t + 100 * MS, 1, txid=7, validity_ms=3000), t + 100 * MS, "COMMIT txid 7", expect="ACCEPT OK"),
            rx(P(t + 200 * MS, 2, txid=8, validity_ms=1000), t + 200 * MS, "PROPOSE txid 8, 1 s window", expect="ACCEPT OK"),
            tick(t + 1001 * MS, "1001 ms: txid 8 ends", expect="expired: transaction 1002/8"),
            query("transactions", t + 1001 * MS, expect="transactions: 1002/7 committed; 1002/8 expired"),
            tick(t + 3001 * MS, "3001 ms: txid 7 ends", expect="expired: transaction 1002/7"),
        ],
        TR,
    )


# -- rules no case checked before (issue 15, item 5) --------------------------------------


def _with_carried(env: Environment, sid: int, t: int, seq: int, cert_coer: bytes) -> bytes:
    """A certificate-signed beacon of ``sid`` carrying ``cert_coer`` as its
    signer (signed with ``sid``'s key, the signature input naming that
    certificate)."""
    from v2vproto import codec
    from v2vproto.security import Credential, sign_data
    from v2vproto.security.certificates import Certificate

    cred = env.credentials[sid]
    fake = Credential(Certificate.from_bytes(cert_coer), cred.private_key)
    return sign_data(codec.encode_pdu(env.beacon_value(sid, t, seq)), credential=fake, generation_time=t, signer="certificate")


def coverage_family(env: Environment) -> Iterator[Case]:
    F = "coverage"
    t = T0
    BQ = ("rx.beacon", "query.neighbors")
    ids = CaseIds({**_FIRST_FREE, "ENC-001": "a", "ENC-006": "a", "GEN-001": "a", "PKI-001": "a", "PKI-002": "a", "SEC-012": "c", "SEC-013": "a", "SEC-014": "a", "TIM-003": "a"})
    B = ("rx.beacon",)

    def case(rule: str, rules: tuple[str, ...], description: str, steps: list[Step], requires: tuple[str, ...] = B) -> Case:
        return Case(ids(rule), F, (rule, *rules), description, tuple(steps), requires)

    # ENC-001: the payload is UPER; the same value in aligned PER is not a V2vPdu
    import asn1tools

    from v2vproto._resources import resource_path

    aper = asn1tools.compile_files([str(resource_path("asn1", "V2V-Tactical.asn"))], "per")
    value = env.beacon_value(OPERATOR, t, 1)
    aligned = bytes(aper.encode("V2vPdu", {"protocolVersion": 1, "message": value}))
    yield case("ENC-001", ("RCV-007",), "an authentic beacon whose V2vPdu is encoded in aligned PER, not UPER, is rejected", [rx(env.sign(aligned, OPERATOR, t), t, "V2vPdu in APER, signed: its header fields read wrong", expect="REJECT INCONSISTENT_PAYLOAD"), query("neighbors", t, expect="neighbors: none")], BQ := ("rx.beacon", "query.neighbors"))

    # ENC-006: the JSON form (JER) of a trigger's state; a field of the wrong type is refused
    from .families import _own_state

    state = _own_state(env, t)
    bad = {**state, "stationId": "1001"}
    misspelled = {k if k != "validityMs" else "validityMS": v for k, v in state.items()}
    yield case(
        "ENC-006",
        ("IUT-017", "ENC-020"),
        "a trigger whose beacon state (JER) has a field of the wrong type, or a member the type does not define, is refused; the right one is emitted",
        [
            Step("trigger", {"time": t, "action": "beacon", "state": bad}, "test", "state.stationId as a string", expect="refused BAD_REQUEST"),
            Step("trigger", {"time": t, "action": "beacon", "state": misspelled}, "test", "state.validityMS (misspelled)", expect="refused BAD_REQUEST"),
            trigger("beacon", t, "the same state, stationId an integer", ("count", "encoding", "identity"), expect="frames 1", state=state),
        ],
        ("tx.beacon",),
    )

    # GEN-001: both channels, one PDU type, one sender
    yield case(
        "GEN-001",
        ("MSG-001",),
        "a beacon and a coordination message of one sender, both V2vPdu in signed envelopes, are each taken on their own channel",
        [
            rx(env.beacon(OPERATOR, t, 1), t, "beacon seq 1", expect="ACCEPT OK"),
            rx(env.coordination("propose", OPERATOR, t + 10 * MS, 1, participants=(OPERATOR, IUT_ID)), t + 10 * MS, "PROPOSE seq 1", expect="ACCEPT OK"),
            query("neighbors", t + 10 * MS, expect="neighbors: 1002 seq 1 limited"),
            query("transactions", t + 10 * MS, expect="transactions: 1002/7 proposed"),
        ],
        RX_ALL + ("query.neighbors", "query.transactions"),
    )

    # PKI-001: an explicit certificate of version 3 only
    ticket = env.credentials[PEER2].certificate.coer
    yield case(
        "PKI-001",
        ("TRU-001",),
        "a carried ticket of version 2, or of type implicit, is INVALID_CERTIFICATE; the same ticket, explicit and of version 3, is accepted",
        [
            # octet 0 of the COER is the SEQUENCE preamble, 1 the version, 2 the type
            rx(env.beacon(PEER2, t, 1, signer="certificate").replace(ticket, ticket[:1] + b"\x02" + ticket[2:]), t, "certificate-signed beacon of 1004, its ticket's version 2", expect="REJECT INVALID_CERTIFICATE"),
            rx(env.beacon(PEER2, t + 5 * MS, 2, signer="certificate").replace(ticket, ticket[:2] + b"\x01" + ticket[3:]), t + 5 * MS, "the same, type implicit", expect="REJECT INVALID_CERTIFICATE"),
            rx(env.beacon(PEER2, t + 10 * MS, 3, signer="certificate"), t + 10 * MS, "the same, explicit, version 3", expect="ACCEPT OK"),
        ],
    )

    # PKI-002: the issuer's signature is over (tbs, the issuer certificate's COER)
    from v2vproto.security.crypto import sign_1609

    cert = env.credentials[PEER2].certificate
    r, s = sign_1609(env.main.aa.private_key, cert.tbs_octets, b"")
    wrong_input = ticket[:-64] + r + s
    yield case(
        "PKI-002",
        ("PKI-023", "TRU-002"),
        "a ticket signed by its CA over the empty string as C (as if self-signed) instead of the CA certificate's COER is rejected",
        [rx(_with_carried(env, PEER2, t, 1, wrong_input), t, "certificate-signed beacon of 1004, ticket signed with C = ''", expect="REJECT CRYPTO_VERIFICATION_FAILURE"), query("neighbors", t, expect="neighbors: none")],
        BQ,
    )

    # SEC-012: rSig forms; SEC-013: HashedId8 is the last 8 octets of SHA-256
    good = env.beacon(OPERATOR, t, 1)
    fill = good[:-65] + b"\x81" + good[-64:-32]  # rSig "fill" (NULL): no r at all
    yield case("SEC-012", (), "an rSig of the fill alternative (no r) is rejected", [rx(fill, t, "rSig CHOICE fill", expect="REJECT INVALID_INPUT")])
    yield case("SEC-012", ("TX-003",), "an emitted beacon's rSig is x-only", [trigger("beacon", t, "emit a beacon", ("count", "encoding", "rsig"), expect="frames 1", state=state)], ("tx.beacon",))
    import hashlib

    cred = env.credentials[OPERATOR]
    head = hashlib.sha256(cred.certificate.coer).digest()[:8]
    at = good.find(cred.hashed_id8)
    yield case(
        "SEC-013",
        ("TRU-001",),
        "a digest that is the first 8 octets of SHA-256 (not the last) names no certificate: CERTIFICATE_NOT_FOUND",
        [rx(good[:at] + head + good[at + 8 :], t, "signer digest = SHA-256(ticket)[0:8]", expect="REJECT CERTIFICATE_NOT_FOUND"), rx(good, t + 10 * MS, "the right digest", expect="ACCEPT OK")],
    )
    # SEC-001 (canonical COER): a length determinant in the long form for a
    # length below 128 is not the canonical encoding (the case is SEC-002's:
    # the envelope does not parse)
    n = good[6]
    ids.start_at("SEC-002", "g")  # a..f: families.py and canonical.py
    yield case(
        "SEC-002",
        ("SEC-001",),
        "the V2vPdu's OER length in the long form (81 nn) for a length below 128 is not canonical COER: INVALID_INPUT",
        [rx(good[:6] + bytes((0x81, n)) + good[7:], t, f"length 81 {n:02x} instead of {n:02x}", expect="REJECT INVALID_INPUT"), rx(good, t + 10 * MS, "the canonical frame", expect="ACCEPT OK")],
    )
    # SEC-014: a header with every optional component is sliced right
    full = env.sign(env.beacon_value(OPERATOR, t, 1), OPERATOR, t, expiry_time=t + 500 * MS, generation_location=(473977000, 85456000, 5200))
    yield case("SEC-014", ("SEC-005",), "a header with generationTime, expiryTime and generationLocation is verified over the octets as sent: ACCEPT", [rx(full, t + 10 * MS, "header with all three optional components", expect="ACCEPT OK")])
    # TIM-003: TimestampMs = Time64 div 1000, never rounded
    yield case(
        "TIM-003",
        ("MSG-013",),
        "an envelope generationTime 999 µs into a millisecond goes with the payload's millisecond (div), not the next (rounding)",
        [
            rx(env.beacon(OPERATOR, t, 1, envelope_time=t + 999), t + 999, "envelope T0 + 999 µs, payload T0 ms", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 1000, 2, envelope_time=t + 1999), t + 1999, "envelope T0 + 1999 µs, payload T0 + 1 ms", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 2000, 3, envelope_time=t + 1999 + 1000), t + 3000, "envelope T0 + 2999 µs, payload T0 + 2 ms", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 4000, 4, envelope_time=t + 3999 + 2), t + 4001, "envelope T0 + 4001 µs, payload T0 + 4 ms", expect="ACCEPT OK"),
            rx(env.beacon(OPERATOR, t + 6000, 5, envelope_time=t + 5500), t + 5500, "envelope T0 + 5500 µs, payload T0 + 6 ms (rounded)", expect="REJECT INCONSISTENT_PAYLOAD"),
        ],
    )
