"""Link figures of a stream of received frames: one accumulator, shared.

What a receiver can measure about its link, from the frames it received
(spec/traces.md [TRC-061], spec/decoding.md [DEC-021], [DEC-022]):

* **latency** (receive - transmit, where the transmit time is known) in a
  histogram of 1 ms bins, hence its mean and quantiles (the upper edge of
  the bin), and the **deadline misses** (latency above the deadline,
  250 ms by default) among those frames;
* the **packet reception ratio from sequence gaps**: per stream (a receiver
  and a sender), the beacons received over the span of sequence numbers
  seen (first to last, unwrapped modulo 2^16, a step back of half the
  space or more being a reorder, not a wrap);
* the **information age**: per stream, the time average of (now - the
  generation time of the freshest beacon received), integrated exactly
  between receptions.

:class:`LinkStats` is fed one frame at a time and keeps one small record
per stream, so memory grows with the number of senders, never with the
number of frames.  :meth:`LinkStats.totals` turns it into
:class:`LinkTotals`, whose fields are sums and a histogram (they merge) and
whose properties are the figures.  ``v2v decode --summary`` computes its
figures here, and so does :mod:`v2vproto.traces.replay`, so both report
the same numbers for the same frames (``tests/test_decode_captures.py``
checks it end to end).

Times: ``rx_ns`` / ``tx_ns`` are integer nanoseconds (any common epoch);
``now`` and generation times are Time64 microseconds.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Hashable
from dataclasses import dataclass, field

__all__ = ["DEFAULT_DEADLINE_MS", "LinkStats", "LinkTotals"]

DEFAULT_DEADLINE_MS = 250
_SEQ_SPACE = 65536


@dataclass(slots=True)
class _Seq:
    first: int
    last: int  # unwrapped
    count: int


@dataclass(slots=True)
class _Age:
    first_rx: int
    last_rx: int
    freshest: int
    integral: float  # µs²


@dataclass
class LinkTotals:
    """Sums and a histogram of link observations; the properties are the figures."""

    deadline_ms: int = DEFAULT_DEADLINE_MS
    latency_hist_ms: Counter[int] = field(default_factory=Counter)
    deadline_misses: int = 0
    seq_received: int = 0
    seq_expected: int = 0
    streams: int = 0
    stream_prr_sum: float = 0.0
    age_integral_us2: float = 0.0
    age_duration_us: int = 0

    def merge(self, other: LinkTotals) -> LinkTotals:
        if other.deadline_ms != self.deadline_ms:
            raise ValueError("cannot merge link totals with different deadlines")
        self.latency_hist_ms.update(other.latency_hist_ms)
        for name in ("deadline_misses", "seq_received", "seq_expected", "streams", "stream_prr_sum", "age_integral_us2", "age_duration_us"):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        return self

    @property
    def latency_count(self) -> int:
        return sum(self.latency_hist_ms.values())

    def latency_quantile_ms(self, q: float) -> float | None:
        """The ``q`` quantile of the latency: the upper edge of its 1 ms bin."""
        total = self.latency_count
        if total == 0:
            return None
        target = q * total
        acc = 0
        for ms in sorted(self.latency_hist_ms):
            acc += self.latency_hist_ms[ms]
            if acc >= target:
                return float(ms + 1)
        return float(max(self.latency_hist_ms) + 1)

    @property
    def mean_latency_ms(self) -> float | None:
        total = self.latency_count
        if total == 0:
            return None
        return sum((ms + 0.5) * n for ms, n in self.latency_hist_ms.items()) / total

    @property
    def deadline_miss_rate(self) -> float | None:
        total = self.latency_count
        return self.deadline_misses / total if total else None

    @property
    def prr_sequence(self) -> float | None:
        """Beacons received / beacons the sequence numbers say were sent."""
        return self.seq_received / self.seq_expected if self.seq_expected else None

    @property
    def mean_stream_prr(self) -> float | None:
        return self.stream_prr_sum / self.streams if self.streams else None

    @property
    def information_age_ms(self) -> float | None:
        return self.age_integral_us2 / self.age_duration_us / 1000 if self.age_duration_us else None

    def figures(self) -> dict[str, float | int | None]:
        """The JSON form (camelCase keys, as ``v2v trace replay --json`` spells them)."""

        def r(x: float | None, nd: int = 4) -> float | None:
            return None if x is None else round(x, nd)

        return {
            "prrSequence": r(self.prr_sequence),
            "meanSenderPrr": r(self.mean_stream_prr),
            "latencyFrames": self.latency_count,
            "latencyMeanMs": r(self.mean_latency_ms, 2),
            "latencyP50Ms": self.latency_quantile_ms(0.5),
            "latencyP95Ms": self.latency_quantile_ms(0.95),
            "latencyP99Ms": self.latency_quantile_ms(0.99),
            "deadlineMs": self.deadline_ms,
            "deadlineMisses": self.deadline_misses,
            "deadlineMissRate": r(self.deadline_miss_rate),
            "informationAgeMs": r(self.information_age_ms, 2),
        }


class LinkStats:
    """Accumulate link observations, one frame at a time (see the module docstring)."""

    __slots__ = ("deadline_ms", "_deadline_us", "_hist", "_misses", "_seqs", "_ages")

    def __init__(self, deadline_ms: int = DEFAULT_DEADLINE_MS) -> None:
        self.deadline_ms = deadline_ms
        self._deadline_us = deadline_ms * 1000
        self._hist: Counter[int] = Counter()
        self._misses = 0
        self._seqs: dict[Hashable, _Seq] = {}
        self._ages: dict[Hashable, _Age] = {}

    def latency(self, rx_ns: int, tx_ns: int) -> None:
        """One frame whose transmit time is known [DEC-021]."""
        lat_us = (rx_ns - tx_ns) // 1000
        self._hist[lat_us // 1000] += 1
        if lat_us > self._deadline_us:
            self._misses += 1

    def beacon(self, stream: Hashable, sequence: int, generation_time: int | None, now: int) -> None:
        """One beacon the receiver took in (accepted or degraded, or simply
        decoded when nothing verifies): ``stream`` is (receiver, sender),
        ``now`` the receive time and ``generation_time`` the envelope's, both
        Time64 µs [DEC-022]."""
        self.beacon_sequence(stream, sequence)
        gen = now if generation_time is None else generation_time
        ag = self._ages.get(stream)
        if ag is None:
            self._ages[stream] = _Age(now, now, gen, 0.0)
        else:
            a0, a1 = ag.last_rx - ag.freshest, now - ag.freshest
            ag.integral += (a1 * a1 - a0 * a0) / 2
            ag.last_rx = now
            ag.freshest = max(ag.freshest, gen)

    def beacon_sequence(self, stream: Hashable, sequence: int) -> None:
        """A beacon whose receive time is unknown: counts for the PRR only."""
        st = self._seqs.get(stream)
        if st is None:
            self._seqs[stream] = _Seq(sequence, sequence, 1)
        else:
            delta = (sequence - (st.last % _SEQ_SPACE)) % _SEQ_SPACE
            if delta < _SEQ_SPACE // 2:
                st.last += delta
            st.count += 1

    def totals(self) -> LinkTotals:
        """The sums so far (the accumulator may go on afterwards)."""
        t = LinkTotals(deadline_ms=self.deadline_ms, latency_hist_ms=Counter(self._hist), deadline_misses=self._misses)
        for st in self._seqs.values():
            expected = st.last - st.first + 1
            received = min(st.count, expected)
            t.seq_received += received
            t.seq_expected += expected
            t.streams += 1
            t.stream_prr_sum += received / expected
        for ag in self._ages.values():
            t.age_integral_us2 += ag.integral
            t.age_duration_us += ag.last_rx - ag.first_rx
        return t
