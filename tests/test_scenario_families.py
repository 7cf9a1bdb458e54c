"""Scenario families (spec/traces.md "Scenario families"): each kind's
stressors and tags, and the replay's check of the receive side against the
spec."""

from __future__ import annotations

import json

import pytest

from v2vproto.traces import ScenarioConfig, TraceConfig, generate_trace
from v2vproto.traces.families import TAG_RULES
from v2vproto.traces.replay import replay_trace
from v2vproto.traces.scenario import FAMILY_EPISODES, SCENARIO_FAMILIES

from .conformance_helpers import v2v

#: family -> (aircraft, seconds, tags that must appear)
EXPECT = {
    "nav-integrity": (16, 6.0, {"nav-alert", "nav-spoofing", "nav-corrupt-unflagged"}),
    "degraded-observability": (12, 6.0, {"observability-low", "observability-dropping"}),
    "mixed-equipage": (12, 4.0, {"intruder-track"}),
    "intruder-burst": (12, 11.0, {"burst-admission"}),
    "pad-jitter": (10, 11.0, {"waveoff", "rejoin"}),
}


def _trace(tmp_path, family: str, **kw) -> str:
    n, duration, _ = EXPECT[family]
    path = tmp_path / f"{family}.mcap"
    cfg = TraceConfig(scenario=ScenarioConfig(n_aircraft=n, density=100.0, duration_s=duration, seed=7, beacon_hz=5.0, episodes=FAMILY_EPISODES[family], family=family), receivers=kw.get("receivers", n))
    generate_trace(cfg, path)
    return str(path)


@pytest.mark.rule("FAM-001", "FAM-002", "FAM-003", "FAM-004", "FAM-005", "FAM-006", "FAM-007", "FAM-008")
@pytest.mark.parametrize("family", sorted(EXPECT))
def test_each_family_tags_its_stressors_and_the_station_is_consistent(tmp_path, family: str) -> None:
    path = _trace(tmp_path, family)
    res = replay_trace(path).to_dict()
    checks = res["familyChecks"]
    assert EXPECT[family][2] <= set(checks), checks
    for tag, row in checks.items():
        assert row["frames"] > 0 and row["consistent"] == row["frames"], (tag, row)
        assert row["rule"] == TAG_RULES[tag][0]
    info = json.loads(v2v("trace", "info", path, "--json").stdout)
    assert info["metadata"]["scenario"]["family"] == family
    assert info["summary"]["family"]["tagged"]


@pytest.mark.rule("FAM-002", "DEG-004")
def test_the_family_check_fails_on_a_station_that_breaks_the_rule(tmp_path) -> None:
    """The check is not vacuous: a station that never degrades low confidence
    is inconsistent with observability-low."""
    path = _trace(tmp_path, "degraded-observability")
    res = replay_trace(path, station_overrides={"min_track_quality_pct": 0}).to_dict()
    row = res["familyChecks"]["observability-low"]
    assert row["consistent"] == 0 < row["frames"]


@pytest.mark.rule("FAM-001")
def test_every_family_is_a_generate_kind_with_help() -> None:
    help_text = v2v("trace", "generate", "--help").stdout
    for family in SCENARIO_FAMILIES:
        assert family in help_text.replace("\n", "").replace(" ", "") or family in help_text


@pytest.mark.rule("FAM-003", "DEG-002")
def test_cli_nav_integrity_replay_prints_the_tag_checks(tmp_path) -> None:
    out = tmp_path / "nav.mcap"
    r = v2v("trace", "generate", "-o", str(out), "--scenario", "nav-integrity", "--aircraft", "12", "--duration", "5")
    assert r.returncode == 0, r.stderr
    text = v2v("trace", "replay", str(out), "--workers", "1").stdout
    assert "family tag nav-alert" in text and "DEG-002" in text
