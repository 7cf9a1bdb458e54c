"""Scenario generation: determinism, kinematics, episodes, link statistics
(spec/traces.md TRC-010..TRC-023, TRC-050)."""

from __future__ import annotations

import hashlib
import io
import math
import random
import statistics
from collections import Counter

import pytest

from v2vproto.codec import decode_pdu
from v2vproto.security import parse_envelope
from v2vproto.traces import (
    IMPAIRMENT_CLASSES,
    FaultConfig,
    LinkModel,
    Scenario,
    ScenarioConfig,
    TraceConfig,
    generate_trace,
    iter_received,
)

SMALL = ScenarioConfig(n_aircraft=20, density=50, duration_s=12, seed=5)


def _bytes(config: TraceConfig) -> bytes:
    buf = io.BytesIO()
    generate_trace(config, buf)
    return buf.getvalue()


@pytest.mark.rule("TRC-050", "TRC-010")
def test_same_seed_gives_byte_identical_trace() -> None:
    cfg = TraceConfig(scenario=ScenarioConfig(n_aircraft=12, duration_s=6, seed=9), faults=FaultConfig(rates={"mixed": 0.1}))
    a, b = _bytes(cfg), _bytes(cfg)
    assert hashlib.sha256(a).digest() == hashlib.sha256(b).digest()
    other = TraceConfig(scenario=ScenarioConfig(n_aircraft=12, duration_s=6, seed=10), faults=cfg.faults)
    assert _bytes(other) != a


@pytest.mark.rule("TRC-010")
def test_area_matches_density() -> None:
    for density in (50, 100, 250):
        cfg = ScenarioConfig(n_aircraft=100, density=density, duration_s=1)
        scn = Scenario(cfg)
        half = cfg.side_m / 2
        assert cfg.n_aircraft / (cfg.side_m / 1000) ** 2 == pytest.approx(density)
        for ac in scn.aircraft.values():
            x, y, _ = ac.position(0.0)
            assert abs(x) <= half and abs(y) <= half


