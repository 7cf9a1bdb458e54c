"""Verify once per transmission [TRC-067]: a replay's receivers share one
signature result per transmitted frame through a bounded memo keyed by
exactly the verify's inputs, and every verdict stays what it was."""

from __future__ import annotations

import re
from typing import Any

import pytest

from conformance.cases.families import SCENARIOS
from tests.conftest import T0, tamper_signature
from v2vproto.perf.verify_memo import ENTRY_OVERHEAD, VerifyMemo
from v2vproto.reasons import Outcome, Reason
from v2vproto.station import ReferenceStation, StationConfig
from v2vproto.traces import FaultConfig, ScenarioConfig, TraceConfig, build_trace_pki, generate_trace, iter_received
from v2vproto.traces.replay import replay_trace, trust_store_for
from v2vproto.traces.scenario import Scenario

MS = 1000


def _receivers(cfg: TraceConfig) -> tuple[StationConfig, Any]:
    """The timing and trust store a replay of ``cfg`` uses [TRC-005], [TRC-060]."""
    from v2vproto.security import TrustStore

    pki, _rogue = build_trace_pki(cfg, Scenario(cfg.scenario).operators)
    store = TrustStore()
    store.add_anchor(pki.root.certificate)
    store.add_certificate(pki.aa.certificate)
    for cred in pki.aircraft.values():
        store.add_certificate(cred.certificate)
    timing = StationConfig(
        max_age_beacon_ms=cfg.faults.max_age_beacon_ms,
        max_age_coordination_ms=cfg.faults.max_age_coordination_ms,
        future_tolerance_ms=cfg.faults.future_tolerance_ms,
    )
    return timing, store


def _replay_frames(cfg: TraceConfig, memo: VerifyMemo | None) -> tuple[list[Any], dict[int, int]]:
    """Every verdict of every receiver of ``cfg`` in receive order, and each
    station's verify count."""
    timing, store = _receivers(cfg)
    stations: dict[int, ReferenceStation] = {}
    verdicts = []
    for rid, rx64, _tx, frame, _label in iter_received(cfg):
        st = stations.get(rid)
        if st is None:
            st = stations[rid] = ReferenceStation(timing, store, verify_memo=memo)
        verdicts.append((rid, st.receive(frame, rx64)))
    return verdicts, {rid: st.verify_count for rid, st in stations.items()}


@pytest.mark.rule("TRC-067", "RCV-006")
@pytest.mark.parametrize("index", range(len(SCENARIOS)), ids=[f"{f}-{d:g}" for f, d, _ in SCENARIOS])
def test_conformance_scenarios_identical_with_and_without_the_memo(index: int) -> None:
    # the conformance suite's scenario traces (same seeds, PKI seeds and fault
    # rates as its TRC-042 cases), with every aircraft receiving
    fault, density, n = SCENARIOS[index]
    cfg = TraceConfig(
        scenario=ScenarioConfig(n_aircraft=n, density=density, duration_s=1.5, seed=100 + index),
        faults=FaultConfig(rates={fault: 0.2}),
        pki_seed=f"v2vproto-conformance-scenario-{index}",
        receivers=n,
    )
    plain, plain_counts = _replay_frames(cfg, None)
    memo = VerifyMemo()
    shared, shared_counts = _replay_frames(cfg, memo)
    assert shared == plain  # every verdict, field for field, events included
    assert shared_counts == plain_counts  # each station counts the verify as its own
    assert memo.hits > 0 and memo.misses < sum(plain_counts.values())
    assert memo.hits + memo.misses == sum(plain_counts.values())


@pytest.mark.rule("TRC-067", "TRC-062")
def test_replay_of_a_multi_receiver_trace_is_identical_with_the_memo(tmp_path: Any) -> None:
    cfg = TraceConfig(
        scenario=ScenarioConfig(n_aircraft=8, density=150.0, duration_s=1.5, seed=11),
        faults=FaultConfig(rates={"mixed": 1.0}),
        receivers=8,
    )
    path = tmp_path / "m.mcap"
    generate_trace(cfg, path)
    off = replay_trace(path, verify_memo=False)
    on = replay_trace(path)  # the default: shared
    a, b = off.to_dict(), on.to_dict()
    assert off.verifies_computed == off.verifies == a["verifies"]
    computed = on.verifies_computed
    assert a == b
    assert off.invalid > 0 and on.invalid_rejected == on.invalid and on.bad_accepts == 0
    # every transmission heard by several receivers is verified once
    assert 0 < computed < on.verifies
    # partitions merge into the same figures, with or without sharing
    parts = [replay_trace(path, partition=(k, 3)) for k in range(3)]
    merged = parts[0]
    for p in parts[1:]:
        merged.merge(p)
    assert merged.to_dict() == a
    # each partition shares within itself: more computed than one memo, fewer than none
    assert computed <= merged.verifies_computed < merged.verifies


