"""Fault families, labels and the reference station's verdicts over a trace
(spec/traces.md TRC-030..TRC-042, TRC-060..TRC-062)."""

from __future__ import annotations

from pathlib import Path

import pytest

from v2vproto.traces import FAMILIES, FaultConfig, LinkModel, ScenarioConfig, TraceConfig, generate_trace, iter_trace
from v2vproto.traces.faults import REPLAY_VARIANTS, SPOOF_VARIANTS, TAMPER_VARIANTS, parse_fault_spec
from v2vproto.traces.link import IMPAIRMENT_CLASSES
from v2vproto.traces.replay import ReplayResult, replay_trace


def _trace(path: Path, rates: dict[str, float], *, density: float = 50, seed: int = 3, duration: float = 12) -> Path:
    cfg = TraceConfig(
        scenario=ScenarioConfig(n_aircraft=24, density=density, duration_s=duration, seed=seed),
        link=LinkModel(impairment=IMPAIRMENT_CLASSES["N1"]),
        faults=FaultConfig(rates=rates, coordination_weight=20.0),
    )
    generate_trace(cfg, path)
    return path


@pytest.fixture(scope="module")
def mixed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rates = {fam: 0.02 for fam in FAMILIES if fam != "mixed"}
    return _trace(tmp_path_factory.mktemp("faults") / "all.mcap", rates)


@pytest.fixture(scope="module")
def replays(mixed: Path) -> tuple[ReplayResult, ReplayResult]:
    return replay_trace(mixed, authenticate=True), replay_trace(mixed, authenticate=False)


@pytest.mark.rule("TRC-030", "TRC-040", "TRC-042")
def test_every_family_and_variant_is_labelled(mixed: Path) -> None:
    keys = {item.label.key: item.label for item in iter_trace(mixed) if item.label is not None}
    expected = {"genuine", "duplicate", "reorder", "stale", "future"}
    expected |= {f"spoof/{v}" for v in SPOOF_VARIANTS} | {f"replay/{v}" for v in REPLAY_VARIANTS} | {f"tamper/{v}" for v in TAMPER_VARIANTS}
    assert expected <= set(keys), expected - set(keys)
    for key, label in keys.items():
        assert label.invalid == (key not in ("genuine", "reorder"))
        if label.invalid:
            assert label.outcomes == ("REJECT",)


@pytest.mark.rule("TRC-031", "TRC-042", "TRC-060")
def test_station_verdicts_match_labels_with_authentication(replays: tuple[ReplayResult, ReplayResult]) -> None:
    on, _ = replays
    assert on.frames > 1000
    assert on.bad_accepts == 0
    assert on.invalid > 100 and on.invalid_rejected == on.invalid
    for key, total in on.expected_total.items():
        assert on.expected_match[key] == total, (key, on.expected_match[key], total, [r for r in on.by_reason.items() if r[0][0] == key])
    # every reason the fault determines is the reason the station gives
    assert on.by_reason[("spoof/forged", "CRYPTO_VERIFICATION_FAILURE")] > 0
    assert on.by_reason[("spoof/no-ssp", "FUNCTION_NOT_PERMITTED_BY_SSP")] > 0
    assert on.by_reason[("replay/fresh", "REPLAYED_SPDU")] > 0
    assert on.by_reason[("stale", "GENERATION_TIME_TOO_FAR_IN_PAST")] > 0
    assert on.by_reason[("future", "GENERATION_TIME_TOO_FAR_IN_FUTURE")] > 0
    assert on.genuine_rejected <= on.genuine * 0.01


@pytest.mark.rule("TRC-041", "TRC-060")
def test_without_authentication_the_attacker_gets_through(replays: tuple[ReplayResult, ReplayResult]) -> None:
    _, off = replays
    assert off.bad_accepts > 0
    for key in ("spoof/forged", "spoof/unknown-signer", "spoof/wrong-id", "spoof/no-ssp", "replay/refreshed"):
        assert off.bad_accepts_by_label[key] > 0, key
    # what needs no signature to catch is still caught
    for key in ("replay/fresh", "replay/old", "stale", "future", "duplicate"):
        assert off.bad_accepts_by_label[key] == 0, key


