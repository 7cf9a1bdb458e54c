"""Scenarios: aircraft, their kinematics and coordination episodes [TRC-010]..[TRC-014].

The operating area is a square of side ``sqrt(n_aircraft / density)`` km
centred on ``origin``; positions are kept in a local east-north-up frame
(metres) and converted to WGS-84 with a flat-earth approximation, good to a
few centimetres over the few kilometres of an area.

Each aircraft flies a plan of straight *legs* (position at the start and end
time of each leg): horizontal speed within ``speed_mps``, vertical rate within
``climb_mps``, random waypoints inside the area.  Its beacon reports the
position and velocity of the current leg and intent waypoints taken from the
same plan, so intent and motion agree [TRC-011].  Episodes edit the plans of
their participants (fly to the pad and descend, wave off and climb, hold short
of a crossing, hover in a contingency) and script the coordination messages
of real lifecycles [TRC-012]:

* **hotspot** (a shared pad): admission PROPOSE/COMMIT, sequencing
  PROPOSE/COMMIT, a wave-off (ABORT, reason waveOff) by the second in the
  sequence, its rejoin PROPOSE/COMMIT, the pad's release PROPOSE/COMMIT, and
  CLEAR of the admission and rejoin transactions;
* **crossing**: a yield-pass PROPOSE by the yielder, COMMIT by the passer,
  CLEAR after both have crossed;
* **contingency**: an operator declares a contingency with a hazard zone
  (PROPOSE, COMMITs by its neighbours), later a HAZARD_CLEAR PROPOSE/COMMIT,
  then CLEAR of both.

Everything is drawn from ``random.Random`` streams seeded from the scenario
seed, so a scenario is a pure function of its :class:`ScenarioConfig`.
"""

from __future__ import annotations

import heapq
import math
import random
from collections import deque
from dataclasses import asdict, dataclass, field
from typing import Any, Iterator

from ..messages import EXAMPLE_TIME_MS
from .context import ContextUpdates, context_class
from .families import FamilyEngine

__all__ = [
    "Aircraft",
    "CoordinationEvent",
    "Leg",
    "Scenario",
    "ScenarioConfig",
    "EPISODE_KINDS",
    "SCENARIO_FAMILIES",
]

EPISODE_KINDS = ("hotspot", "crossing", "contingency")
#: the scenario families of the paper's Table IV that are more than episodes
#: and faults (spec/traces.md "Scenario families")
SCENARIO_FAMILIES = (
    "context-update",
    "nav-integrity",
    "degraded-observability",
    "intruder-burst",
    "mixed-equipage",
    "pad-jitter",
)
#: the coordination episodes each family runs with
FAMILY_EPISODES: dict[str, tuple[str, ...]] = {
    "context-update": (),
    "nav-integrity": EPISODE_KINDS,
    "degraded-observability": EPISODE_KINDS,
    "intruder-burst": ("hotspot",),
    "mixed-equipage": EPISODE_KINDS,
    "pad-jitter": ("hotspot",),
}
EARTH_RADIUS_M = 6_371_008.8
FIRST_STATION_ID = 1001


