"""The sans-IO send scheduler: congestion-aware prioritisation (spec/congestion.md).

The scheduler sits between the station's send side (which builds and signs
frames) and the radio.  It does no I/O and reads no clock; every call takes
``now`` (Time64, TAI µs since 2004), like the station's timers:

- :meth:`SendScheduler.observe_load` takes the channel busy ratio (CBR) the
  radio measured [CNG-010];
- :meth:`SendScheduler.admit_beacon` refuses a beacon sooner than the
  load-adapted interval allows [CNG-020]..[CNG-022];
- :meth:`SendScheduler.enqueue` holds a frame with its priority class
  [CNG-001] and the latest time it may still go on air [CNG-032];
- :meth:`SendScheduler.transmit` says what goes on air at ``now``: highest
  class first, first in first out within a class [CNG-030], within each
  class's channel-occupancy budget [CNG-011], [CNG-012], and drops what
  lapsed instead of sending it late [CNG-032];
- :meth:`SendScheduler.next_transmission` says when to call it next.

Frames are classified from their own bytes (:func:`frame_priority`), so a
caller needs to know nothing about classes.
"""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

from ..codec import DecodeError, decode_pdu
from ..reasons import Reason
from ..security import EnvelopeError, parse_envelope
from .station import LocalProtocolError

__all__ = [
    "BEACON_CLASS",
    "CBR_RANGES",
    "CR_LIMITS",
    "CongestionConfig",
    "DEFAULT_CONGESTION",
    "Dropped",
    "PRIORITY_CLASSES",
    "SendScheduler",
    "airtime_us",
    "beacon_min_interval_ms",
    "cbr_range",
    "congestion_config_for",
    "cr_limit",
    "frame_priority",
    "message_priority",
]

_MS = 1000

#: Priority classes [CNG-001]: 1 is the most urgent.
PRIORITY_CLASSES = (1, 2, 3, 4, 5)
#: The class of a routine beacon [CNG-001].
BEACON_CLASS = 5
#: Operating states that raise a beacon to class 3 [CNG-002].
RAISED_STATES = frozenset({"emergency", "contingency"})
#: Functions whose every message is class 1 [CNG-001].
URGENT_FUNCTIONS = frozenset({"contingency", "hazardClear"})
_LIFECYCLE_CLASS = {"abort": 2, "clear": 2, "commit": 3, "propose": 4}

#: Upper bounds (exclusive) of the CBR ranges 0..3; range 4 is [0.80, 1] [CNG-012].
CBR_RANGES = (0.30, 0.50, 0.65, 0.80)

#: CR_limit[class][range] as a fraction of the 1000 ms window [CNG-012].
CR_LIMITS: dict[int, tuple[float, ...]] = {
    1: (1.0, 1.0, 1.0, 0.040, 0.030),
    2: (1.0, 0.040, 0.030, 0.020, 0.010),
    3: (1.0, 0.030, 0.020, 0.010, 0.006),
    4: (1.0, 0.020, 0.010, 0.006, 0.004),
    5: (1.0, 0.020, 0.010, 0.004, 0.002),
}


def message_priority(kind: str, body: dict[str, Any]) -> int:
    """The priority class of a decoded message [CNG-001], [CNG-002]."""
    if kind == "beacon":
        return 3 if body.get("operatingState") in RAISED_STATES else BEACON_CLASS
    if body.get("function") in URGENT_FUNCTIONS:
        return 1
    return _LIFECYCLE_CLASS.get(body.get("lifecycle", "propose"), 4)


def _classify(frame: bytes) -> tuple[int, tuple[int, int] | None, int, int]:
    """(priority class, transaction key or None, the last Time64 at which its
    content is valid, its envelope generation time) of a signed frame."""
    try:
        sf = parse_envelope(frame)
        kind, body = decode_pdu(sf.payload)
    except (EnvelopeError, DecodeError) as exc:
        raise ValueError(f"frame does not parse: {exc}") from None
    if kind == "beacon":
        key = None
        valid_until = (body["generationTime"] + body["validityMs"]) * _MS + _MS - 1
    else:
        key = (body["initiator"], body["transactionId"])
        valid_until = body["validity"]["notAfter"] * _MS + _MS - 1  # inclusive in ms
    return message_priority(kind, body), key, valid_until, sf.generation_time


