"""The reference station over a trace: verdict counts and link figures
[TRC-060]..[TRC-066].

:func:`replay_trace` is the unit of work: one trace file in, one
:class:`ReplayResult` out.  It rebuilds the trust store from the trace's PKI
record, runs one :class:`~v2vproto.station.ReferenceStation` per receiver
over the streamed frames (each at its receive time) and counts:

* frames by label x outcome, and by label x reason;
* whether each verdict matches the label's expectation (authentication on);
* invalid frames rejected, and **bad accepts**: invalid frames the station
  accepted or degraded [TRC-061];
* link figures of the genuine frames: latency (receive - transmit) histogram
  in 1 ms bins, hence p50/p95/p99; the deadline-miss rate (latency above the
  deadline, 250 ms by default, among received genuine frames); the packet
  reception ratio from per-sender beacon sequence gaps and, when the trace
  records it, the ground-truth PRR within the neighbourhood range; and the
  time-average information age of each sender's freshest accepted beacon.

Every field of a result is a sum or a histogram, so results merge
(:meth:`ReplayResult.merge`): a campaign may replay traces in parallel and
add the results up.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..reasons import Outcome
from ..security import TrustStore
from ..security.pki import build_pki
from .labels import Label
from .mcap_io import TraceError, iter_trace, read_metadata, unix_ns_to_time64

__all__ = ["ReplayResult", "replay_trace", "trust_store_for"]

DEFAULT_DEADLINE_MS = 250


@dataclass
class _SeqState:
    first: int
    last: int  # unwrapped
    count: int


@dataclass
class _AgeState:
    first_rx: int
    last_rx: int
    freshest: int
    integral: float  # µs²


@dataclass
class ReplayResult:
    """Mergeable counts and link figures of one or more replays."""

    authenticate: bool = True
    deadline_ms: int = DEFAULT_DEADLINE_MS
    frames: int = 0
    by_outcome: Counter[tuple[str, str]] = field(default_factory=Counter)
    by_reason: Counter[tuple[str, str]] = field(default_factory=Counter)
    expected_match: Counter[str] = field(default_factory=Counter)
    expected_total: Counter[str] = field(default_factory=Counter)
    invalid: int = 0
    invalid_rejected: int = 0
    bad_accepts: int = 0
    bad_accepts_by_label: Counter[str] = field(default_factory=Counter)
    genuine: int = 0
    genuine_rejected: int = 0
    latency_hist_ms: Counter[int] = field(default_factory=Counter)
    deadline_misses: int = 0
    seq_received: int = 0
    seq_expected: int = 0
    senders: int = 0
    sender_prr_sum: float = 0.0
    truth_in_range: int = 0
    truth_delivered: int = 0
    age_integral_us2: float = 0.0
    age_duration_us: int = 0
    traces: int = 0

    # -- merging -------------------------------------------------------------------

    def merge(self, other: ReplayResult) -> ReplayResult:
        """Add ``other`` into this result (returns self)."""
        if other.authenticate != self.authenticate or other.deadline_ms != self.deadline_ms:
            raise ValueError("cannot merge replays with different authentication or deadline")
        for name in (
            "frames", "invalid", "invalid_rejected", "bad_accepts", "genuine", "genuine_rejected",
            "deadline_misses", "seq_received", "seq_expected", "senders", "sender_prr_sum",
            "truth_in_range", "truth_delivered", "age_integral_us2", "age_duration_us", "traces",
        ):  # fmt: skip
            setattr(self, name, getattr(self, name) + getattr(other, name))
        for name in ("by_outcome", "by_reason", "expected_match", "expected_total", "bad_accepts_by_label", "latency_hist_ms"):
            getattr(self, name).update(getattr(other, name))
        return self

    # -- figures -----------------------------------------------------------------------

    def latency_quantile_ms(self, q: float) -> float | None:
        total = sum(self.latency_hist_ms.values())
        if total == 0:
            return None
        target = q * total
        acc = 0
        for ms in sorted(self.latency_hist_ms):
            acc += self.latency_hist_ms[ms]
            if acc >= target:
                return float(ms + 1)  # upper edge of the 1 ms bin
        return float(max(self.latency_hist_ms) + 1)

    @property
    def mean_latency_ms(self) -> float | None:
        total = sum(self.latency_hist_ms.values())
        if total == 0:
            return None
        return sum((ms + 0.5) * n for ms, n in self.latency_hist_ms.items()) / total

    @property
    def prr(self) -> float | None:
        """Ground-truth PRR within the range (None if the traces do not record it)."""
        return self.truth_delivered / self.truth_in_range if self.truth_in_range else None

    @property
    def prr_sequence(self) -> float | None:
        """PRR from sequence gaps of accepted beacons (what a receiver can measure)."""
        return self.seq_received / self.seq_expected if self.seq_expected else None

    @property
    def deadline_miss_rate(self) -> float | None:
        total = sum(self.latency_hist_ms.values())
        return self.deadline_misses / total if total else None

    @property
    def information_age_ms(self) -> float | None:
        return self.age_integral_us2 / self.age_duration_us / 1000 if self.age_duration_us else None

    def table(self) -> list[dict[str, Any]]:
        """One row per label: counts per outcome, top reasons, expectation matches."""
        rows: dict[str, dict[str, Any]] = {}
        for (label, outcome), n in self.by_outcome.items():
            row = rows.setdefault(label, {"label": label, "ACCEPT": 0, "DEGRADE": 0, "REJECT": 0, "reasons": {}})
            row[outcome] += n
        for (label, reason), n in self.by_reason.items():
            rows[label]["reasons"][reason] = n
        for label, row in rows.items():
            row["total"] = row["ACCEPT"] + row["DEGRADE"] + row["REJECT"]
            row["expected"] = self.expected_match.get(label, 0)
            row["reasons"] = dict(sorted(row["reasons"].items(), key=lambda kv: -kv[1]))
        return [rows[k] for k in sorted(rows, key=lambda k: (k != "genuine", k))]

    def to_dict(self) -> dict[str, Any]:
        def r(x: float | None, nd: int = 4) -> float | None:
            return None if x is None else round(x, nd)

        return {
            "authenticate": self.authenticate,
            "traces": self.traces,
            "frames": self.frames,
            "byLabel": self.table(),
            "invalid": self.invalid,
            "invalidRejected": self.invalid_rejected,
            "badAccepts": self.bad_accepts,
            "badAcceptsByLabel": dict(sorted(self.bad_accepts_by_label.items())),
            "genuine": self.genuine,
            "genuineRejected": self.genuine_rejected,
            "expectedMatch": sum(self.expected_match.values()),
            "expectedTotal": sum(self.expected_total.values()),
            "link": {
                "prr": r(self.prr),
                "prrSequence": r(self.prr_sequence),
                "meanSenderPrr": r(self.sender_prr_sum / self.senders if self.senders else None),
                "latencyMeanMs": r(self.mean_latency_ms, 2),
                "latencyP50Ms": self.latency_quantile_ms(0.5),
                "latencyP95Ms": self.latency_quantile_ms(0.95),
                "latencyP99Ms": self.latency_quantile_ms(0.99),
                "deadlineMs": self.deadline_ms,
                "deadlineMissRate": r(self.deadline_miss_rate),
                "informationAgeMs": r(self.information_age_ms, 2),
            },
        }


def trust_store_for(meta: dict[str, Any]) -> TrustStore:
    """The trust store a trace's receivers use: the PKI rebuilt from its seed,
    checked against the root certificate the trace records [TRC-005]."""
    try:
        pki_meta = meta["pki"]
        pki = build_pki(
            station_ids=pki_meta["stationIds"],
            operators=pki_meta["operators"],
            seed=pki_meta["seed"],
            start=pki_meta["start"],
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise TraceError(f"trace PKI record is incomplete ({exc})", rule="TRC-005") from None
    if pki.root.certificate.coer.hex() != pki_meta.get("root"):
        raise TraceError("the PKI rebuilt from the trace's seed does not match its root certificate", rule="TRC-005")
    store = TrustStore()
    store.add_anchor(pki.root.certificate)
    store.add_certificate(pki.aa.certificate)
    for cred in pki.aircraft.values():
        store.add_certificate(cred.certificate)
    return store


def _expected(label: Label, outcome: str, reason: str) -> bool:
    if outcome not in label.outcomes:
        return False
    return label.reason is None or label.reason == reason


def replay_trace(
    path: str | os.PathLike[str],
    *,
    authenticate: bool = True,
    deadline_ms: int = DEFAULT_DEADLINE_MS,
    progress: Callable[[int, int], None] | None = None,
    partition: tuple[int, int] = (0, 1),
    station_overrides: dict[str, Any] | None = None,
) -> ReplayResult:
    """Run the reference station over the trace at ``path`` (see the module
    docstring).  ``progress(frames_done, frames_total)`` is called now and then;
    ``station_overrides`` sets further :class:`StationConfig` values (the timing
    the labels assume always comes from the trace).

    ``partition=(k, n)`` replays only the receivers ``sorted(receivers)[k::n]``
    (receivers are independent stations), so n workers can share one trace;
    the trace-level counts (``traces``, ground-truth PRR) go to partition 0,
    and merging the n results gives the whole replay
    (:func:`v2vproto.perf.parallel.replay_parallel`)."""
    from ..station import ReferenceStation, StationConfig

    meta, summary, stats = read_metadata(path)
    receivers = [int(r) for r in meta.get("receivers", [])]
    faults = meta.get("faults", {})
    try:
        config = StationConfig(
            authenticate=authenticate,
            max_age_beacon_ms=int(faults.get("max_age_beacon_ms", 1000)),
            max_age_coordination_ms=int(faults.get("max_age_coordination_ms", 2000)),
            future_tolerance_ms=int(faults.get("future_tolerance_ms", 100)),
            tactical_deadline_ms=deadline_ms,
            **(station_overrides or {}),
        )
    except (TypeError, ValueError) as exc:
        raise TraceError(f"trace timing parameters are invalid ({exc})", rule="TRC-002") from None
    store = trust_store_for(meta) if authenticate else None
    part, parts = partition
    if not (parts >= 1 and 0 <= part < parts):
        raise ValueError(f"bad partition {partition!r}")
    mine = set(sorted(receivers)[part::parts])
    stations = {rid: ReferenceStation(config, store) for rid in receivers if rid in mine}
    others = set(receivers) - mine
    leaps = int(meta["timeBase"]["leapSeconds"])
    total = sum(n for topic, n in stats.get("perChannel", {}).items() if topic.endswith("/frames"))
    res = ReplayResult(authenticate=authenticate, deadline_ms=deadline_ms, traces=1 if part == 0 else 0)
    seqs: dict[tuple[int, int], _SeqState] = {}
    ages: dict[tuple[int, int], _AgeState] = {}
    deadline_us = deadline_ms * 1000
    reject = Outcome.REJECT
    for item in iter_trace(path):
        station = stations.get(item.receiver)
        if station is None:
            if item.receiver in others:
                continue  # another partition's receiver
            raise TraceError(f"frames for receiver {item.receiver}, which the metadata does not list", rule="TRC-002")
        now = unix_ns_to_time64(item.rx_ns, leaps)
        verdict = station.receive(item.frame, now)
        res.frames += 1
        label = item.label
        key = label.key if label is not None else "unlabelled"
        outcome = verdict.outcome.value
        reason = verdict.reason.name
        res.by_outcome[(key, outcome)] += 1
        res.by_reason[(key, reason)] += 1
        if label is not None:
            res.expected_total[key] += 1
            if _expected(label, outcome, reason):
                res.expected_match[key] += 1
            if label.invalid:
                res.invalid += 1
                if verdict.outcome is reject:
                    res.invalid_rejected += 1
                else:
                    res.bad_accepts += 1
                    res.bad_accepts_by_label[key] += 1
            elif label.kind == "genuine":
                res.genuine += 1
                if verdict.outcome is reject:
                    res.genuine_rejected += 1
                lat_us = (item.rx_ns - item.tx_ns) // 1000
                res.latency_hist_ms[lat_us // 1000] += 1
                if lat_us > deadline_us:
                    res.deadline_misses += 1
        if verdict.outcome is not reject and verdict.kind == "beacon" and verdict.sender is not None:
            sk = (item.receiver, verdict.sender)
            seq = verdict.sequence or 0
            st = seqs.get(sk)
            if st is None:
                seqs[sk] = _SeqState(seq, seq, 1)
            else:
                delta = (seq - (st.last % 65536)) % 65536
                if delta < 32768:
                    st.last += delta
                st.count += 1
            gen = verdict.generation_time or now
            ag = ages.get(sk)
            if ag is None:
                ages[sk] = _AgeState(now, now, gen, 0.0)
            else:
                a0, a1 = ag.last_rx - ag.freshest, now - ag.freshest
                ag.integral += (a1 * a1 - a0 * a0) / 2
                ag.last_rx = now
                ag.freshest = max(ag.freshest, gen)
        if progress is not None and res.frames % 2000 == 0:
            progress(res.frames, total)
    for st in seqs.values():
        expected = st.last - st.first + 1
        res.seq_received += min(st.count, expected)
        res.seq_expected += expected
        res.senders += 1
        res.sender_prr_sum += min(st.count, expected) / expected
    for ag in ages.values():
        res.age_integral_us2 += ag.integral
        res.age_duration_us += ag.last_rx - ag.first_rx
    if summary is not None and part == 0:
        res.truth_in_range = sum(int(v) for v in summary.get("inRange", {}).values())
        res.truth_delivered = sum(int(v) for v in summary.get("deliveredInRange", {}).values())
    if progress is not None:
        progress(res.frames, total)
    return res