@dataclass(frozen=True)
class ScenarioConfig:
    """What a scenario is made of; every field is recorded in the trace metadata."""

    n_aircraft: int = 40
    #: vehicles per km² (sets the side of the square area) [TRC-010]
    density: float = 50.0
    duration_s: float = 20.0
    seed: int = 1
    beacon_hz: float = 10.0
    #: WGS-84 centre of the area: latitude, longitude (1e-7 degree), altitude (0.01 m)
    origin: tuple[int, int, int] = (473_977_000, 85_456_000, 0)
    #: Time64 (µs) of the scenario start
    start_time64: int = EXAMPLE_TIME_MS * 1000
    speed_mps: tuple[float, float] = (6.0, 18.0)
    climb_mps: float = 3.0
    altitude_m: tuple[float, float] = (40.0, 120.0)
    episodes: tuple[str, ...] = EPISODE_KINDS
    #: an episode of each kind starts every episode_period_s
    episode_period_s: float = 20.0
    first_station_id: int = FIRST_STATION_ID
    #: a scenario family of spec/traces.md "Scenario families" ("" = none: the
    #: episodes alone); recorded in the metadata only when set [CTX-001], [FAM-001]
    family: str = ""
    #: the context class of the context-update family (C0..C3) [CTX-002]
    context_class: str = "C2"
    #: whether aircraft relay hazards over V2V (False: the strategic path alone) [CTX-005]
    context_relay: bool = True

    def __post_init__(self) -> None:
        if not 2 <= self.n_aircraft <= 2000:
            raise ValueError("n_aircraft must be within 2..2000")
        if not 1.0 <= self.density <= 1000.0:
            raise ValueError("density must be within 1..1000 vehicles/km²")
        if not 0 < self.duration_s <= 86_400:
            raise ValueError("duration_s must be within 0..86400 s")
        if not 0.1 <= self.beacon_hz <= 50:
            raise ValueError("beacon_hz must be within 0.1..50")
        unknown = set(self.episodes) - set(EPISODE_KINDS)
        if unknown:
            raise ValueError(f"unknown episode kind(s) {sorted(unknown)}; expected {', '.join(EPISODE_KINDS)}")
        if self.episode_period_s < 12:
            raise ValueError("episode_period_s must be >= 12 s (an episode lasts about 10 s)")
        if self.family and self.family not in SCENARIO_FAMILIES:
            raise ValueError(f"unknown scenario family {self.family!r}; expected one of {', '.join(SCENARIO_FAMILIES)}")
        if self.context_class not in ("C0", "C1", "C2", "C3"):
            raise ValueError(f"unknown context class {self.context_class!r}; expected C0, C1, C2 or C3")

    @property
    def side_m(self) -> float:
        return math.sqrt(self.n_aircraft / self.density) * 1000.0

    @property
    def station_ids(self) -> list[int]:
        return [self.first_station_id + i for i in range(self.n_aircraft)]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["origin"] = list(self.origin)
        d["speed_mps"] = list(self.speed_mps)
        d["altitude_m"] = list(self.altitude_m)
        d["episodes"] = list(self.episodes)
        if not self.family:  # the metadata of a trace without a family is as it always was
            for key in ("family", "context_class", "context_relay"):
                del d[key]
        elif self.family != "context-update":
            del d["context_class"], d["context_relay"]
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ScenarioConfig:
        d = dict(data)
        for key in ("origin", "speed_mps", "altitude_m", "episodes"):
            if key in d:
                d[key] = tuple(d[key])
        return cls(**d)


Vec = tuple[float, float, float]


@dataclass
class Leg:
    """Straight flight from ``p0`` at ``t0`` to ``p1`` at ``t1`` (seconds, metres ENU)."""

    t0: float
    t1: float
    p0: Vec
    p1: Vec
    state: str = "nominal"

    def at(self, t: float) -> Vec:
        if self.t1 <= self.t0:
            return self.p1
        f = min(max((t - self.t0) / (self.t1 - self.t0), 0.0), 1.0)
        return (
            self.p0[0] + (self.p1[0] - self.p0[0]) * f,
            self.p0[1] + (self.p1[1] - self.p0[1]) * f,
            self.p0[2] + (self.p1[2] - self.p0[2]) * f,
        )

    @property
    def velocity(self) -> Vec:
        dt = self.t1 - self.t0
        if dt <= 0:
            return (0.0, 0.0, 0.0)
        return ((self.p1[0] - self.p0[0]) / dt, (self.p1[1] - self.p0[1]) / dt, (self.p1[2] - self.p0[2]) / dt)


