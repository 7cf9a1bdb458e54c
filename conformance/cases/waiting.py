"""Cases the mutation analysis was waiting on (issue 15, "survivors that
wait on a case"): two behaviours no case told apart.

- *The replay cache's shrink order* [RPL-004]: when a sender needs more keys
  than its bound, the keys dropped are its oldest by generation time, of
  every message class together.  A cache that orders them otherwise (by
  class first, say) drops a newer beacon while an older PROPOSE stays, raises
  the floor too high, and refuses an unseen, fresh beacon as a replay.  With
  4 keys per sender the fifth key drops the two oldest (down to 3,
  three quarters of the bound), so the floor is the second oldest.
- *A relayed origin signed with several certificates* [HAZ-005], [SEC-021]:
  the origin is judged as if it had been received, and a ``certificate``
  signer's first certificate is the signing one, each further one the issuer
  of the one before.  An origin carrying its ticket with the ticket's CA (and
  the root) is the ticket's; a receiver that took another certificate of the
  list for the signer refuses an authentic hazard.

Every step states its answer from the spec (``expect=``).  IDs come from
:class:`conformance.caseids.CaseIds`: the next free ID of each rule when this
module was written; PKI-001 had used ``a`` to ``z``, so its case here is
``PKI-001-aa`` [IUT-021].
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from v2vproto import codec

from ..caseids import CaseIds
from ..model import Case, Step
from .env import MS, OPERATOR, PEER, T0, Environment
from .families import FAMILIES, RX_ALL, pre, rx
from .mut_security import header, oer_uint, signed, tbs_data

__all__ = ["waiting_family"]

F = "waiting"

#: the first free ID of each rule when this module was written
_FIRST_FREE = {"RPL-004": "h", "HAZ-005": "d", "PKI-001": "aa"}

ZONE = ("zone", 41)
HAZARD = ("contingency", {"kind": "propulsionFailure", "hazardZone": ("circle", {"center": {"latitude": 473_977_000, "longitude": 85_456_000}, "radiusM": 150, "floor": 0, "ceiling": 15_000})})


def waiting_family(env: Environment) -> Iterator[Case]:
    ids = CaseIds(_FIRST_FREE)

    def case(rule: str, rules: tuple[str, ...], description: str, steps: list[Step], parameters: dict[str, Any] | None = None) -> Case:
        return Case(ids(rule), F, (rule, *rules), description, tuple(steps), RX_ALL, parameters or {})

    yield from _shrink_order(env, case)
    yield from _relayed_chains(env, case)


def _shrink_order(env: Environment, case: Any) -> Iterator[Case]:
    """[RPL-004]: the oldest keys by generation time go, whatever their class."""
    t = T0
    per4 = {"replay_per_sender": 4}

    def beacon(ms: int, seq: int) -> bytes:
        return env.beacon(OPERATOR, t + ms * MS, seq, validityMs=5000)

    # the PROPOSE is the oldest key; four beacons follow, the fourth the fifth key
    propose = env.coordination("propose", OPERATOR, t, 1)
    steps = [pre(propose, t, "1002's PROPOSE at T0: its first key", expect="ACCEPT OK")]
    steps += [pre(beacon(10 * i, i), t + 10 * i * MS, f"1002's beacon seq {i} at T0 + {10 * i} ms", expect="ACCEPT OK") for i in range(1, 4)]
    steps += [
        rx(beacon(40, 4), t + 40 * MS, "beacon seq 4 at T0 + 40 ms: the fifth key; the PROPOSE (T0) and beacon seq 1 (T0 + 10 ms) are the oldest, the floor is T0 + 10 ms", expect="ACCEPT OK"),
        rx(env.beacon(OPERATOR, t + 15 * MS, 9, validityMs=5000), t + 50 * MS, "an unseen beacon generated at T0 + 15 ms, above the floor (older than the belief's)", expect="ACCEPT OUT_OF_ORDER_BEACON"),
        rx(beacon(20, 2), t + 60 * MS, "beacon seq 2 again (kept)", expect="REJECT REPLAYED_SPDU"),
        rx(propose, t + 70 * MS, "the PROPOSE again (dropped, at or below the floor)", expect="REJECT REPLAYED_SPDU"),
    ]
    yield case(
        "RPL-004",
        ("RPL-001", "SEQ-003"),
        "with 4 keys per sender, a PROPOSE older than four beacons is among the two oldest keys the fifth drops: the floor is the older beacon's, so an unseen beacon above it is no replay",
        steps,
        per4,
    )

    # a PROPOSE between beacons: the fifth key drops beacon seq 1 and the PROPOSE
    between = env.coordination("propose", OPERATOR, t + 10 * MS, 1)
    steps = [
        pre(beacon(0, 1), t, "1002's beacon seq 1 at T0", expect="ACCEPT OK"),
        pre(between, t + 10 * MS, "1002's PROPOSE at T0 + 10 ms", expect="ACCEPT OK"),
        pre(beacon(20, 2), t + 20 * MS, "beacon seq 2 at T0 + 20 ms", expect="ACCEPT OK"),
        pre(beacon(30, 3), t + 30 * MS, "beacon seq 3 at T0 + 30 ms", expect="ACCEPT OK"),
        rx(beacon(40, 4), t + 40 * MS, "beacon seq 4 at T0 + 40 ms: the fifth key; the floor is the PROPOSE's T0 + 10 ms", expect="ACCEPT OK"),
        rx(env.beacon(OPERATOR, t + 10 * MS, 8, validityMs=5000), t + 50 * MS, "an unseen beacon generated at the floor (T0 + 10 ms)", expect="REJECT REPLAYED_SPDU"),
        rx(env.beacon(OPERATOR, t + 11 * MS, 9, validityMs=5000), t + 51 * MS, "an unseen beacon generated 1 ms above the floor", expect="ACCEPT OUT_OF_ORDER_BEACON"),
        rx(beacon(30, 3), t + 60 * MS, "beacon seq 3 again (kept)", expect="REJECT REPLAYED_SPDU"),
    ]
    yield case(
        "RPL-004",
        ("RPL-001", "SEQ-003"),
        "with 4 keys per sender, the fifth drops the two oldest by generation time, a beacon and the PROPOSE after it, whatever their class: the floor is the PROPOSE's",
        steps,
        per4,
    )


def _relayed_chains(env: Environment, case: Any) -> Iterator[Case]:
    """[HAZ-005], [SEC-021]: an origin whose certificate signer lists its
    ticket and the ticket's issuers is the ticket's."""
    t = T0
    me = env.credentials[OPERATOR]
    ticket, aa, root = me.certificate.coer, env.main.aa.certificate.coer, env.main.root.certificate.coer
    psid = oer_uint(env.main.psid)

    def origin(certs: list[bytes]) -> bytes:
        value = env.coordination_value(
            "propose", OPERATOR, t, 1, txid=20, function="contingency", participants=(OPERATOR,), resource=ZONE, parameters=HAZARD, validity_ms=30_000, not_before=t,
        )
        signer = b"\x81\x01" + bytes([len(certs)]) + b"".join(certs)
        return signed(me, tbs_data(codec.encode_pdu(value), header(psid, t)), signer=signer, signer_input=ticket)

    def relay(of: bytes, t_: int, seq: int) -> bytes:
        value = env.coordination_value(
            "propose", PEER, t_, seq, txid=300 + seq, function="contingency", participants=(PEER,), resource=ZONE, parameters=HAZARD, validity_ms=5_000, not_before=t_,
        )
        value[1]["hazardRelay"] = {"originator": OPERATOR, "originFrame": of}
        return env.sign(value, PEER, t_)

    lists = (
        ("HAZ-005", ("SEC-021", "HAZ-011"), [ticket, aa], "its ticket and the ticket's CA"),
        ("PKI-001", ("HAZ-005", "SEC-021", "HAZ-011"), [ticket, aa, root], "its ticket, the ticket's CA and the root (sha256AndDigest issuers, then self)"),
    )
    for rule, rules, certs, what in lists:
        of = origin(certs)
        yield case(
            rule,
            rules,
            f"a relayed hazard whose origin is signed with a certificate list of {len(certs)} ({what}) is the ticket's: ACCEPT, and the revision is then known (a second relay is REPLAYED_SPDU)",
            [
                rx(relay(of, t + 800 * MS, 1), t + 800 * MS, f"1003 relays 1002's hazard; the origin lists {what}", expect="ACCEPT OK"),
                rx(relay(of, t + 900 * MS, 2), t + 900 * MS, "1003 relays the same revision again", expect="REJECT REPLAYED_SPDU"),
            ],
        )
    # the same origin carried with one certificate, then with two: one revision
    yield case(
        "HAZ-005",
        ("HAZ-009", "SEC-021"),
        "an origin carried with its ticket alone and then with the ticket and its CA is the same revision: the second relay is REPLAYED_SPDU",
        [
            rx(relay(origin([ticket]), t + 800 * MS, 1), t + 800 * MS, "1003 relays 1002's hazard, the origin carrying its ticket alone", expect="ACCEPT OK"),
            rx(relay(origin([ticket, aa]), t + 900 * MS, 2), t + 900 * MS, "1003 relays it with the origin carrying the ticket and its CA", expect="REJECT REPLAYED_SPDU"),
        ],
    )


FAMILIES["waiting"] = waiting_family
