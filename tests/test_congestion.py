"""Congestion-aware prioritisation (spec/congestion.md): the send scheduler
[CNG-001]..[CNG-033], the suite's congestion cases through the public runner
[CNG-040], [IUT-050], and the link model's offered load [CNG-060]..[CNG-062]."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from v2vproto.messages import example_parameters
from v2vproto.reasons import Reason
from v2vproto.station import LocalProtocolError, SendScheduler, frame_priority, message_priority
from v2vproto.station.scheduler import CR_LIMITS, CongestionConfig, airtime_us, beacon_min_interval_ms, cbr_range, cr_limit
from tests.conftest import MS, T0

from .conformance_helpers import iut_command_text, v2v


@pytest.fixture
def tx(make_station, pki):
    return make_station(credential=pki.aircraft[1001])


def beacon_state(**over):
    from v2vproto.messages import example_beacon

    _, body = example_beacon()
    body["authority"]["validUntil"] = T0 // MS + 600_000
    body.update(over)
    return body


def proposals(tx, n, t, function="yieldPass"):
    return [tx.propose(function, [1002], example_parameters(function), 5000, t + i * MS)[1] for i in range(n)]


# -- classes --------------------------------------------------------------------------------------


@pytest.mark.rule("CNG-001")
@pytest.mark.rule("CNG-002")
def test_every_message_has_its_class():
    assert message_priority("coordination", {"function": "contingency", "lifecycle": "commit"}) == 1
    assert message_priority("coordination", {"function": "hazardClear", "lifecycle": "propose"}) == 1
    assert message_priority("coordination", {"function": "yieldPass", "lifecycle": "abort"}) == 2
    assert message_priority("coordination", {"function": "release", "lifecycle": "clear"}) == 2
    assert message_priority("coordination", {"function": "admission", "lifecycle": "commit"}) == 3
    assert message_priority("coordination", {"function": "rejoin", "lifecycle": "propose"}) == 4
    assert message_priority("beacon", {"operatingState": "nominal"}) == 5
    assert message_priority("beacon", {"operatingState": "emergency"}) == 3
    assert message_priority("beacon", {"operatingState": "contingency"}) == 3


@pytest.mark.rule("CNG-001")
def test_a_frame_is_classified_from_its_own_bytes(tx):
    frame = tx.build_beacon(beacon_state(operatingState="emergency"), T0)
    assert frame_priority(frame) == 3
    with pytest.raises(ValueError, match="does not parse"):
        frame_priority(b"\x03\x81")


# -- load and budgets ------------------------------------------------------------------------------


@pytest.mark.rule("CNG-010")
def test_the_cbr_report_is_used_for_at_most_a_second_and_checked():
    s = SendScheduler()
    assert s.cbr(T0) == 0.0
    s.observe_load(0.7, T0)
    assert s.cbr(T0 + 1000 * MS) == 0.7 and s.cbr(T0 + 1001 * MS) == 0.0
    for bad in (-0.1, 1.5, "0.5", True, float("nan")):
        with pytest.raises(ValueError, match="cbr"):
            s.observe_load(bad, T0)
    assert SendScheduler(CongestionConfig(cbr_default=0.4)).cbr(T0) == 0.4


@pytest.mark.rule("CNG-011")
@pytest.mark.rule("CNG-012")
def test_the_budget_table_and_airtime():
    assert airtime_us(0) == 100 and airtime_us(300) == 500 and airtime_us(177) == 336
    assert [cbr_range(c) for c in (0.0, 0.29, 0.30, 0.5, 0.64, 0.65, 0.8, 1.0)] == [0, 0, 1, 2, 2, 3, 4, 4]
    assert cr_limit(5, 0.9) == 0.002 and cr_limit(1, 0.9) == 0.030 and cr_limit(4, 0.1) == 1.0
    for r in range(5):  # a higher class never gets less than a lower one
        assert [CR_LIMITS[p][r] for p in range(1, 6)] == sorted((CR_LIMITS[p][r] for p in range(1, 6)), reverse=True)
    # CNG-021: the class-5 budget at the highest load holds a beacon every 600 ms
    assert airtime_us(400) * 1000 / 600 <= CR_LIMITS[5][4] * 1e6


@pytest.mark.rule("CNG-012")
@pytest.mark.rule("CNG-011")
def test_a_class_stays_within_its_budget_and_the_window_frees_it(tx):
    s = SendScheduler()
    s.observe_load(0.9, T0)
    frames = proposals(tx, 16, T0)
    for f in frames:
        s.enqueue(f, T0 + 20 * MS)
    sent = s.transmit(T0 + 20 * MS)
    used = sum(airtime_us(len(f)) for f in sent)
    assert 0 < len(sent) < 16 and used <= 0.004 * 1e6 < used + airtime_us(len(frames[-1]))
    assert s.occupancy_us(4, T0 + 20 * MS) == s.occupancy_us(1, T0 + 20 * MS) == used and s.occupancy_us(5, T0 + 20 * MS) == 0
    # the rest lapse (CNG-032) rather than wait for the window
    assert s.next_transmission(T0 + 20 * MS) == T0 + len(sent) * MS + 100 * MS + 1  # the oldest left lapses
    assert s.transmit(T0 + 200 * MS) == [] and len(s.dropped) == 16 - len(sent)
    assert s.occupancy_us(4, T0 + 20 * MS + 1000 * MS) == 0  # out of the window


@pytest.mark.rule("CNG-011")
def test_frames_sent_outside_the_queue_count(tx):
    s = SendScheduler()
    s.observe_load(0.9, T0)
    for i in range(5):
        s.record_sent(tx.build_beacon(beacon_state(), T0 + i * 100 * MS), T0 + i * 100 * MS)
    assert s.occupancy_us(5, T0 + 500 * MS) > 0.002 * 1e6  # over the class-5 budget already
    b = tx.build_beacon(beacon_state(), T0 + 600 * MS)
    s.enqueue(b, T0 + 600 * MS)
    assert s.transmit(T0 + 600 * MS) == []
    # a contingency is not held back by the beacons' spent budget
    _, c = tx.propose("contingency", [1002], example_parameters("contingency"), 5000, T0 + 600 * MS)
    s.enqueue(c, T0 + 600 * MS)
    assert s.transmit(T0 + 601 * MS) == [c]


# -- beacon interval --------------------------------------------------------------------------------


@pytest.mark.rule("CNG-020")
@pytest.mark.rule("CNG-021")
def test_the_adapted_interval_runs_from_100_to_600_ms():
    assert beacon_min_interval_ms(0.0) == 50 and beacon_min_interval_ms(0.29) == 50
    assert beacon_min_interval_ms(0.30) == 100 and beacon_min_interval_ms(0.55) == 350
    assert beacon_min_interval_ms(0.80) == 600 and beacon_min_interval_ms(1.0) == 600
    assert beacon_min_interval_ms(1.0, 3) == 100  # a raised beacon [CNG-002]
    with pytest.raises(ValueError, match="CNG-021"):
        CongestionConfig(beacon_max_interval_ms=1500)


@pytest.mark.rule("CNG-020")
@pytest.mark.rule("CNG-002")
def test_a_beacon_sooner_than_the_adapted_interval_is_refused():
    s = SendScheduler()
    s.observe_load(0.9, T0)
    s.admit_beacon(T0)
    s.beacon_sent(T0)
    with pytest.raises(LocalProtocolError) as err:
        s.admit_beacon(T0 + 599 * MS)
    assert err.value.reason is Reason.BEACON_RATE_EXCEEDED and err.value.rule == "CNG-020"
    s.admit_beacon(T0 + 100 * MS, 3)  # emergency: still 10 Hz
    s.admit_beacon(T0 + 600 * MS)
    assert s.next_beacon(T0 + 10 * MS) == T0 + 600 * MS


# -- queue discipline ------------------------------------------------------------------------------


@pytest.mark.rule("CNG-030")
@pytest.mark.rule("CNG-031")
def test_higher_classes_pre_empt_and_a_transaction_keeps_its_order(tx):
    s = SendScheduler()
    s.observe_load(0.55, T0)
    b = tx.build_beacon(beacon_state(), T0)
    key, p = tx.propose("yieldPass", [1002], example_parameters("yieldPass"), 5000, T0 + 1 * MS)
    _, c = tx.propose("contingency", [1002], example_parameters("contingency"), 5000, T0 + 2 * MS)
    a = tx.abort(key, "conflictDetected", T0 + 3 * MS)
    for i, f in enumerate((b, p, c, a)):
        s.enqueue(f, T0 + i * MS)
    assert s.next_transmission(T0 + 3 * MS) == T0 + 3 * MS
    # contingency, then the PROPOSE raised to its ABORT's class ahead of it, then the beacon
    assert s.transmit(T0 + 4 * MS) == [c, p, a, b]
    assert s.queued == 0 and s.next_transmission(T0 + 5 * MS) is None


@pytest.mark.rule("CNG-032")
def test_a_lapsed_frame_is_dropped_never_sent_late(tx):
    s = SendScheduler()
    old, fresh = proposals(tx, 1, T0)[0], proposals(tx, 1, T0 + 60 * MS)[0]
    s.enqueue(old, T0)
    s.enqueue(fresh, T0 + 60 * MS)
    assert s.transmit(T0 + 101 * MS) == [fresh]
    assert [d.frame for d in s.dropped] == [old] and s.dropped[0].latest == T0 + 100 * MS
    # a frame whose own validity ends first lapses then
    _, short = tx.propose("yieldPass", [1002], example_parameters("yieldPass"), 20, T0 + 200 * MS)
    s.enqueue(short, T0 + 200 * MS)
    assert s.transmit(T0 + 221 * MS) == []


@pytest.mark.rule("CNG-033")
def test_the_queue_is_bounded_dropping_the_lowest_class_newest(tx):
    s = SendScheduler(CongestionConfig(max_queued=3))
    c = proposals(tx, 1, T0, "contingency")[0]
    p1, p2 = proposals(tx, 2, T0 + 1 * MS)
    b = tx.build_beacon(beacon_state(), T0 + 5 * MS)
    for f in (c, p1, b, p2):
        s.enqueue(f, T0 + 5 * MS)
    assert [d.frame for d in s.dropped] == [b] and s.transmit(T0 + 6 * MS) == [c, p1, p2]


# -- the suite, through the public runner ----------------------------------------------------------


@pytest.mark.rule("IUT-050")
@pytest.mark.rule("CNG-040")
def test_the_reference_and_the_example_adapter_pass_the_congestion_cases(tmp_path):
    import shlex
    import sys

    for i, iut in enumerate((iut_command_text(), f"{shlex.quote(sys.executable)} conformance/examples/adapter_example.py")):
        proc = v2v("conformance", "run", "--iut", iut, "-k", "congestion", "--json", str(tmp_path / f"r{i}.json"))
        assert proc.returncode == 0, proc.stdout[-2000:]
        results = json.loads((tmp_path / f"r{i}.json").read_text())["results"]
        assert len(results) == 15 and {r["verdict"] for r in results} == {"PASS"}


@pytest.mark.rule("IUT-011")
@pytest.mark.rule("IUT-050")
def test_an_iut_without_tx_congestion_gets_unsupported_not_fail():
    from conformance.adapter import LocalIut
    from conformance.cases import catalog, configure_for, tx_checker
    from conformance.iut import ReferenceIut
    from conformance.model import Verdict
    from conformance.runner import run_cases, select_cases

    class Plain(ReferenceIut):
        capabilities = tuple(c for c in ReferenceIut.capabilities if c != "tx.congestion")

    cases = select_cases(catalog(), ["congestion", "TX-001-a", "TX-002-a"])
    run = run_cases(cases, LocalIut(Plain), configure=configure_for, tx_checker=tx_checker)
    verdicts = {r.case_id: r.verdict for r in run.results}
    assert verdicts.pop("TX-001-a") is Verdict.PASS and verdicts.pop("TX-002-a") is Verdict.PASS
    assert verdicts["CNG-040-a"] is Verdict.PASS  # receive side: needs no tx.congestion
    assert {v for c, v in verdicts.items() if c != "CNG-040-a"} == {Verdict.UNSUPPORTED}


@pytest.mark.rule("CNG-030")
@pytest.mark.rule("CNG-032")
@pytest.mark.rule("CNG-020")
@pytest.mark.parametrize("fault", ["no-prioritisation"])
def test_congestion_faults_are_caught_by_the_cli(fault, tmp_path):
    """Through ``v2v conformance run`` (tests/test_conformance_faulty.py runs
    every fault, these included, over the whole catalog)."""
    from conformance.faulty import FAULTS

    proc = v2v("conformance", "run", "--iut", iut_command_text("--fault", fault), "-k", "congestion", "--json", str(tmp_path / "r.json"))
    assert proc.returncode == 1
    results = {r["id"]: r["verdict"] for r in json.loads((tmp_path / "r.json").read_text())["results"]}
    failed = {c for c, v in results.items() if v == "FAIL"}
    from conformance.cases import catalog

    family = {c.id for c in catalog() if c.family == "congestion"}  # -k congestion runs the family (the mut-station CNG cases are not in it)
    assert failed and failed == {c for c in FAULTS[fault].expected_failures if c in family}


# -- the link model's offered load -----------------------------------------------------------------


def _config(density=250.0, duration=14.0, n=12, **load):
    from v2vproto.campaign.calibration import cell_link_model
    from v2vproto.traces import ScenarioConfig, TraceConfig
    from v2vproto.traces.congestion import OfferedLoad

    scenario = ScenarioConfig(n_aircraft=n, density=density, duration_s=duration, seed=3, episode_period_s=12.0)
    return TraceConfig(scenario=scenario, link=cell_link_model("calibrated", "N3"), congestion=None if load.get("none") else OfferedLoad(**{k: v for k, v in load.items() if k != "none"}))


@pytest.mark.rule("CNG-060")
def test_off_the_offered_load_changes_nothing_and_is_not_recorded():
    from v2vproto.traces.generate import iter_received, trace_metadata

    plain = _config(none=True)
    meta: dict = {}
    stats: dict = {}
    frames = list(iter_received(plain, on_start=meta.update, stats=stats))
    assert "congestion" not in meta and "byMessage" not in stats and "cbrMean" not in stats
    again = list(iter_received(replace(plain)))
    assert [(r, t, f) for r, t, _, f, _ in frames] == [(r, t, f) for r, t, _, f, _ in again]
    on: dict = {}
    list(iter_received(_config(), on_start=on.update))
    assert on["congestion"]["sense_range_m"] == 500.0
    assert trace_metadata  # the metadata function is the one used above


@pytest.mark.rule("CNG-060")
def test_the_cbr_follows_what_is_sent_and_10hz_is_neutral():
    from v2vproto.traces.congestion import REFERENCE_AIRTIME_US, ChannelLoad, OfferedLoad

    load = ChannelLoad(OfferedLoad(), density=250.0, n_aircraft=2, start_time64=T0)
    assert load.effective_density(T0) == 250.0  # nothing sent yet: the reference
    for i in range(10):  # 10 Hz, the generator's beacon sizes, one second
        for sid in range(2):
            load.sent(T0 + i * 100 * MS + sid, 314 if i == 0 else 177, 5)
    now = T0 + 999 * MS
    assert load.airtime_per_aircraft(now) == pytest.approx(REFERENCE_AIRTIME_US, rel=2e-3)
    assert load.effective_density(now) == pytest.approx(250.0, rel=2e-3)
    assert load.cbr(now) == pytest.approx(250 * 3.14159265 * 0.25 * REFERENCE_AIRTIME_US / 1e6, rel=2e-3)
    assert load.queue_factor(now, 1) == 1.0  # priority queueing off


@pytest.mark.rule("CNG-061")
@pytest.mark.rule("CNG-062")
def test_prioritisation_shortens_the_urgent_queue_and_adapts_beacons():
    from v2vproto.traces.congestion import ChannelLoad, OfferedLoad

    load = ChannelLoad(OfferedLoad(priority_queueing=True, beacon_adaptation=True), density=250.0, n_aircraft=1, start_time64=T0)
    for i in range(10):
        load.sent(T0 + i * 100 * MS, 177, 5)
    load.sent(T0 + 999 * MS, 160, 1)
    now = T0 + 999 * MS
    f1, f5 = load.queue_factor(now, 1), load.queue_factor(now, 5)
    assert f1 < 1.0 < f5
    assert load.beacon_due(7, now, "nominal") and not load.beacon_due(7, now + 100 * MS, "nominal")
    assert load.beacon_due(8, now, "emergency") and load.beacon_due(8, now + 100 * MS, "emergency")


@pytest.mark.rule("CNG-062")
def test_the_congestion_campaign_task_pairs_off_and_on(tmp_path):
    from v2vproto.campaign.spec import Cell
    from v2vproto.campaign.tasks import METRIC_COLUMNS, execute

    cell = Cell(task="congestion", scenario="mixed", density=250.0, impairment="N1", fault="none", auth=True, seed=0, duration=14.0, aircraft=12)
    row = execute(cell)
    assert row["status"] == "ok", row["error"]
    assert set(METRIC_COLUMNS["congestion"]) <= set(row)
    assert row["beacons_sent_on"] < row["beacons_sent_off"]  # adapted at this load
    assert row["cbr_mean_on"] < row["cbr_mean_off"]
    assert row["d_prr"] == pytest.approx(row["prr_on"] - row["prr_off"])
    assert "link" in cell.key and "/congestion/" not in cell.key and cell.key.startswith("congestion/")


@pytest.mark.rule("IUT-050")
@pytest.mark.rule("CNG-010")
def test_bad_congestion_fields_are_refused_naming_the_field():
    from conformance.cases import catalog, configure_for
    from conformance.iut import ReferenceIut

    iut = ReferenceIut()
    case = next(c for c in catalog() if c.id == "CNG-020-a")
    assert iut.handle({"id": 1, "op": "configure", **configure_for(case)})["ok"]
    state = case.steps[0].fields["state"]
    for field, value, word in (("cbr", 2, "trigger.cbr"), ("cbr", "high", "trigger.cbr"), ("queue", "yes", "trigger.queue")):
        answer = iut.handle({"id": 2, "op": "trigger", "time": T0, "action": "beacon", "state": state, field: value})
        assert not answer["ok"] and answer["error"]["code"] == "BAD_REQUEST" and word in answer["error"]["message"]
    answer = iut.handle({"id": 3, "op": "trigger", "time": T0, "action": "transmit"})
    assert answer == {"id": 3, "ok": True, "frames": [], "dropped": 0}
