"""The neighbor table: each neighbor's latest usable state and intent
[BEL-001]..[BEL-004].

An entry is immutable and replaced by each beacon that updates belief.  It
keeps the decoded beacon (owned, never copied) and the values a control use
reads, with every *unavailable* sentinel turned into None so that no sentinel
is ever used as a value [MSG-002].  The table is ordered by last update, so
silent neighbors are found at its front [BEL-002], and it holds at most
``max_neighbors`` entries [BEL-003].
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from .._frozen import fast_init
from ..reasons import Reason
from .verdict import AUTHORITY_LEVELS

__all__ = ["NeighborEntry", "NeighborTable", "usable"]

# Sentinels of asn1/V2V-Tactical.asn [MSG-002]
LAT_UNAVAILABLE = 900_000_001
LON_UNAVAILABLE = 1_800_000_001
ALT_UNAVAILABLE = 800_001
VEL_UNAVAILABLE = 10_001
HEADING_UNAVAILABLE = 3600
DISTANCE_UNAVAILABLE = 10_001  # "or larger"
SPEED_ACCURACY_UNAVAILABLE = 1001  # "or larger"


_RANK = {level: i for i, level in enumerate(AUTHORITY_LEVELS)}


def usable(value: int, sentinel: int) -> int | None:
    """``value``, or None when it is the unavailable sentinel [MSG-002]."""
    return None if value == sentinel else value


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True, slots=True)
class NeighborEntry:
    """What the station believes about one neighbor (times in Time64 µs)."""

    station_id: int
    generation_time: int  # of the state held
    last_heard: int  # when the beacon that set it was received
    sequence: int
    beacon: dict[str, Any]  # the decoded TacticalBeacon (read-only by convention)
    position: tuple[int | None, int | None, int | None]  # 1e-7 deg, 1e-7 deg, 0.01 m
    velocity: tuple[int | None, int | None, int | None]  # 0.01 m/s east, north, up
    heading: int | None  # 0.1 deg
    horizontal_accuracy: int | None  # 0.1 m; None: unavailable (or larger)
    authenticated: bool
    degrade_causes: tuple[Reason, ...]
    authority: str  # the level it may be used with: min(claimed, verdict cap) [BEL-004]
    authority_factor: float
    authority_valid_until: int  # Time64 µs; after it the claimed authority is "none" [MSG-015]

    @property
    def intent(self) -> dict[str, Any]:
        return self.beacon["intent"]

    @property
    def degraded(self) -> bool:
        return bool(self.degrade_causes)

    def age(self, now: int) -> int:
        """Information age at ``now``, µs [BEL-001]."""
        return now - self.generation_time

    def authority_at(self, now: int) -> str:
        """The authority at ``now``: "none" once the claim lapsed [MSG-015]."""
        return "none" if now >= self.authority_valid_until else self.authority

    @classmethod
    def from_beacon(
        cls,
        body: dict[str, Any],
        *,
        generation_time: int,
        now: int,
        authenticated: bool,
        degrade_causes: tuple[Reason, ...],
        cap: str,
        factor: float,
    ) -> NeighborEntry:
        kin = body["kinematics"]
        pos = kin["position"]
        vel = kin["velocity"]
        claim = body["authority"]
        claimed = claim["level"]
        granted = claimed if _RANK[claimed] <= _RANK[cap] else cap
        lat, lon, alt = pos["latitude"], pos["longitude"], pos["altitude"]
        east, north, up = vel["east"], vel["north"], vel["up"]
        heading = kin["heading"]
        acc = kin["horizontalAccuracy"]
        # positional, in field order (the hot path: one entry per accepted beacon);
        # validUntil is inclusive in ms: the claim lapses at the next millisecond
        return cls(
            body["stationId"],
            generation_time,
            now,
            body["sequenceNumber"],
            body,
            (
                None if lat == LAT_UNAVAILABLE else lat,
                None if lon == LON_UNAVAILABLE else lon,
                None if alt == ALT_UNAVAILABLE else alt,
            ),
            (
                None if east == VEL_UNAVAILABLE else east,
                None if north == VEL_UNAVAILABLE else north,
                None if up == VEL_UNAVAILABLE else up,
            ),
            None if heading == HEADING_UNAVAILABLE else heading,
            None if acc >= DISTANCE_UNAVAILABLE else acc,
            authenticated,
            degrade_causes,
            granted,
            factor,
            (claim["validUntil"] + 1) * 1000,
        )


class NeighborTable:
    """Neighbors by station ID, least recently heard first."""

    def __init__(self, expiry_us: int, max_neighbors: int) -> None:
        self.expiry_us = expiry_us
        self.max_neighbors = max_neighbors
        self._entries: OrderedDict[int, NeighborEntry] = OrderedDict()

    def __len__(self) -> int:
        return len(self._entries)

    def get(self, station_id: int) -> NeighborEntry | None:
        return self._entries.get(station_id)

    def snapshot(self) -> dict[int, NeighborEntry]:
        return dict(self._entries)

    def update(self, entry: NeighborEntry) -> list[NeighborEntry]:
        """Store ``entry``; returns the entries evicted to stay within the bound [BEL-003]."""
        entries = self._entries
        entries[entry.station_id] = entry
        entries.move_to_end(entry.station_id)
        evicted = []
        while len(entries) > self.max_neighbors:
            evicted.append(entries.popitem(last=False)[1])
        return evicted

    def first(self) -> NeighborEntry | None:
        """The least recently heard neighbor (the next to expire), or None."""
        entries = self._entries
        return next(iter(entries.values())) if entries else None

    def next_deadline(self) -> int | None:
        """When the least recently heard neighbor expires."""
        if not self._entries:
            return None
        return next(iter(self._entries.values())).last_heard + self.expiry_us

    def expire(self, now: int) -> list[NeighborEntry]:
        """Remove neighbors silent for the expiry time or longer [BEL-002]."""
        out = []
        entries = self._entries
        while entries:
            first = next(iter(entries.values()))
            if first.last_heard + self.expiry_us > now:
                break
            out.append(entries.popitem(last=False)[1])
        return out