class Aircraft:
    """One aircraft: a plan of legs, extended with random waypoints on demand."""

    def __init__(self, station_id: int, cfg: ScenarioConfig, rng: random.Random) -> None:
        self.id = station_id
        self.cfg = cfg
        self.rng = rng
        half = cfg.side_m / 2
        start = (rng.uniform(-half, half), rng.uniform(-half, half), rng.uniform(*cfg.altitude_m))
        self.legs: deque[Leg] = deque([Leg(0.0, 0.0, start, start)])
        self.heading_deg = rng.uniform(0, 360)
        self.phase_s = rng.uniform(0, 1.0 / cfg.beacon_hz)
        self.operator = False

    # -- the plan ----------------------------------------------------------------

    def _random_leg(self, last: Leg) -> Leg:
        cfg, rng = self.cfg, self.rng
        half = cfg.side_m / 2
        margin = min(50.0, half / 4)
        target = (rng.uniform(-half + margin, half - margin), rng.uniform(-half + margin, half - margin))
        speed = rng.uniform(*cfg.speed_mps)
        dist = math.hypot(target[0] - last.p1[0], target[1] - last.p1[1])
        duration = max(dist / speed, 1.0)
        alt = rng.uniform(*cfg.altitude_m)
        dz = max(-cfg.climb_mps * duration, min(cfg.climb_mps * duration, alt - last.p1[2]))
        return Leg(last.t1, last.t1 + duration, last.p1, (target[0], target[1], last.p1[2] + dz))

    def ensure(self, t: float) -> None:
        """Extend the plan to cover time ``t``."""
        while self.legs[-1].t1 < t:
            self.legs.append(self._random_leg(self.legs[-1]))

    def _leg(self, t: float) -> Leg:
        self.ensure(t)
        while len(self.legs) > 1 and self.legs[0].t1 < t and self.legs[1].t0 <= t:
            self.legs.popleft()
        for leg in self.legs:
            if leg.t0 <= t <= leg.t1:
                return leg
        return self.legs[-1]

    def position(self, t: float) -> Vec:
        return self._leg(t).at(t)

    def state(self, t: float) -> tuple[Vec, Vec, str]:
        """(position, velocity, operating state) at ``t``."""
        leg = self._leg(t)
        return leg.at(t), leg.velocity, leg.state

    def heading(self, velocity: Vec) -> float:
        if math.hypot(velocity[0], velocity[1]) > 0.2:
            self.heading_deg = math.degrees(math.atan2(velocity[0], velocity[1])) % 360.0
        return self.heading_deg

    def predict(self, t: float) -> Vec:
        """The planned position at ``t`` (used for intent waypoints)."""
        self.ensure(t)
        for leg in self.legs:
            if leg.t0 <= t <= leg.t1:
                return leg.at(t)
        return self.legs[-1].p1

    def replan(self, t: float, waypoints: list[tuple[Vec, float, str]]) -> None:
        """Replace the plan from ``t`` on: fly to each ``(point, duration_s, state)``
        in turn (a duration is stretched so that speed and climb limits hold)."""
        here = self.position(t)
        kept = deque(leg for leg in self.legs if leg.t1 <= t)
        cur = self._leg(t)
        kept.append(Leg(cur.t0, t, cur.p0, here, cur.state))
        last = kept[-1]
        for point, duration, state in waypoints:
            dist = math.hypot(point[0] - last.p1[0], point[1] - last.p1[1])
            dz = abs(point[2] - last.p1[2])
            need = max(dist / self.cfg.speed_mps[1], dz / self.cfg.climb_mps, 0.0)
            leg = Leg(last.t1, last.t1 + max(duration, need, 0.1), last.p1, point, state)
            kept.append(leg)
            last = leg
        self.legs = kept


@dataclass(frozen=True, order=True)
class CoordinationEvent:
    """One scripted coordination message: sent by ``sender`` at ``t`` (s)."""

    t: float
    order: int
    sender: int = field(compare=False)
    message: dict[str, Any] = field(compare=False)  # CoordinationMessage without generationTime / sequenceNumber