@pytest.mark.rule("TRC-011", "TRC-013")
def test_beacons_agree_with_motion_and_counters_increment() -> None:
    cfg = TraceConfig(scenario=SMALL, link=LinkModel(range_m=5000), receivers=1)
    per_sender: dict[int, list[tuple[int, dict]]] = {}
    for _rid, _rx, _tx, frame, label in iter_received(cfg):
        env = parse_envelope(frame)
        kind, msg = decode_pdu(env.payload)
        assert msg["generationTime"] == env.generation_time // 1000  # MSG-013
        if kind == "beacon":
            per_sender.setdefault(msg["stationId"], []).append((env.generation_time, msg))
    assert len(per_sender) == SMALL.n_aircraft - 1
    lat_m = 1e-7 * math.pi / 180 * 6_371_008.8
    for sid, beacons in per_sender.items():
        beacons.sort(key=lambda b: b[0])
        for (t0, a), (t1, b) in zip(beacons, beacons[1:]):
            dt = (t1 - t0) / 1e6
            # sequence numbers only ever increase (lost frames leave gaps)
            assert (b["sequenceNumber"] - a["sequenceNumber"]) % 65536 >= 1
            vel = a["kinematics"]["velocity"]
            speed = math.hypot(vel["east"], vel["north"]) / 100
            assert speed <= SMALL.speed_mps[1] + 0.01
            assert abs(vel["up"]) / 100 <= SMALL.climb_mps + 0.01
            # the reported velocity predicts the next position (within a leg change)
            dn = (b["kinematics"]["position"]["latitude"] - a["kinematics"]["position"]["latitude"]) * lat_m
            assert abs(dn - vel["north"] / 100 * dt) <= SMALL.speed_mps[1] * 2 * dt + 0.5
            assert 0 <= a["kinematics"]["heading"] <= 3599
        # the intent waypoint 5 s ahead is where the aircraft is 5 s later,
        # unless an episode re-planned it in between
        by_time = {t // 100_000: m for t, m in beacons}
        hits = total = 0
        for t, m in beacons:
            later = by_time.get((t + 5_000_000) // 100_000)
            if later is None:
                continue
            wp = m["intent"]["waypoints"][0]["position"]
            total += 1
            d = abs(wp["latitude"] - later["kinematics"]["position"]["latitude"]) * lat_m
            hits += d < 2.0
        if total:
            assert hits / total > 0.6, (sid, hits, total)


@pytest.mark.rule("TRC-012")
def test_episodes_run_whole_lifecycles() -> None:
    cfg = TraceConfig(scenario=ScenarioConfig(n_aircraft=20, density=50, duration_s=14, seed=2), link=LinkModel(range_m=5000), receivers=20)
    seen: set[tuple[int, int, int, str]] = set()
    for _rid, _rx, _tx, frame, label in iter_received(cfg):
        kind, msg = decode_pdu(parse_envelope(frame).payload)
        if kind == "coordination":
            seen.add((msg["initiator"], msg["transactionId"], msg["sender"], f"{msg['function']}:{msg['lifecycle']}:{msg.get('abortReason', msg.get('clearOutcome', ''))}"))
    steps = Counter(s[3] for s in seen)
    for needed in (
        "admission:propose:", "admission:commit:", "admission:clear:completed",
        "sequencing:propose:", "sequencing:commit:", "sequencing:abort:waveOff",
        "rejoin:propose:", "rejoin:commit:", "rejoin:clear:completed",
        "release:propose:", "release:commit:", "release:clear:completed",
        "yieldPass:propose:", "yieldPass:commit:", "yieldPass:clear:completed",
        "contingency:propose:", "contingency:commit:", "contingency:clear:completed",
        "hazardClear:propose:", "hazardClear:commit:", "hazardClear:clear:completed",
    ):  # fmt: skip
        assert steps[needed] >= 1, needed


@pytest.mark.rule("TRC-021", "TRC-022")
@pytest.mark.parametrize("name", list(IMPAIRMENT_CLASSES))
def test_latency_and_loss_of_each_impairment_class(name: str) -> None:
    imp = IMPAIRMENT_CLASSES[name]
    model = LinkModel(impairment=imp, queue_max_ms=0.0)
    rng = random.Random(1)
    lat = [model.sample_latency_ms(rng, 50) for _ in range(20_000)]
    assert statistics.fmean(lat) == pytest.approx(imp.mean_latency_ms, rel=0.03)
    assert statistics.pstdev(lat) == pytest.approx(imp.jitter_ms, rel=0.08)
    # loss at close range and no congestion is the class loss
    near = LinkModel(impairment=imp, congestion_half_density=1e9)
    assert near.reception_probability(10.0, 50) == pytest.approx(1 - imp.loss, abs=1e-4)


@pytest.mark.rule("TRC-020", "TRC-022", "TRC-023")
def test_range_and_congestion_terms() -> None:
    m = LinkModel(range_m=1000)
    assert m.range_probability(1000) == pytest.approx(0.5)
    assert m.range_probability(200) > 0.99
    assert m.range_probability(1600) == 0.0
    probs = [m.reception_probability(300, rho) for rho in (50, 100, 150, 250)]
    assert probs == sorted(probs, reverse=True) and probs[0] > probs[-1] + 0.3
    q = [m.mean_latency_ms(rho) for rho in (50, 150, 250)]
    assert q == sorted(q) and q[0] > m.impairment.mean_latency_ms
    assert LinkModel.from_dict(m.to_dict()) == m
    with pytest.raises(ValueError):
        LinkModel(range_m=10)


@pytest.mark.rule("TRC-020", "TRC-021")
def test_generated_latency_and_loss_match_the_model() -> None:
    imp = IMPAIRMENT_CLASSES["N2"]
    link = LinkModel(impairment=imp, range_m=5000, queue_max_ms=0.0, congestion_half_density=1e9)
    scn = ScenarioConfig(n_aircraft=20, density=50, duration_s=10, seed=4, episodes=())
    stats: dict = {}
    lat = [(rx - tx) / 1000 for _r, rx, tx, _f, _l in iter_received(TraceConfig(scenario=scn, link=link), stats=stats)]
    assert statistics.fmean(lat) == pytest.approx(imp.mean_latency_ms, rel=0.05)
    (rid,) = stats["inRange"]
    loss = 1 - stats["deliveredInRange"][rid] / stats["inRange"][rid]
    assert loss == pytest.approx(imp.loss, abs=0.01)
    # jitter reorders frames: transmit times are not monotonic in receive order
    tx_order = [tx for _r, _rx, tx, _f, _l in iter_received(TraceConfig(scenario=scn, link=link))]
    assert any(b < a for a, b in zip(tx_order, tx_order[1:]))
