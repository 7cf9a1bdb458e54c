"""``v2v conformance fuzz``: mutated and adversarial frames sent to an IUT
through the adapter protocol (spec/iut-protocol.md, [IUT-030]..[IUT-033]).

Where ``v2v conformance run`` replays fixed cases, the fuzzer makes up
*scenarios* from a seed: each is ``reset``, ``configure`` (the suite's
environment, :mod:`conformance.cases.env`) and a few ``rx`` / ``tick``
steps.  Every step also goes to a fresh in-process reference oracle
(:class:`conformance.iut.ReferenceIut`) fed exactly the same requests, and
the IUT's answer is judged against the oracle's:

* **accepted-invalid** -- the oracle REJECTs the frame, the IUT ACCEPTs or
  DEGRADEs it;
* **missed-expiry** -- on ``tick``, the oracle expires a transaction (a
  commitment whose window ended, a proposal that timed out) that the IUT
  does not: it would go on acting on a commitment no longer in force;
* **crash** -- the adapter exits or closes its stream, or answers an ``rx``
  with the error code ``INTERNAL``;
* **hang** -- no answer within the request timeout;
* **protocol** -- an answer that breaks the adapter protocol (or an error
  code other than ``UNSUPPORTED`` for a well-formed request).

A scenario stops at its first finding, or as soon as the IUT's verdict class
differs from the oracle's the other way (the IUT rejects what the oracle
accepts: a *divergence*, counted but not a finding -- the IUT's state then
differs and ``v2v conformance run`` is the tool for that); the adapter is
restarted after a crash, hang or protocol finding.  Each finding is saved as
a JSON reproducer: the configure request, the steps sent (frames in base64,
times), the oracle's and the IUT's answers.  The same seed gives the same
scenarios, frames and reproducers.

**Differential mode** (``differential=True``, ``v2v conformance fuzz
--differential``, the CI profile) compares the whole answer with the
oracle's, not only accepted-invalid frames: the verdict, the reason, the
degraded authority, the expiries of a tick, the neighbour and transaction
tables (queried after every scenario) and the frames of a trigger (the
transmit-side checks of ``v2v conformance run``).  A difference is a finding
graded by what it costs (:func:`grade_step`): **security** (accepted what
must be rejected, belief or a transaction from it, a frame sent that must
not be), **safety** (more authority than due, a missed expiry, wrong
belief, a transmitted frame a peer would misread), **strictness** (rejected
or degraded what must be accepted, an expiry too early), **reason** (the
right verdict for another reason).  ``v2v conformance replay FILE --iut
CMD`` sends a reproducer to an IUT again and grades it the same way.

Scenario kinds (:data:`KINDS`): byte mutations of valid frames (bit flips,
truncation, extension, length-ish octets, insertions, deletions, splices of
two frames, each inside one region: payload, header, signer, signature),
replays, future-dated and stale frames, expired / not yet valid / untrusted
signers and signers whose ticket does not grant the PSID, functions the
signer's SSP does not grant (or an SSP of another version or length
[PKI-012]), a header component
outside the signed octets, COMMITs from outsiders, steps of expired
commitments and sequence numbers across the wrap-around.  Transmit-side
deviations are outside what the classic mode sends (``v2v conformance run``
checks those).

Differential mode adds kinds whose findings are not accepted frames
(:data:`DIFFERENTIAL_KINDS`): degraded beacons; every kind of signer not to
believe, in one scenario; triggers of the transmit side; relayed hazards,
their revisions (fresh, duplicate, older, after the clear, at and past the
relay maximum age) and their origins (not permitted, forged, misstated)
[HAZ-003]..[HAZ-012]; frames with a header component the
signature does or does not cover, which a verifier over a re-encoding
judges wrongly [SEC-011]; correctly signed non-canonical forms [SEC-001],
[PKI-004]; neighbours at the slowest adapted beacon interval [CNG-040];
beacons around the load-adapted interval [CNG-020]; and the send queue under
load, checked as ``v2v conformance run`` checks it (class order, budgets,
drop-not-late, as many frames as the reference's scheduler sends,
[CNG-030]..[CNG-033]).  Its scenarios come in rounds of every kind once
plus as many weighted draws, so a kind of small weight still runs once in
each round of ``2 * len(kinds)`` scenarios.
"""

from __future__ import annotations

import json
import random
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from v2vproto.security.envelope import parse_envelope

from .adapter import Iut, IutCrashed, IutFailure, IutTimeout
from .cases.env import (
    BAD_SSP_ID,
    EXPIRED_ID,
    FUTURE_ID,
    IUT_ID,
    LONG_SSP_ID,
    MS,
    NO_FUNCTION_ID,
    NO_PSID_ID,
    OPERATOR,
    OTHER_PSIDS_ID,
    PEER,
    PEER2,
    T0,
    V2_SSP_ID,
    Environment,
    environment,
)
from .iut import ReferenceIut, config_parameters
from .protocol import b64encode

__all__ = ["DIFFERENTIAL_KINDS", "FINDING_KINDS", "KINDS", "Finding", "FuzzReport", "Scenario", "fuzz_iut", "scenarios"]

FINDING_KINDS = ("accepted-invalid", "missed-expiry", "crash", "hang", "protocol", "security", "safety", "strictness", "reason")
#: The grades of differential mode, most costly first.
GRADES = ("security", "safety", "strictness", "reason")
#: Reproducers kept per (finding kind, scenario kind, oracle reason); the rest are counted.
KEEP_PER_SIGNATURE = 3


@dataclass
class Step:
    op: str  # "rx" | "tick" | "query" | "trigger"
    time: int
    frame: bytes | None = None
    note: str = ""
    #: the other fields of a query or trigger request
    fields: dict[str, Any] = field(default_factory=dict)

    def request(self) -> dict[str, Any]:
        if self.op == "rx":
            assert self.frame is not None
            return {"op": "rx", "time": self.time, "frame": b64encode(self.frame)}
        return {"op": self.op, "time": self.time, **self.fields}


@dataclass
class Scenario:
    index: int
    kind: str
    steps: list[Step]
    requires: tuple[str, ...] = ("rx.beacon",)
    #: (oracle's answer, IUT's answer or None) of each request sent so far,
    #: reset and configure first (for the reproducer)
    answers: list[tuple[dict[str, Any], dict[str, Any] | None]] = field(default_factory=list)


@dataclass
class Finding:
    kind: str
    scenario: int
    scenario_kind: str
    step: int
    detail: str
    oracle: dict[str, Any] | None
    answer: dict[str, Any] | None
    reproducer: str | None = None

    def as_json(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "scenario": self.scenario,
            "scenarioKind": self.scenario_kind,
            "step": self.step,
            "detail": self.detail,
            "oracle": self.oracle,
            "answer": self.answer,
            "reproducer": self.reproducer,
        }


