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

from ..linkstats import DEFAULT_DEADLINE_MS, LinkStats, LinkTotals
from ..perf.verify_memo import VerifyMemo
from ..reasons import Outcome, Reason
from ..security import TrustStore
from ..security.pki import build_pki
from ..security.time import EPOCH_UNIX
from .context import ContextObserver, ContextStats
from .families import TAG_RULES, tag_consistent
from .labels import Label
from ..frameio.mcap import TraceError, read_metadata, scan_trace
from ..frameio.metadata import ground_truth, station_config_for

__all__ = ["ReplayResult", "replay_trace", "trust_store_for"]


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
    #: what the reader skipped (chunks that failed their checks) [DEC-041]
    warnings: list[str] = field(default_factory=list)
    #: latency of genuine frames, PRR from sequence gaps and information age of
    #: accepted beacons: the arithmetic ``v2v decode --summary`` shares
    link: LinkTotals = field(default_factory=LinkTotals)
    truth_in_range: int = 0
    truth_delivered: int = 0
    traces: int = 0
    #: signature verifies the stations counted (each its own), and of them
    #: the ones computed (the rest were shared through the replay's verify
    #: memo: verify once per transmission).  ``verifies_computed`` is a cost,
    #: not a result: it depends on how receivers were partitioned, so
    #: :meth:`to_dict` (which equals a serial replay's) leaves it out
    verifies: int = 0
    verifies_computed: int = 0
    #: context-update awareness (traces of the context-update family) [CTX-009]
    context: ContextStats | None = None
    #: scenario-family tags: (tag, "consistent" | "inconsistent") -> frames [FAM-002]
    family_checks: Counter[tuple[str, str]] = field(default_factory=Counter)

    def __post_init__(self) -> None:
        self.link.deadline_ms = self.deadline_ms

    # -- merging -------------------------------------------------------------------

    def merge(self, other: ReplayResult) -> ReplayResult:
        """Add ``other`` into this result (returns self)."""
        if other.authenticate != self.authenticate or other.deadline_ms != self.deadline_ms:
            raise ValueError("cannot merge replays with different authentication or deadline")
        for name in (
            "frames", "invalid", "invalid_rejected", "bad_accepts", "genuine", "genuine_rejected",
            "truth_in_range", "truth_delivered", "traces", "verifies", "verifies_computed",
        ):  # fmt: skip
            setattr(self, name, getattr(self, name) + getattr(other, name))
        for name in ("by_outcome", "by_reason", "expected_match", "expected_total", "bad_accepts_by_label", "family_checks"):
            getattr(self, name).update(getattr(other, name))
        self.link.merge(other.link)
        self.warnings.extend(other.warnings)
        if other.context is not None:
            self.context = other.context if self.context is None else self.context.merge(other.context)
        return self

    # -- figures -----------------------------------------------------------------------

    def latency_quantile_ms(self, q: float) -> float | None:
        return self.link.latency_quantile_ms(q)

    @property
    def mean_latency_ms(self) -> float | None:
        return self.link.mean_latency_ms

    @property
    def prr(self) -> float | None:
        """Ground-truth PRR within the range (None if the traces do not record it)."""
        return self.truth_delivered / self.truth_in_range if self.truth_in_range else None

    @property
    def prr_sequence(self) -> float | None:
        """PRR from sequence gaps of accepted beacons (what a receiver can measure)."""
        return self.link.prr_sequence

    @property
    def deadline_miss_rate(self) -> float | None:
        return self.link.deadline_miss_rate

    @property
    def information_age_ms(self) -> float | None:
        return self.link.information_age_ms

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

    def family_table(self) -> dict[str, dict[str, Any]]:
        """Per scenario-family tag: the rule, what it requires, frames and how
        many verdicts were consistent with it [FAM-002]."""
        out: dict[str, dict[str, Any]] = {}
        for (tag, result), n in sorted(self.family_checks.items()):
            rule, text, _ = TAG_RULES[tag]
            row = out.setdefault(tag, {"rule": rule, "requires": text, "frames": 0, "consistent": 0})
            row["frames"] += n
            if result == "consistent":
                row["consistent"] += n
        return out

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
            "link": {"prr": r(self.prr), **self.link.figures()},
            "verifies": self.verifies,
            **({"warnings": list(self.warnings)} if self.warnings else {}),
            **({"context": self.context.figures()} if self.context is not None else {}),
            **({"familyChecks": self.family_table()} if self.family_checks else {}),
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


_DISTINCT_LABELS = 50_000


def _add_counts(
    res: ReplayResult, counts: dict[tuple[int, int, Reason], int], labels: dict[int, Label | None], outcomes: dict[int, Outcome]
) -> None:
    """Add the replay loop's (label id, outcome id, reason) counts into ``res``."""
    reject = Outcome.REJECT
    for (lid, oid, reason), n in counts.items():
        label, outcome = labels[lid], outcomes[oid]
        key = label.key if label is not None else "unlabelled"
        res.by_outcome[(key, outcome.value)] += n
        res.by_reason[(key, reason.name)] += n
        if label is None:
            continue
        res.expected_total[key] += n
        if _expected(label, outcome.value, reason.name):
            res.expected_match[key] += n
        if label.invalid:
            res.invalid += n
            if outcome is reject:
                res.invalid_rejected += n
            else:
                res.bad_accepts += n
                res.bad_accepts_by_label[key] += n
        elif label.kind == "genuine":
            res.genuine += n
            if outcome is reject:
                res.genuine_rejected += n


