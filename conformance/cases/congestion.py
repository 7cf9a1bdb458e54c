"""Cases and transmit checks for congestion-aware prioritisation (spec/congestion.md).

Transmit side: the runner reports the channel busy ratio with a trigger's
``cbr`` field, hands frames to the IUT's scheduler with ``queue: true`` and
asks what goes on air with the ``transmit`` action [IUT-017].  The checks
below read the frames themselves: the order of classes [CNG-030], [CNG-031],
each class's channel-occupancy budget [CNG-011], [CNG-012], no frame later
than its queue delay allows [CNG-032], and as many frames as the oracle's
scheduler sends (a frame that fits its budget is not held back, [CNG-030]).
Receive side: a neighbour beaconing at the slowest adapted interval stays
current [CNG-040].
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from v2vproto import codec, messages
from v2vproto.codec import decode_pdu
from v2vproto.security import parse_envelope
from v2vproto.station import DEFAULT_CONGESTION, message_priority
from v2vproto.station.scheduler import CR_LIMITS, airtime_us, cbr_range

from ..model import Case, Step
from ..protocol import ProtocolError, b64decode
from .env import IUT_ID, MS, OPERATOR, PEER, T0, Environment
from .families import _case, _own_state, pre, query, rx, tick, trigger

__all__ = ["CONGESTION_CHECKS", "congestion_family"]

Problem = tuple[str, str]
TXQ = ("tx.beacon", "tx.coordination", "tx.congestion")
TXB = ("tx.beacon", "tx.congestion")


def _classes(frames: list[bytes]) -> list[tuple[int, int, tuple[int, int] | None, int]]:
    """(class, envelope generation time, transaction key, length) per frame."""
    out = []
    for f in frames:
        sf = parse_envelope(f)
        kind, body = decode_pdu(sf.payload)
        key = None if kind == "beacon" else (body["initiator"], body["transactionId"])
        out.append((message_priority(kind, body), sf.generation_time, key, len(f)))
    return out


def _load(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    """Record the reported CBR and the frames on air (for the budget check)."""
    now = step.fields["time"]
    if "cbr" in step.fields:
        state["cng_cbr"] = (float(step.fields["cbr"]), now)
    sent = state.setdefault("cng_sent", [])
    for cls, _, _, n in _classes(frames):
        sent.append((now, cls, airtime_us(n)))
    return []


def _cbr(state: dict[str, Any], now: int) -> float:
    c = state.get("cng_cbr")
    if c is None or now - c[1] > DEFAULT_CONGESTION.cbr_max_age_ms * MS:
        return DEFAULT_CONGESTION.cbr_default
    return c[0]


def _order(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    """Highest class first, oldest first within a class, and never a later step
    of a transaction before an earlier one [CNG-030], [CNG-031]."""
    items = _classes(frames)
    # a step queued while an earlier one of its transaction waits raises that
    # one to its own class [CNG-031]: each frame's place in line is the highest
    # class of its own and its transaction's later steps sent with it
    raised = []
    for i, (c, g, k, n) in enumerate(items):
        if k is not None:
            c = min([c] + [items[j][0] for j in range(i + 1, len(items)) if items[j][2] == k])
        raised.append((c, g, k, n))
    items = raised
    problems: list[Problem] = []
    for i in range(1, len(items)):
        (c0, g0, k0, _), (c1, g1, k1, _) = items[i - 1], items[i]
        if k0 is not None and k0 == k1:
            if g1 < g0:
                problems.append(("CNG-031", f"frame {i}: a step of transaction {k1} generated before the one sent ahead of it"))
            continue
        if c1 < c0:
            problems.append(("CNG-030", f"frame {i}: class {c1} sent after class {c0}: a higher class goes first"))
        elif c1 == c0 and g1 < g0:
            problems.append(("CNG-030", f"frame {i}: within class {c1} a frame generated earlier was sent later (first in, first out)"))
    return problems


def _budget(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    """Each class's occupancy, with every lower class's, within CR_limit [CNG-011], [CNG-012].
    Run after ``load`` has recorded this step's frames."""
    now = step.fields["time"]
    cbr = _cbr(state, now)
    edge = now - DEFAULT_CONGESTION.cr_window_ms * MS
    sent = [(t, c, a) for t, c, a in state.get("cng_sent", []) if edge < t <= now]
    problems = []
    for p, limits in CR_LIMITS.items():
        used = sum(a for _, c, a in sent if c >= p)
        limit = limits[cbr_range(cbr)] * DEFAULT_CONGESTION.cr_window_ms * MS
        if used > limit:
            problems.append(("CNG-012", f"class {p} and below occupy {used} us of the last {DEFAULT_CONGESTION.cr_window_ms} ms, CR_limit at CBR {cbr:.2f} is {limit:.0f} us"))
    return problems


