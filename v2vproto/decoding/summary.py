"""``v2v decode --summary``: per sender and overall [DEC-020]..[DEC-023].

:class:`Summary` takes :class:`~.records.Decoded` frames one at a time and
keeps a few counters and one :class:`~v2vproto.linkstats.LinkStats` per
sender plus one overall, so memory grows with the number of senders only.

What counts, the way ``v2v trace replay`` counts it (so both report the same
figures for the same trace):

* **latency** and **deadline misses**: frames whose transmit time the input
  records (MCAP publish time, the ``txNs`` of an exported pcapng's label),
  except frames a ground-truth label marks as injected faults (a replayed
  or delayed copy's "latency" is the attack, not the link) [DEC-021];
* **PRR from sequence gaps** and **information age**: the beacons of each
  (receiver, sender) stream that the station accepted or degraded; without
  ``--trust``, every beacon that decoded and was not generated after its
  receipt [DEC-022];
* **verdict counts**: ACCEPT / DEGRADE / REJECT from the station, or
  UNVERIFIED, ERROR for frames that did not decode, and FOREIGN for other
  1609.2 applications' frames, counted apart from our errors [DEC-016].
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from ..linkstats import DEFAULT_DEADLINE_MS, LinkStats
from .records import Decoded, ns_to_iso

__all__ = ["Summary"]

_TAKEN = ("ACCEPT", "DEGRADE", "UNVERIFIED")
#: Per-sender rows for at most this many senders; frames of further senders
#: are counted in one row (station null) and none of their beacons enters the
#: PRR and information-age streams [DEC-040].
MAX_SENDERS = 1 << 16


@dataclass
class _Sender:
    frames: int = 0
    statuses: Counter[str] = field(default_factory=Counter)
    reasons: Counter[str] = field(default_factory=Counter)
    first_ns: int | None = None
    last_ns: int | None = None
    link: LinkStats | None = None


class Summary:
    """Accumulate decoded frames; :meth:`to_dict` is the ``--summary --json`` document."""

    def __init__(self, *, deadline_ms: int = DEFAULT_DEADLINE_MS, verifying: bool = False) -> None:
        self.deadline_ms = deadline_ms
        self.verifying = verifying
        self.frames = 0
        self.failed = 0
        self.statuses: Counter[str] = Counter()
        self.reasons: Counter[str] = Counter()
        self.messages: Counter[str] = Counter()
        self.link = LinkStats(deadline_ms)
        self._senders: dict[int | None, _Sender] = {}
        self.first_ns: int | None = None
        self.last_ns: int | None = None

    def add(self, d: Decoded) -> None:
        self.frames += 1
        if d.failed:
            self.failed += 1
        rec, sf = d.record, d.source
        self.statuses[d.status] += 1
        reason = rec["verdict"]["reason"] if rec.get("verdict") else (rec["error"]["rule"] if rec.get("error") else None)
        if reason is not None:
            self.reasons[reason] += 1
        if d.kind:
            self.messages[d.kind] += 1
        key = d.station
        overflow = key not in self._senders and len(self._senders) >= MAX_SENDERS
        if overflow:
            key = None
        s = self._senders.get(key)
        if s is None:
            s = self._senders[key] = _Sender(link=LinkStats(self.deadline_ms))
        s.frames += 1
        s.statuses[d.status] += 1
        if reason is not None:
            s.reasons[reason] += 1
        if sf.rx_ns is not None:
            if self.first_ns is None or sf.rx_ns < self.first_ns:
                self.first_ns = sf.rx_ns
            if self.last_ns is None or sf.rx_ns > self.last_ns:
                self.last_ns = sf.rx_ns
            if s.first_ns is None:
                s.first_ns = sf.rx_ns
            s.last_ns = sf.rx_ns
        assert s.link is not None
        links = (self.link, s.link)
        # [DEC-021] latency where the transmit time is known, faults excluded
        if sf.tx_ns is not None and sf.rx_ns is not None and (sf.label is None or sf.label.get("kind") == "genuine"):
            for link in links:
                link.latency(sf.rx_ns, sf.tx_ns)
        # [DEC-022] the beacons the receiver took in
        if d.kind == "beacon" and d.station is not None and not overflow and d.status in _TAKEN and not self._from_future(d):
            stream = (sf.receiver, d.station)
            seq = d.sequence or 0
            for link in links:
                if d.now is not None:
                    link.beacon(stream, seq, d.generation_time, d.now)
                else:
                    link.beacon_sequence(stream, seq)

    @staticmethod
    def _from_future(d: Decoded) -> bool:
        """Unverified only: a beacon generated after its receipt is no
        information (the station rejects it [RLV-001]; nothing judged it here)."""
        return d.status == "UNVERIFIED" and d.now is not None and d.generation_time is not None and d.generation_time > d.now

    @staticmethod
    def _statuses(c: Counter[str]) -> dict[str, int]:
        order = ("ACCEPT", "DEGRADE", "REJECT", "UNVERIFIED", "ERROR", "FOREIGN")
        return {k: c.get(k, 0) for k in order}

    def to_dict(self) -> dict[str, Any]:
        senders = []
        for station in sorted(self._senders, key=lambda k: (k is None, k or 0)):
            s = self._senders[station]
            assert s.link is not None
            fig = s.link.totals().figures()
            senders.append(
                {
                    "station": station,
                    "frames": s.frames,
                    "verdicts": self._statuses(s.statuses),
                    "reasons": dict(s.reasons.most_common()),
                    "firstRxTime": None if s.first_ns is None else ns_to_iso(s.first_ns),
                    "lastRxTime": None if s.last_ns is None else ns_to_iso(s.last_ns),
                    "prrSequence": fig["prrSequence"],
                    "latencyFrames": fig["latencyFrames"],
                    "latencyP95Ms": fig["latencyP95Ms"],
                    "deadlineMisses": fig["deadlineMisses"],
                    "informationAgeMs": fig["informationAgeMs"],
                }
            )
        return {
            "frames": self.frames,
            "failed": self.failed,
            "foreign": self.statuses.get("FOREIGN", 0),  # other applications' frames, not errors [DEC-016]
            "verified": self.verifying,
            "messages": dict(self.messages.most_common()),
            "verdicts": self._statuses(self.statuses),
            "reasons": dict(self.reasons.most_common()),
            "firstRxTime": None if self.first_ns is None else ns_to_iso(self.first_ns),
            "lastRxTime": None if self.last_ns is None else ns_to_iso(self.last_ns),
            "link": self.link.totals().figures(),
            "senders": senders,
        }
