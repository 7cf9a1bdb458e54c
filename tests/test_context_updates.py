"""Context updates C0..C3 (spec/traces.md "Context updates"): the
strategic model, the V2V relays, the ground truth and the replay's figures,
through ``v2v trace generate`` / ``replay`` and the package API."""

from __future__ import annotations

import hashlib
import io
import json
import math
from types import SimpleNamespace
from typing import Any

import pytest

from v2vproto.traces import FaultConfig, LinkModel, ScenarioConfig, TraceConfig, generate_trace
from v2vproto.traces.context import CONTEXT_CLASSES, ContextStats, ContextUpdates, context_stats_from_truth, simulate_context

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


@pytest.mark.rule("CTX-008", "CTX-010", "HAZ-011")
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


# -- HAZ-013: the relays a station sends, clause by clause --------------------------------
#
# ContextUpdates is driven through its public interface with a fake clock:
# a fake scenario (aircraft at fixed points, a sink for what the engine
# sends), ``advance(t)`` as the clock, and ``transmitted`` to deliver a relay
# to chosen aircraft at chosen times, the way the trace generator does.  The
# link is deaf, so nobody learns anything the test does not deliver.

ORIGINATOR = 9
HAZARD_MAX_AGE_S = 30.0  # HAZ-008: the hazard relay maximum age


class _Plane:
    def __init__(self, x: float, y: float) -> None:
        self.at = (x, y, 30.0)

    def predict(self, t: float) -> tuple[float, float, float]:
        return self.at


class _Sky:
    """A fake scenario: what ContextUpdates reads of one, and a log of what it sends."""

    def __init__(self, where: dict[int, tuple[float, float]], *, seed: int = 3, duration_s: float = 100.0) -> None:
        self.cfg = SimpleNamespace(seed=seed, duration_s=duration_s, start_time64=0, density=100.0)
        self.operators = [ORIGINATOR]
        self.aircraft = {sid: _Plane(*p) for sid, p in {ORIGINATOR: (0.0, 0.0), **where}.items()}
        self.sent: list[tuple[float, int, dict[str, Any]]] = []
        self._txids: dict[int, int] = {}

    def to_wgs84(self, p: Any) -> dict[str, int]:
        return {"latitude": 0, "longitude": 0, "altitude": 0}

    def time64(self, t: float) -> int:
        return round(t * 1_000_000)

    def _next_txid(self, sid: int) -> int:
        self._txids[sid] = self._txids.get(sid, 0) + 1
        return self._txids[sid]

    def _emit(self, t: float, sender: int, message: dict[str, Any]) -> None:
        self.sent.append((t, sender, message))

    def relays(self) -> list[tuple[float, int, int]]:
        """(time, relaying aircraft, revision) of every relay sent."""
        return [(t, sid, m["_relayOf"]) for t, sid, m in self.sent if "_relayOf" in m]

    def origins(self) -> dict[int, dict[str, Any]]:
        return {m["_hazard"]: m for _, _, m in self.sent if "_hazard" in m and "_relayOf" not in m}


class _Deaf:
    """A link on which nobody hears anything the test does not deliver."""

    max_range_m = 0.0

    def reception_probability(self, dist: float, density: float) -> float:
        return 0.0

    def sample_latency_ms(self, rng: Any, density: float) -> float:
        return 0.0


def _engine(cls: str, where: dict[int, tuple[float, float]], **kw: Any) -> tuple[ContextUpdates, _Sky]:
    sky = _Sky(where, **kw)
    return ContextUpdates(sky, CONTEXT_CLASSES[cls]), sky  # type: ignore[arg-type]


def _deliver(ctx: ContextUpdates, revision: int, at: float, to: list[int], latency_ms: float = 20.0) -> None:
    """A relay of ``revision`` sent at ``at`` (by the originator's neighbourhood),
    delivered to ``to`` ``latency_ms`` later."""
    ctx.advance(at)
    ctx.transmitted(at, ORIGINATOR, {"_hazard": revision, "_relayOf": revision}, [(r, 10.0, latency_ms) for r in to], _Deaf(), list(to))