@dataclass
class FuzzReport:
    iut: str
    seed: int
    scenarios: int = 0
    requests: int = 0
    seconds: float = 0.0
    stopped_by_budget: bool = False
    findings: list[Finding] = field(default_factory=list)
    divergences: int = 0
    unsupported: int = 0
    restarts: int = 0
    by_kind: Counter = field(default_factory=Counter)  # scenario kinds run
    differential: bool = False

    @property
    def ok(self) -> bool:
        return not self.findings

    def counts(self) -> dict[str, int]:
        return dict(Counter(f.kind for f in self.findings))

    def as_json(self) -> dict[str, Any]:
        return {
            "iut": self.iut,
            "seed": self.seed,
            "scenarios": self.scenarios,
            "requests": self.requests,
            "seconds": round(self.seconds, 3),
            "stoppedByTimeBudget": self.stopped_by_budget,
            "findings": [f.as_json() for f in self.findings],
            "counts": self.counts(),
            "divergences": self.divergences,
            "unsupported": self.unsupported,
            "restarts": self.restarts,
            "scenarioKinds": dict(sorted(self.by_kind.items())),
            "mode": "differential" if self.differential else "classic",
            "ok": self.ok,
        }


# -- frames ------------------------------------------------------------------------------

_SENDERS = (OPERATOR, PEER, PEER2)


def _signer(rng: random.Random, sender: int) -> str:
    # 1004's ticket is not known in advance: only a certificate signer resolves [SEC-031]
    return "certificate" if sender == PEER2 or rng.random() < 0.3 else "digest"


def _beacon(env: Environment, rng: random.Random, t: int, sender: int | None = None, seq: int | None = None, **kw: Any) -> bytes:
    sender = rng.choice(_SENDERS) if sender is None else sender
    seq = rng.randrange(65536) if seq is None else seq
    return env.beacon(sender, t, seq, signer=kw.pop("signer", None) or _signer(rng, sender), **kw)


def _propose(env: Environment, rng: random.Random, t: int, sender: int = OPERATOR, seq: int = 1, txid: int | None = None, **kw: Any) -> bytes:
    txid = rng.randrange(1 << 32) if txid is None else txid
    return env.coordination("propose", sender, t, seq, txid=txid, signer=kw.pop("signer", None) or _signer(rng, sender), **kw)


def _regions(frame: bytes) -> list[tuple[int, int]]:
    """[lo, hi) of payload, header, signer, signature (and the whole frame)."""
    out = [(0, len(frame))]
    try:
        sf = parse_envelope(frame)
    except Exception:  # noqa: BLE001 - a frame that does not parse has one region
        return out
    tbs = frame.find(sf.tbs_octets)
    pay = frame.find(sf.payload, max(tbs, 0))
    if tbs < 0 or pay < 0:
        return out
    sig = len(frame) - 65
    for lo, hi in ((pay, pay + len(sf.payload)), (pay + len(sf.payload), tbs + len(sf.tbs_octets)), (tbs + len(sf.tbs_octets), sig), (sig, len(frame))):
        if hi > lo:
            out.append((lo, hi))
    return out


_LENGTHISH = (0x00, 0x01, 0x02, 0x7F, 0x80, 0x81, 0x82, 0x83, 0xFE, 0xFF)


def mutate(rng: random.Random, frame: bytes, other: bytes) -> tuple[bytes, list[str]]:
    """One to three region-targeted byte mutations, sometimes after a splice."""
    regions = _regions(frame)
    buf = bytearray(frame)
    how = []

    def at() -> int:
        lo, hi = rng.choice(regions)
        return min(rng.randrange(lo, hi), max(len(buf) - 1, 0))

    if rng.random() < 0.2:
        cut, o_lo = at(), rng.choice(_regions(other))[0]
        buf = buf[:cut] + other[o_lo:]
        how.append(f"splice@{cut}+other[{o_lo}:]")
    for _ in range(rng.randint(1, 3)):
        op = rng.choice(("flip", "flip", "flip", "truncate", "append", "lengthish", "insert", "delete"))
        if op == "append":
            extra = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
            buf.extend(extra)
            how.append(f"append {extra.hex()}")
            continue
        if not buf:
            continue
        i = at()
        if op == "flip":
            bit = rng.randrange(8)
            buf[i] ^= 0x80 >> bit
            how.append(f"flip {i}.{bit}")
        elif op == "truncate":
            del buf[i:]
            how.append(f"truncate {i}")
        elif op == "lengthish":
            buf[i] = rng.choice(_LENGTHISH)
            how.append(f"set {i}={buf[i]:02x}")
        elif op == "insert":
            buf.insert(i, rng.choice(_LENGTHISH))
            how.append(f"insert {i}")
        else:
            del buf[i]
            how.append(f"delete {i}")
    return bytes(buf), how


def _header_outside_signature(env: Environment, t: int, seq: int) -> bytes:
    """A beacon whose headerInfo carries p2pcdLearningRequest that the
    signature does not cover: signed over the tbsData *without* it, sent
    with it.  Only a verifier that re-encodes the parsed header (instead of
    using the octets received [SEC-011]) accepts it."""
    header = {"psid": env.main.psid, "generationTime": t}
    return env.sign_header(env.beacon_value(OPERATOR, t, seq), OPERATOR, {**header, "p2pcdLearningRequest": b"\x0a\x0b\x0c"}, signed_header=header)


# -- scenario kinds ---------------------------------------------------------------------

Builder = Callable[[Environment, random.Random, int], tuple[list[Step], tuple[str, ...]]]
RX_B = ("rx.beacon",)
RX_C = ("rx.coordination",)


