"""Cases the mutation analysis of the station asked for (issue 15, items 1-2).

``v2v conformance mutate`` over ``v2vproto/station/`` left survivors where no
case stood at a rule's number, on both sides of it, or where a rule was never
applied to one of the classes, roles or instants it names.  Each case here
pins one of those down, with every expectation stated on its step (``expect=``,
:mod:`.expect`) from the spec's numbers, never copied from the oracle:

- the send scheduler (spec/congestion.md): each class's CR_limit at each
  loaded CBR range, met and missed ([CNG-012] ladders, several transmit
  opportunities at one instant each reporting another CBR); the airtime
  formula and the budget's "at most" to the microsecond ([CNG-011]); the CR
  window's edge, (t - 1000 ms, t]; the CBR report's 1000 ms life
  ([CNG-010]); the adapted beacon interval at 0.30, 0.40, 0.55, 0.90 and for
  a raised beacon ([CNG-020], [CNG-002]); the queue delay and a frame's own
  validity as the last instant on air ([CNG-032]); CLEAR and raised beacons
  in the class order ([CNG-001], [CNG-030]); the queue bound's victim
  ([CNG-033]);
- relayed hazards (spec/hazards.md): the relay maximum age and the future
  tolerance at their edges, the origin's notAfter in ms, relays and origins
  of the wrong form, a certificate-signed origin, a forged origin that must
  not teach a certificate, and the 256-hazard table ([HAZ-003]..[HAZ-014]);
- the station: two pending proposals expiring in turn [LIF-005], the
  certificate period on the send side [TX-005], a configured beacon
  interval [TX-001], and the send counters' first values [TX-002], [TX-006].

Case IDs take letters from ``m`` on (``<RULE>-m``, ``-n``, ...), so that
cases other branches add to the same rules in parallel never collide.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

from v2vproto import codec, messages
from v2vproto.codec import decode_pdu
from v2vproto.security import parse_envelope
from v2vproto.security.time import iso_to_time64

from ..caseids import CaseIds
from ..model import Case, Step
from .env import IUT_ID, MS, OPERATOR, PEER, PEER2, S, T0, Environment
from .families import RX_ALL, _own_state, flip, pre, query, rx, tick, trigger

__all__ = ["MUT_STATION_CHECKS", "mut_station_family"]

US = 1
Problem = tuple[str, str]

# -- transmit checks: the send counters' values [TX-002], [TX-006] -----------------------


def _counters(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    """Sequence numbers start at 0 per class [TX-002]; a PROPOSE's transaction
    ID counts up from 0 [TX-006]; a COMMIT / ABORT / CLEAR names the
    transaction the trigger asked for."""
    problems: list[Problem] = []
    seen = state.setdefault("mut_first_seq", set())
    for i, f in enumerate(frames):
        kind, body = decode_pdu(parse_envelope(f).payload)
        if kind not in seen:
            seen.add(kind)
            if body["sequenceNumber"] != 0:
                problems.append(("TX-002", f"frame {i}: the first {kind} has sequence {body['sequenceNumber']}, a counter starts at 0"))
        if kind != "coordination":
            continue
        key = (body["initiator"], body["transactionId"])
        if body["lifecycle"] == "propose":
            want = (IUT_ID, state.get("mut_next_txid", 0))
            state["mut_next_txid"] = want[1] + 1
        else:
            want = (int(step.fields["initiator"]), int(step.fields["transactionId"]))
        if key != want:
            problems.append(("TX-006", f"frame {i}: transaction {key}, expected {want}"))
    return problems


#: name -> check, registered into the transmit checks (conformance.cases.txchecks.TX_CHECKS).
MUT_STATION_CHECKS = {"mut-counters": _counters}

# -- congestion helpers --------------------------------------------------------------------

TXQ = ("tx.beacon", "tx.coordination", "tx.congestion")
#: the congestion family's checks but the budget one, which counts direct sends (here far
#: beyond a budget, on purpose) as if the scheduler had sent them; how many frames
#: go is what "cng-work" compares with the oracle's scheduler
SEND = ("encoding", "signature", "cng-load", "cng-order", "cng-late", "cng-work")
QUEUED = ("count", "cng-load")
DIRECT = ("count", "encoding", "cng-load")
BEACON = ("count", "encoding", "signature", "identity", "cng-load")

#: CR_limit (µs of the 1000 ms window) per class and CBR range 1..4 [CNG-012]
#: (range 0, below CBR 0.30, is unlimited), written from spec/congestion.md.
LIMIT_US = {
    1: (None, 1_000_000, 1_000_000, 40_000, 30_000),
    2: (None, 40_000, 30_000, 20_000, 10_000),
    3: (None, 30_000, 20_000, 10_000, 6_000),
    4: (None, 20_000, 10_000, 6_000, 4_000),
}
#: a CBR inside each range 4, 3, 2, 1, most restrictive first
LADDER = ((4, 0.9), (3, 0.7), (2, 0.55), (1, 0.4))


def airtime(n: int) -> int:
    """[CNG-011]: 100 µs plus the octets at 6 Mbit/s, rounded up."""
    return 100 + -(-8 * n // 6)


def mut_station_family(env: Environment) -> Iterator[Case]:
    global _ID
    _ID = CaseIds(default="m")  # each build numbers from m again
    yield from _scheduler_cases(env)
    yield from _hazard_cases(env)
    yield from _station_cases(env)
    yield from _peek_cases(env)
    yield from _replay_cases(env)


_ID = CaseIds(default="m")
F = "mut-station"


def _case(rule: str, rules: tuple[str, ...], description: str, steps: list[Step], requires: tuple[str, ...] = ("rx.beacon",), parameters: dict[str, Any] | None = None) -> Case:
    return Case(_ID(rule), F, (rule, *rules), description, tuple(steps), requires, parameters or {})


def _scheduler_cases(env: Environment) -> Iterator[Case]:
    t = T0
    base = _own_state(env, t)
    tr_id, tr_anon = base["awareness"]["tracks"]
    wp = base["intent"]["waypoints"][0]

    def state(t_: int, tracks: int = 2, with_id: int = 1, waypoints: int = 2, **fields: Any) -> dict[str, Any]:
        """The IUT's own beacon state with ``tracks`` perception tracks (the first
        ``with_id`` naming a station) and ``waypoints`` intent waypoints: the
        knobs that set a beacon's size (UPER, one canonical encoding [ENC-001])."""
        s = copy.deepcopy(base)
        s["generationTime"] = t_ // MS
        s["awareness"]["tracks"] = [dict(tr_id, trackId=i, stationId=2000 + i) for i in range(with_id)] + [dict(tr_anon, trackId=i + with_id) for i in range(tracks - with_id)]
        s["intent"]["waypoints"] = [dict(wp, timeOffsetMs=1000 * (i + 1)) for i in range(waypoints)]
        s.update(fields)
        return s

    # the largest beacon: 16 tracks, each naming a station, 8 waypoints: 610
    # octets digest-signed (914 µs), 747 with the certificate (1096 µs)
    BIG = dict(tracks=16, with_id=16, waypoints=8)

    def beacon(t_: int, note: str, expect: str, *, queue: bool = False, cbr: float | None = 0.2, role: str = "test", size: dict[str, int] | None = None, **fields: Any) -> Step:
        extra: dict[str, Any] = {} if cbr is None else {"cbr": cbr}
        if queue:
            extra.update(queue=True, expectFrames=0)
        return trigger("beacon", t_, note, QUEUED if queue else BEACON, role, expect=expect, state=state(t_, **(size or {}), **fields), **extra)

    def transmit(t_: int, cbr: float, expect: str, note: str = "") -> Step:
        return trigger("transmit", t_, note or f"a transmission opportunity at CBR {cbr}", SEND, expect=expect, cbr=cbr)

    yield_params = codec.to_json("FunctionParameters", ("yieldPass", {"yielder": PEER, "passer": IUT_ID, "crossingPoint": {"latitude": 473_977_000, "longitude": 85_456_000, "altitude": 52_000}}))
    _, cont = messages.example_coordination("propose", "contingency")
    cont_params = codec.to_json("FunctionParameters", cont["parameters"])
    crowd = [IUT_ID] + [3000 + i for i in range(15)]
    seq_params = codec.to_json("FunctionParameters", ("sequencing", {"order": crowd, "spacingMs": 1000}))
    poly = ("contingency", {"kind": "propulsionFailure", "hazardZone": ("polygon", {"vertices": [{"latitude": 473_977_000 + i, "longitude": 85_456_000 + i} for i in range(12)], "floor": 0, "ceiling": 15_000})})
    poly_params = codec.to_json("FunctionParameters", poly)

    def propose(t_: int, note: str, expect: str, *, kind: str = "yield", queue: bool = False, role: str = "test", **fields: Any) -> Step:
        if kind == "yield":  # class 4, 157 octets
            body = dict(function="yieldPass", participants=[IUT_ID, PEER], resource={"kind": "crossing", "id": 12}, parameters=yield_params)
        elif kind == "bulk":  # class 4, sixteen stations: 262 octets (450 µs), 399 with the certificate (632 µs)
            body = dict(function="sequencing", participants=crowd, resource={"kind": "corridor", "id": 3}, parameters=seq_params)
        elif kind == "contingency":  # class 1, 154 octets
            body = dict(function="contingency", participants=[IUT_ID, PEER], resource={"kind": "zone", "id": 3}, parameters=cont_params)
        else:  # "bigcontingency": class 1, 296 octets (495 µs)
            body = dict(function="contingency", participants=crowd, resource={"kind": "zone", "id": 4}, parameters=poly_params)
        body.setdefault("durationMs", fields.pop("durationMs", 5000))
        if queue:
            return trigger("propose", t_, note, QUEUED, role, expect=expect, queue=True, expectFrames=0, **body, **fields)
        return trigger("propose", t_, note, DIRECT, role, expect=expect, **body, **fields)

    def step(action: str, t_: int, note: str, expect: str, *, queue: bool = True, **fields: Any) -> Step:
        if queue:
            return trigger(action, t_, note, QUEUED, "test", expect=expect, queue=True, expectFrames=0, **fields)
        return trigger(action, t_, note, DIRECT, "test", expect=expect, **fields)

    # -- CNG-012: every class's CR_limit at every loaded range, met and missed ----------------
    # Direct-sent class-4 PROPOSEs (450 µs each, the first 632 µs with the
    # certificate [TX-005]) fill the window; at each level one frame of
    # classes 1..4 is queued and offered at CBR 0.9, 0.7, 0.55 and 0.4 at the
    # same instant: each goes at the first range whose limit, its class's
    # occupancy and its own airtime included, holds it [CNG-011], [CNG-012].
    # The expected counts follow from the table (LIMIT_US) and the frames'
    # airtimes: class 1 a 154-octet contingency PROPOSE (306 µs), class 2 the
    # ABORT of a sixteen-station PROPOSE (194 octets, 359 µs), class 3 a COMMIT
    # (157 octets, 310 µs), class 4 a yieldPass PROPOSE (157 octets, 310 µs).
    own = {1: 306, 2: 359, 3: 310, 4: 310}
    steps: list[Step] = []
    sent: list[tuple[int, int]] = []  # (class, airtime) sent in the window (all of this case)
    now = t
    for j in range(8):
        steps.append(pre(env.coordination("propose", OPERATOR, t, 1 + j, txid=40 + j, participants=(OPERATOR, IUT_ID)), t, f"1002 proposes transaction {40 + j} to the IUT (to commit to)", expect="ACCEPT OK"))
    bulk = 0
    txid = 0  # the IUT's next transaction ID (they count up from 0 over every PROPOSE [TX-006])
    bulk_txids: list[int] = []

    def occ(p: int) -> int:
        return sum(a for c, a in sent if c >= p)

    levels = (2_000, 5_000, 8_000, 15_000, 25_000, 35_000, 45_000)
    for k, level in enumerate(levels):
        now = t + 1 * MS + k * 110 * MS
        while occ(4) + 310 < level:
            steps.append(propose(now, f"sixteen-station PROPOSE {bulk}, sent at once", "frames 1", kind="bulk", role="preamble", **({"cbr": 0.2} if bulk == 0 else {})))
            sent.append((4, 632 if bulk == 0 else 450))
            bulk_txids.append(txid)
            bulk += 1
            txid += 1
            now += 100 * US
        queued = {
            1: propose(now, "a contingency PROPOSE, queued (class 1)", "frames 0", kind="contingency", queue=True),
            2: step("abort", now, f"ABORT of sixteen-station PROPOSE {k}, queued (class 2)", "frames 0", initiator=IUT_ID, transactionId=bulk_txids[k], reason="conflictDetected"),
            3: step("commit", now, f"COMMIT to (1002, {40 + k}), queued (class 3)", "frames 0", initiator=OPERATOR, transactionId=40 + k),
            4: propose(now, "a yieldPass PROPOSE, queued (class 4)", "frames 0", queue=True),
        }
        steps.extend(queued.values())
        txid += 2  # the contingency and the yieldPass PROPOSE
        waiting = [1, 2, 3, 4]
        for r, cbr in LADDER:
            go = []
            for p in waiting:
                if occ(p) + own[p] <= LIMIT_US[p][r]:
                    sent.append((p, own[p]))
                    go.append(p)
            waiting = [p for p in waiting if p not in go]
            steps.append(transmit(now, cbr, f"frames {len(go)}", f"level {k + 1} ({level // 1000} ms), CBR {cbr}: class(es) {go or 'none'} within their CR_limit"))
    now += 110 * MS
    steps += [
        propose(now, "a contingency PROPOSE, queued", "frames 0", kind="contingency", queue=True),
        transmit(now, 0.4, "frames 1", "at CBR 0.4 class 1 is not limited: it goes whatever the occupancy"),
        step("abort", now + 1 * MS, "an ABORT, queued (class 2)", "frames 0", initiator=IUT_ID, transactionId=bulk_txids[7], reason="conflictDetected"),
        step("commit", now + 1 * MS, "a COMMIT, queued (class 3)", "frames 0", initiator=OPERATOR, transactionId=47),
        transmit(now + 1 * MS, 0.2, "frames 2", "below CBR 0.30 nothing is limited: both go"),
    ]
    yield _case("CNG-012", ("CNG-011", "CNG-001"), "classes 1 to 4 at CBR 0.9, 0.7, 0.55, 0.4 as the window fills: each goes exactly while its CR_limit holds it", steps, TXQ + ("rx.coordination",))

    # class 5: only beacons count against it (610 octets, 914 µs; the first with the certificate, 1096 µs)
    steps = [
        beacon(t, "a large beacon, queued (first frame: certificate, 1096 µs)", "frames 0", queue=True, size=BIG),
        transmit(t, 0.9, "frames 1", "CBR 0.9: 1096 µs within class 5's 2 ms"),
        beacon(t + 50 * MS, "a large beacon, sent at once", "frames 1", size=BIG),
        beacon(t + 100 * MS, "a large beacon, queued", "frames 0", queue=True, size=BIG),
        transmit(t + 100 * MS, 0.9, "frames 0", "CBR 0.9: 2924 µs would exceed 2 ms"),
        transmit(t + 100 * MS, 0.7, "frames 1", "CBR 0.7: within 4 ms"),
        beacon(t + 150 * MS, "a large beacon, sent at once", "frames 1", size=BIG),
        beacon(t + 200 * MS, "a large beacon, queued", "frames 0", queue=True, size=BIG),
        transmit(t + 200 * MS, 0.9, "frames 0", "CBR 0.9: 4752 µs exceeds 2 ms"),
        transmit(t + 200 * MS, 0.7, "frames 0", "CBR 0.7: 4752 µs exceeds 4 ms"),
        transmit(t + 200 * MS, 0.55, "frames 1", "CBR 0.55: within 10 ms"),
    ]
    steps += [beacon(t + (250 + 50 * i) * MS, f"a large beacon, sent at once ({i + 6})", "frames 1", size=BIG) for i in range(5)]
    steps += [
        beacon(t + 500 * MS, "a large beacon, queued", "frames 0", queue=True, size=BIG),
        transmit(t + 500 * MS, 0.9, "frames 0", "CBR 0.9: 10236 µs exceeds 2 ms"),
        transmit(t + 500 * MS, 0.7, "frames 0", "CBR 0.7: exceeds 4 ms"),
        transmit(t + 500 * MS, 0.55, "frames 0", "CBR 0.55: 10236 µs exceeds 10 ms"),
        transmit(t + 500 * MS, 0.4, "frames 1", "CBR 0.4: within 20 ms"),
    ]
    yield _case("CNG-012", ("CNG-011", "CNG-020"), "class 5 (beacons) at CBR 0.9, 0.7, 0.55, 0.4 as its own traffic fills the window", steps, TXQ)

    # -- CNG-011 / CNG-012: the airtime formula and "would exceed" to the µs ---------------------
    # 312 octets (certificate) = 100 + 416 µs; 352 octets = 100 + 470 µs; 610 = 100 + 814: 2000 µs, class 5's limit at CBR 0.9
    yield _case("CNG-011", ("CNG-012",), "three beacons of exactly 2000 µs of air at CBR 0.9: the third fits class 5's 2 ms exactly and goes", [
        beacon(t, "a beacon of 1 track: 312 octets with the certificate (516 µs)", "frames 1", size=dict(tracks=1, with_id=1, waypoints=0)),
        beacon(t + 50 * MS, "a beacon of 5 tracks, 7 waypoints: 352 octets (570 µs)", "frames 1", size=dict(tracks=5, with_id=5, waypoints=7)),
        beacon(t + 100 * MS, "a large beacon, 610 octets (914 µs), queued", "frames 0", queue=True, size=BIG),
        transmit(t + 100 * MS, 0.9, "frames 1", "516 + 570 + 914 = 2000 µs: not more than the limit"),
    ], TXQ)
    # 290 octets (certificate) = 100 + 387; 375 = 100 + 500; 610 = 100 + 814: 2001 µs
    yield _case("CNG-011", ("CNG-012",), "three beacons of 2001 µs of air at CBR 0.9: the third would exceed class 5's 2 ms by 1 µs and waits", [
        beacon(t, "a beacon without tracks or waypoints: 290 octets with the certificate (487 µs)", "frames 1", size=dict(tracks=0, with_id=0, waypoints=0)),
        beacon(t + 50 * MS, "a beacon of 6 tracks (3 naming a station), 8 waypoints: 375 octets (600 µs)", "frames 1", size=dict(tracks=6, with_id=3, waypoints=8)),
        beacon(t + 100 * MS, "a large beacon, 610 octets (914 µs), queued", "frames 0", queue=True, size=BIG),
        transmit(t + 100 * MS, 0.9, "frames 0", "487 + 600 + 914 = 2001 µs: 1 µs over the limit"),
    ], TXQ)

    # -- CNG-011: the window is (t - 1000 ms, t] --------------------------------------------------
    yield _case("CNG-011", ("CNG-012",), "a beacon sent at t still counts at t + 999.999 ms and no longer at t + 1000 ms", [
        beacon(t, "a large beacon with the certificate (1096 µs), sent at once", "frames 1", size=BIG),
        beacon(t + 960 * MS, "a large beacon (914 µs), queued", "frames 0", queue=True, size=BIG),
        transmit(t + 1000 * MS - US, 0.9, "frames 0", "t + 999.999 ms: 1096 + 914 µs exceed class 5's 2 ms"),
        transmit(t + 1000 * MS, 0.9, "frames 1", "t + 1000 ms: the first beacon left the window"),
    ], TXQ)
    yield _case("CNG-011", ("CNG-012", "CNG-001"), "class-1 traffic does not use the class-4 budget: after 5 ms of contingency PROPOSEs at CBR 0.9 a yieldPass PROPOSE still goes", [
        *[propose(t + i * 10 * US, f"a large contingency PROPOSE {i}, sent at once (class 1)", "frames 1", kind="bigcontingency", role="preamble", **({"cbr": 0.9} if i == 0 else {})) for i in range(10)],
        propose(t + 1 * MS, "a yieldPass PROPOSE, queued (class 4, 310 µs)", "frames 0", queue=True),
        transmit(t + 1 * MS, 0.9, "frames 1", "class 4's occupancy counts classes 4 and 5 only"),
    ], TXQ)

    # -- CNG-010: a report is used for at most 1000 ms ----------------------------------------------
    yield _case("CNG-010", ("CNG-020",), "a CBR report exactly 1000 ms old is still in force; 1 µs later the default load applies", [
        propose(t, "a PROPOSE sent at once, reporting CBR 0.9", "frames 1", cbr=0.9, role="preamble"),
        beacon(t + 500 * MS, "the first beacon", "frames 1", cbr=None, role="preamble"),
        beacon(t + 1000 * MS, "a beacon 500 ms later, the report 1000 ms old: CBR 0.9, interval 600 ms", "refused BAD_REQUEST", cbr=None),
        beacon(t + 1000 * MS + US, "a beacon 500.001 ms later, the report older than 1000 ms: interval 50 ms", "frames 1", cbr=None),
    ], ("tx.beacon", "tx.coordination", "tx.congestion"))
    yield _case("CNG-010", (), "CBR 0 is a valid report, -0.1 and a boolean are not", [
        trigger("transmit", t, "CBR 0.0", SEND, expect="frames 0", cbr=0.0),
        trigger("transmit", t + 1 * MS, "CBR -0.1", SEND, expect="refused BAD_REQUEST", cbr=-0.1),
        trigger("transmit", t + 2 * MS, "CBR true", SEND, expect="refused BAD_REQUEST", cbr=True),
    ], ("tx.congestion",))

    # -- CNG-020 / CNG-002: the adapted interval at its edges ---------------------------------------
    for cbr, interval in ((0.30, 100), (0.40, 200), (0.55, 350), (0.9, 600)):
        yield _case("CNG-020", ("CNG-010",), f"at CBR {cbr} the interval is {interval} ms: a beacon {interval - 1}.999 ms after the last is refused, one {interval} ms after it is sent", [
            beacon(t, "a beacon", "frames 1", cbr=cbr, role="preamble"),
            beacon(t + interval * MS - US, f"a beacon {interval} ms - 1 µs later", "refused BAD_REQUEST", cbr=cbr),
            beacon(t + interval * MS, f"a beacon {interval} ms later", "frames 1", cbr=cbr),
        ], ("tx.beacon", "tx.congestion"))
    yield _case("CNG-002", ("CNG-020",), "at CBR 0.9 an emergency beacon keeps 100 ms: 99.999 ms after the last is refused, 100 ms is sent", [
        beacon(t, "an emergency beacon", "frames 1", cbr=0.9, role="preamble", operatingState="emergency"),
        beacon(t + 100 * MS - US, "an emergency beacon 100 ms - 1 µs later", "refused BAD_REQUEST", cbr=0.9, operatingState="emergency"),
        beacon(t + 100 * MS, "an emergency beacon 100 ms later", "frames 1", cbr=0.9, operatingState="emergency"),
    ], ("tx.beacon", "tx.congestion"))

    # -- CNG-032: the queue delay and the frame's own validity, each at its last instant ------------
    yield _case("CNG-032", (), "a queued frame goes at its generation + 100 ms, and is dropped 1 µs later", [
        propose(t, "PROPOSE 0, queued", "frames 0", queue=True, cbr=0.2),
        transmit(t + 100 * MS + US, 0.2, "frames 0", "100.001 ms after its generation: dropped"),
        propose(t + 200 * MS, "PROPOSE 1, queued", "frames 0", queue=True),
        transmit(t + 300 * MS, 0.2, "frames 1", "100 ms after its generation: sent"),
    ], TXQ)
    yield _case("CNG-032", ("RLV-005",), "a queued beacon of validityMs 50 goes until generation + 50.999 ms, never at + 51 ms", [
        beacon(t, "a beacon of validityMs 50, queued", "frames 0", queue=True, validityMs=50),
        transmit(t + 51 * MS - US, 0.2, "frames 1", "50.999 ms after generation: still valid"),
        beacon(t + 100 * MS, "a beacon of validityMs 50, queued", "frames 0", queue=True, validityMs=50),
        transmit(t + 151 * MS, 0.2, "frames 0", "51 ms after generation: past its validity, dropped"),
    ], TXQ)
    yield _case("CNG-032", ("MSG-031",), "a queued PROPOSE of a 50 ms window goes until generation + 50.999 ms, never at + 51 ms", [
        propose(t, "a PROPOSE of durationMs 50, queued", "frames 0", queue=True, durationMs=50, cbr=0.2),
        transmit(t + 51 * MS - US, 0.2, "frames 1", "50.999 ms after generation: notAfter is inclusive in ms"),
        propose(t + 100 * MS, "a PROPOSE of durationMs 50, queued", "frames 0", queue=True, durationMs=50),
        transmit(t + 151 * MS, 0.2, "frames 0", "51 ms after generation: past notAfter, dropped"),
    ], TXQ)

    # -- CNG-001 / CNG-030: CLEAR and raised beacons in the class order -----------------------------
    yield _case("CNG-030", ("CNG-001",), "a queued CLEAR (class 2) goes after a contingency PROPOSE and before a COMMIT, whatever the order they were queued in", [
        pre(env.coordination("propose", OPERATOR, t, 1, txid=7, participants=(OPERATOR, IUT_ID)), t, "1002 proposes transaction 7", expect="ACCEPT OK"),
        pre(env.coordination("propose", OPERATOR, t, 2, txid=8, participants=(OPERATOR, IUT_ID)), t, "1002 proposes transaction 8", expect="ACCEPT OK"),
        step("commit", t + 1 * MS, "the IUT commits to 7 at once", "frames 1", queue=False, initiator=OPERATOR, transactionId=7, cbr=0.2),
        step("commit", t + 2 * MS, "COMMIT to 8, queued (class 3)", "frames 0", initiator=OPERATOR, transactionId=8),
        step("clear", t + 3 * MS, "CLEAR of 7, queued (class 2)", "frames 0", initiator=OPERATOR, transactionId=7, outcome="completed"),
        propose(t + 4 * MS, "a contingency PROPOSE, queued (class 1)", "frames 0", kind="contingency", queue=True),
        transmit(t + 4 * MS, 0.2, "frames 3", "contingency, CLEAR, COMMIT (queued the other way round)"),
    ], TXQ + ("rx.coordination",))
    yield _case("CNG-002", ("CNG-030", "CNG-001"), "a queued emergency beacon (class 3) goes after an ABORT and before a PROPOSE queued ahead of it", [
        propose(t, "PROPOSE 0, sent at once", "frames 1", role="preamble", cbr=0.2),
        propose(t + 1 * MS, "PROPOSE 1, queued (class 4)", "frames 0", queue=True),
        beacon(t + 2 * MS, "an emergency beacon, queued (class 3)", "frames 0", queue=True, operatingState="emergency"),
        step("abort", t + 3 * MS, "ABORT of PROPOSE 0, queued (class 2)", "frames 0", initiator=IUT_ID, transactionId=0, reason="conflictDetected"),
        transmit(t + 3 * MS, 0.2, "frames 3", "ABORT, beacon, PROPOSE"),
    ], TXQ)

    # -- CNG-033: the newest frame of the lowest class is the one dropped --------------------------
    steps = [beacon(t, "beacon 1, queued (class 5)", "frames 0", queue=True)]
    steps += [propose(t + 50 * MS + i * 10 * US, f"PROPOSE {i}, queued", "frames 0", queue=True, role="preamble") for i in range(254)]
    steps += [
        beacon(t + 60 * MS, "beacon 2, queued (the 256th frame)", "frames 0", queue=True),
        propose(t + 61 * MS, "a contingency PROPOSE, queued (the 257th): beacon 2, the newest of class 5, is dropped", "frames 0", kind="contingency", queue=True),
        transmit(t + 105 * MS, 0.2, "frames 255", "beacon 1 lapsed at t + 100 ms; beacon 2 was dropped: the PROPOSEs and the contingency go"),
    ]
    yield _case("CNG-033", ("CNG-032",), "with 256 frames queued the newest beacon, not the oldest, makes room", steps, TXQ)