# C0: radius 140 m (the strategic path), relays from within 280 m, relay delay 0.5 s +-20 %,
# revisions at 1 s (appear), 11 s (change), 21 s (clear)
NEAR, FAR_A, FAR_B, FAR_C, FAR_D, OUTSIDE = 1, 2, 3, 4, 5, 6
WHERE = {NEAR: (50.0, 0.0), FAR_A: (200.0, 0.0), FAR_B: (0.0, 200.0), FAR_C: (-200.0, 0.0), FAR_D: (0.0, -200.0), OUTSIDE: (1000.0, 0.0)}
C0_DELAY = (0.5 * 0.8, 0.5 * 1.2)


@pytest.mark.rule("HAZ-013")
def test_a_station_relays_each_revision_once_after_its_relay_delay() -> None:
    ctx, sky = _engine("C0", WHERE)
    _deliver(ctx, 0, 3.0, [FAR_A])  # FAR_A learns revision 0 at 3.02 s on the V2V path
    _deliver(ctx, 0, 3.3, [FAR_A])  # and again, before its relay went
    _deliver(ctx, 0, 6.0, [FAR_A, NEAR])  # and again after; NEAR already holds it (strategic)
    ctx.advance(10.5)
    by = [(sid, rev) for _, sid, rev in sky.relays()]
    assert by.count((FAR_A, 0)) == 1 and by.count((NEAR, 0)) == 1  # once, whatever it heard since
    (at,) = [t for t, sid, rev in sky.relays() if (sid, rev) == (FAR_A, 0)]
    assert C0_DELAY[0] - 1e-9 <= at - 3.02 <= C0_DELAY[1] + 1e-9  # its relay delay after it learnt it
    near_learnt = 1.0 + next(r["strategicS"] for r in ctx.truth()["updates"][0]["affected"] if r["id"] == NEAR)
    (at,) = [t for t, sid, rev in sky.relays() if (sid, rev) == (NEAR, 0)]
    assert C0_DELAY[0] - 1e-9 <= at - near_learnt <= C0_DELAY[1] + 1e-9
    assert ORIGINATOR not in {sid for _, sid, _ in sky.relays()}  # an origin is not relayed by its sender [HAZ-003]
    assert OUTSIDE not in {sid for _, sid, _ in sky.relays()}  # nothing learnt, nothing relayed
    ctx.advance(60.0)  # nothing more later: each revision once per station
    for sid in WHERE:
        for rev in range(3):
            assert [(s, r) for _, s, r in sky.relays()].count((sid, rev)) <= 1, (sid, rev)
    assert ctx.relays_sent == len(sky.relays())


@pytest.mark.rule("HAZ-013", "HAZ-008")
def test_a_station_relays_only_while_the_origin_is_fresh() -> None:
    ctx, sky = _engine("C0", WHERE)
    _deliver(ctx, 0, 27.98, [FAR_A])  # learnt when the origin is 27 s old: relayed (SHOULD)
    _deliver(ctx, 0, 30.68, [FAR_B])  # learnt 29.7 s after it: its relay would go after 30 s
    _deliver(ctx, 0, 31.5, [FAR_C])  # learnt after the origin went stale
    ctx.advance(40.0)
    origin = sky.origins()[0]
    t0, not_after = origin["validityS"]
    relays = [(t, sid) for t, sid, rev in sky.relays() if rev == 0]
    assert FAR_A in {sid for _, sid in relays}
    assert FAR_B not in {sid for _, sid in relays} and FAR_C not in {sid for _, sid in relays}
    for t, rev in [(t, rev) for t, _, rev in sky.relays()]:  # every relay, of every revision
        o_t, o_after = sky.origins()[rev]["validityS"]
        assert t - o_t <= HAZARD_MAX_AGE_S and t <= o_after, (t, rev)


