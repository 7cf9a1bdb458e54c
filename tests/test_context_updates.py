"""Context updates C0..C3 (spec/traces.md "Context updates"): the
strategic model, the V2V relays, the ground truth and the replay's figures,
through ``v2v trace generate`` / ``replay`` and the package API."""

from __future__ import annotations

import hashlib
import io
import json
import math

import pytest

from v2vproto.traces import FaultConfig, LinkModel, ScenarioConfig, TraceConfig, generate_trace
from v2vproto.traces.context import CONTEXT_CLASSES, ContextStats, context_stats_from_truth, simulate_context

from .conformance_helpers import v2v


def _truth(cls: str, *, relay: bool = True, seed: int = 4, n: int = 40, density: float = 150.0, duration: float = 50.0) -> dict:
    cfg = ScenarioConfig(n_aircraft=n, density=density, duration_s=duration, seed=seed, episodes=(), family="context-update", context_class=cls, context_relay=relay)
    return simulate_context(cfg, LinkModel())


@pytest.mark.rule("CTX-002", "CTX-003")
@pytest.mark.parametrize("cls", sorted(CONTEXT_CLASSES))
def test_the_strategic_path_follows_the_class(cls: str) -> None:
    c = CONTEXT_CLASSES[cls]
    truth = _truth(cls)
    assert [u["kind"] for u in truth["updates"]] == ["appear", "change", "clear"]
    rows = [r for u in truth["updates"] for r in u["affected"]]
    assert rows
    for row in rows:
        if row["strategicS"] is not None:
            assert row["strategic"] == "full"
            assert 0.8 * c.propagation_delay_s - 1e-6 <= row["strategicS"] <= 1.2 * c.propagation_delay_s + 1e-6
        if row["strategic"] == "never":
            assert row["partialS"] is None
    if c.completeness == 1.0:
        assert all(r["strategic"] == "full" for r in rows)
    else:  # many seeds: the fraction informed in full is near the completeness
        many = [r for s in range(1, 9) for u in _truth(cls, seed=s)["updates"] for r in u["affected"]]
        full = sum(r["strategic"] == "full" for r in many) / len(many)
        assert abs(full - c.completeness) < 0.12, (cls, full)


@pytest.mark.rule("CTX-005", "CTX-009")
def test_relays_off_keeps_the_strategic_draws_and_removes_the_v2v_path() -> None:
    on, off = _truth("C2"), _truth("C2", relay=False)
    strip = lambda t: [[(r["id"], r["strategic"], r["strategicS"]) for r in u["affected"]] for u in t["updates"]]  # noqa: E731
    assert strip(on) == strip(off)
    assert off["relaysSent"] == 0 and on["relaysSent"] > 0
    assert all(r["v2vS"] is None for u in off["updates"] for r in u["affected"])
    s_on, s_off = context_stats_from_truth(on), context_stats_from_truth(off)
    assert s_off.sum_gain_s == 0.0 and s_on.sum_gain_s > 0.0
    assert s_on.figures()["awarenessStrategicMeanS"] == s_off.figures()["awarenessStrategicMeanS"]
    assert s_on.figures()["neverInformedWithV2v"] <= s_off.figures()["neverInformedWithV2v"]


@pytest.mark.rule("CTX-006", "CTX-007", "CTX-011")
def test_figures_from_a_hand_made_truth_and_merging() -> None:
    truth = {
        "endS": 30.0,
        "updates": [
            {"revision": 0, "kind": "appear", "t": 1.0, "originTime64": 0, "affected": [
                {"id": 1, "strategic": "full", "strategicS": 10.0, "partialS": 4.0, "v2vS": 6.0},
                {"id": 2, "strategic": "never", "strategicS": None, "partialS": None, "v2vS": 7.0},
            ]},
            {"revision": 1, "kind": "change", "t": 11.0, "originTime64": 0, "affected": [
                {"id": 1, "strategic": "partial", "strategicS": None, "partialS": 4.0, "v2vS": None},
            ]},
        ],
    }
    st = context_stats_from_truth(truth)
    f = st.figures()
    assert (f["affected"], f["strategicFull"], f["strategicPartial"], f["strategicNever"]) == (3, 1, 1, 1)
    assert f["awarenessStrategicMeanS"] == 10.0 and f["awarenessCombinedMeanS"] == 6.5
    assert f["v2vGainMeanS"] == 4.0 and f["v2vGainPaired"] == 1
    # the change: never aware, the window runs to the trace end (30 - 11 s)
    assert f["staleWindowN"] == 1 and f["staleWindowWithV2vMeanS"] == 19.0 == f["staleWindowStrategicMeanS"]
    assert f["neverInformedStrategicOnly"] == round(2 / 3, 4) and f["neverInformedWithV2v"] == round(1 / 3, 4)
    merged = ContextStats().merge(st).merge(st)
    assert merged.affected == 6 and merged.figures()["v2vGainMeanS"] == 4.0