def _late(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    """No frame on air later than its generation plus the queue delay [CNG-032]."""
    now = step.fields["time"]
    bound = DEFAULT_CONGESTION.max_queue_delay_ms * MS
    return [
        ("CNG-032", f"frame {i}: sent {(now - gen) // MS} ms after its generation (at most {bound // MS} ms): a lapsed frame is dropped, never sent late")
        for i, (_, gen, _, _) in enumerate(_classes(frames))
        if now - gen > bound
    ]


def _work(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    """As many frames as the oracle's scheduler sends: a frame that fits its
    budget goes at the opportunity [CNG-030]."""
    exp = step.expected or {}
    try:
        want = [b64decode(f, "expected") for f in exp.get("frames", [])]
    except ProtocolError:  # pragma: no cover - the oracle's own frames
        return []
    got, ref = [c for c, _, _, _ in _classes(frames)], [c for c, _, _, _ in _classes(want)]
    if sorted(got) != sorted(ref):
        return [("CNG-030", f"sent classes {got}, the reference scheduler sends {ref}")]
    return []


#: name -> check, registered into the transmit checks (conformance.cases.txchecks.TX_CHECKS).
CONGESTION_CHECKS: dict[str, Callable[[Step, list[bytes], dict[str, Any]], list[Problem]]] = {
    "cng-load": _load,
    "cng-order": _order,
    "cng-budget": _budget,
    "cng-late": _late,
    "cng-work": _work,
}

SEND = ("encoding", "signature", "cng-load", "cng-order", "cng-budget", "cng-late", "cng-work")
QUEUED = ("count", "cng-load")


def congestion_family(env: Environment) -> Iterator[Case]:
    F = "congestion"
    t = T0

    def beacon(t_: int, note: str, role: str = "test", checks: tuple[str, ...] = ("count", "encoding", "signature", "identity", "cng-load"), **fields: Any) -> Step:
        state = _own_state(env, t_)
        if "operatingState" in fields:
            state["operatingState"] = fields.pop("operatingState")
        return trigger("beacon", t_, note, checks, role, state=state, **fields)

    def queued(action: str, t_: int, note: str, **fields: Any) -> Step:
        return trigger(action, t_, note, QUEUED, "preamble", queue=True, expectFrames=0, **fields)

    def transmit(t_: int, note: str, **fields: Any) -> Step:
        return trigger("transmit", t_, note, SEND, **fields)

    yield_params = codec.to_json("FunctionParameters", ("yieldPass", {"yielder": PEER, "passer": IUT_ID, "crossingPoint": {"latitude": 473_977_000, "longitude": 85_456_000, "altitude": 52_000}}))
    _, cont = messages.example_coordination("propose", "contingency")
    cont_params = codec.to_json("FunctionParameters", cont["parameters"])

    def propose(t_: int, note: str, function: str = "yieldPass", role: str = "queued", **fields: Any) -> Step:
        body = dict(
            function=function,
            participants=[IUT_ID, PEER],
            resource={"kind": "crossing", "id": 12},
            durationMs=5000,
            parameters=yield_params if function == "yieldPass" else cont_params,
        )
        if role == "queued":
            return queued("propose", t_, note, **body, **fields)
        return trigger("propose", t_, note, ("count", "encoding", "cng-load"), "preamble", **body, **fields)

    # -- order under load ------------------------------------------------------------------------
    yield _case(
        "CNG-030-a",
        F,
        ("CNG-030", "CNG-001", "CNG-002"),
        "under load, queued frames go on air highest class first: contingency, abort, commit, propose, beacon",
        [
            pre(env.coordination("propose", OPERATOR, t, 1, participants=(OPERATOR, IUT_ID)), t, "PROPOSE 1002 -> 1001 (to commit to)"),
            propose(t, "an own PROPOSE sent at once (to abort)", role="now", cbr=0.55),
            beacon(t + 1 * MS, "a routine beacon, queued (class 5)", "preamble", QUEUED, queue=True, expectFrames=0),
            propose(t + 2 * MS, "a yieldPass PROPOSE, queued (class 4)"),
            queued("commit", t + 3 * MS, "COMMIT to (1002, 7), queued (class 3)", initiator=OPERATOR, transactionId=7),
            queued("abort", t + 4 * MS, "ABORT of (1001, 0), queued (class 2)", initiator=IUT_ID, transactionId=0, reason="conflictDetected"),
            propose(t + 5 * MS, "a contingency PROPOSE, queued (class 1)", function="contingency"),
            transmit(t + 6 * MS, "the transmission opportunity: five frames, class 1 first"),
        ],
        TXQ + ("rx.coordination",),
    )
    yield _case(
        "CNG-031-a",
        F,
        ("CNG-031", "CNG-030"),
        "a transaction's ABORT does not overtake its own queued PROPOSE",
        [
            propose(t, "a yieldPass PROPOSE, queued (class 4)", cbr=0.55),
            beacon(t + 1 * MS, "a routine beacon, queued (class 5)", "preamble", QUEUED, queue=True, expectFrames=0),
            queued("abort", t + 2 * MS, "its ABORT, queued (class 2)", initiator=IUT_ID, transactionId=0, reason="conflictDetected"),
            transmit(t + 3 * MS, "PROPOSE, then ABORT, then the beacon"),
        ],
        TXQ,
    )
    yield _case(
        "CNG-030-b",
        F,
        ("CNG-030", "CNG-001", "CNG-012"),
        "at CBR 0.9, a contingency PROPOSE queued behind sixteen yieldPass PROPOSEs goes first; the class-4 budget holds the rest",
        [propose(t + i * MS, f"yieldPass PROPOSE {i}, queued (class 4)", **({"cbr": 0.9} if i == 0 else {})) for i in range(16)]
        + [propose(t + 16 * MS, "a contingency PROPOSE, queued (class 1)", function="contingency"), transmit(t + 17 * MS, "the contingency first, then as many PROPOSEs as the budget allows")],
        TXQ,
    )

    # -- per-priority budgets --------------------------------------------------------------------
    yield _case(
        "CNG-012-a",
        F,
        ("CNG-012", "CNG-011", "CNG-010"),
        "at CBR 0.9, sixteen queued PROPOSEs: only as many go as the class-4 budget (4 ms of air per second) allows",
        [propose(t + i * MS, f"PROPOSE {i}, queued", **({"cbr": 0.9} if i == 0 else {})) for i in range(16)]
        + [transmit(t + 16 * MS, "the opportunity: within the budget")],
        TXQ,
    )
    yield _case(
        "CNG-012-b",
        F,
        ("CNG-012", "CNG-011"),
        "at CBR 0.2 there is no budget limit: twelve queued PROPOSEs all go",
        [propose(t + i * MS, f"PROPOSE {i}, queued", **({"cbr": 0.2} if i == 0 else {})) for i in range(12)]
        + [transmit(t + 12 * MS, "the opportunity: all twelve")],
        TXQ,
    )

    # -- drop, never late ------------------------------------------------------------------------
    yield _case(
        "CNG-032-a",
        F,
        ("CNG-032",),
        "frames still queued past their queue delay are dropped, never sent late; a fresh one still goes",
        [
            propose(t, "PROPOSE 0, queued", cbr=0.55),
            propose(t + 10 * MS, "PROPOSE 1, queued"),
            beacon(t + 20 * MS, "a beacon, queued", "preamble", QUEUED, queue=True, expectFrames=0),
            propose(t + 120 * MS, "PROPOSE 2, queued"),
            transmit(t + 150 * MS, "the first opportunity, 150 ms on: only PROPOSE 2 is fresh"),
        ],
        TXQ,
    )

    yield _case(
        "CNG-022-a",
        F,
        ("CNG-022", "CNG-032"),
        "a queued beacon that missed its queue delay is dropped; the next beacon goes with fresh content",
        [
            beacon(t, "a beacon, queued", "preamble", QUEUED, cbr=0.2, queue=True, expectFrames=0),
            transmit(t + 150 * MS, "the first opportunity, 150 ms on: nothing fresh to send"),
            beacon(t + 150 * MS, "the next beacon, queued", "preamble", QUEUED, queue=True, expectFrames=0),
            transmit(t + 151 * MS, "the fresh beacon goes"),
        ],
        TXB,
    )
    yield _case(
        "CNG-033-a",
        F,
        ("CNG-033", "CNG-030"),
        "the send queue holds 256 frames: the newest of the lowest class queued is dropped to make room",
        [propose(t + i * 10, f"PROPOSE {i}, queued", **({"cbr": 0.2} if i == 0 else {})) for i in range(255)]
        + [
            beacon(t + 3 * MS, "a routine beacon, queued (the 256th frame)", "preamble", QUEUED, queue=True, expectFrames=0),
            propose(t + 4 * MS, "a contingency PROPOSE, queued (the 257th)", function="contingency"),
            transmit(t + 5 * MS, "the contingency and the 255 PROPOSEs; the beacon was dropped"),
        ],
        TXQ,
    )

    # -- beacon interval adaptation --------------------------------------------------------------
    def state_at(t_: int) -> dict[str, Any]:
        return _own_state(env, t_)

    yield _case(
        "CNG-020-a",
        F,
        ("CNG-020", "CNG-010"),
        "at CBR 0.9 a beacon 100 ms after the last is refused; 600 ms after it is sent",
        [
            beacon(t, "a beacon", "preamble", cbr=0.9),
            trigger("beacon", t + 100 * MS, "a beacon 100 ms later", state=state_at(t + 100 * MS)),
            beacon(t + 600 * MS, "a beacon 600 ms after the first"),
        ],
        TXB,
    )
    yield _case(
        "CNG-020-b",
        F,
        ("CNG-020",),
        "at CBR 0.55 the interval is 350 ms: a beacon at 300 ms is refused, one at 350 ms is sent",
        [
            beacon(t, "a beacon", "preamble", cbr=0.55),
            trigger("beacon", t + 300 * MS, "a beacon 300 ms later", state=state_at(t + 300 * MS)),
            beacon(t + 350 * MS, "a beacon 350 ms after the first"),
        ],
        TXB,
    )
    yield _case(
        "CNG-021-a",
        F,
        ("CNG-021", "CNG-020"),
        "at full load (CBR 1.0) a beacon every 600 ms, the slowest interval, is still sent",
        [beacon(t, "a beacon", "preamble", cbr=1.0)] + [beacon(t + i * 600 * MS, f"a beacon at {i * 600} ms", cbr=1.0) for i in range(1, 4)],
        TXB,
    )
    yield _case(
        "CNG-002-a",
        F,
        ("CNG-002", "CNG-020"),
        "at CBR 0.9 a beacon in the emergency operating state keeps 10 Hz",
        [
            beacon(t, "a routine beacon", "preamble", cbr=0.9),
            beacon(t + 100 * MS, "an emergency beacon 100 ms later", operatingState="emergency"),
            beacon(t + 200 * MS, "another emergency beacon 100 ms later", operatingState="emergency"),
        ],
        TXB,
    )
    yield _case(
        "CNG-010-a",
        F,
        ("CNG-010", "CNG-020"),
        "a CBR report older than 1000 ms is not used: the interval falls back to the default load's",
        [
            beacon(t, "a beacon at CBR 0.9", "preamble", cbr=0.9),
            beacon(t + 1000 * MS, "a beacon 1000 ms later"),
            beacon(t + 1100 * MS, "a beacon 100 ms later, the report now 1100 ms old"),
        ],
        TXB,
    )
    yield _case(
        "CNG-010-b",
        F,
        ("CNG-010",),
        "a channel busy ratio outside 0..1 is refused",
        [trigger("beacon", t, "a beacon with cbr 1.5", state=state_at(t), cbr=1.5)],
        TXB,
    )

    # -- receive side: freshness under an adapted interval ----------------------------------------
    slow = DEFAULT_CONGESTION.beacon_max_interval_ms * MS
    yield _case(
        "CNG-040-a",
        F,
        ("CNG-040", "BEL-002"),
        "a neighbour beaconing at the slowest adapted interval (600 ms) stays in the table between beacons",
        [
            rx(env.beacon(OPERATOR, t, 1), t, "beacon 1 of 1002"),
            rx(env.beacon(OPERATOR, t + slow, 2), t + slow, "beacon 2, 600 ms later"),
            tick(t + 2 * slow - 10 * MS, "590 ms of silence"),
            query("neighbors", t + 2 * slow - 10 * MS, "1002 still current"),
            rx(env.beacon(OPERATOR, t + 2 * slow, 3), t + 2 * slow, "beacon 3, 600 ms later"),
            tick(t + 3 * slow + 500 * MS, "1100 ms of silence: two adapted beacons lost"),
            query("neighbors", t + 3 * slow + 500 * MS, "1002 still current"),
        ],
        ("rx.beacon", "query.neighbors", "timers"),
    )
