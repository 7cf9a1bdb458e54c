"""The deterministic trace pipeline [TRC-050]..[TRC-053]::

    scenario -> transmitted frames -> link model (per receiver) -> faults
             -> reorder buffer (receive-time order) -> received frames with labels -> MCAP

Transmissions are produced in transmit-time order: every beacon period each
aircraft beacons at its own phase, and scripted coordination messages come
at their times.  A frame is encoded and signed only if some receiver hears
it (or a fault needs it), once.  Each reception is pushed into a heap keyed
by receive time; a frame leaves the heap as soon as no later transmission can
arrive before it (latency is never negative), so the heap holds at most the
frames of the longest latency-plus-fault delay -- its size does not grow
with the trace [TRC-051].

Randomness: separate ``random.Random`` streams for the scenario, each
receiver's link and each receiver's faults, all seeded from the scenario
seed, so the same configuration gives a byte-identical trace [TRC-050] and
turning a fault on does not change which genuine frames the link delivers.
"""

from __future__ import annotations

import heapq
import math
import os
import random
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from typing import IO, Any

from ..security.pki import BuiltPki, build_pki
from ..security.time import leap_seconds_before, time64_to_unix, unix_to_time32
from ..station.scheduler import message_priority
from .congestion import ChannelLoad, OfferedLoad
from .faults import Delivery, FaultConfig, FaultInjector
from .frames import Sender, beacon_message, coordination_message, sign_frame
from .labels import Label
from .link import LinkModel
from .mcap_io import TRACE_FORMAT, TraceWriter
from .scenario import Scenario, ScenarioConfig

__all__ = ["GenerateResult", "TraceConfig", "build_trace_pki", "generate_trace", "iter_received", "trace_metadata"]

#: the insider's station ID offset from the first aircraft (a PKI member that does not fly)
INSIDER_OFFSET = 9000


@dataclass(frozen=True)
class TraceConfig:
    """Everything a trace is a function of."""

    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    link: LinkModel = field(default_factory=LinkModel)
    faults: FaultConfig = field(default_factory=FaultConfig)
    #: how many aircraft receive: the one nearest the centre first
    receivers: int = 1
    pki_seed: str = "v2vproto-trace"
    #: the channel load follows from what the aircraft send [CNG-060]..[CNG-062]; None: off
    congestion: OfferedLoad | None = None

    def __post_init__(self) -> None:
        if not 1 <= self.receivers <= self.scenario.n_aircraft:
            raise ValueError("receivers must be within 1..n_aircraft")

    @property
    def insider_id(self) -> int:
        return self.scenario.first_station_id + INSIDER_OFFSET


@dataclass
class GenerateResult:
    """What :func:`generate_trace` wrote."""

    frames: int
    transmitted: int
    by_label: dict[str, int]
    receivers: list[int]
    summary: dict[str, Any]


def _pki_start(start_time64: int) -> int:
    """Time32 of 1 January (UTC) of the scenario's year: certificates are valid then."""
    year = datetime.fromtimestamp(time64_to_unix(start_time64), tz=timezone.utc).year
    return unix_to_time32(datetime(year, 1, 1, tzinfo=timezone.utc).timestamp())


def build_trace_pki(config: TraceConfig, operators: list[int]) -> tuple[BuiltPki, BuiltPki]:
    """(the scenario's PKI, the attacker's rogue PKI), both from the seed [TRC-005]."""
    start = _pki_start(config.scenario.start_time64)
    ids = [*config.scenario.station_ids, config.insider_id]
    pki = build_pki(station_ids=ids, operators=operators, seed=config.pki_seed, start=start)
    rogue = build_pki(station_ids=[config.insider_id + 1], seed=config.pki_seed + "/rogue", start=start)
    return pki, rogue


def trace_metadata(config: TraceConfig, scn: Scenario, receivers: list[int], pki: BuiltPki) -> dict[str, Any]:
    """The ``v2v.trace`` metadata record [TRC-002]."""
    start = config.scenario.start_time64
    leaps = leap_seconds_before(time64_to_unix(start))
    meta: dict[str, Any] = {
        "format": TRACE_FORMAT,
        "scenario": config.scenario.to_dict(),
        "link": config.link.to_dict(),
        "faults": config.faults.to_dict(),
        "receivers": receivers,
        "pki": {
            "seed": config.pki_seed,
            "start": _pki_start(start),
            "stationIds": [*config.scenario.station_ids, config.insider_id],
            "operators": scn.operators,
            "insider": config.insider_id,
            "root": pki.root.certificate.coer.hex(),
        },
        "timeBase": {"startTime64": start, "leapSeconds": leaps, "unit": "ns since the Unix epoch (MCAP log/publish time)"},
    }
    if config.congestion is not None:  # recorded only when on: other traces are unchanged
        meta["congestion"] = config.congestion.to_dict()
    return meta


_Emit = tuple[int, int, int, int, bytes, Label]  # receiver, rx64, tx64, -, frame, label