@pytest.mark.rule("HAZ-013", "HAZ-010")
def test_a_station_never_relays_a_revision_older_than_the_newest_it_holds() -> None:
    ctx, sky = _engine("C0", WHERE)
    # FAR_A holds revision 1 (the change), then hears revision 0 (the appearance) late
    _deliver(ctx, 1, 12.0, [FAR_A])
    _deliver(ctx, 0, 12.2, [FAR_A])
    # FAR_B learns revision 0, and revision 1 while its relay of 0 waits out the relay delay
    _deliver(ctx, 0, 13.0, [FAR_B])
    _deliver(ctx, 1, 13.1, [FAR_B])
    # FAR_C learns revision 1, then 2, each after the other's relay went: both relayed
    _deliver(ctx, 1, 14.0, [FAR_C])
    _deliver(ctx, 2, 23.5, [FAR_C])
    ctx.advance(50.0)
    by = [(sid, rev) for _, sid, rev in sky.relays()]
    assert (FAR_A, 0) not in by and by.count((FAR_A, 1)) == 1
    assert (FAR_B, 0) not in by and by.count((FAR_B, 1)) == 1
    assert by.count((FAR_C, 1)) == 1 and by.count((FAR_C, 2)) == 1
    # in time order, no station's relays ever go back to an older revision
    last: dict[int, int] = {}
    for _, sid, rev in sorted(sky.relays()):
        assert rev > last.get(sid, -1), (sid, rev)
        last[sid] = rev


@pytest.mark.rule("HAZ-013", "CTX-003")
def test_a_station_relays_only_origins_it_holds_in_full() -> None:
    """A partial strategic notice carries no origin frame, so there is nothing
    the station verified to relay; only the aircraft that hold the origin's
    signed frame (in full on the strategic path, or by a relay) relay it."""
    ring = {10 + i: (100.0 * math.cos(i), 100.0 * math.sin(i)) for i in range(24)}  # all inside C3's 200 m
    ctx, sky = _engine("C3", ring, seed=5)
    ctx.advance(90.0)
    truth = ctx.truth()["updates"]
    partial_or_never = {(r["id"], u["revision"]) for u in truth for r in u["affected"] if r["strategic"] != "full"}
    assert partial_or_never  # the class leaves half of them without the origin
    relayed = {(sid, rev) for _, sid, rev in sky.relays()}
    assert relayed  # and the others do relay
    full = {(r["id"], u["revision"]) for u in truth for r in u["affected"] if r["strategic"] == "full"}
    # nobody hears a relay here (the link is deaf), so only the strategic path teaches an origin
    for sid, rev in relayed:
        assert (sid, rev) in full, (sid, rev)
    assert not relayed & partial_or_never


@pytest.mark.rule("HAZ-013", "CTX-004")
def test_a_station_relays_only_an_origin_it_received_intact() -> None:
    """The generator tells the engine which trace receivers got a relay as sent
    (after its fault injection): a receiver whose copy was tampered with, or
    arrived stale, never verified the origin, so it neither holds nor relays it."""
    ctx, sky = _engine("C0", WHERE)
    relay = {"_hazard": 0, "_relayOf": 0}
    ctx.advance(3.0)
    hits = [(FAR_A, 10.0, 20.0), (FAR_B, 10.0, 20.0)]
    assert ctx.transmitted(3.0, ORIGINATOR, relay, hits, _Deaf(), [FAR_A, FAR_B], learn_hits=False) == hits
    ctx.received(3.02, FAR_A, relay)  # FAR_A's copy arrived intact; FAR_B's did not
    ctx.advance(10.5)
    senders = {sid for _, sid, rev in sky.relays() if rev == 0}
    assert FAR_A in senders and FAR_B not in senders
    assert FAR_B not in ctx.holds


@pytest.mark.rule("HAZ-013", "CTX-010", "TRC-042")
def test_with_tampered_relays_the_truth_still_agrees_with_the_station(tmp_path) -> None:
    out = tmp_path / "cu-tamper.mcap"
    r = v2v("trace", "generate", "-o", str(out), "--scenario", "context-update", "--context", "C0", "--aircraft", "14",
            "--density", "100", "--duration", "8", "--receivers", "4", "--faults", "tamper", "--fault-rate", "0.5")
    assert r.returncode == 0, r.stderr
    rep = v2v("trace", "replay", str(out), "--json", "--workers", "1")
    ctx = json.loads(rep.stdout)["context"]
    # a receiver the ground truth calls informed (and lets relay) is one whose station accepted a relay
    assert ctx["stationChecked"] > 0 and ctx["stationAgree"] == ctx["stationChecked"], ctx