def _hazard_cases(env: Environment) -> Iterator[Case]:
    t = T0 + 40 * S
    zone = ("zone", 41)

    def zone_params(function: str, radius: int = 150) -> tuple[str, dict[str, Any]]:
        z = ("circle", {"center": {"latitude": 473_977_000, "longitude": 85_456_000}, "radiusM": radius, "floor": 0, "ceiling": 15_000})
        return ("contingency", {"kind": "propulsionFailure", "hazardZone": z}) if function == "contingency" else ("hazardClear", {"hazardZone": z})

    def origin(t_: int, seq: int, *, lifecycle: str = "propose", function: str = "contingency", sender: int = OPERATOR, txid: int = 20, validity_ms: int = 30_000, resource: Any = zone, not_before: int | None = None, signer: str = "digest") -> bytes:
        value = env.coordination_value(
            lifecycle, sender, t_, seq, txid=txid, function=function, participants=(sender,), resource=resource,
            parameters=zone_params(function), validity_ms=validity_ms, not_before=t_ if not_before is None else not_before,
        )
        if resource is None:
            del value[1]["resource"]
        return env.sign(value, sender, t_, signer=signer)

    def relay(of: bytes, by: int, t_: int, seq: int, *, lifecycle: str = "propose", originator: int = OPERATOR, resource: Any = zone, txid: int = 300, signer: str = "digest") -> bytes:
        value = env.coordination_value(
            lifecycle, by, t_, seq, txid=txid, function="contingency", participants=(by,), resource=resource,
            parameters=zone_params("contingency"), validity_ms=5_000, not_before=t_,
        )
        value[1]["hazardRelay"] = {"originator": originator, "originFrame": of}
        return env.sign(value, by, t_, signer=signer)

    # -- HAZ-008: the relay maximum age (30000 ms), the future tolerance (100 ms), notAfter in ms ----
    for age, verdict in ((30 * S, "ACCEPT OK"), (30 * S + US, "REJECT GENERATION_TIME_TOO_FAR_IN_PAST")):
        o = origin(t - age, 1, not_before=t - 5 * S, validity_ms=10_000)
        yield _case("HAZ-008", ("HAZ-011",), f"a relay of an origin {age / 1000:.3f} ms old: {verdict} (the hazard relay maximum age is 30000 ms)",
                    [rx(relay(o, PEER, t, 1), t, f"1003 relays an origin generated {age} µs ago", expect=verdict)], RX_ALL)
    for ahead, verdict in ((-50 * MS, "ACCEPT OK"), (100 * MS, "ACCEPT OK"), (100 * MS + US, "REJECT GENERATION_TIME_TOO_FAR_IN_FUTURE")):
        o = origin(t + ahead, 1)
        yield _case("HAZ-008", ("RLV-001",), f"a relay of an origin generated {ahead / 1000:+.3f} ms from the receive time: {verdict} (future tolerance 100 ms)",
                    [rx(relay(o, PEER, t, 1), t, f"the origin's generation time is receive time {ahead / 1000:+.3f} ms", expect=verdict)], RX_ALL)
    o = origin(t - 6 * S, 1, validity_ms=5_000)  # notAfter = (t - 1 s) in ms
    for at, verdict in ((t - 1 * S + 999 * US, "ACCEPT OK"), (t - 1 * S + 1 * MS, "REJECT EXPIRY_TIME_IN_PAST")):
        yield _case("HAZ-008", ("RLV-005",), f"a relay received {'in' if verdict.startswith('A') else 'after'} the millisecond of its origin's notAfter: {verdict}",
                    [rx(relay(o, PEER, at, 1), at, f"received at notAfter + {(at - (t - 1 * S)) / 1000:.3f} ms", expect=verdict)], RX_ALL)

    # -- HAZ-003 / HAZ-005 / HAZ-007: form ----------------------------------------------------------
    appear = origin(t, 1)
    yield _case("HAZ-003", (), "a relay sent as a COMMIT (not a PROPOSE) is INCONSISTENT_PAYLOAD",
                [rx(relay(appear, PEER, t + 800 * MS, 1, lifecycle="commit"), t + 800 * MS, "1003 relays 1002's hazard in a COMMIT", expect="REJECT INCONSISTENT_PAYLOAD")], RX_ALL)
    yield _case("HAZ-003", ("HAZ-001",), "a relay whose resource is a crossing, not a zone, is INCONSISTENT_PAYLOAD, and a contingency PROPOSE without a resource is an ordinary PROPOSE", [
        rx(relay(origin(t, 1, resource=("crossing", 12)), PEER, t + 800 * MS, 1, resource=("crossing", 12)), t + 800 * MS, "1003 relays a contingency of crossing 12", expect="REJECT INCONSISTENT_PAYLOAD"),
        rx(origin(t + 900 * MS, 2, resource=None, txid=21), t + 900 * MS, "1002's contingency PROPOSE without a resource", expect="ACCEPT OK"),
    ], RX_ALL)
    yield _case("HAZ-005", ("HAZ-002",), "a relay whose origin is a COMMIT of a contingency (not a hazard PROPOSE) is INCONSISTENT_PAYLOAD",
                [rx(relay(origin(t, 1, lifecycle="commit"), PEER, t + 800 * MS, 1), t + 800 * MS, "1003 embeds a COMMIT by 1002", expect="REJECT INCONSISTENT_PAYLOAD")], RX_ALL)
    yield _case("HAZ-007", (), "a relay naming another originator than its origin's sender is INCONSISTENT_PAYLOAD",
                [rx(relay(appear, PEER, t + 800 * MS, 1, originator=PEER2), t + 800 * MS, "1003 relays 1002's origin as 1004's hazard", expect="REJECT INCONSISTENT_PAYLOAD")], RX_ALL)
    yield _case("HAZ-007", (), "a relay naming another zone number than its origin's is INCONSISTENT_PAYLOAD",
                [rx(relay(appear, PEER, t + 800 * MS, 1, resource=("zone", 42)), t + 800 * MS, "1003 relays zone 41 as zone 42", expect="REJECT INCONSISTENT_PAYLOAD")], RX_ALL)
    yield _case("HAZ-005", ("HAZ-011", "SEC-020"), "a relay of a certificate-signed origin is ACCEPTed",
                [rx(relay(origin(t, 1, signer="certificate"), PEER, t + 800 * MS, 1), t + 800 * MS, "the origin carries 1002's certificate", expect="ACCEPT OK")], RX_ALL)
    forged = origin(t, 1, sender=PEER2, signer="certificate")
    yield _case("HAZ-005", ("PKI-020", "TRU-005"), "a forged certificate-signed origin does not teach its certificate: 1004's digest-signed beacon stays unknown", [
        rx(relay(flip(forged, len(forged) - 5), PEER, t + 800 * MS, 1), t + 800 * MS, "1003 relays an origin with 1004's certificate and a broken signature", expect="REJECT CRYPTO_VERIFICATION_FAILURE"),
        rx(env.beacon(PEER2, t + 900 * MS, 1), t + 900 * MS, "1004's digest-signed beacon", expect="REJECT CERTIFICATE_NOT_FOUND"),
    ], RX_ALL)

    # -- HAZ-014: 256 hazards, the least recently updated dropped ----------------------------------
    frames = {z: origin(t + z * 500 * US, z, txid=100 + z, resource=("zone", z)) for z in range(1, 258)}
    steps = [pre(frames[z], t + z * 500 * US, f"1002 declares zone {z}", expect="ACCEPT OK") for z in range(1, 257)]
    steps += [
        rx(frames[257], t + 131 * MS, "1002 declares zone 257: zone 1, the least recently updated, is dropped", expect="ACCEPT OK"),
        rx(relay(frames[2], PEER, t + 140 * MS, 1, resource=("zone", 2)), t + 140 * MS, "1003 relays zone 2: held, a duplicate", expect="REJECT REPLAYED_SPDU"),
        rx(relay(frames[1], PEER, t + 150 * MS, 2, resource=("zone", 1), txid=301), t + 150 * MS, "1003 relays zone 1: dropped, so judged as new", expect="ACCEPT OK"),
    ]
    yield _case("HAZ-014", ("HAZ-012", "HAZ-009"), "the hazard table holds 256 hazards; the 257th drops the least recently updated, whose relay is then new", steps, RX_ALL)

    # HAZ-012: only a newer revision updates the table.  One zone every 20 ms
    # (fewer than 128 of 1002's keys in any 2000 ms, [RPL-004]); 1.9 s on,
    # 1002 proposes zone 1 again with the origin time it has: not newer, so
    # zone 1 stays the least recently updated and is the one zone 257 drops.
    steps = []
    seq = 0
    for z in range(1, 258):
        seq += 1
        steps.append(pre(origin(t + z * 20 * MS, seq, txid=500 + z, resource=("zone", z)), t + z * 20 * MS, f"1002 declares zone {z}", expect="ACCEPT OK"))
        if z == 95:
            seq += 1
            same = env.sign(env.coordination_value("propose", OPERATOR, t + 20 * MS, seq, txid=499, function="contingency", participants=(OPERATOR,), resource=("zone", 1), parameters=zone_params("contingency"), validity_ms=30_000, not_before=t + 20 * MS), OPERATOR, t + 20 * MS)
            steps.append(rx(same, t + 1920 * MS, "1002 proposes zone 1 again, with zone 1's origin time, 1.9 s later: not newer [HAZ-012]", expect="DEGRADE DEGRADED_PAST_DEADLINE advisory"))
    end = t + 258 * 20 * MS
    steps += [
        rx(relay(origin(t + 2 * 20 * MS, 2, txid=502, resource=("zone", 2)), PEER, end, 1, resource=("zone", 2)), end, "1003 relays zone 2: held, a duplicate", expect="REJECT REPLAYED_SPDU"),
        rx(relay(origin(t + 20 * MS, 1, txid=501, resource=("zone", 1)), PEER, end + 10 * MS, 2, resource=("zone", 1), txid=301), end + 10 * MS, "1003 relays zone 1: dropped by zone 257, so judged as new", expect="ACCEPT OK"),
    ]
    yield _case("HAZ-012", ("HAZ-014", "HAZ-001"), "a PROPOSE of a hazard with the origin time already held does not update it: it stays the least recently updated and the 257th hazard drops it", steps, RX_ALL)