@pytest.mark.rule("TRC-061", "TRC-062")
def test_link_figures_and_merge(replays: tuple[ReplayResult, ReplayResult]) -> None:
    on, _ = replays
    d = on.to_dict()["link"]
    assert 0.8 < d["prr"] <= 1.0 and 0.5 < d["prrSequence"] <= 1.0
    assert 50 < d["latencyMeanMs"] < 150  # N1 50 ms + queueing
    assert d["latencyP95Ms"] >= d["latencyP50Ms"]
    assert 0 <= d["deadlineMissRate"] < 0.05
    assert 50 < d["informationAgeMs"] < 1000
    merged = ReplayResult().merge(on).merge(on)
    assert merged.frames == 2 * on.frames and merged.bad_accepts == 0
    assert merged.latency_quantile_ms(0.95) == on.latency_quantile_ms(0.95)
    with pytest.raises(ValueError):
        ReplayResult(authenticate=False).merge(on)


@pytest.mark.rule("TRC-031")
@pytest.mark.parametrize("family", ["spoof", "replay", "mixed"])
def test_integrity_families_at_high_density(tmp_path: Path, family: str) -> None:
    path = _trace(tmp_path / f"{family}.mcap", {family: 0.1}, density=150, duration=6, seed=11)
    on = replay_trace(path)
    off = replay_trace(path, authenticate=False)
    assert on.invalid > 0 and on.bad_accepts == 0 and on.invalid_rejected == on.invalid
    assert off.bad_accepts > 0


def test_fault_spec_parsing() -> None:
    assert parse_fault_spec("spoof,replay=0.02", 0.1) == {"spoof": 0.1, "replay": 0.02}
    assert parse_fault_spec("none") == {}
    with pytest.raises(ValueError, match="unknown fault family"):
        parse_fault_spec("jamming")
    with pytest.raises(ValueError, match="not a number"):
        parse_fault_spec("spoof=lots")
    with pytest.raises(ValueError):
        FaultConfig(rates={"spoof": 0.7, "replay": 0.7})


@pytest.mark.rule("TRC-032")
def test_genuine_beacons_are_expected_accept_or_degrade_and_get_it(mixed: Path) -> None:
    from v2vproto.station import ReferenceStation, StationConfig
    from v2vproto.traces.mcap_io import read_metadata, unix_ns_to_time64
    from v2vproto.traces.replay import trust_store_for

    meta, _, _ = read_metadata(mixed)
    leaps = int(meta["timeBase"]["leapSeconds"])
    genuine = [item for item in iter_trace(mixed) if item.label is not None and item.label.kind == "genuine"]
    beacons = [item for item in genuine if item.label.message == "beacon"]
    assert beacons and all(item.label.outcomes == ("ACCEPT", "DEGRADE") for item in beacons)
    coordination = [item for item in genuine if item.label.message == "coordination"]
    assert coordination and all(set(item.label.outcomes) == {"ACCEPT", "DEGRADE", "REJECT"} for item in coordination)
    # The station, run over every frame as replay does, gives genuine beacons no REJECT.
    station = ReferenceStation(StationConfig(), trust_store_for(meta))
    rejected = 0
    for item in iter_trace(mixed):
        verdict = station.receive(item.frame, unix_ns_to_time64(item.rx_ns, leaps))
        if item.label is not None and item.label.kind == "genuine" and item.label.message == "beacon":
            rejected += verdict.outcome.value == "REJECT"
    assert rejected <= len(beacons) * 0.01


@pytest.mark.rule("TRC-005")
def test_replay_rebuilds_the_pki_from_the_trace_and_refuses_a_wrong_root(mixed: Path) -> None:
    import copy

    from v2vproto.traces.mcap_io import TraceError, read_metadata
    from v2vproto.traces.replay import trust_store_for

    meta, _, _ = read_metadata(mixed)
    store = trust_store_for(meta)
    assert [a.coer.hex() for a in store.anchors] == [meta["pki"]["root"]]
    # the root as anchor, the authorization CA and every aircraft's ticket cached
    assert len(store) == 2 + len(meta["pki"]["stationIds"])
    wrong = copy.deepcopy(meta)
    wrong["pki"]["seed"] = wrong["pki"]["seed"] + "-other"
    with pytest.raises(TraceError) as info:
        trust_store_for(wrong)
    assert info.value.rule == "TRC-005"
    incomplete = copy.deepcopy(meta)
    del incomplete["pki"]["stationIds"]
    with pytest.raises(TraceError):
        trust_store_for(incomplete)
