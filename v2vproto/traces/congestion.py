"""Offered load in the link model [CNG-060]..[CNG-062] (spec/congestion.md).

:class:`OfferedLoad` holds the parameters; :class:`ChannelLoad` is the
running state of one trace generation: it is told every frame the
scenario's aircraft send (:meth:`ChannelLoad.sent`) and answers, at any
scenario time, the channel busy ratio those frames make at the scenario's
density, the effective density the link model's congestion loss and queueing
use, a frame's priority-queue factor, and whether an aircraft's beacon is
due under the load-adapted interval.

With :attr:`TraceConfig.congestion <v2vproto.traces.generate.TraceConfig>`
left at None none of this runs, and traces are what they always were.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass
from typing import Any

from ..station.scheduler import BEACON_CLASS, PRIORITY_CLASSES, RAISED_STATES, airtime_us, beacon_min_interval_ms

__all__ = ["ARM_FIGURES", "ChannelLoad", "OfferedLoad", "REFERENCE_AIRTIME_US", "measure_trace"]

#: Airtime per second of one aircraft's 10 Hz reference traffic (µs): nine
#: digest-signed beacons of 177 octets (336 µs each) and one certificate-signed
#: beacon of 314 octets (519 µs) per second, as the generator's beacons are
#: (3543 µs) [CNG-011], [CNG-060].
REFERENCE_AIRTIME_US = 9 * airtime_us(177) + airtime_us(314)

#: The CR window over which the offered load is measured (µs) [CNG-011].
_WINDOW_US = 1_000_000
#: The largest channel utilisation the priority-queue factor uses [CNG-061].
_U_MAX = 0.95


@dataclass(frozen=True)
class OfferedLoad:
    """The offered-load parameters of a trace [CNG-060]..[CNG-062]."""

    #: radius within which a station senses others' transmissions as busy channel
    sense_range_m: float = 500.0
    #: airtime per second of one aircraft's 10 Hz reference traffic (µs)
    reference_airtime_us: float = float(REFERENCE_AIRTIME_US)
    #: order the queue by priority class [CNG-061]
    priority_queueing: bool = False
    #: adapt the beacon interval to the load [CNG-062]
    beacon_adaptation: bool = False

    def __post_init__(self) -> None:
        if not 10.0 <= self.sense_range_m <= 10_000.0:
            raise ValueError("sense_range_m must be within 10..10000 m")
        if self.reference_airtime_us <= 0:
            raise ValueError("reference_airtime_us must be > 0")

    @property
    def prioritised(self) -> bool:
        return self.priority_queueing or self.beacon_adaptation

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OfferedLoad:
        return cls(**data)


class ChannelLoad:
    """The channel load of one generation (see the module docstring)."""

    def __init__(self, model: OfferedLoad, density: float, n_aircraft: int, start_time64: int) -> None:
        self.model = model
        self.density = density
        self.n = max(1, n_aircraft)
        self.start = start_time64
        self._area_km2 = math.pi * (model.sense_range_m / 1000.0) ** 2
        self._window: deque[tuple[int, int, int]] = deque()  # (time64, class, airtime µs)
        self._sum = dict.fromkeys(PRIORITY_CLASSES, 0)
        self._last_beacon: dict[int, int] = {}
        self._cbr_sum = 0.0
        self._cbr_n = 0

    def _expire(self, now: int) -> None:
        edge = now - _WINDOW_US
        while self._window and self._window[0][0] <= edge:
            _, p, a = self._window.popleft()
            self._sum[p] -= a

    def sent(self, now: int, frame_len: int, priority: int) -> None:
        """An aircraft of the scenario sent a frame of ``frame_len`` octets."""
        a = airtime_us(frame_len)
        self._window.append((now, priority, a))
        self._sum[priority] += a
        self._cbr_sum += self.cbr(now)
        self._cbr_n += 1

    @property
    def mean_cbr(self) -> float | None:
        """The CBR averaged over the frames sent (each frame's CBR just after it)."""
        return self._cbr_sum / self._cbr_n if self._cbr_n else None

    def airtime_per_aircraft(self, now: int) -> float:
        """*L*: airtime (µs) per second per aircraft over the last second
        (the reference before anything was sent) [CNG-060]."""
        self._expire(now)
        total = sum(self._sum.values())
        if total == 0:
            return self.model.reference_airtime_us
        span = min(1.0, max(0.1, (now - self.start) / 1e6))
        return total / span / self.n

    def cbr(self, now: int) -> float:
        """The channel busy ratio at the scenario's density [CNG-060]."""
        return min(1.0, self.density * self._area_km2 * self.airtime_per_aircraft(now) / 1e6)

    def effective_density(self, now: int) -> float:
        """The density whose congestion loss and queueing the link applies [CNG-060]."""
        return self.density * self.airtime_per_aircraft(now) / self.model.reference_airtime_us

    def queue_factor(self, now: int, priority: int) -> float:
        """The non-pre-emptive priority-queue factor of a class [CNG-061]; 1 when off."""
        if not self.model.priority_queueing:
            return 1.0
        self._expire(now)
        total = sum(self._sum.values())
        u = min(self.cbr(now), _U_MAX)
        if total == 0 or u <= 0:
            return 1.0
        above = sum(self._sum[p] for p in PRIORITY_CLASSES if p < priority) / total * u
        upto = above + self._sum.get(priority, 0) / total * u
        return (1.0 - u) / ((1.0 - above) * (1.0 - upto))

    def beacon_due(self, sid: int, now: int, operating_state: str) -> bool:
        """Whether aircraft ``sid`` beacons at ``now`` [CNG-062]: always at
        10 Hz without adaptation; with it, when the nominal interval of
        [CNG-020] (at least 100 ms) has passed since its last beacon."""
        if not self.model.beacon_adaptation:
            return True
        last = self._last_beacon.get(sid)
        priority = 3 if operating_state in RAISED_STATES else BEACON_CLASS
        interval_ms = max(100, beacon_min_interval_ms(self.cbr(now), priority))
        if last is not None and now - last < interval_ms * 1000 - 1000:  # 1 ms slack for the phase grid
            return False
        self._last_beacon[sid] = now
        return True


# -- measured figures of one trace (the campaign's ``congestion`` task) ---------------------------

#: The figures of one arm (prioritisation off or on) of a trace, by name.
ARM_FIGURES = (
    "prr",
    "prr_beacon",
    "prr_coord",
    "p95_beacon_ms",
    "p95_coord_ms",
    "miss_beacon",
    "miss_coord",
    "age_mean_ms",
    "age_p95_ms",
    "cbr_mean",
    "beacons_sent",
)


def _p95(values: list[float]) -> float | None:
    if not values:
        return None
    v = sorted(values)
    return round(v[min(len(v) - 1, math.ceil(0.95 * len(v)) - 1)], 1)


def measure_trace(config: Any, *, deadline_ms: float = 250.0, age_step_ms: int = 100, expiry_ms: int = 3000) -> dict[str, float | None]:
    """The figures of :data:`ARM_FIGURES` of the genuine traffic of one trace
    (``config`` a :class:`~v2vproto.traces.generate.TraceConfig` with the
    offered load on), from its ground truth, without a station: per message
    class the PRR (receptions within range over transmissions within range),
    the latency p95 and the share later than ``deadline_ms``; the beacon
    information age sampled every ``age_step_ms`` at every receiver for every
    neighbour heard within ``expiry_ms`` (now − generation time of its newest
    beacon received, [CNG-040]); the mean CBR and the beacons sent."""
    from .generate import iter_received

    stats: dict[str, Any] = {}
    lat: dict[str, list[float]] = {"beacon": [], "coordination": []}
    newest: dict[tuple[int, int], int] = {}
    ages: list[float] = []
    step = age_step_ms * 1000
    start = config.scenario.start_time64
    next_sample = start + 1_000_000  # after a second of warm-up
    expiry = expiry_ms * 1000

    def sample_until(t: int) -> None:
        nonlocal next_sample
        while next_sample <= t:
            for (_, _), gen in newest.items():
                if next_sample - gen <= expiry and gen <= next_sample:
                    ages.append((next_sample - gen) / 1000.0)
            next_sample += step

    for _rid, rx64, tx64, _frame, label in iter_received(config, stats=stats):
        if label.kind != "genuine":
            continue
        sample_until(rx64)
        lat[label.message].append((rx64 - tx64) / 1000.0)
        if label.message == "beacon":
            key = (_rid, label.sender)
            if tx64 > newest.get(key, -1):
                newest[key] = tx64
    sample_until(start + round(config.scenario.duration_s * 1e6))
    by = stats.get("byMessage", {})
    inr, dlv = by.get("inRange", {}), by.get("deliveredInRange", {})

    def prr(kinds: tuple[str, ...]) -> float | None:
        n = sum(inr.get(k, 0) for k in kinds)
        return None if n == 0 else sum(dlv.get(k, 0) for k in kinds) / n

    def miss(kind: str) -> float | None:
        v = lat[kind]
        return None if not v else sum(1 for x in v if x > deadline_ms) / len(v)

    return {
        "prr": prr(("beacon", "coordination")),
        "prr_beacon": prr(("beacon",)),
        "prr_coord": prr(("coordination",)),
        "p95_beacon_ms": _p95(lat["beacon"]),
        "p95_coord_ms": _p95(lat["coordination"]),
        "miss_beacon": miss("beacon"),
        "miss_coord": miss("coordination"),
        "age_mean_ms": sum(ages) / len(ages) if ages else None,
        "age_p95_ms": _p95(ages),
        "cbr_mean": stats.get("cbrMean"),
        "beacons_sent": by.get("transmitted", {}).get("beacon", 0),
    }
