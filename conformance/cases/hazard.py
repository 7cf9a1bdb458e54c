"""Hazard relay cases [HAZ-003]..[HAZ-012] (spec/hazards.md).

An operator (1002) declares a hazard zone with a CONTINGENCY PROPOSE; peers
relay it with ``hazardRelay`` carrying the operator's signed PROPOSE.  The
IUT must take a fresh relay of an authentic, permitted origin, and refuse
duplicates, superseded revisions (a relayed "appear" after the hazard was
cleared), origins that are forged, not the originator's, not permitted by
its SSP or too old, and relays whose sender may not relay or that misstate
their origin.  Expected answers come from the reference oracle, as for
every family.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from ..model import Case
from .env import MS, NO_FUNCTION_ID, OPERATOR, PEER, PEER2, S, T0, Environment
from .families import RX_ALL, _case, flip, pre, query, rx

__all__ = ["hazard_family"]

ZONE = ("zone", 41)


def _zone(radius: int) -> tuple[str, dict[str, Any]]:
    return ("circle", {"center": {"latitude": 473_977_000, "longitude": 85_456_000}, "radiusM": radius, "floor": 0, "ceiling": 15_000})


def hazard_family(env: Environment) -> Iterator[Case]:
    F = "hazard"
    t = T0

    def origin(t_: int, seq: int, *, function: str = "contingency", sender: int = OPERATOR, radius: int = 150, signer_id: int | None = None, txid: int = 20, validity_ms: int = 30_000, **kw: Any) -> bytes:
        params = ("contingency", {"kind": "propulsionFailure", "hazardZone": _zone(radius)}) if function == "contingency" else ("hazardClear", {"hazardZone": _zone(radius)})
        value = env.coordination_value(
            "propose", sender, t_, seq, txid=txid, function=function, participants=(sender,), resource=kw.pop("resource", ZONE),
            parameters=params, validity_ms=validity_ms, not_before=kw.pop("not_before", t_), **kw,
        )
        return env.sign(value, sender if signer_id is None else signer_id, t_)

    def relay(of: bytes, by: int, t_: int, seq: int, *, function: str = "contingency", radius: int = 150, originator: int = OPERATOR, participants: tuple[int, ...] | None = None, signer: str = "digest", **kw: Any) -> bytes:
        params = ("contingency", {"kind": "propulsionFailure", "hazardZone": _zone(radius)}) if function == "contingency" else ("hazardClear", {"hazardZone": _zone(radius)})
        value = env.coordination_value(
            "propose", by, t_, seq, txid=kw.pop("txid", 300), function=function, participants=participants or (by,), resource=kw.pop("resource", ZONE),
            parameters=params, validity_ms=5_000, not_before=t_, **kw,
        )
        value[1]["hazardRelay"] = {"originator": originator, "originFrame": of}
        return env.sign(value, by, t_, signer=signer)

    appear = origin(t, 1)
    change = origin(t + 2 * S, 2, radius=250, txid=21)
    clear = origin(t + 4 * S, 3, function="hazardClear", txid=22)
    intro = pre(env.beacon(PEER2, t - 10 * MS, 1, signer="certificate"), t - 10 * MS, "1004 introduces its ticket")

    yield _case("HAZ-011-a", F, ("HAZ-011", "HAZ-003", "HAZ-005"), "a fresh relay of an operator's hazard the IUT never heard is ACCEPTed",
                [rx(relay(appear, PEER, t + 800 * MS, 1), t + 800 * MS, "1003 relays 1002's hazard"),
                 query("transactions", t + 800 * MS, "a relay opens no transaction [HAZ-003]")], RX_ALL)
    yield _case("HAZ-011-b", F, ("HAZ-011", "DEG-001"), "a relay received after the tactical deadline is DEGRADEd, not refused",
                [rx(relay(appear, PEER, t + 800 * MS, 1), t + 1200 * MS, "the relay arrives 400 ms after it was sent")], RX_ALL)
    yield _case("HAZ-009-a", F, ("HAZ-009", "HAZ-012"), "a relay of a hazard revision received directly before is REPLAYED_SPDU",
                [pre(appear, t, "1002 declares the hazard"), rx(relay(appear, PEER, t + 800 * MS, 1), t + 800 * MS, "1003 relays the same revision")], RX_ALL)
    yield _case("HAZ-009-b", F, ("HAZ-009",), "a second relay of the same revision, by another relayer, is REPLAYED_SPDU",
                [intro, pre(relay(appear, PEER, t + 800 * MS, 1), t + 800 * MS, "1003 relays the hazard"),
                 rx(relay(appear, PEER2, t + 900 * MS, 1, signer="certificate"), t + 900 * MS, "1004 relays it too")], RX_ALL)
    yield _case("HAZ-010-a", F, ("HAZ-010", "HAZ-001"), "a relay of an older revision after the newer one is SEQUENCE_REGRESSION",
                [pre(relay(change, PEER, t + 2500 * MS, 1, radius=250), t + 2500 * MS, "1003 relays the change (revision 2)"),
                 rx(relay(appear, PEER, t + 2600 * MS, 2), t + 2600 * MS, "1003 relays the appearance (revision 1) late")], RX_ALL)
    yield _case("HAZ-010-b", F, ("HAZ-010", "HAZ-002"), "after the hazard is cleared, a relay of its appearance cannot resurrect it",
                [pre(clear, t + 4 * S, "1002 clears the hazard"), rx(relay(appear, PEER, t + 4500 * MS, 1), t + 4500 * MS, "1003 relays the appearance")], RX_ALL)
    yield _case("HAZ-011-c", F, ("HAZ-011", "HAZ-001"), "a relayed clear of a known hazard is ACCEPTed",
                [pre(appear, t, "1002 declares the hazard"), rx(relay(clear, PEER, t + 4500 * MS, 1, function="hazardClear"), t + 4500 * MS, "1003 relays the clear")], RX_ALL)
    yield _case("HAZ-006-a", F, ("HAZ-006", "HAZ-002", "PKI-011"), "a relayed CONTINGENCY whose originator's ticket lacks CONTINGENCY is FUNCTION_NOT_PERMITTED_BY_SSP",
                [intro, rx(relay(origin(t, 1, sender=PEER2), PEER, t + 800 * MS, 1, originator=PEER2), t + 800 * MS, "1003 relays a 'hazard' declared by 1004 (basic ticket)")], RX_ALL)
    yield _case("HAZ-004-a", F, ("HAZ-004",), "a relay by a station whose SSP grants no hazard information is FUNCTION_NOT_PERMITTED_BY_SSP",
                [rx(relay(appear, NO_FUNCTION_ID, t + 800 * MS, 1), t + 800 * MS, "1008 (no function granted) relays 1002's hazard")], RX_ALL)
    yield _case("HAZ-005-a", F, ("HAZ-005", "TRU-005"), "a relay whose origin's signature does not verify is CRYPTO_VERIFICATION_FAILURE",
                [rx(relay(flip(appear, len(appear) - 5), PEER, t + 800 * MS, 1), t + 800 * MS, "the origin's signature altered")], RX_ALL)
    yield _case("HAZ-005-b", F, ("HAZ-005", "TRU-006"), "a relayed origin claiming the operator but signed by a peer is STATION_CERTIFICATE_MISMATCH",
                [rx(relay(origin(t, 1, signer_id=PEER), PEER, t + 800 * MS, 1), t + 800 * MS, "1003 signs a 'hazard of 1002' itself")], RX_ALL)
    yield _case("HAZ-005-c", F, ("HAZ-005",), "a relay of a relay (the origin is not the originator's own PROPOSE) is INCONSISTENT_PAYLOAD",
                [intro, rx(relay(relay(appear, PEER2, t + 500 * MS, 1), PEER, t + 800 * MS, 1), t + 800 * MS, "1003 embeds 1004's relay")], RX_ALL)
    yield _case("HAZ-008-a", F, ("HAZ-008",), "a fresh relay of an origin older than the hazard relay maximum age is GENERATION_TIME_TOO_FAR_IN_PAST",
                [rx(relay(origin(t - 31 * S, 1, not_before=t - 5 * S, validity_ms=10_000), PEER, t, 1), t, "the origin is 31 s old, its validity window still open")], RX_ALL)
    yield _case("HAZ-008-b", F, ("HAZ-008", "RLV-005"), "a relay of an origin whose validity has passed is EXPIRY_TIME_IN_PAST",
                [rx(relay(origin(t - 6 * S, 1, validity_ms=5_000), PEER, t, 1), t, "the origin's validity ended 1 s ago")], RX_ALL)
    yield _case("HAZ-007-a", F, ("HAZ-007",), "a relay whose zone differs from its origin's is INCONSISTENT_PAYLOAD",
                [rx(relay(appear, PEER, t + 800 * MS, 1, radius=900), t + 800 * MS, "1003 relays the hazard with a larger zone")], RX_ALL)
    yield _case("HAZ-003-a", F, ("HAZ-003",), "a relay naming other participants is INCONSISTENT_PAYLOAD",
                [rx(relay(appear, PEER, t + 800 * MS, 1, participants=(PEER, OPERATOR)), t + 800 * MS, "1003's relay lists 1002 as a participant")], RX_ALL)
