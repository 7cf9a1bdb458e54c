"""Cases for the rules no other family reached: the hazard table's bound [HAZ-014].

The hazard table holds 256 hazards; when a 257th is learnt the least
recently *updated* one is dropped, and a late relay of a dropped hazard is
judged as new (spec/hazards.md).  Through the adapter that is observable as
the verdict of a relay of an origin the IUT heard before: REPLAYED_SPDU while
the hazard is held [HAZ-009], ACCEPT once it was dropped.  The cases fill the
table with distinct hazards (one operator, zones 101..357, each declared by
a CONTINGENCY PROPOSE heard directly [HAZ-012]) and test at the bound and one
past it, that the entry dropped is the least recently updated (not the first
learnt), and that a refused duplicate is not an update [RCV-008].

The origin and relay builders are module functions so that the differential
fuzzer (:mod:`conformance.fuzz`) draws relays from the same code.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from v2vproto.station.hazard import MAX_HAZARDS

from ..model import Case, Step
from .env import MS, OPERATOR, PEER, T0, Environment
from .families import RX_ALL, _case, pre, rx

__all__ = ["hazard_origin", "hazard_relay", "hazard_table_cases", "hazard_table_family"]

#: the first zone number the table cases use (one hazard per zone)
ZONE0 = 101


def _zone_shape(radius: int) -> tuple[str, dict[str, Any]]:
    return ("circle", {"center": {"latitude": 473_977_000, "longitude": 85_456_000}, "radiusM": radius, "floor": 0, "ceiling": 15_000})


def _hazard_parameters(function: str, radius: int) -> tuple[str, dict[str, Any]]:
    if function == "contingency":
        return ("contingency", {"kind": "propulsionFailure", "hazardZone": _zone_shape(radius)})
    return ("hazardClear", {"hazardZone": _zone_shape(radius)})


def hazard_origin(
    env: Environment,
    t: int,
    seq: int,
    zone: int,
    *,
    function: str = "contingency",
    sender: int = OPERATOR,
    radius: int = 150,
    txid: int | None = None,
    validity_ms: int = 30_000,
    signer: str = "digest",
) -> bytes:
    """A hazard origin [HAZ-002]: ``sender``'s signed zone PROPOSE of
    ``function`` for zone ``zone``, generated at ``t``."""
    value = env.coordination_value(
        "propose", sender, t, seq, txid=zone if txid is None else txid, function=function, participants=(sender,),
        resource=("zone", zone), parameters=_hazard_parameters(function, radius), validity_ms=validity_ms, not_before=t,
    )
    return env.sign(value, sender, t, signer=signer)


def hazard_relay(
    env: Environment,
    origin: bytes,
    by: int,
    t: int,
    seq: int,
    zone: int,
    *,
    function: str = "contingency",
    radius: int = 150,
    originator: int = OPERATOR,
    txid: int = 300,
    signer: str = "digest",
) -> bytes:
    """``by``'s relay of ``origin`` [HAZ-003], generated at ``t``: a PROPOSE
    of the origin's function, zone and parameters by ``by`` alone, carrying
    the origin verbatim."""
    value = env.coordination_value(
        "propose", by, t, seq, txid=txid, function=function, participants=(by,), resource=("zone", zone),
        parameters=_hazard_parameters(function, radius), validity_ms=5_000, not_before=t,
    )
    value[1]["hazardRelay"] = {"originator": originator, "originFrame": origin}
    return env.sign(value, by, t, signer=signer)


def hazard_table_family(relays: Callable[[Environment], Iterator[Case]]) -> Callable[[Environment], Iterator[Case]]:
    """The "hazard" family: the relay cases of ``relays``, then the table's."""

    def family(env: Environment) -> Iterator[Case]:
        yield from relays(env)
        yield from hazard_table_cases(env)

    return family


def hazard_table_cases(env: Environment) -> Iterator[Case]:
    F = "hazard"
    t = T0
    n = MAX_HAZARDS

    # zone ZONE0 + i declared at t + i ms (revision 1 of each hazard)
    origins = [hazard_origin(env, t + i * MS, i + 1, ZONE0 + i) for i in range(n + 1)]

    def fill(count: int, start: int = 0) -> list[Step]:
        return [pre(origins[i], t + i * MS, f"1002 declares hazard zone {ZONE0 + i}", expect="ACCEPT OK") for i in range(start, count)]

    at = t + (n + 40) * MS  # after the table is filled; every origin still fresh [HAZ-008]

    def relay(i: int, when: int, seq: int, note: str, expect: str, of: bytes | None = None, radius: int = 150) -> Step:
        return rx(hazard_relay(env, origins[i] if of is None else of, PEER, when, seq, ZONE0 + i, radius=radius, txid=300 + seq), when, note, expect=expect)

    yield _case(
        "HAZ-014-a", F, ("HAZ-014", "HAZ-009", "HAZ-012"),
        f"with exactly {n} hazards held (the bound) none is dropped: a relay of the first one learnt is REPLAYED_SPDU",
        fill(n) + [relay(0, at, 1, f"1003 relays zone {ZONE0}, the first hazard learnt", "REJECT REPLAYED_SPDU")],
        RX_ALL,
    )
    yield _case(
        "HAZ-014-b", F, ("HAZ-014", "HAZ-011"),
        f"a {n + 1}st hazard drops the least recently updated one, and only it: a relay of the next one is REPLAYED_SPDU, the dropped one's late relay is judged as new (ACCEPT)",
        fill(n + 1)
        + [
            relay(1, at, 1, f"1003 relays zone {ZONE0 + 1}, still held", "REJECT REPLAYED_SPDU"),
            relay(0, at + 10 * MS, 2, f"1003 relays zone {ZONE0}, dropped for zone {ZONE0 + n}", "ACCEPT OK"),
        ],
        RX_ALL,
    )
    # zone ZONE0 changed (revision 2) after the others were learnt: it is the most recently updated
    change = hazard_origin(env, t + n * MS, n + 1, ZONE0, radius=250, txid=900)
    yield _case(
        "HAZ-014-c", F, ("HAZ-014", "HAZ-001", "HAZ-012"),
        "the hazard dropped at the bound is the least recently updated, not the first learnt: a hazard changed since is kept",
        fill(n)
        + [
            pre(change, t + n * MS, f"1002 changes hazard zone {ZONE0} (revision 2)", expect="ACCEPT OK"),
            pre(hazard_origin(env, t + (n + 1) * MS, n + 2, ZONE0 + n), t + (n + 1) * MS, f"1002 declares hazard zone {ZONE0 + n}: one too many", expect="ACCEPT OK"),
            relay(0, at, 1, f"1003 relays zone {ZONE0}'s revision 2: still held", "REJECT REPLAYED_SPDU", of=change, radius=250),
            relay(1, at + 10 * MS, 2, f"1003 relays zone {ZONE0 + 1}: the least recently updated, dropped", "ACCEPT OK"),
        ],
        RX_ALL,
    )
    yield _case(
        "HAZ-014-d", F, ("HAZ-014", "HAZ-009", "RCV-008"),
        "a refused duplicate relay is not an update: the hazard it named is still the one dropped at the bound",
        fill(n)
        + [
            relay(0, t + n * MS, 1, f"1003 relays zone {ZONE0}: a duplicate, refused", "REJECT REPLAYED_SPDU"),
            pre(origins[n], t + (n + 1) * MS, f"1002 declares hazard zone {ZONE0 + n}: one too many", expect="ACCEPT OK"),
            relay(0, at, 2, f"1003 relays zone {ZONE0} again: dropped, judged as new", "ACCEPT OK"),
        ],
        RX_ALL,
    )