@pytest.mark.rule("CTX-008", "CTX-010", "HAZ-011", "HAZ-013")
def test_generate_and_replay_report_context_metrics(tmp_path) -> None:
    out = tmp_path / "cu.mcap"
    r = v2v("trace", "generate", "-o", str(out), "--scenario", "context-update", "--context", "C0", "--aircraft", "14",
            "--density", "100", "--duration", "8", "--receivers", "4", "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(v2v("trace", "info", str(out), "--json").stdout)
    scn = info["metadata"]["scenario"]
    assert (scn["family"], scn["context_class"], scn["context_relay"]) == ("context-update", "C0", True)
    truth = info["summary"]["context"]
    assert truth["class"] == "C0" and truth["relaysSent"] > 0
    rep = v2v("trace", "replay", str(out), "--json", "--workers", "1")
    assert rep.returncode == 0, rep.stderr
    ctx = json.loads(rep.stdout)["context"]
    assert ctx["affected"] > 0 and ctx["strategicFull"] == ctx["affected"]  # C0 is complete
    assert ctx["stationChecked"] > 0 and ctx["stationAgree"] == ctx["stationChecked"]
    assert ctx["awarenessCombinedMeanS"] <= ctx["awarenessStrategicMeanS"]
    text = v2v("trace", "replay", str(out), "--workers", "1").stdout
    assert "V2V gain" in text and "stale-validity window" in text and "never informed" in text
    # the parallel replay merges to the same figures (partitions by receiver)
    par = json.loads(v2v("trace", "replay", str(out), "--json", "--workers", "2").stdout)["context"]
    assert par == ctx


@pytest.mark.rule("CTX-008", "TRC-050")
def test_a_trace_without_family_is_byte_for_byte_as_before() -> None:
    from v2vproto.security import sign_data
    from conformance.cases.env import environment

    env = environment()
    cred = env.credentials[1002]
    if sign_data(b"x", credential=cred, generation_time=1) != sign_data(b"x", credential=cred, generation_time=1):
        pytest.skip("this cryptography build signs non-deterministically: no golden hash")
    cfg = TraceConfig(scenario=ScenarioConfig(n_aircraft=10, duration_s=4, seed=5), faults=FaultConfig(rates={"mixed": 0.1}), receivers=2)
    buf = io.BytesIO()
    generate_trace(cfg, buf)
    # measured on main before the scenario families existed (b5d5f07)
    assert hashlib.sha256(buf.getvalue()).hexdigest() == "155959aec20cc1b574df0637a6c5a6975248c83727a4d1cea7759f9131c37c68"
    assert "family" not in ScenarioConfig().to_dict() and "context_class" not in ScenarioConfig().to_dict()


@pytest.mark.rule("CTX-012")
def test_the_context_campaign_task_and_example(tmp_path) -> None:
    from v2vproto.campaign.spec import Cell
    from v2vproto.campaign.tasks import METRIC_COLUMNS, execute

    row = execute(Cell("context", "context-C3", 150.0, "N1", "none", True, 3, 60.0, 40))
    assert row["status"] == "ok", row
    assert set(METRIC_COLUMNS["context"]) <= set(row)
    assert row["v2v_gain_s"] >= 0 and row["awareness_combined_s"] <= row["awareness_strategic_s"]
    assert math.isclose(row["awareness_strategic_s"], 24.0, rel_tol=0.1)
    r = v2v("campaign", "example", "context-update")
    assert r.returncode == 0 and 'task = "context"' in r.stdout