def _clamp_alt(z: float) -> float:
    return max(z, 0.0)


class Scenario:
    """A scenario: the aircraft and the scripted coordination episodes."""

    def __init__(self, cfg: ScenarioConfig) -> None:
        self.cfg = cfg
        master = random.Random(f"v2v-scenario/{cfg.seed}")
        self.aircraft: dict[int, Aircraft] = {
            sid: Aircraft(sid, cfg, random.Random(f"{cfg.seed}/aircraft/{sid}/{master.random()}")) for sid in cfg.station_ids
        }
        self._rng = random.Random(f"v2v-episodes/{cfg.seed}")
        self._txid: dict[int, int] = {}
        self._pending: list[CoordinationEvent] = []
        self._order = 0
        self._episode_clock: list[tuple[float, int, str]] = []
        offsets = {"hotspot": 1.0, "crossing": 2.0, "contingency": 3.0}
        for i, kind in enumerate(cfg.episodes):
            heapq.heappush(self._episode_clock, (offsets[kind], i, kind))
        lat0 = cfg.origin[0] * 1e-7
        self._m_per_lat = math.pi / 180.0 * EARTH_RADIUS_M * 1e-7
        self._m_per_lon = self._m_per_lat * math.cos(math.radians(lat0))
        # the operator: the aircraft whose ticket carries CONTINGENCY and PRIORITY
        self.operators = [cfg.station_ids[-1]]
        for sid in self.operators:
            self.aircraft[sid].operator = True
        self.ego = self.nearest(0.0, 0.0, 0.0)
        #: the context-update engine (traces/context.py), None without that family
        self.context: ContextUpdates | None = None
        if cfg.family == "context-update":
            self.context = ContextUpdates(self, context_class(cfg.context_class), relay=cfg.context_relay)
        #: the stressors of the other families (traces/families.py), None without one
        self.family_engine: FamilyEngine | None = None
        if cfg.family and cfg.family != "context-update":
            self.family_engine = FamilyEngine(self, cfg.family)

    # -- geometry ----------------------------------------------------------------

    def to_wgs84(self, p: Vec) -> dict[str, int]:
        """Position3D (1e-7 deg, 0.01 m) of an ENU point."""
        return {
            "latitude": self.cfg.origin[0] + round(p[1] / self._m_per_lat),
            "longitude": self.cfg.origin[1] + round(p[0] / self._m_per_lon),
            "altitude": max(-100_000, min(800_000, self.cfg.origin[2] + round(p[2] * 100))),
        }

    def time64(self, t: float) -> int:
        return self.cfg.start_time64 + round(t * 1_000_000)

    def nearest(self, x: float, y: float, t: float, *, exclude: set[int] | frozenset[int] = frozenset(), k: int = 1) -> list[int]:
        ranked = sorted(
            (math.hypot(a.position(t)[0] - x, a.position(t)[1] - y), sid)
            for sid, a in self.aircraft.items()
            if sid not in exclude
        )
        return [sid for _, sid in ranked[:k]]

    # -- episodes ----------------------------------------------------------------

    def _next_txid(self, initiator: int) -> int:
        self._txid[initiator] = self._txid.get(initiator, 0) + 1
        return self._txid[initiator]

    def _emit(self, t: float, sender: int, message: dict[str, Any]) -> None:
        self._order += 1
        heapq.heappush(self._pending, CoordinationEvent(t, self._order, sender, message))

    def _tx(
        self,
        t: float,
        initiator: int,
        participants: list[int],
        function: str,
        resource: tuple[str, int],
        params: tuple[str, dict[str, Any]],
        hold_s: float,
    ) -> dict[str, Any]:
        """Script PROPOSE by the initiator and COMMIT by every other participant;
        returns the transaction's base message for later ABORT/CLEAR."""
        base = {
            "sender": initiator,
            "initiator": initiator,
            "transactionId": self._next_txid(initiator),
            "function": function,
            "participants": list(participants),
            "resource": resource,
            "validityS": (t, t + hold_s),
        }
        self._emit(t, initiator, {**base, "lifecycle": "propose", "parameters": params})
        for i, sid in enumerate(p for p in participants if p != initiator):
            self._emit(t + 0.2 + 0.1 * i + self._rng.uniform(0, 0.05), sid, {**base, "sender": sid, "lifecycle": "commit", "parameters": params})
        return base

    def _end(self, t: float, base: dict[str, Any], sender: int, **fields: Any) -> None:
        lifecycle = "abort" if "abortReason" in fields else "clear"
        self._emit(t, sender, {**base, "sender": sender, "lifecycle": lifecycle, **fields})

    def _hotspot(self, t: float, n: int) -> None:
        rng = self._rng
        half = self.cfg.side_m / 2
        pad_xy = (rng.uniform(-half / 4, half / 4), rng.uniform(-half / 4, half / 4))
        family = self.cfg.family
        if family == "pad-jitter":  # the pad's position jitters per episode [FAM-007]
            pad_xy = (pad_xy[0] + rng.uniform(-30, 30), pad_xy[1] + rng.uniform(-30, 30))
        pad_no = 1 + n % 100
        excl = set(self.operators)
        a, b, c = self.nearest(pad_xy[0], pad_xy[1], t, exclude=excl, k=3)
        pad3 = (pad_xy[0], pad_xy[1], 0.0)
        pad_pos = self.to_wgs84(pad3)
        parts = [a, b, c]
        t64 = self.time64
        adm = self._tx(t, a, parts, "admission", ("pad", pad_no),
                       ("admission", {"slotStart": t64(t + 4) // 1000, "slotDurationMs": 20_000, "approachPoint": self.to_wgs84((pad_xy[0], pad_xy[1], 30.0))}), 14)
        seq = self._tx(t + 1.0, a, parts, "sequencing", ("pad", pad_no), ("sequencing", {"order": parts, "spacingMs": 3_000}), 12)
        # kinematics: A lands first, B approaches then waves off, C holds at 40 m
        self.aircraft[a].replan(t, [((pad_xy[0], pad_xy[1], 30.0), 3.0, "landing"), (pad3, 8.0, "landing"), (pad3, 0.5, "landing"), ((pad_xy[0], pad_xy[1], 40.0), 4.0, "takeoff")])
        self.aircraft[b].replan(t, [((pad_xy[0] + 60, pad_xy[1], 35.0), 4.0, "landing"), ((pad_xy[0] + 120, pad_xy[1] + 60, 60.0), 6.0, "holding"), ((pad_xy[0] + 60, pad_xy[1], 40.0), 6.0, "holding")])
        self.aircraft[c].replan(t, [((pad_xy[0] - 80, pad_xy[1] - 80, 40.0), 6.0, "holding"), ((pad_xy[0] - 80, pad_xy[1] - 80, 40.0), 8.0, "holding")])
        # the wave-off: B leaves the sequence, then asks to rejoin after C
        if family in ("pad-jitter", "intruder-burst"):
            self._family_hotspot(t, n, pad_xy, pad_no, parts, adm, seq)
            return
        self._end(t + 4.0, seq, b, abortReason="waveOff")
        rejoin = self._tx(t + 5.0, b, [b, a, c], "rejoin", ("pad", pad_no),
                          ("rejoin", {"rejoinPoint": self.to_wgs84((pad_xy[0] + 60, pad_xy[1], 40.0)), "rejoinTime": t64(t + 12) // 1000, "afterStation": c}), 10)
        # A has landed and lifts off: it releases the pad
        release = self._tx(t + 7.0, a, parts, "release", ("pad", pad_no), ("release", {"releaseTime": t64(t + 8) // 1000}), 6)
        self._end(t + 8.5, adm, a, clearOutcome="completed")
        self._end(t + 9.0, release, a, clearOutcome="completed")
        self._end(t + 9.5, rejoin, b, clearOutcome="completed")

    def _family_hotspot(self, t: float, n: int, pad_xy: tuple[float, float], pad_no: int, parts: list[int], adm: dict[str, Any], seq: dict[str, Any]) -> None:
        """The rest of a hotspot episode in the pad-jitter and intruder-burst
        families [FAM-006], [FAM-007]: wave-offs are tagged, pad-jitter waves
        off a second time (ABORT of the rejoin, a second REJOIN), and
        intruder-burst sends a burst of aircraft that crowd the pad and propose
        their own admissions."""
        rng, t64 = self._rng, self.time64
        a, b, c = parts
        jitter = rng.uniform(-1.0, 1.0) if self.cfg.family == "pad-jitter" else 0.0
        self._end(t + 4.0, {**seq, "_tag": "waveoff"}, b, abortReason="waveOff")

        def rejoin_at(when: float) -> dict[str, Any]:
            params = ("rejoin", {"rejoinPoint": self.to_wgs84((pad_xy[0] + 60, pad_xy[1], 40.0)), "rejoinTime": t64(t + 12 + jitter) // 1000, "afterStation": c})
            return self._tagged_tx(when, b, [b, a, c], "rejoin", ("pad", pad_no), params, 10, "rejoin")

        rejoin = rejoin_at(t + 5.0)
        if self.cfg.family == "pad-jitter":
            self._end(t + 6.5, {**rejoin, "_tag": "waveoff"}, b, abortReason="waveOff")
            rejoin = rejoin_at(t + 7.2)
        else:  # intruder-burst: four more aircraft crowd the pad and ask for it
            # (plans change only at the episode's start: a plan is never read ahead of the clock)
            crowd = self.nearest(pad_xy[0], pad_xy[1], t, exclude=set(self.operators) | set(parts), k=4)
            for i, x in enumerate(crowd):
                ang = 2 * math.pi * i / max(len(crowd), 1)
                spot = (pad_xy[0] + 50 * math.cos(ang), pad_xy[1] + 50 * math.sin(ang), 35.0)
                here = self.aircraft[x].position(t)
                self.aircraft[x].replan(t, [(here, 2.0, "nominal"), (spot, 4.0, "holding"), (spot, 6.0, "holding")])
                self._tagged_tx(t + 2.0 + 0.1 * i, x, [x, a], "admission", ("pad", pad_no),
                                ("admission", {"slotStart": t64(t + 10) // 1000, "slotDurationMs": 10_000}), 8, "burst-admission")
        release = self._tx(t + 7.0 + jitter * 0.3, a, parts, "release", ("pad", pad_no), ("release", {"releaseTime": t64(t + 8) // 1000}), 6)
        self._end(t + 8.5, adm, a, clearOutcome="completed")
        self._end(t + 9.0, release, a, clearOutcome="completed")
        self._end(t + 9.5, rejoin, b, clearOutcome="completed")

    def _tagged_tx(self, t: float, initiator: int, participants: list[int], function: str, resource: tuple[str, int], params: tuple[str, dict[str, Any]], hold_s: float, tag: str) -> dict[str, Any]:
        """:meth:`_tx` whose PROPOSE carries the family tag (a COMMIT too for rejoin)."""
        base = {
            "sender": initiator,
            "initiator": initiator,
            "transactionId": self._next_txid(initiator),
            "function": function,
            "participants": list(participants),
            "resource": resource,
            "validityS": (t, t + hold_s),
        }
        self._emit(t, initiator, {**base, "lifecycle": "propose", "parameters": params, "_tag": tag})
        if function != "admission":
            for i, sid in enumerate(p for p in participants if p != initiator):
                self._emit(t + 0.2 + 0.1 * i + self._rng.uniform(0, 0.05), sid, {**base, "sender": sid, "lifecycle": "commit", "parameters": params, "_tag": tag})
        return base

    def _crossing(self, t: float, n: int) -> None:
        rng = self._rng
        excl = set(self.operators)
        y = rng.choice(sorted(set(self.aircraft) - excl))
        py = self.aircraft[y].position(t)
        p = self.nearest(py[0], py[1], t, exclude=excl | {y}, k=1)[0]
        pp = self.aircraft[p].position(t)
        cross = ((py[0] + pp[0]) / 2, (py[1] + pp[1]) / 2, (py[2] + pp[2]) / 2)
        point = self.to_wgs84(cross)
        base = self._tx(t, y, [y, p], "yieldPass", ("crossing", 1 + n % 1000), ("yieldPass", {"yielder": y, "passer": p, "crossingPoint": point}), 10)

        def beyond(src: Vec) -> Vec:
            return (2 * cross[0] - src[0], 2 * cross[1] - src[1], cross[2])

        # the passer goes through first; the yielder holds short, then crosses
        self.aircraft[p].replan(t, [(cross, 4.0, "nominal"), (beyond(pp), 4.0, "nominal")])
        short = (cross[0] + (py[0] - cross[0]) * 0.3, cross[1] + (py[1] - cross[1]) * 0.3, cross[2])
        self.aircraft[y].replan(t, [(short, 4.0, "holding"), (short, 2.0, "holding"), (beyond(py), 4.0, "nominal")])
        self._end(t + 8.0, base, y, clearOutcome="completed")

    def _contingency(self, t: float, n: int) -> None:
        o = self.operators[0]
        po = self.aircraft[o].position(t)
        others = self.nearest(po[0], po[1], t, exclude={o}, k=3)
        zone = ("circle", {"center": {k: v for k, v in self.to_wgs84(po).items() if k != "altitude"}, "radiusM": 150, "floor": 0, "ceiling": 15_000})
        parts = [o, *others]
        cont = self._tx(t, o, parts, "contingency", ("zone", 1 + n % 1000), ("contingency", {"kind": "propulsionFailure", "hazardZone": zone}), 12)
        down = (po[0], po[1], 0.0)
        self.aircraft[o].replan(t, [((po[0], po[1], po[2]), 1.0, "contingency"), (down, 6.0, "emergency"), (down, 60.0, "emergency")])
        for sid in others:  # neighbours step out of the zone
            ps = self.aircraft[sid].position(t)
            dx, dy = ps[0] - po[0], ps[1] - po[1]
            norm = math.hypot(dx, dy) or 1.0
            out = (po[0] + dx / norm * 250, po[1] + dy / norm * 250, ps[2])
            self.aircraft[sid].replan(t, [(out, 3.0, "nominal")])
        hz = self._tx(t + 8.0, o, parts, "hazardClear", ("zone", 1 + n % 1000), ("hazardClear", {"hazardZone": zone}), 4)
        self._end(t + 9.0, cont, o, clearOutcome="completed")
        self._end(t + 9.5, hz, o, clearOutcome="completed")

    def coordination_until(self, t: float) -> Iterator[CoordinationEvent]:
        """Scripted coordination messages due at or before ``t`` (in time order);
        episodes are scripted when they start, so plans change at that time."""
        if self.context is not None:
            self.context.advance(t)
        while self._episode_clock and self._episode_clock[0][0] <= t:
            start, i, kind = heapq.heappop(self._episode_clock)
            if start + 10.0 <= self.cfg.duration_s:
                getattr(self, f"_{kind}")(start, int(start // self.cfg.episode_period_s))
            heapq.heappush(self._episode_clock, (start + self.cfg.episode_period_s, i, kind))
        while self._pending and self._pending[0].t <= t:
            yield heapq.heappop(self._pending)