def _station_cases(env: Environment) -> Iterator[Case]:
    t = T0
    yield _case("LIF-005", ("LIF-006",), "two pending proposals expire each at its own timeout: at t + 1200 ms the first, not the second", [
        pre(env.coordination("propose", OPERATOR, t, 1, txid=7), t, "1002 proposes 7", expect="ACCEPT OK"),
        pre(env.coordination("propose", OPERATOR, t + 500 * MS, 2, txid=8), t + 500 * MS, "1002 proposes 8, 500 ms later", expect="ACCEPT OK"),
        tick(t + 1200 * MS, "1200 ms after the first", expect="expired: transaction 1002/7"),
        query("transactions", t + 1200 * MS, expect="transactions: 1002/7 expired; 1002/8 proposed"),
    ], RX_ALL + ("timers", "query.transactions"))
    checks = ("count", "encoding", "signature", "identity", "certificate")
    yield _case("TX-005", ("SEC-022",), "a frame 999.5 ms after the last certificate is signed with the digest", [
        trigger("beacon", t, "the first beacon: the certificate", checks, "test", expect="frames 1", state=_own_state(env, t)),
        trigger("beacon", t + 999_500, "a beacon 999.5 ms later: the digest", checks, "test", expect="frames 1", state=_own_state(env, t + 999_500)),
    ], ("tx.beacon",))
    yield _case("TX-001", (), "with beacon_min_interval_ms 100 a beacon 60 ms after the last is refused, 100 ms after it is sent", [
        trigger("beacon", t, "a beacon", role="preamble", expect="frames 1", state=_own_state(env, t)),
        trigger("beacon", t + 60 * MS, "a beacon 60 ms later", expect="refused BAD_REQUEST", state=_own_state(env, t + 60 * MS)),
        trigger("beacon", t + 100 * MS, "a beacon 100 ms later", expect="frames 1", state=_own_state(env, t + 100 * MS)),
    ], ("tx.beacon",), parameters={"beacon_min_interval_ms": 100})
    checks = ("count", "encoding", "signature", "identity", "mut-counters")
    yield _case("TX-002", ("TX-006", "MSG-012"), "the first beacon and the first coordination message carry sequence 0; proposals are numbered from 0; a step names its transaction", [
        trigger("beacon", t, "the first beacon: sequence 0", checks, expect="frames 1", state=_own_state(env, t)),
        pre(env.coordination("propose", OPERATOR, t, 1, txid=7), t, "1002 proposes 7 to the IUT", expect="ACCEPT OK"),
        trigger("commit", t + 1 * MS, "COMMIT to (1002, 7): coordination sequence 0", checks, expect="frames 1", initiator=OPERATOR, transactionId=7),
        trigger("propose", t + 2 * MS, "the first PROPOSE: transaction (1001, 0)", checks, expect="frames 1", function="release", participants=[IUT_ID, PEER], parameters=codec.to_json("FunctionParameters", ("release", {"releaseTime": t // MS + 1000})), durationMs=5000),
        trigger("propose", t + 3 * MS, "the second: (1001, 1)", checks, expect="frames 1", function="release", participants=[IUT_ID, PEER], parameters=codec.to_json("FunctionParameters", ("release", {"releaseTime": t // MS + 1000})), durationMs=5000),
        trigger("abort", t + 4 * MS, "ABORT of (1001, 1)", checks, expect="frames 1", initiator=IUT_ID, transactionId=1, reason="conflictDetected"),
    ], ("tx.beacon", "tx.coordination", "rx.coordination"))


def _peek_cases(env: Environment) -> Iterator[Case]:
    """The payload header is read at fixed bit offsets before anything is
    decoded [RCV-005]: a beacon's 90 header bits end in octet 13, a
    coordination message's in octet 14; relevance is judged on them before
    the payload is decoded [RCV-006]."""
    t = T0
    late = t + 1500 * MS  # past the beacon maximum age (1000 ms)
    beacon = codec.encode_pdu(env.beacon_value(OPERATOR, t, 1))
    coord = codec.encode_pdu(env.coordination_value("propose", OPERATOR, t, 1))
    yield _case("RCV-005", ("RCV-006", "RLV-002"), "a beacon payload cut after its 13th octet still has its header: 1500 ms late it is GENERATION_TIME_TOO_FAR_IN_PAST, not a decode error",
                [rx(env.sign(beacon[:13], OPERATOR, t), late, "an authentic frame, beacon payload of 13 octets, received 1500 ms after generation", expect="REJECT GENERATION_TIME_TOO_FAR_IN_PAST")])
    yield _case("RCV-005", ("ENC-002",), "a beacon payload cut after its 12th octet ends inside its header: INVALID_PAYLOAD, whenever it arrives",
                [rx(env.sign(beacon[:12], OPERATOR, t), late, "an authentic frame, beacon payload of 12 octets, received 1500 ms after generation", expect="REJECT INVALID_PAYLOAD")])
    old = t + 2500 * MS  # past the coordination maximum age (2000 ms)
    yield _case("RCV-005", ("RCV-006", "RLV-002"), "a coordination payload cut after its 14th octet still has its header: 2500 ms late it is GENERATION_TIME_TOO_FAR_IN_PAST",
                [rx(env.sign(coord[:14], OPERATOR, t), old, "an authentic frame, coordination payload of 14 octets, received 2500 ms after generation", expect="REJECT GENERATION_TIME_TOO_FAR_IN_PAST")], RX_ALL)
    yield _case("RCV-005", ("ENC-002",), "a coordination payload cut after its 13th octet ends inside its header: INVALID_PAYLOAD",
                [rx(env.sign(coord[:13], OPERATOR, t), old, "an authentic frame, coordination payload of 13 octets, received 2500 ms after generation", expect="REJECT INVALID_PAYLOAD")], RX_ALL)
    yield _case("RCV-005", ("ENC-002",), "a payload of the protocol version octet alone is INVALID_PAYLOAD",
                [rx(env.sign(b"\x01", OPERATOR, t), t, "an authentic frame whose payload is 01", expect="REJECT INVALID_PAYLOAD")])
    big_id = (1 << 27) + OPERATOR  # its top bit sits in the last bit of the payload's second octet
    yield _case("RCV-005", ("TRU-006", "MSG-011"), "a beacon of station 134218730 (stationId bit 27 set, in the second octet) is read as a beacon: STATION_CERTIFICATE_MISMATCH for 1002's ticket",
                [rx(env.beacon(OPERATOR, t, 1, stationId=big_id), t, "1002 signs a beacon claiming station 2^27 + 1002", expect="REJECT STATION_CERTIFICATE_MISMATCH")])
    kind, body = env.coordination_value("commit", OPERATOR, t, 1, initiator=IUT_ID, txid=9, participants=(IUT_ID, OPERATOR))
    for optional in ("resource", "parameters", "abortReason", "clearOutcome"):
        body.pop(optional, None)
    yield _case("RCV-005", ("LIF-002",), "a COMMIT without any optional member (its second octet 0x40) is read as a coordination message: UNKNOWN_TRANSACTION",
                [rx(env.sign((kind, body), OPERATOR, t), t, "1002 commits to (1001, 9), never proposed", expect="REJECT UNKNOWN_TRANSACTION")], RX_ALL)
    late_century = iso_to_time64("2080-01-01T00:00:00Z")  # a TimestampMs of 2^41 ms or more (42 bits, [MSG-013])
    yield _case("RCV-005", ("MSG-013", "TRU-003"), "a beacon generated in 2080 has its header read to the 42nd bit of generationTime: it agrees with the envelope, and 1002's ticket has expired (CERTIFICATE_EXPIRED)",
                [rx(env.beacon(OPERATOR, late_century, 1), late_century, "1002's beacon generated and received on 2080-01-01", expect="REJECT CERTIFICATE_EXPIRED")])


def _replay_cases(env: Environment) -> Iterator[Case]:
    t = T0
    first = env.coordination("propose", OPERATOR, t, 1)
    steps = [pre(first, t, "1002's PROPOSE, generated and received at t", expect="ACCEPT OK")]
    steps += [pre(env.beacon(OPERATOR, t + i * 15 * MS, i), t + i * 15 * MS, f"1002's beacon {i}", expect="ACCEPT OK") for i in range(1, 128)]
    steps += [
        rx(env.beacon(OPERATOR, t + 2000 * MS, 128), t + 2000 * MS, "beacon 128 at t + 2000 ms: the 129th key of 1002, the PROPOSE's still inside the 2000 ms window", expect="ACCEPT OK"),
        rx(first, t + 2000 * MS, "the PROPOSE again, 2000 ms after its generation (still relevant)", expect="REJECT REPLAYED_SPDU"),
    ]
    yield _case("RPL-004", ("RPL-003", "RLV-002"), "a sender's 129th key at the replay window's edge: the oldest keys go and the floor rises, so a copy of its PROPOSE 2000 ms on is REPLAYED_SPDU", steps, RX_ALL)