@pytest.mark.rule("TRC-067", "SEC-010", "TRU-005")
def test_a_frame_differing_in_one_bit_is_verified_on_its_own(frames: Any, trust_store: Any) -> None:
    memo = VerifyMemo()
    a = ReferenceStation(StationConfig(), trust_store, verify_memo=memo)
    b = ReferenceStation(StationConfig(), trust_store, verify_memo=memo)
    good = frames.beacon(1001, at=T0)
    assert a.receive(good, T0 + 5 * MS).outcome is not Outcome.REJECT
    assert (memo.hits, memo.misses) == (0, 1)
    # the same tbsData with one signature bit flipped: another key, verified, rejected
    bad = tamper_signature(good)
    v = b.receive(bad, T0 + 6 * MS)
    assert (v.outcome, v.reason, v.rule) == (Outcome.REJECT, Reason.CRYPTO_VERIFICATION_FAILURE, "TRU-005")
    assert (memo.hits, memo.misses) == (0, 2)
    # the good copy at a third station shares the first result
    c = ReferenceStation(StationConfig(), trust_store, verify_memo=memo)
    assert c.receive(good, T0 + 7 * MS).outcome is not Outcome.REJECT
    assert (memo.hits, memo.misses) == (1, 2)
    assert (a.verify_count, b.verify_count, c.verify_count) == (1, 1, 1)
    # and the tampered one at a fourth shares the failure
    d = ReferenceStation(StationConfig(), trust_store, verify_memo=memo)
    assert d.receive(bad, T0 + 8 * MS).reason is Reason.CRYPTO_VERIFICATION_FAILURE
    assert (memo.hits, memo.misses) == (2, 2)


@pytest.mark.rule("TRC-067", "SEC-010")
def test_the_key_is_the_certificate_the_signed_octets_and_the_signature(frames: Any, trust_store: Any) -> None:
    from v2vproto.security.envelope import parse_envelope

    memo = VerifyMemo()
    sf = parse_envelope(frames.beacon(1001, at=T0))
    right = trust_store.lookup(sf.signer_digest)
    other = frames.credential(1002).certificate
    assert memo.verify(sf, right) is True
    # the same frame checked against another certificate (another public key
    # and signer octets) is not the same input: computed again, and fails
    assert memo.verify(sf, other) is False
    assert (memo.hits, memo.misses, len(memo)) == (0, 2, 2)
    assert memo.verify(sf, right) is True and memo.hits == 1


@pytest.mark.rule("TRC-067")
def test_the_memo_is_bounded_in_entries_and_octets(frames: Any, trust_store: Any) -> None:
    from v2vproto.security.envelope import parse_envelope

    signed = [parse_envelope(frames.beacon(1001, at=T0 + i * 100 * MS)) for i in range(10)]
    cert = trust_store.lookup(signed[0].signer_digest)
    by_entries = VerifyMemo(max_entries=4)
    for sf in signed:
        assert by_entries.verify(sf, cert)
        assert len(by_entries) <= 4
    assert by_entries.evictions == 6 and by_entries.misses == 10
    # the oldest went first: the newest is still shared, the first is not
    assert by_entries.verify(signed[-1], cert) and by_entries.hits == 1
    assert by_entries.verify(signed[0], cert) and by_entries.misses == 11
    one = len(cert.coer) + len(signed[0].tbs_octets) + 64 + ENTRY_OVERHEAD
    by_bytes = VerifyMemo(max_bytes=3 * one)
    for sf in signed:
        by_bytes.verify(sf, cert)
        assert by_bytes.bytes <= 3 * one
    assert len(by_bytes) == 3
    # a horizon: entries generated more than it before the newest frame go
    timed = VerifyMemo(horizon_us=250 * MS)
    for sf in signed:  # 100 ms apart
        assert timed.verify(sf, cert)
        assert len(timed) <= 4
    assert len(timed) == 3 and timed.verify(signed[-1], cert) and timed.hits == 1
    tiny = VerifyMemo(max_bytes=16)  # no entry fits: verified, not kept
    assert tiny.verify(signed[0], cert) and len(tiny) == 0 and tiny.bytes == 0
    with pytest.raises(ValueError):
        VerifyMemo(max_entries=0)


@pytest.mark.rule("TRC-067")
def test_the_oracle_does_not_share(trust_store: Any, frames: Any) -> None:
    from conformance.iut import ReferenceIut

    assert ReferenceStation(StationConfig(), trust_store).verify_memo is None
    oracle = ReferenceIut().make_station(StationConfig(), trust_store, frames.credential(1001))
    assert oracle.verify_memo is None


@pytest.mark.rule("TRC-067")
def test_trace_replay_cli_gives_the_same_figures_with_and_without_sharing(tmp_path: Any, capsys: Any) -> None:
    import json

    from v2vproto.cli import main

    path = tmp_path / "m.mcap"
    generate_trace(
        TraceConfig(scenario=ScenarioConfig(n_aircraft=6, density=150.0, duration_s=1.0, seed=4), faults=FaultConfig(rates={"mixed": 0.5}), receivers=6),
        path,
    )
    docs = []
    for extra in ([], ["--no-verify-memo"]):
        assert main(["trace", "replay", str(path), "--workers", "1", "--json", *extra]) == 0
        docs.append(json.loads(capsys.readouterr().out))
    shared, plain = docs
    assert shared == plain and plain["verifies"] > 0
    counts = []
    for extra in ([], ["--no-verify-memo"]):
        assert main(["trace", "replay", str(path), "--workers", "1", *extra]) == 0
        line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("signature verifies"))
        counted, computed = map(int, re.findall(r"(\d+) (?:counted|computed)", line))
        counts.append((counted, computed))
    (c1, k1), (c2, k2) = counts
    assert c1 == c2 == plain["verifies"] and k2 == c2 and 0 < k1 < c1