def replay_trace(
    path: str | os.PathLike[str],
    *,
    authenticate: bool = True,
    deadline_ms: int = DEFAULT_DEADLINE_MS,
    progress: Callable[[int, int], None] | None = None,
    partition: tuple[int, int] = (0, 1),
    station_overrides: dict[str, Any] | None = None,
    verify_memo: VerifyMemo | bool = True,
) -> ReplayResult:
    """Run the reference station over the trace at ``path`` (see the module
    docstring).  ``progress(frames_done, frames_total)`` is called now and then;
    ``station_overrides`` sets further :class:`StationConfig` values (the timing
    the labels assume always comes from the trace).

    ``partition=(k, n)`` replays only the receivers ``sorted(receivers)[k::n]``
    (receivers are independent stations), so n workers can share one trace;
    the trace-level counts (``traces``, ground-truth PRR) go to partition 0,
    and merging the n results gives the whole replay
    (:func:`v2vproto.perf.parallel.replay_parallel`).

    ``verify_memo``: the stations of this replay share signature results
    (:class:`~v2vproto.perf.verify_memo.VerifyMemo`; verify once per
    transmission, identical verdicts); True (the default) makes one with the
    default bounds, False verifies at every station, or pass a memo."""
    from ..station import ReferenceStation

    meta, summary, stats = read_metadata(path)
    receivers = [int(r) for r in meta.get("receivers", [])]
    try:
        config = station_config_for(meta, deadline_ms, authenticate=authenticate, overrides=station_overrides)
    except (TypeError, ValueError) as exc:
        raise TraceError(f"trace timing parameters are invalid ({exc})", rule="TRC-002") from None
    store = trust_store_for(meta) if authenticate else None
    part, parts = partition
    if not (parts >= 1 and 0 <= part < parts):
        raise ValueError(f"bad partition {partition!r}")
    mine = set(sorted(receivers)[part::parts])
    memo: VerifyMemo | None = None
    if authenticate and verify_memo is not False:
        # no frame older than the maximum age (plus the future tolerance)
        # reaches the verify [RLV-001], [RLV-002]: the memo need hold no more
        us = config.us
        horizon = max(us.max_age_beacon, us.max_age_coordination) + us.future_tolerance
        memo = VerifyMemo(horizon_us=horizon) if verify_memo is True else verify_memo
    misses0 = memo.misses if memo is not None else 0
    stations = {rid: ReferenceStation(config, store, verify_memo=memo) for rid in receivers if rid in mine}
    others = set(receivers) - mine
    leaps = int(meta["timeBase"]["leapSeconds"])
    total = sum(n for topic, n in stats.get("perChannel", {}).items() if topic.endswith("/frames"))
    res = ReplayResult(authenticate=authenticate, deadline_ms=deadline_ms, traces=1 if part == 0 else 0)
    link = LinkStats(deadline_ms)
    latency, beacon = link.latency, link.beacon
    reject = Outcome.REJECT
    # per frame, one count keyed by (label, outcome, reason), with the label and
    # outcome by id(): the reader hands out one Label object per distinct label
    # (without its distance), and hashing a dataclass or an Enum runs Python
    # code; the counts go into the result's tables at the end (or when many
    # distinct labels have been seen, so memory stays bounded)
    counts: dict[tuple[int, int, Reason], int] = {}
    labels: dict[int, Label | None] = {}
    genuine: dict[int, bool] = {}
    outcomes = {id(o): o for o in Outcome}
    epoch_ns, offset_us = EPOCH_UNIX * 1_000_000_000, leaps * 1_000_000  # now, as in unix_ns_to_time64 [TRC-003]
    frames = 0
    tags: dict[int, str | None] = {}  # label id -> its family tag (scenario families)
    ctx = ContextObserver(summary["context"], mine) if summary is not None and "context" in summary else None
    for rid, _seq, rx_ns, tx_ns, frame, label, _dist in scan_trace(path, skip=others, warn=res.warnings.append):
        station = stations.get(rid)
        if station is None:
            raise TraceError(f"frames for receiver {rid}, which the metadata does not list", rule="TRC-002")
        now = (rx_ns - epoch_ns) // 1000 + offset_us
        verdict = station.receive(frame, now)
        frames += 1
        outcome = verdict.outcome
        lid = id(label)
        is_genuine = genuine.get(lid)
        if is_genuine is None:
            if len(labels) >= _DISTINCT_LABELS:
                _add_counts(res, counts, labels, outcomes)
                counts.clear()
                labels.clear()
                genuine.clear()
                tags.clear()
            labels[lid] = label  # keeps the object, hence its id, alive
            genuine[lid] = is_genuine = label is not None and not label.invalid and label.kind == "genuine"
            tags[lid] = label.variant if is_genuine and label.variant in TAG_RULES else None  # type: ignore[union-attr]
        key = (lid, id(outcome), verdict.reason)
        counts[key] = counts.get(key, 0) + 1
        if is_genuine:
            latency(rx_ns, tx_ns)
        if outcome is not reject and verdict.kind == "beacon" and verdict.sender is not None:
            beacon((rid, verdict.sender), verdict.sequence or 0, verdict.generation_time, now)
        if ctx is not None and verdict.events:
            ctx.observe(rid, verdict.events, now)
        tag = tags[lid]
        if tag is not None:
            res.family_checks[(tag, "consistent" if tag_consistent(tag, verdict) else "inconsistent")] += 1
        if progress is not None and frames % 2000 == 0:
            progress(frames, total)
    res.frames = frames
    res.verifies = sum(st.verify_count for st in stations.values())
    res.verifies_computed = res.verifies if memo is None else memo.misses - misses0
    if ctx is not None:
        res.context = ctx.stats(with_truth=part == 0)
    _add_counts(res, counts, labels, outcomes)
    res.link = link.totals()
    truth = ground_truth(summary) if part == 0 else None
    if truth is not None:
        res.truth_in_range, res.truth_delivered = truth.in_range, truth.delivered_in_range
    if progress is not None:
        progress(res.frames, total)
    return res