def frame_priority(frame: bytes) -> int:
    """The priority class of a signed frame, read from its payload [CNG-001].
    Raises ValueError for a frame that does not parse."""
    return _classify(frame)[0]


def airtime_us(frame_len: int) -> int:
    """The nominal channel time of a frame of ``frame_len`` octets [CNG-011]:
    100 µs of preamble and control plus the octets at 6 Mbit/s, rounded up."""
    return 100 + (8 * frame_len + 5) // 6


def cbr_range(cbr: float) -> int:
    """The CBR range index 0..4 of a channel busy ratio [CNG-012]."""
    return bisect.bisect_right(CBR_RANGES, cbr)


def cr_limit(priority: int, cbr: float) -> float:
    """CR_limit of ``priority`` at ``cbr`` [CNG-012]."""
    return CR_LIMITS[priority][cbr_range(cbr)]


def beacon_min_interval_ms(cbr: float, priority: int = BEACON_CLASS, *, floor_ms: int = 50, max_ms: int = 600) -> int:
    """The shortest interval allowed between two beacons at ``cbr`` [CNG-020]:
    ``floor_ms`` (TX-001) below CBR 0.30, then 100 ms rising linearly to
    ``max_ms`` at CBR 0.80 and above, rounded down to the millisecond; a
    raised beacon (class 3) keeps 100 ms at any load [CNG-002]."""
    if cbr < CBR_RANGES[0]:
        return floor_ms
    if priority < BEACON_CLASS:
        return max(floor_ms, 100)
    span = (min(cbr, CBR_RANGES[-1]) - CBR_RANGES[0]) / (CBR_RANGES[-1] - CBR_RANGES[0])
    return max(floor_ms, int(100 + span * (max_ms - 100) + 1e-9))