def iter_received(
    config: TraceConfig, *, on_start: Callable[[dict[str, Any]], None] | None = None, stats: dict[str, Any] | None = None
) -> Iterator[tuple[int, int, int, bytes, Label]]:
    """The received frames ``(receiver, rx_time64, tx_time64, frame, label)`` in
    receive-time order (per receiver and overall).  ``on_start`` gets the trace
    metadata before the first frame; ``stats`` (a dict) is filled with the
    ground-truth counts as the generation goes."""
    cfg = config.scenario
    scn = Scenario(cfg)
    pki, rogue_pki = build_trace_pki(config, scn.operators)
    link = config.link
    if config.receivers == 1:
        receivers = scn.ego
    else:
        receivers = scn.nearest(0.0, 0.0, 0.0, k=config.receivers)
    senders = {sid: Sender(sid, pki.aircraft[sid]) for sid in cfg.station_ids}
    digests = {sid: cred.hashed_id8 for sid, cred in pki.aircraft.items()}
    injector = FaultInjector(
        config.faults,
        digests=digests,
        insider=(config.insider_id, pki.aircraft[config.insider_id]),
        rogue=next(iter(rogue_pki.aircraft.values())),
        seed=cfg.seed,
    )
    meta = trace_metadata(config, scn, receivers, pki)
    if on_start is not None:
        on_start(meta)
    link_rng = {rid: random.Random(f"v2v-link/{cfg.seed}/{rid}") for rid in receivers}
    density = cfg.density
    in_range: Counter[int] = Counter()
    delivered: Counter[int] = Counter()
    by_label: Counter[str] = Counter()
    transmitted = 0
    heap: list[tuple[int, int, int, int, bytes, Label]] = []
    counter = 0
    period = 1.0 / cfg.beacon_hz
    n_steps = int(math.floor(cfg.duration_s / period + 1e-9))
    neighbor_counts: dict[int, int] = {}
    max_range = link.max_range_m
    ac_items = sorted(scn.aircraft.items())
    load = None if config.congestion is None else ChannelLoad(config.congestion, density, cfg.n_aircraft, cfg.start_time64)
    by_message: dict[str, Counter[str]] = {"inRange": Counter(), "deliveredInRange": Counter(), "transmitted": Counter()}

    def build(t: float, sid: int, is_coord: int, script: Any, seq: int, tx64: int, signer: str) -> tuple[bytes, Any, str | None]:
        """Encode and sign one transmission: (frame, message, family tag)."""
        gen_ms = tx64 // 1000
        if is_coord:
            message = coordination_message(scn, script, seq, gen_ms)
        else:
            message = beacon_message(scn, scn.aircraft[sid], t, seq, gen_ms, neighbor_counts.get(sid, 0))
        fam = scn.family_engine  # scenario families: stressors and their tags [FAM-002]
        if fam is not None:
            tag = fam.tag_message(scn.aircraft[sid], t, script if is_coord else None, message)
        else:  # a scripted tag, e.g. a relayed hazard's
            tag = script.get("_tag") if is_coord else None
        frame = sign_frame(message, senders[sid].credential, tx64, signer)
        if is_coord and scn.context is not None:
            scn.context.signed(script, frame)  # relays embed the origin's octets [HAZ-003]
        return frame, message, tag

    def update_neighbors(t: float) -> None:
        pos = {sid: ac.position(t) for sid, ac in ac_items}
        items = list(pos.items())
        for sid, p in items:
            neighbor_counts[sid] = sum(
                1 for oid, q in items if oid != sid and math.hypot(p[0] - q[0], p[1] - q[1]) <= link.range_m
            )

    for step in range(n_steps):
        t_step = step * period
        if step % max(1, int(round(cfg.beacon_hz))) == 0:
            update_neighbors(t_step)
        events: list[tuple[float, int, int, Any]] = []
        for ev in scn.coordination_until(t_step + period):
            events.append((max(ev.t, t_step), 1, ev.sender, ev.message))
        for sid, ac in ac_items:
            events.append((t_step + ac.phase_s, 0, sid, None))
        events.sort(key=lambda e: (e[0], e[1], e[2]))
        for t, is_coord, sid, script in events:
            if t >= cfg.duration_s:
                continue
            tx64 = scn.time64(t)
            # flush what can no longer be overtaken
            while heap and heap[0][0] <= tx64:
                rx64, _, rid, tx_of, frame, label = heapq.heappop(heap)
                by_label[label.key] += 1
                yield rid, rx64, tx_of, frame, label
            sender = senders[sid]
            kind = "coordination" if is_coord else "beacon"
            if load is not None and not is_coord and not load.beacon_due(sid, tx64, scn.aircraft[sid].state(t)[2]):
                continue  # CNG-062: the adapted interval has not passed
            seq = sender.next_seq(kind)
            signer = sender.policy.choose(tx64 // 1000)
            transmitted += 1
            rho, qf, frame, tag = density, 1.0, None, None
            if load is not None:  # CNG-060, CNG-061: every frame counts, heard or not
                frame, message, tag = build(t, sid, is_coord, script, seq, tx64, signer)
                prio = message_priority(*message)
                load.sent(tx64, len(frame), prio)
                rho, qf = load.effective_density(tx64), load.queue_factor(tx64, prio)
                by_message["transmitted"][kind] += 1
            sp = scn.aircraft[sid].position(t)
            hits: list[tuple[int, float, float]] = []
            for rid in receivers:
                if rid == sid:
                    continue
                rp = scn.aircraft[rid].position(t)
                dist = math.sqrt((sp[0] - rp[0]) ** 2 + (sp[1] - rp[1]) ** 2 + (sp[2] - rp[2]) ** 2)
                if dist <= link.range_m:
                    in_range[rid] += 1
                    by_message["inRange"][kind] += 1
                if dist > max_range:
                    continue
                rng = link_rng[rid]
                if rng.random() < link.reception_probability(dist, rho):
                    hits.append((rid, dist, link.sample_latency_ms(rng, rho, qf)))
            ctx = scn.context
            if is_coord and ctx is not None:  # context updates: who hears a hazard [CTX-004]
                # the trace's receivers learn only from what reaches them intact, below [HAZ-013]
                hits = ctx.transmitted(t, sid, script, hits, link, receivers, learn_hits=False)
            if not hits and not (is_coord and ctx is not None and ctx.keeps(script)):
                continue
            if frame is None:
                frame, message, tag = build(t, sid, is_coord, script, seq, tx64, signer)
            for rid, dist, lat_ms in hits:
                if dist <= link.range_m:
                    delivered[rid] += 1
                    by_message["deliveredInRange"][kind] += 1
                d = Delivery(rid, tx64 + round(lat_ms * 1000), tx64, frame, kind, message, sid, dist)
                for rx64, out_frame, label in injector.apply(d):
                    if is_coord and ctx is not None and out_frame == frame and label.kind in ("genuine", "reorder"):
                        # a frame the receiver verifies: its hazard is learnt when it arrives
                        ctx.received(t + (lat_ms / 1000.0 if rx64 == d.rx_time64 else (rx64 - tx64) / 1e6), rid, script)
                    if tag is not None and label.kind == "genuine":
                        label = replace(label, variant=tag)
                    counter += 1
                    tx_of = label.tx_time64 if label.kind not in ("spoof", "replay", "future") else rx64
                    heapq.heappush(heap, (rx64, counter, rid, tx_of if tx_of is not None else rx64, out_frame, label))
    while heap:
        rx64, _, rid, tx_of, frame, label = heapq.heappop(heap)
        by_label[label.key] += 1
        yield rid, rx64, tx_of, frame, label
    if stats is not None:
        stats.update(
            {
                "transmitted": transmitted,
                "inRange": {str(r): in_range[r] for r in receivers},
                "deliveredInRange": {str(r): delivered[r] for r in receivers},
                "frames": dict(sorted(by_label.items())),
            }
        )
        if load is not None:  # per message class, only when the offered load is on [CNG-060]
            stats["byMessage"] = {k: dict(sorted(v.items())) for k, v in by_message.items()}
            stats["cbrMean"] = load.mean_cbr
        if scn.context is not None:  # the context-update ground truth [CTX-008]
            stats["context"] = scn.context.truth()
        if scn.family_engine is not None:  # a family's ground truth [FAM-008]
            stats["family"] = scn.family_engine.truth()


def generate_trace(
    config: TraceConfig,
    output: str | os.PathLike[str] | IO[bytes],
    *,
    progress: Callable[[float], None] | None = None,
    chunk_size: int = 1 << 20,
) -> GenerateResult:
    """Generate a trace into ``output`` (a path or a binary stream).
    ``progress`` is called with the scenario time reached (seconds);
    ``chunk_size`` is the MCAP chunk size (the writer's buffer)."""
    holder: dict[str, Any] = {}
    stats: dict[str, Any] = {}
    writer: TraceWriter | None = None

    def start(meta: dict[str, Any]) -> None:
        nonlocal writer
        holder["meta"] = meta
        writer = TraceWriter(output, meta, list(meta["receivers"]), chunk_size=chunk_size)

    n = 0
    start64 = config.scenario.start_time64
    last_report = 0
    try:
        for rid, rx64, tx64, frame, label in iter_received(config, on_start=start, stats=stats):
            assert writer is not None
            writer.write(rid, rx64, tx64, frame, label)
            n += 1
            if progress is not None and n - last_report >= 2000:
                last_report = n
                progress((rx64 - start64) / 1e6)
        assert writer is not None
        writer.close(summary=stats)
    except BaseException:
        if writer is not None:
            writer.__exit__(RuntimeError, None, None)
        raise
    if progress is not None:
        progress(config.scenario.duration_s)
    return GenerateResult(n, stats["transmitted"], stats["frames"], list(holder["meta"]["receivers"]), stats)