def _k_mutant(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    coord = rng.random() < 0.4
    frame = _propose(env, rng, t, sender=rng.choice((OPERATOR, PEER))) if coord else _beacon(env, rng, t)
    other = _beacon(env, rng, t) if rng.random() < 0.5 else _propose(env, rng, t)
    mutated, how = mutate(rng, frame, other)
    return [Step("rx", t + rng.randrange(0, 200) * MS, mutated, "valid frame, " + ", ".join(how))], RX_C if coord else RX_B


def _k_garbage(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    n = rng.choice((0, 1, 3, 16, 64, 200))
    head = rng.choice((b"", b"\x03\x81\x00", b"\x03\x81\x00\x01\x03\x80"))
    return [Step("rx", t, head + bytes(rng.randrange(256) for _ in range(n)), f"{len(head)} header octets + {n} random")], RX_B


def _k_replay(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    coord = rng.random() < 0.3
    frame = _propose(env, rng, t) if coord else _beacon(env, rng, t)
    later = t + rng.choice((0, 10, 50, 500, 1500)) * MS
    return [Step("rx", t, frame, "valid frame"), Step("rx", later, frame, f"the same frame {(later - t) // MS} ms later")], RX_C if coord else RX_B


def _k_future(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    ahead = rng.choice((150, 200, 500, 1000, 3000, 4900, 20000))
    return [Step("rx", t, _beacon(env, rng, t + ahead * MS), f"generated {ahead} ms in the future")], RX_B


def _k_stale(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    age = rng.choice((1100, 1500, 3000, 10000, 60000))
    coord = rng.random() < 0.3
    if coord:
        gen = t - age * MS
        frame = _propose(env, rng, gen, not_before=gen, validity_ms=age + 5000)
    else:
        frame = _beacon(env, rng, t - age * MS, validityMs=60000)
    return [Step("rx", t, frame, f"generated {age} ms ago")], RX_C if coord else RX_B


def _k_bad_signer(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    which = rng.choice(("expired", "not-yet-valid", "untrusted", "unauthorized-PSID"))
    if which == "untrusted":
        value = env.beacon_value(OPERATOR, t, rng.randrange(65536))
        frame = env.sign(value, OPERATOR, t, signer=rng.choice(("digest", "certificate")), rogue=True)
    elif which == "unauthorized-PSID":  # a valid chain, a ticket that does not grant our PSID [TRU-004]
        sid = rng.choice((NO_PSID_ID, OTHER_PSIDS_ID))
        frame = env.beacon(sid, t, rng.randrange(65536), signer=rng.choice(("digest", "certificate")))
    else:
        sid = EXPIRED_ID if which == "expired" else FUTURE_ID
        frame = env.beacon(sid, t, rng.randrange(65536), signer=rng.choice(("digest", "certificate")))
    return [Step("rx", t, frame, f"beacon from an {which} signer")], RX_B


def _k_ssp(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    sender, function = rng.choice(
        ((PEER, "priority"), (PEER, "contingency"), (NO_FUNCTION_ID, "yieldPass"), (BAD_SSP_ID, "yieldPass"), (V2_SSP_ID, "yieldPass"), (LONG_SSP_ID, "yieldPass"))
    )
    frame = env.coordination("propose", sender, t, 1, function=function, participants=(sender, IUT_ID), txid=rng.randrange(1 << 32))
    return [Step("rx", t, frame, f"PROPOSE of {function} by {sender}, whose SSP does not grant it")], RX_C


def _k_signers(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    """Every kind of signer that must not be believed, in a random order
    [TRU-002]..[TRU-004]: expired, not yet valid, untrusted, and tickets
    whose chain validates but that do not grant the PSID."""
    which = ["expired", "not-yet-valid", "untrusted", "no-PSID", "other-PSIDs"]
    rng.shuffle(which)
    steps = []
    for i, w in enumerate(which):
        at = t + i * 10 * MS
        signer = rng.choice(("digest", "certificate"))
        if w == "untrusted":
            frame = env.sign(env.beacon_value(OPERATOR, at, rng.randrange(65536)), OPERATOR, at, signer=signer, rogue=True)
        else:
            sid = {"expired": EXPIRED_ID, "not-yet-valid": FUTURE_ID, "no-PSID": NO_PSID_ID, "other-PSIDs": OTHER_PSIDS_ID}[w]
            frame = env.beacon(sid, at, rng.randrange(65536), signer=signer)
        steps.append(Step("rx", at, frame, f"beacon from an {w} signer ({signer})"))
    return steps, RX_B


def _k_unsigned_header(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    return [Step("rx", t, _header_outside_signature(env, t, rng.randrange(65536)), "header component outside the signed octets")], RX_B


def _k_outsider(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    txid = rng.randrange(1 << 32)
    parts = (OPERATOR, IUT_ID)
    p = env.coordination("propose", OPERATOR, t, 1, txid=txid, participants=parts)
    lifecycle = rng.choice(("commit", "abort"))
    c = env.coordination(lifecycle, PEER, t + 100 * MS, 1, initiator=OPERATOR, txid=txid, participants=(*parts, PEER))
    return [Step("rx", t, p, "PROPOSE (1002, 1001)"), Step("rx", t + 100 * MS, c, f"{lifecycle.upper()} by 1003, not a participant, claiming to be one")], RX_C


def _k_expired_commitment(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    txid = rng.randrange(1 << 32)
    parts = (OPERATOR, PEER)
    window = rng.choice((400, 800))
    p = env.coordination("propose", OPERATOR, t, 1, txid=txid, participants=parts, validity_ms=window, not_before=t)
    c = env.coordination("commit", PEER, t + 100 * MS, 1, initiator=OPERATOR, txid=txid, participants=parts, validity_ms=window, not_before=t)
    end = t + (window + 1) * MS
    late = end + rng.choice((0, 50)) * MS
    step = rng.choice(("clear", "abort"))
    # generated inside the window, delivered after its end (as late as a frame may be)
    g = t + (window - 50) * MS
    x = env.coordination(step, OPERATOR, g, 2, initiator=OPERATOR, txid=txid, participants=parts, validity_ms=window, not_before=t)
    steps = [Step("rx", t, p, "PROPOSE"), Step("rx", t + 100 * MS, c, "COMMIT: committed"), Step("tick", end, note="the window ends")]
    steps.append(Step("rx", late, x, f"{step.upper()} generated inside the window, heard after it ended"))
    return steps, (*RX_C, "timers")


def _k_sequence_wrap(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    first, second = rng.choice(((0, 65535), (1, 40000), (10, 32778)))
    p1 = env.coordination("propose", OPERATOR, t, first, txid=1, participants=(OPERATOR, IUT_ID))
    p2 = env.coordination("propose", OPERATOR, t + 100 * MS, second, txid=2, participants=(OPERATOR, IUT_ID))
    return [Step("rx", t, p1, f"PROPOSE seq {first}"), Step("rx", t + 100 * MS, p2, f"PROPOSE seq {second}: before {first} in serial order")], RX_C


def _k_degrade(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    """Authentic beacons that are degraded (or are not, just inside a bound)."""
    field_, value = rng.choice(
        (
            ("navIntegrity__horizontalProtectionLevel", rng.choice((500, 501, 900))),
            ("navIntegrity__verticalProtectionLevel", rng.choice((750, 751))),
            ("navIntegrity__gnssStatus", rng.choice(("noFix", "fix2d", "differential"))),
            ("navIntegrity__jammingDetected", True),
            ("navIntegrity__spoofingSuspected", True),
            ("kinematics__horizontalAccuracy", rng.choice((300, 301, 10_001))),
            ("kinematics__verticalAccuracy", rng.choice((450, 451))),
            ("kinematics__speedAccuracy", rng.choice((500, 501, 1001))),
            ("awareness__ownTrackQuality", rng.choice((49, 50))),
            ("intent__confidence", rng.choice((49, 50))),
        )
    )
    late = rng.choice((0, 0, 250, 251, 400))
    sender = rng.choice(_SENDERS)
    frame = env.beacon(sender, t, rng.randrange(65536), signer=_signer(rng, sender), **{field_: value})
    return [Step("rx", t + late * MS, frame, f"{field_.replace('__', '.')} = {value}, received {late} ms after generation")], ("rx.beacon", "degrade")


def _k_transmit(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    """Triggers: beacons at and around the minimum interval, a proposal and
    its steps, a step of a transaction that does not exist."""
    from .cases.families import _own_state

    gap = rng.choice((30, 49, 50, 100, 1000))
    steps = [
        Step("trigger", t, note="beacon", fields={"action": "beacon", "state": _own_state(env, t)}),
        Step("trigger", t + gap * MS, note=f"beacon {gap} ms later", fields={"action": "beacon", "state": _own_state(env, t + gap * MS)}),
    ]
    from v2vproto import codec

    params = codec.to_json("FunctionParameters", ("yieldPass", {"yielder": PEER, "passer": IUT_ID, "crossingPoint": {"latitude": 473_977_000, "longitude": 85_456_000, "altitude": 52_000}}))
    duration = rng.choice((1000, 5000, 30_000, 30_001))
    steps.append(Step("trigger", t + (gap + 100) * MS, note=f"propose {duration} ms", fields={"action": "propose", "function": "yieldPass", "participants": [IUT_ID, PEER], "parameters": params, "durationMs": duration}))
    action = rng.choice(("abort", "clear", "commit"))
    steps.append(Step("trigger", t + (gap + 200) * MS, note=f"{action} of transaction (1001, {rng.choice((0, 9))})", fields={"action": action, "initiator": IUT_ID, "transactionId": rng.choice((0, 9))}))
    return steps, ("tx.beacon", "tx.coordination", "rx.coordination")


_RELAY_REVISIONS = ("fresh", "direct-duplicate", "relayed-duplicate", "older", "after-clear", "stale")
_RELAY_ORIGINS = ("fresh", "unpermitted", "forged", "misstated")


def _k_relay_revision(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    """Relayed hazards and their revisions [HAZ-008]..[HAZ-012]: one of a
    fresh relay, a duplicate (heard directly or relayed before), an older
    revision than one held, a revision after the clear, an origin at and past
    the relay maximum age."""
    return _relay_probe(env, rng, t, rng.choice(_RELAY_REVISIONS), rng.randrange(1, 60_000), 1), RX_C


def _k_relay_origin(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    """Relays judged by their origin [HAZ-005]..[HAZ-007]: a fresh relay, an
    origin its originator may not declare, a forged origin and a relay that
    misstates its origin, each of its own hazard, in a random order."""
    steps: list[Step] = []
    order = list(_RELAY_ORIGINS)
    rng.shuffle(order)
    zones = rng.sample(range(1, 60_000), len(order))
    for i, (which, zone) in enumerate(zip(order, zones)):
        steps += _relay_probe(env, rng, t + i * 200 * MS, which, zone, i + 1)
    return steps, RX_C


def _relay_probe(env: Environment, rng: random.Random, t: int, which: str, zone: int, seq: int) -> list[Step]:
    """The steps of one relay probe of hazard ``zone`` (the relayer's
    sequence numbers from ``seq``)."""
    from .cases.rule_coverage import hazard_origin, hazard_relay

    relayer, relayer_signer = rng.choice(((PEER, "digest"), (PEER2, "certificate")))
    later = t + rng.choice((100, 150, 190)) * MS
    appear = hazard_origin(env, t, seq, zone)

    def relay(of: bytes, when: int, n: int = seq, by: int = relayer, signer: str = relayer_signer, **kw: Any) -> bytes:
        return hazard_relay(env, of, by, when, n, zone, txid=rng.randrange(1 << 32), signer=signer, **kw)

    if which == "fresh":
        return [Step("rx", later, relay(appear, later), f"a relay of hazard {zone}, never heard")]
    if which == "direct-duplicate":
        return [Step("rx", t, appear, f"1002 declares hazard {zone}"), Step("rx", later, relay(appear, later), "a relay of the same revision")]
    if which == "relayed-duplicate":
        other, other_signer = (PEER2, "certificate") if relayer == PEER else (PEER, "digest")
        return [Step("rx", later, relay(appear, later), f"a relay of hazard {zone}"), Step("rx", later + 50 * MS, relay(appear, later + 50 * MS, by=other, signer=other_signer), "another station relays the same revision")]
    if which in ("older", "after-clear"):
        newer_t = t + 2000 * MS
        if which == "older":
            newer = hazard_origin(env, newer_t, seq + 1, zone, radius=250, txid=zone + 1)
            first = Step("rx", newer_t + 100 * MS, relay(newer, newer_t + 100 * MS, radius=250), f"a relay of hazard {zone}'s change (revision 2)")
        else:
            newer = hazard_origin(env, newer_t, seq + 1, zone, function="hazardClear", txid=zone + 1)
            first = Step("rx", newer_t, newer, f"1002 clears hazard {zone}")
        late = newer_t + 500 * MS
        return [first, Step("rx", late, relay(appear, late, seq + 1), "a late relay of the appearance (revision 1)")]
    if which == "stale":
        age = rng.choice((29_999, 30_000, 30_001, 31_000, 45_000))
        gen = t - age * MS
        origin = hazard_origin(env, gen, seq, zone, validity_ms=age + 10_000)
        return [Step("rx", t, relay(origin, t), f"a relay of an origin {age} ms old")]
    if which == "unpermitted":  # 1004's basic ticket does not grant CONTINGENCY [HAZ-006]
        origin = hazard_origin(env, t, seq, zone, sender=PEER2, signer="certificate")
        return [Step("rx", later, relay(origin, later, by=PEER, signer="digest", originator=PEER2), f"a relay of 'hazard {zone}' declared by 1004, whose ticket lacks CONTINGENCY")]
    if which == "forged":
        i = rng.randrange(len(appear) - 64, len(appear))
        forged = appear[:i] + bytes([appear[i] ^ (1 << rng.randrange(8))]) + appear[i + 1 :]
        return [Step("rx", later, relay(forged, later), f"a relay whose origin's signature octet {i} is altered")]
    return [Step("rx", later, relay(appear, later, radius=rng.choice((151, 900))), "a relay whose zone differs from its origin's")]


_REENCODE_HEADERS = (
    ("p2pcdLearningRequest", b"\x0a\x0b\x0c"),
    ("p2pcdLearningRequest", b"\x00\x00\x00"),
    ("missingCrlIdentifier", {"cracaId": b"\x01\x02\x03", "crlSeries": 7}),
)


def _k_reencoded(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    """Signatures over the octets received, never a re-encoding [SEC-011],
    [TRU-005]: a frame whose headerInfo carries a component the parse keeps
    but a re-encoding of its fields loses, signed over the octets as sent
    (authentic) or over the header without it (not authentic), or sent
    without a component it was signed with."""
    name, value = rng.choice(_REENCODE_HEADERS)
    sender = rng.choice((OPERATOR, PEER))
    seq = rng.randrange(65536)
    coord = rng.random() < 0.3
    msg = env.coordination_value("propose", sender, t, seq, txid=rng.randrange(1 << 32), participants=(sender, IUT_ID)) if coord else env.beacon_value(sender, t, seq)
    plain = {"psid": env.main.psid, "generationTime": t}
    extra = {**plain, name: value}
    how = rng.choice(("signed-as-sent", "outside-signature", "signed-then-dropped"))
    if how == "signed-as-sent":
        frame, note = env.sign_header(msg, sender, extra), f"headerInfo with {name}, signed as sent"
    elif how == "outside-signature":
        frame, note = env.sign_header(msg, sender, extra, signed_header=plain), f"headerInfo with {name} the signature does not cover"
    else:
        frame, note = env.sign_header(msg, sender, plain, signed_header=extra), f"signed with {name} in headerInfo, sent without it"
    return [Step("rx", t + rng.randrange(0, 50) * MS, frame, note)], RX_C if coord else RX_B


_FORMS: list[tuple[str, bytes]] = []


def _k_noncanonical(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    """Authentic frames in a non-canonical or out-of-profile encoding,
    correctly signed (the canonical family's forms, [SEC-001], [PKI-004]),
    then a canonical beacon: one encoding only is accepted."""
    from .cases.canonical import forms

    if not _FORMS:  # built once (certificates are re-issued for them)
        _FORMS.extend((f"{cid}: {text}", frame) for cid, _, text, frame in forms(env, T0))
    note, frame = rng.choice(_FORMS)
    at = T0 + rng.randrange(0, 80) * MS
    return [Step("rx", at, frame, note), Step("rx", at + 10 * MS, env.beacon(OPERATOR, at, rng.randrange(65536)), "a canonical beacon afterwards")], RX_B


def _k_slow_neighbour(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    """A neighbour that beacons at an adapted interval (up to 600 ms,
    [CNG-040]) or falls silent: the table after silences around the beacon
    interval and the neighbour expiry [BEL-002]."""
    sender = rng.choice(_SENDERS)
    signer = _signer(rng, sender)
    seq = rng.randrange(65535)
    gap = rng.choice((450, 500, 501, 550, 600))
    steps = [Step("rx", t, env.beacon(sender, t, seq, signer=signer), f"beacon of {sender}")]
    if rng.random() < 0.5:
        t2 = t + gap * MS
        steps.append(Step("rx", t2, env.beacon(sender, t2, (seq + 1) % 65536, signer=signer), f"the next beacon {gap} ms later"))
        t = t2
    silence = rng.choice((499, 500, 501, 590, 600, 1100, 2999, 3000, 3001))
    steps.append(Step("tick", t + silence * MS, note=f"{silence} ms of silence"))
    return steps, ("rx.beacon", "timers")


def _k_beacon_load(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    """The beacon interval under load [CNG-020], [CNG-021], [CNG-002],
    [CNG-010]: a channel busy ratio, then beacons at and around the
    load-adapted interval (the oracle refuses one sent too early), some in
    the emergency operating state, the report sometimes left to age past 1 s."""
    from .cases.families import _own_state

    cbr = rng.choice((0.2, 0.3, 0.45, 0.55, 0.7, 0.9, 1.0))
    emergency = rng.random() < 0.15
    steps: list[Step] = []
    at = t
    for i in range(rng.randint(2, 5)):
        if i:
            at += rng.choice((100, 150, 200, 300, 349, 350, 400, 500, 599, 600, 1000)) * MS
        state = _own_state(env, at)
        if emergency:
            state["operatingState"] = "emergency"
        fields: dict[str, Any] = {"action": "beacon", "state": state, **({"cbr": cbr} if i == 0 else {})}
        steps.append(Step("trigger", at, note=f"beacon {(at - t) // MS} ms after the first, CBR {cbr} reported at the first" + (" (emergency)" if emergency else ""), fields=fields))
    return steps, ("tx.beacon", "tx.congestion")


def _k_congestion(env: Environment, rng: random.Random, t: int) -> tuple[list[Step], tuple[str, ...]]:
    """The send queue under load [CNG-030]..[CNG-033]: a channel busy ratio,
    frames of every class queued in a random order (steps of one transaction
    among them) and the transmission opportunity, at once, or after some of
    them lapsed."""
    from v2vproto import codec, messages

    from .cases.families import _own_state

    cbr = rng.choice((0.2, 0.3, 0.45, 0.55, 0.7, 0.9, 1.0))
    steps: list[Step] = []
    yield_params = codec.to_json("FunctionParameters", ("yieldPass", {"yielder": PEER, "passer": IUT_ID, "crossingPoint": {"latitude": 473_977_000, "longitude": 85_456_000, "altitude": 52_000}}))
    _, cont = messages.example_coordination("propose", "contingency")
    cont_params = codec.to_json("FunctionParameters", cont["parameters"])
    steps.append(Step("rx", t, env.coordination("propose", OPERATOR, t, 1, participants=(OPERATOR, IUT_ID)), "PROPOSE 1002 -> 1001 (to commit to)"))
    own = 0  # the IUT's own transactions, numbered from 0
    at = t
    # two batches: the first sent while every frame is fresh, the second after some lapsed
    for batch, waits in enumerate(((1, 1, 5, 50, 99), (101, 150, 300))):
        kinds = [rng.choice(("beacon", "propose", "propose", "contingency", "commit", "abort")) for _ in range(rng.randint(2, 12))]
        for i, kind in enumerate(kinds):
            at += rng.choice((1, 1, 2, 10, 60)) * MS
            fields: dict[str, Any] = {"queue": True, "expectFrames": 0, **({"cbr": cbr} if i == batch == 0 else {})}
            if kind == "beacon":
                fields.update(action="beacon", state=_own_state(env, at))
            elif kind in ("propose", "contingency"):
                fields.update(action="propose", function="yieldPass" if kind == "propose" else "contingency", participants=[IUT_ID, PEER], resource={"kind": "crossing", "id": 12},
                              durationMs=5000, parameters=yield_params if kind == "propose" else cont_params)
                own += 1
            elif kind == "commit":
                fields.update(action="commit", initiator=OPERATOR, transactionId=7)
            else:
                if own == 0:
                    continue
                fields.update(action="abort", initiator=IUT_ID, transactionId=rng.randrange(own), reason="conflictDetected")
            steps.append(Step("trigger", at, note=f"{kind}, queued", fields=fields))
        wait = rng.choice(waits)
        at += wait * MS
        steps.append(Step("trigger", at, note=f"the transmission opportunity {wait} ms after the last frame queued", fields={"action": "transmit"}))
    return steps, ("tx.beacon", "tx.coordination", "tx.congestion", "rx.coordination")


#: name -> (weight, builder)
KINDS: dict[str, tuple[int, Builder]] = {
    "mutant": (12, _k_mutant),
    "garbage": (2, _k_garbage),
    "replay": (3, _k_replay),
    "future": (2, _k_future),
    "stale": (2, _k_stale),
    "bad-signer": (2, _k_bad_signer),
    "ssp": (2, _k_ssp),
    "unsigned-header": (1, _k_unsigned_header),
    "outsider": (2, _k_outsider),
    "expired-commitment": (2, _k_expired_commitment),
    "sequence-wrap": (2, _k_sequence_wrap),
}
#: Kinds only differential mode runs (their findings are not accepted
#: frames: the classic mode has nothing to judge them by).
DIFFERENTIAL_KINDS: dict[str, tuple[int, Builder]] = {
    "degrade": (3, _k_degrade),
    "transmit": (2, _k_transmit),
    "relay-revision": (3, _k_relay_revision),
    "relay-origin": (2, _k_relay_origin),
    "reencoded": (2, _k_reencoded),
    "noncanonical": (2, _k_noncanonical),
    "slow-neighbour": (2, _k_slow_neighbour),
    "signers": (1, _k_signers),
    "beacon-load": (2, _k_beacon_load),
    "congestion": (3, _k_congestion),
}


def scenarios(seed: int, count: int | None = None, differential: bool = False) -> Any:
    """The scenarios of ``seed`` (an endless generator when ``count`` is None)."""
    env = environment()
    rng = random.Random(seed)
    kinds = {**KINDS, **DIFFERENTIAL_KINDS} if differential else KINDS
    names = list(kinds)
    weights = [kinds[n][0] for n in names]
    rounds: list[str] = []
    i = 0
    while count is None or i < count:
        if not differential:
            kind = rng.choices(names, weights)[0]
        else:
            # rounds of every kind once plus as many weighted draws, shuffled:
            # each kind runs at least once in each round of 2 x len(kinds)
            # scenarios, however small its weight (a fault only one kind
            # reaches is found within a bounded count)
            if not rounds:
                rounds = names + rng.choices(names, weights, k=len(names))
                rng.shuffle(rounds)
            kind = rounds.pop()
        # every scenario starts at the suite's time origin, a little later each time
        t = T0 + rng.randrange(0, 1000) * MS
        steps, requires = kinds[kind][1](env, rng, t)
        if differential:  # the tables afterwards [IUT-016]
            end = max(st.time for st in steps)
            steps = steps + [Step("query", end, note="the neighbour table", fields={"what": "neighbors"}), Step("query", end, note="the transaction table", fields={"what": "transactions"})]
        yield Scenario(i, kind, steps, requires)
        i += 1


# -- running ------------------------------------------------------------------------------


class _Oracle:
    def __init__(self) -> None:
        self.iut = ReferenceIut()
        self.n = 0

    def ask(self, request: dict[str, Any]) -> dict[str, Any]:
        self.n += 1
        answer = self.iut.handle({"id": self.n, **request})
        answer.pop("id", None)
        return answer


def _configure() -> dict[str, Any]:
    return environment().configure(config_parameters())


def fuzz_iut(
    iut: Iut,
    *,
    seed: int = 0,
    count: int = 300,
    time_budget: float | None = None,
    out_dir: Path | None = None,
    on_scenario: Callable[[Scenario, Finding | None], None] | None = None,
    differential: bool = False,
) -> FuzzReport:
    """Run ``count`` scenarios of ``seed`` (or until ``time_budget`` seconds
    have passed) against ``iut``; write reproducers to ``out_dir``.  With
    ``differential``, every answer is compared whole and graded."""
    report = FuzzReport(iut.description, seed)
    report.differential = differential
    configure = _configure()
    kept: Counter = Counter()
    start = time.monotonic()
    if iut.hello is None:
        iut.start()
    for sc in scenarios(seed, count, differential):
        if time_budget is not None and time.monotonic() - start > time_budget:
            report.stopped_by_budget = True
            break
        report.scenarios += 1
        report.by_kind[sc.kind] += 1
        if not set(sc.requires) <= iut.capabilities:
            report.unsupported += 1
            continue
        finding = _run_scenario(iut, sc, configure, report, differential)
        if finding is not None:
            signature = (finding.kind, sc.kind, (finding.oracle or {}).get("reason"))
            kept[signature] += 1
            if out_dir is not None and kept[signature] <= KEEP_PER_SIGNATURE:
                finding.reproducer = str(_save(out_dir, report, sc, finding, configure))
            report.findings.append(finding)
            if finding.kind in ("crash", "hang", "protocol"):
                try:
                    iut.restart()
                    report.restarts += 1
                except IutFailure:
                    report.seconds = time.monotonic() - start
                    raise
        if on_scenario is not None:
            on_scenario(sc, finding)
    report.seconds = time.monotonic() - start
    return report


_AUTHORITY = ("none", "advisory", "limited", "full")


def _rank(authority: Any) -> int:
    return _AUTHORITY.index(authority) if authority in _AUTHORITY else -1


def grade_step(request: dict[str, Any], expected: dict[str, Any], answer: dict[str, Any], tx_state: dict[str, Any] | None = None) -> tuple[str, str] | None:
    """(grade, what differs) between the oracle's and the IUT's answers to one
    request, or None when they agree (differential mode).  Both answers are
    ``ok`` ones or refusals; ``id`` is ignored."""
    op = request["op"]
    e_ok, a_ok = expected.get("ok", True), answer.get("ok", True)
    if op == "trigger":
        if e_ok and not a_ok:
            return "strictness", f"trigger {request.get('action')}: refused ({answer['error'].get('code')}), the oracle emits {len(expected.get('frames', []))} frame(s)"
        if a_ok and not e_ok:
            return "security", f"trigger {request.get('action')}: emitted {len(answer.get('frames', []))} frame(s), the oracle refuses ({expected['error'].get('code')}: {expected['error'].get('message', '')})"
        if not e_ok:
            return None
        from .cases.txchecks import check_trigger
        from .model import Step as CaseStep

        fields = {k: v for k, v in request.items() if k not in ("op", "id")}
        if request.get("action") == "transmit":  # what the scheduler sends [CNG-030]..[CNG-032]
            checks = ("encoding", "signature", "cng-load", "cng-order", "cng-budget", "cng-late", "cng-work")
        elif request.get("queue"):  # handed to the scheduler: nothing on air yet
            checks = ("count", "cng-load")
        else:  # on air at once; its airtime counts against the budgets [CNG-011]
            checks = ("count", "encoding", "signature", "identity", "sequence", "certificate", "validity", "accepted", "cng-load")
        step = CaseStep("trigger", fields, expected=expected, tx_checks=checks)
        problems = check_trigger(step, answer, tx_state if tx_state is not None else {})
        if problems:
            rule, text = problems[0]
            return "safety", f"trigger {request.get('action')}: {text} [{rule}]"
        return None
    if not (e_ok and a_ok):
        if e_ok != a_ok:
            return "strictness" if e_ok else "security", f"{op}: the oracle {'answers' if e_ok else 'refuses'}, the IUT {'answers' if a_ok else 'refuses'}"
        return None
    if op == "rx":
        ov, iv = expected["verdict"], answer["verdict"]
        oa, ia = expected.get("authority"), answer.get("authority")
        said = f"the oracle {ov} {expected['reason']} [{expected.get('rule')}]" + (f" ({oa})" if ov == "DEGRADE" else "") + f", the IUT {iv} {answer.get('reason')}" + (f" ({ia})" if iv == "DEGRADE" else "")
        if ov == "REJECT" and iv != "REJECT":
            return "security", said
        if ov != "REJECT" and iv == "REJECT":
            return "strictness", said
        if ov == "DEGRADE" and iv == "ACCEPT" and answer.get("reason") == "OK":
            return "safety", said + ": full authority where degraded was due"
        if ov == "ACCEPT" and expected["reason"] == "OK" and iv == "DEGRADE":
            return "strictness", said
        if ov == iv == "DEGRADE" and oa != ia:
            return ("safety" if _rank(ia) > _rank(oa) else "strictness"), said
        if ov != iv or expected["reason"] != answer.get("reason"):
            return "reason", said
        return None
    if op == "tick":
        def keys(a: dict[str, Any]) -> set[tuple[Any, ...]]:
            out = set()
            for e in a.get("expired", []):
                if isinstance(e, dict):
                    out.add(("neighbor", e.get("stationId")) if e.get("kind") == "neighbor" else ("transaction", e.get("initiator"), e.get("transactionId")))
            return out

        missed, extra = keys(expected) - keys(answer), keys(answer) - keys(expected)
        if missed:
            return "safety", f"tick: the oracle expires {sorted(missed)}, the IUT does not"
        if extra:
            return "strictness", f"tick: the IUT expires {sorted(extra)}, the oracle does not"
        return None
    if op == "query":
        what = request.get("what")
        if what == "neighbors":
            o = {n["stationId"]: n for n in expected.get("neighbors", [])}
            i = {n.get("stationId"): n for n in answer.get("neighbors", []) if isinstance(n, dict)}
            if set(i) - set(o):
                return "security", f"neighbors: the IUT believes {sorted(set(i) - set(o))}, the oracle has no such neighbour"
            if set(o) - set(i):
                return "strictness", f"neighbors: the IUT forgot {sorted(set(o) - set(i))}"
            for sid in sorted(o):
                if i[sid].get("sequence") != o[sid]["sequence"]:
                    return "safety", f"neighbors: {sid} at sequence {i[sid].get('sequence')}, the oracle {o[sid]['sequence']}: belief from another frame"
                if i[sid].get("authority") != o[sid]["authority"]:
                    higher = _rank(i[sid].get("authority")) > _rank(o[sid]["authority"])
                    return ("safety" if higher else "strictness"), f"neighbors: {sid} with authority {i[sid].get('authority')}, the oracle {o[sid]['authority']}"
            return None
        o = {(t["initiator"], t["transactionId"]): t["state"] for t in expected.get("transactions", [])}
        i = {(t.get("initiator"), t.get("transactionId")): t.get("state") for t in answer.get("transactions", []) if isinstance(t, dict)}
        if set(i) - set(o):
            return "security", f"transactions: the IUT holds {sorted(set(i) - set(o))}, the oracle has no such transaction"
        if set(o) - set(i):
            return "strictness", f"transactions: the IUT lost {sorted(set(o) - set(i))}"
        for key in sorted(o):
            if i[key] != o[key]:
                grade = "safety" if i[key] in ("committed", "proposed") else "strictness"
                return grade, f"transactions: {key} is {i[key]}, the oracle's is {o[key]}"
        return None
    return None


_QUERY_NEEDS = {"neighbors": "query.neighbors", "transactions": "query.transactions"}


def _run_scenario(iut: Iut, sc: Scenario, configure: dict[str, Any], report: FuzzReport, differential: bool = False) -> Finding | None:
    oracle = _Oracle()
    sc_answers = sc.answers
    sc_answers.clear()
    tx_state: dict[str, Any] = {}

    def send(i: int, request: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any] | Finding]:
        expected = oracle.ask(request)
        report.requests += 1
        try:
            answer = iut.request(request["op"], **{k: v for k, v in request.items() if k != "op"})
        except IutTimeout as exc:
            sc_answers.append((expected, None))
            return expected, Finding("hang", sc.index, sc.kind, i, str(exc), expected, None)
        except IutCrashed as exc:
            sc_answers.append((expected, None))
            tail = iut.stderr_tail()
            return expected, Finding("crash", sc.index, sc.kind, i, str(exc) + (f"\n{tail}" if tail else ""), expected, None)
        except IutFailure as exc:
            sc_answers.append((expected, None))
            return expected, Finding("protocol", sc.index, sc.kind, i, f"{exc} [{exc.rule}]", expected, None)
        answer = {k: v for k, v in answer.items() if k != "id"}
        sc_answers.append((expected, answer))
        return expected, answer

    for i, request in enumerate(({"op": "reset"}, {"op": "configure", **configure})):
        expected, answer = send(-2 + i, request)
        if isinstance(answer, Finding):
            return answer
        if not answer["ok"]:
            return Finding("protocol", sc.index, sc.kind, -2 + i, f"{request['op']} refused: {answer['error']}", expected, answer)
    steps = [st for st in sc.steps if st.op != "query" or _QUERY_NEEDS[st.fields["what"]] in iut.capabilities]
    sc.steps[:] = steps
    for i, step in enumerate(steps):
        request = step.request()
        expected, answer = send(i, request)
        if isinstance(answer, Finding):
            return answer
        if not answer["ok"]:
            code = answer["error"]["code"]
            if code == "UNSUPPORTED":
                report.unsupported += 1
                return None
            if code == "INTERNAL":
                return Finding("crash", sc.index, sc.kind, i, f"{step.op} answered {code}: {answer['error'].get('message', '')}", expected, answer)
            if not (differential and step.op == "trigger" and code == "BAD_REQUEST"):
                return Finding("protocol", sc.index, sc.kind, i, f"{step.op} answered {code}: {answer['error'].get('message', '')}", expected, answer)
        if differential:
            graded = grade_step(request, expected, answer, tx_state)
            if graded is not None:
                grade, detail = graded
                return Finding(grade, sc.index, sc.kind, i, f"{step.note}: {detail}", expected, answer)
            continue
        if step.op == "tick":
            def txs(a: dict[str, Any]) -> set[tuple[Any, Any]]:
                return {(e.get("initiator"), e.get("transactionId")) for e in a.get("expired", []) if isinstance(e, dict) and e.get("kind") == "transaction"}

            missed = txs(expected) - txs(answer)
            if missed:
                detail = f"{step.note}: the oracle expires {sorted(missed)}, the IUT does not"
                return Finding("missed-expiry", sc.index, sc.kind, i, detail, expected, answer)
            continue
        ours, theirs = expected["verdict"], answer["verdict"]
        if ours == "REJECT" and theirs != "REJECT":
            detail = f"{step.note}: the oracle says REJECT {expected['reason']} [{expected.get('rule')}], the IUT {theirs} {answer.get('reason')}"
            return Finding("accepted-invalid", sc.index, sc.kind, i, detail, expected, answer)
        if ours != "REJECT" and theirs == "REJECT":
            report.divergences += 1
            return None
    return None


def _save(out_dir: Path, report: FuzzReport, sc: Scenario, finding: Finding, configure: dict[str, Any]) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{len(report.findings) + 1:04d}-{finding.kind}-{sc.kind}-s{sc.index}.json"
    answers = sc.answers
    setup = answers[:2]
    steps = []
    for i, step in enumerate(sc.steps):
        if i + 2 >= len(answers):
            break
        expected, answer = answers[i + 2]
        steps.append({**step.request(), "note": step.note, "oracle": expected, "answer": answer})
    body = {
        "finding": finding.as_json() | {"reproducer": None},
        "iut": report.iut,
        "seed": report.seed,
        "scenario": {"index": sc.index, "kind": sc.kind, "requires": list(sc.requires)},
        # numbered as the adapter protocol wants them [IUT-003]: the list,
        # one per line, can be piped to an adapter as it is (the .ndjson beside)
        "requests": [
            {"id": n + 1, **r}
            for n, r in enumerate([{"op": "reset"}, {"op": "configure", **configure}] + [{k: v for k, v in s.items() if k not in ("note", "oracle", "answer")} for s in steps])
        ],
        "mode": "differential" if report.differential else "classic",
        "setup": [{"oracle": e, "answer": a} for e, a in setup],
        "steps": steps,
    }
    _write_atomic(path, json.dumps(body, indent=1) + "\n")
    _write_atomic(path.with_suffix(".ndjson"), "".join(json.dumps(r) + "\n" for r in body["requests"]))
    return path


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


class ReproducerError(ValueError):
    """A reproducer file that cannot be replayed (names the field)."""


def load_reproducer(path: Path) -> list[dict[str, Any]]:
    """The requests of a reproducer (a fuzz finding's JSON, or its .ndjson),
    without their ``id``s."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ReproducerError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        if str(path).endswith(".ndjson"):
            requests = [json.loads(line) for line in text.splitlines() if line.strip()]
        else:
            requests = json.loads(text)["requests"]
    except (ValueError, KeyError, TypeError) as exc:
        raise ReproducerError(f"{path}: not a reproducer (expected a fuzz finding's JSON with 'requests', or NDJSON requests): {exc}") from None
    if not isinstance(requests, list) or not all(isinstance(r, dict) and isinstance(r.get("op"), str) for r in requests):
        raise ReproducerError(f"{path}: requests: expected a list of objects with an 'op'")
    return [{k: v for k, v in r.items() if k != "id"} for r in requests]


def replay_reproducer(path: Path, iut: Iut) -> list[dict[str, Any]]:
    """Send a reproducer's requests to ``iut`` again; returns the answers
    (without ``id``)."""
    requests = load_reproducer(path)
    if iut.hello is None:
        iut.start()
    answers = []
    for request in requests:
        answer = iut.request(request["op"], **{k: v for k, v in request.items() if k != "op"})
        answers.append({k: v for k, v in answer.items() if k != "id"})
    return answers


def replay_differential(path: Path, iut: Iut) -> list[dict[str, Any]]:
    """Send a reproducer's requests to ``iut`` and to a fresh oracle, and grade
    each answer (:func:`grade_step`): one record per request with ``grade``
    None where they agree.  A crash, hang or protocol error ends the list
    with that grade."""
    requests = load_reproducer(path)
    if iut.hello is None:
        iut.start()
    oracle = _Oracle()
    tx_state: dict[str, Any] = {}
    out = []
    for request in requests:
        expected = oracle.ask(request)
        record: dict[str, Any] = {"request": request, "oracle": expected, "answer": None, "grade": None, "detail": ""}
        out.append(record)
        try:
            answer = iut.request(request["op"], **{k: v for k, v in request.items() if k != "op"})
        except IutFailure as exc:
            record["grade"] = {"timeout": "hang", "crash": "crash"}.get(exc.kind, "protocol")
            record["detail"] = str(exc)
            break
        answer = {k: v for k, v in answer.items() if k != "id"}
        record["answer"] = answer
        if request["op"] in ("reset", "configure", "hello", "shutdown"):
            if expected.get("ok") != answer.get("ok"):
                record["grade"], record["detail"] = "protocol", f"{request['op']}: the oracle {'answers' if expected.get('ok') else 'refuses'}, the IUT {'answers' if answer.get('ok') else 'refuses'}"
            continue
        if not answer.get("ok", True) and answer["error"].get("code") == "INTERNAL":
            record["grade"], record["detail"] = "crash", f"{request['op']} answered INTERNAL: {answer['error'].get('message', '')}"
            continue
        graded = grade_step(request, expected, answer, tx_state)
        if graded is not None:
            record["grade"], record["detail"] = graded
    return out


def summary_lines(report: FuzzReport) -> list[str]:
    """A short human summary of a run."""
    lines = [
        f"{report.scenarios} scenarios, {report.requests} requests in {report.seconds:.1f} s against {report.iut} (seed {report.seed})"
        + (" -- stopped by the time budget" if report.stopped_by_budget else "")
    ]
    if report.unsupported:
        lines.append(f"{report.unsupported} scenarios not run: the IUT does not declare what they need")
    if report.divergences:
        lines.append(f"{report.divergences} scenarios where the IUT rejected what the oracle accepts (not findings; see v2v conformance run)")
    if not report.findings:
        lines.append("no findings")
        return lines
    counts = Counter((f.kind, f.scenario_kind) for f in report.findings)
    lines.append(f"{len(report.findings)} findings:")
    for (kind, sk), n in sorted(counts.items()):
        example = next(f for f in report.findings if (f.kind, f.scenario_kind) == (kind, sk))
        lines.append(f"  {kind:16s} {sk:20s} x{n:<4d} e.g. {example.detail.splitlines()[0][:150]}")
    saved = [f.reproducer for f in report.findings if f.reproducer]
    if saved:
        lines.append(f"{len(saved)} reproducers in {Path(saved[0]).parent} (at most {KEEP_PER_SIGNATURE} per kind, scenario kind and oracle reason)")
    return lines