@dataclass(frozen=True)
class CongestionConfig:
    """The scheduler's values (spec/congestion.md, "Configurable values")."""

    #: the CR window [CNG-011]
    cr_window_ms: int = 1000
    #: a CBR report is used for at most this long [CNG-010]
    cbr_max_age_ms: int = 1000
    #: the CBR assumed with no usable report [CNG-010]
    cbr_default: float = 0.0
    #: the slowest beacon interval the adaptation may reach [CNG-021]
    beacon_max_interval_ms: int = 600
    #: TX-001's minimum interval, the adaptation's floor [CNG-020]: the
    #: station's configured ``beacon_min_interval_ms`` (:func:`congestion_config_for`)
    beacon_floor_ms: int = 50
    #: a frame goes on air no later than this after its generation [CNG-032]
    max_queue_delay_ms: int = 100
    #: the queue holds at most this many frames; the lowest class newest goes first [CNG-033]
    max_queued: int = 256

    def __post_init__(self) -> None:
        for name in ("cr_window_ms", "cbr_max_age_ms", "beacon_max_interval_ms", "beacon_floor_ms", "max_queue_delay_ms", "max_queued"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        if self.beacon_floor_ms > 100:  # TX-001: an idle channel always allows 10 Hz
            raise ValueError("beacon_floor_ms must be within 1..100 [TX-001]")
        if not 0.0 <= self.cbr_default <= 1.0:
            raise ValueError("cbr_default must be within 0..1")
        if not 100 <= self.beacon_max_interval_ms <= 1000:
            # CNG-021: the slowest beacon must still be fresh at the receiver's MaxAge (RLV-002, 1000 ms)
            raise ValueError("beacon_max_interval_ms must be within 100..1000 [CNG-021]")


DEFAULT_CONGESTION = CongestionConfig()


def congestion_config_for(station_config: Any, base: CongestionConfig = DEFAULT_CONGESTION) -> CongestionConfig:
    """``base`` with the beacon floor of a station's configuration: CNG-020's
    interval below CBR 0.30 is the station's own TX-001 interval
    (``beacon_min_interval_ms``), whatever it is configured to [CNG-020]."""
    return replace(base, beacon_floor_ms=station_config.beacon_min_interval_ms)


@dataclass(frozen=True)
class Dropped:
    """A queued frame that lapsed before it could be sent [CNG-032]."""

    frame: bytes
    priority: int
    generation_time: int
    latest: int
    at: int


@dataclass(order=True)
class _Queued:
    priority: int
    order: int
    frame: bytes = field(compare=False)
    generation_time: int = field(compare=False)
    latest: int = field(compare=False)
    #: the frame's own class (``priority`` may be raised by a later step of its transaction)
    own: int = field(compare=False, default=BEACON_CLASS)
    tx: tuple[int, int] | None = field(compare=False, default=None)


class SendScheduler:
    """The send queue of one station (see the module docstring)."""

    def __init__(self, config: CongestionConfig = DEFAULT_CONGESTION) -> None:
        self.config = config
        self._cbr: tuple[float, int] | None = None  # (value, reported at)
        self._queue: list[_Queued] = []
        self._order = 0
        #: (sent at, priority, airtime µs) within the CR window, oldest first
        self._sent: deque[tuple[int, int, int]] = deque()
        self._last_beacon: int | None = None
        self.dropped: list[Dropped] = []

    # -- load -------------------------------------------------------------------

    def observe_load(self, cbr: float, now: int) -> None:
        """The CBR the radio measured over the window ending at ``now`` [CNG-010]."""
        if isinstance(cbr, bool) or not isinstance(cbr, (int, float)) or not 0.0 <= cbr <= 1.0:
            raise ValueError(f"cbr must be a number within 0..1, got {cbr!r} [CNG-010]")
        self._cbr = (float(cbr), now)

    def cbr(self, now: int) -> float:
        """The CBR in force at ``now`` [CNG-010]."""
        if self._cbr is None or now - self._cbr[1] > self.config.cbr_max_age_ms * _MS:
            return self.config.cbr_default
        return self._cbr[0]

    # -- beacons ----------------------------------------------------------------

    def beacon_interval_us(self, now: int, priority: int = BEACON_CLASS) -> int:
        """The shortest interval allowed after the last beacon at ``now`` [CNG-020]."""
        c = self.config
        ms = beacon_min_interval_ms(self.cbr(now), priority, floor_ms=c.beacon_floor_ms, max_ms=c.beacon_max_interval_ms)
        return ms * _MS

    def next_beacon(self, now: int, priority: int = BEACON_CLASS) -> int:
        """When the next beacon may be generated: at once, or the last beacon
        plus the adapted interval [CNG-020]; never later than the last plus
        ``beacon_max_interval_ms`` [CNG-021]."""
        if self._last_beacon is None:
            return now
        return max(now, self._last_beacon + self.beacon_interval_us(now, priority))

    def admit_beacon(self, now: int, priority: int = BEACON_CLASS) -> None:
        """Refuse a beacon the load holds back: one at least the floor (the
        station's TX-001 interval) but less than the adapted interval after
        the last [CNG-020], [CNG-022], with a LocalProtocolError
        (BEACON_RATE_EXCEEDED, rule CNG-020).  A beacon sooner than the floor
        is the station's to refuse (``build_beacon``, rule TX-001), so each
        refusal has one check and one rule; :meth:`beacon_sent` records one
        that was built."""
        last = self._last_beacon
        interval = self.beacon_interval_us(now, priority)
        if last is not None and now >= last and now - last < interval:
            if now - last < self.config.beacon_floor_ms * _MS:
                return  # sooner than TX-001's interval: the station's own check refuses it [TX-001]
            raise LocalProtocolError(
                Reason.BEACON_RATE_EXCEEDED,
                "CNG-020",
                f"{(now - last) // 1000} ms after the last beacon; at CBR {self.cbr(now):.2f} the interval is {interval // 1000} ms",
            )

    def beacon_sent(self, now: int) -> None:
        """A beacon was generated at ``now`` (the interval runs from here) [CNG-020]."""
        last = self._last_beacon
        self._last_beacon = now if last is None else max(last, now)

    # -- the queue --------------------------------------------------------------

    @property
    def queued(self) -> int:
        return len(self._queue)

    def enqueue(self, frame: bytes, now: int, *, priority: int | None = None, generation_time: int | None = None) -> int:
        """Hold ``frame`` (queued at ``now``) for sending; returns its priority
        class.  It may go on air until its generation time (the envelope's,
        unless ``generation_time`` is given) plus ``max_queue_delay_ms``, and
        not after its own validity [CNG-032]."""
        own, tx, valid_until, generated = _classify(frame)
        p = own if priority is None else priority
        if p not in PRIORITY_CLASSES:
            raise ValueError(f"priority must be one of {PRIORITY_CLASSES}, got {p!r}")
        gen = generated if generation_time is None else generation_time
        latest = min(gen + self.config.max_queue_delay_ms * _MS, valid_until)
        if tx is not None:  # CNG-031: an earlier step of the transaction goes first, raised to this class
            for q in self._queue:
                if q.tx == tx and q.priority > p:
                    q.priority = p
        self._order += 1
        self._queue.append(_Queued(p, self._order, frame, gen, latest, p, tx))
        if len(self._queue) > self.config.max_queued:  # CNG-033: the lowest class, newest, goes
            victim = max(self._queue, key=lambda q: (q.priority, q.order))
            self._queue.remove(victim)
            self.dropped.append(Dropped(victim.frame, victim.own, victim.generation_time, victim.latest, now))
        return p

    def _expire_window(self, now: int) -> None:
        edge = now - self.config.cr_window_ms * _MS
        while self._sent and self._sent[0][0] <= edge:
            self._sent.popleft()

    def occupancy_us(self, priority: int, now: int) -> int:
        """Channel time of this station's frames of ``priority`` and every lower
        class within the CR window ending at ``now`` [CNG-011]."""
        edge = now - self.config.cr_window_ms * _MS
        return sum(a for t, p, a in self._sent if p >= priority and edge < t <= now)

    def _fits(self, priority: int, airtime: int, now: int) -> bool:
        limit = cr_limit(priority, self.cbr(now)) * self.config.cr_window_ms * _MS
        return self.occupancy_us(priority, now) + airtime <= limit + 1e-6

    def record_sent(self, frame: bytes, now: int, priority: int | None = None) -> None:
        """Count a frame sent outside the queue against the budgets [CNG-011]."""
        p = frame_priority(frame) if priority is None else priority
        self._expire_window(now)  # bounded: only the window's frames are kept
        self._sent.append((now, p, airtime_us(len(frame))))

    def transmit(self, now: int) -> list[bytes]:
        """The frames that go on air at ``now``, in order [CNG-030]..[CNG-032]:
        lapsed frames are dropped first (:attr:`dropped`), then the queue is
        sent highest class first, oldest first within a class, each frame only
        while its class's budget allows."""
        self._expire_window(now)
        keep: list[_Queued] = []
        for q in self._queue:
            if q.latest < now:
                self.dropped.append(Dropped(q.frame, q.own, q.generation_time, q.latest, now))
            else:
                keep.append(q)
        keep.sort()
        out: list[bytes] = []
        left: list[_Queued] = []
        for q in keep:
            # the budget is the frame's own class's [CNG-012]; its place in line may be raised [CNG-031]
            if q.generation_time <= now and self._fits(q.own, airtime_us(len(q.frame)), now):
                self._sent.append((now, q.own, airtime_us(len(q.frame))))
                out.append(q.frame)
            else:
                left.append(q)
        self._queue = left
        return out

    def next_transmission(self, now: int) -> int | None:
        """When :meth:`transmit` next has something to do (a frame to send or
        one to drop), or None with an empty queue."""
        if not self._queue:
            return None
        best: int | None = None
        window = self.config.cr_window_ms * _MS
        for q in self._queue:
            at = self._earliest_fit(q, now, window)
            t = q.latest + 1 if at is None or at > q.latest else at
            best = t if best is None else min(best, t)
        return best

    def _earliest_fit(self, q: _Queued, now: int, window: int) -> int | None:
        start = max(now, q.generation_time)
        if self._fits(q.own, airtime_us(len(q.frame)), start):
            return start
        # the budget frees as sent frames leave the window
        for sent_at, _, _ in self._sent:
            t = sent_at + window + 1
            if t > start and self._fits(q.own, airtime_us(len(q.frame)), t):
                return t
        return None
