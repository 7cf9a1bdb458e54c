"""``v2v conformance fuzz`` (conformance/fuzz.py): every faulty IUT that
accepts invalid frames is found, the reference IUT yields nothing, crashes
and hangs are reported with reproducers that replay [IUT-030]..[IUT-033]."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conformance import faulty
from conformance.adapter import LocalIut, ProcessIut
from conformance.fuzz import DIFFERENTIAL_KINDS, KINDS, fuzz_iut, replay_reproducer, scenarios
from conformance.iut import ReferenceIut

ROOT = Path(__file__).resolve().parent.parent
#: Faults of the transmit side: the fuzzer only sends frames, so it cannot see them.
TRANSMIT_ONLY = {"beacon-sequence-stuck", "always-digest"}
#: Faults the fuzzer's mutations cannot reach: a lenient decoder differs from
#: the reference only on correctly signed non-canonical encodings, which the
#: canonical family of cases sends (tests/test_conformance_faulty.py).
NOT_FUZZABLE = {"lenient-coer"}
#: What the fuzzer must report for each receive-side fault.
#: Faults in relayed hazards: the classic mode sends no relays (spec/hazards.md);
#: the differential mode's relay kinds find them (below), and the hazard cases
#: of ``v2v conformance run`` catch them (tests/test_hazard_relays.py).
RELAY_ONLY = {"accepts-stale-relays", "relay-origin-unchecked"}
#: Faults of the send scheduler and of neighbour expiry under an adapted
#: interval: no frame is wrongly accepted, so the classic mode cannot see them;
#: the differential mode finds them (below), the congestion cases catch them
#: (spec/congestion.md).
CONGESTION_ONLY = {"no-prioritisation", "beacons-never-adapted", "late-sends", "neighbor-expiry-10hz"}
EXPECTED = {name: "accepted-invalid" for name in faulty.FAULTS if name not in TRANSMIT_ONLY | RELAY_ONLY | NOT_FUZZABLE | CONGESTION_ONLY}
EXPECTED["commitments-never-expire"] = "missed-expiry"  # every late frame is stale anyway [RLV-005]
COUNT = 200


@pytest.fixture(scope="module")
def reference_report():
    return fuzz_iut(LocalIut(ReferenceIut), seed=0, count=COUNT)


@pytest.mark.rule("IUT-030", "IUT-031")
def test_the_reference_iut_yields_no_finding(reference_report) -> None:
    r = reference_report
    assert r.findings == [] and r.divergences == 0 and r.unsupported == 0, r.as_json()
    assert r.scenarios == COUNT and set(r.by_kind) == set(KINDS)  # every kind ran


@pytest.mark.rule("IUT-030", "IUT-031", "IUT-032")
@pytest.mark.parametrize("fault", sorted(EXPECTED))
def test_every_fault_that_accepts_invalid_frames_is_found(fault: str, tmp_path: Path) -> None:
    report = fuzz_iut(LocalIut(faulty.FAULTS[fault].factory), seed=0, count=COUNT, out_dir=tmp_path)
    kinds = {f.kind for f in report.findings}
    assert EXPECTED[fault] in kinds, report.as_json()["counts"]
    saved = sorted(tmp_path.glob("*.json"))
    assert saved and len(saved) <= len(report.findings)
    # a reproducer sent again to the same IUT gives the same answers
    body = json.loads(saved[0].read_text())
    assert [r["op"] for r in body["requests"]][:2] == ["reset", "configure"]
    answers = replay_reproducer(saved[0], LocalIut(faulty.FAULTS[fault].factory))
    assert [a for a in answers[2:] if "verdict" in a or "expired" in a] == [s["answer"] for s in body["steps"]]


@pytest.mark.parametrize("fault", sorted(TRANSMIT_ONLY))
def test_transmit_side_faults_are_outside_what_the_fuzzer_sees(fault: str) -> None:
    report = fuzz_iut(LocalIut(faulty.FAULTS[fault].factory), seed=0, count=60)
    assert report.findings == []


@pytest.mark.rule("IUT-030")
def test_the_same_seed_makes_the_same_scenarios() -> None:
    def frames(seed: int) -> list[str]:
        return [s.frame.hex() if s.frame else f"tick {s.time}" for sc in scenarios(seed, 40) for s in sc.steps]

    assert frames(3) == frames(3)
    assert frames(3) != frames(4)


_FLAKY_ADAPTER = textwrap.dedent(
    """
    import os, sys, time
    sys.path.insert(0, {root!r})
    from conformance.iut import ReferenceIut, serve_stdio

    class Flaky(ReferenceIut):
        def receive(self, station, frame, now):
            if len(frame) < 4:
                os._exit(3)          # dies on tiny frames
            if len(frame) in range(16, 64):
                time.sleep(30)       # hangs on mid-sized garbage
            if frame[:1] == b"\\x00":
                raise RuntimeError("boom")  # INTERNAL error answer
            return super().receive(station, frame, now)

    serve_stdio(Flaky)
    """
)


@pytest.mark.slow
@pytest.mark.rule("IUT-032")
def test_crashes_hangs_and_internal_errors_are_findings_with_reproducers(tmp_path: Path) -> None:
    script = tmp_path / "flaky.py"
    script.write_text(_FLAKY_ADAPTER.format(root=str(ROOT)))
    # generous enough for configure on a loaded machine; the hang sleeps 30 s
    iut = ProcessIut([sys.executable, str(script)], request_timeout=2.0)
    try:
        seed = next(s for s in range(50) if sum(sc.kind == "garbage" for sc in scenarios(s, 60)) >= 6)
        report = fuzz_iut(iut, seed=seed, count=60, out_dir=tmp_path / "out")
    finally:
        iut.shutdown()
    kinds = {f.kind for f in report.findings}
    assert {"crash", "hang"} <= kinds, report.as_json()["counts"]
    assert report.restarts >= 2
    crash = next(f for f in report.findings if f.kind == "crash" and f.reproducer)
    body = json.loads(Path(crash.reproducer).read_text())
    assert body["steps"][-1]["answer"] is None and body["steps"][-1]["op"] == "rx"
    assert body["requests"][1]["op"] == "configure" and body["requests"][1]["trustAnchors"]


@pytest.mark.rule("IUT-033")
def test_cli_reference_iut_exits_zero_and_faulty_one_exits_one(tmp_path: Path) -> None:
    v2v = [sys.executable, "-m", "v2vproto"]
    ok = subprocess.run([*v2v, "conformance", "fuzz", "--iut", f"{sys.executable} -m v2vproto iut", "--count", "40", "--json", "--out", str(tmp_path / "a")], capture_output=True, text=True, cwd=ROOT)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["ok"] is True and not (tmp_path / "a").exists()
    bad = subprocess.run(
        [*v2v, "conformance", "fuzz", "--iut", f"{sys.executable} -m v2vproto iut --fault clock-tolerance-5s", "--count", "60", "--seed", "1", "--out", str(tmp_path / "b")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert bad.returncode == 1, bad.stdout + bad.stderr
    assert "accepted-invalid" in bad.stdout and "future" in bad.stdout
    assert list((tmp_path / "b").glob("*-accepted-invalid-future-*.json"))


@pytest.mark.rule("IUT-033")
def test_cli_time_budget_stops_the_run() -> None:
    v2v = [sys.executable, "-m", "v2vproto"]
    r = subprocess.run([*v2v, "conformance", "fuzz", "--iut", f"{sys.executable} -m v2vproto iut", "--count", "100000", "--time-budget", "1", "--json"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    report = json.loads(r.stdout)
    assert r.returncode == 0 and report["stoppedByTimeBudget"] and report["scenarios"] < 100000


# -- differential mode (the CI profile) and replay ---------------------------------------

#: the grade each fault's first finding must include, in differential mode
DIFFERENTIAL_EXPECTED = {
    "no-replay-check": "security",
    "clock-tolerance-5s": "security",
    "stale-as-fresh": "security",
    "commitments-never-expire": "safety",
    "commit-from-non-participant": "security",
    "no-signature-check": "security",
    "ssp-ignored": "security",
    "psid-ignored": "security",
    "sequence-wrap-bug": "security",
    "certificate-validity-ignored": "security",
    # transmit-side faults: the trigger scenarios' frames fail the transmit checks
    "beacon-sequence-stuck": "safety",
    "always-digest": "safety",
    # correctly signed non-canonical forms (the "noncanonical" kind) are taken
    "lenient-coer": "security",
    # a header component outside the signed octets is taken (the "reencoded" kind)
    "signature-over-reencoding": "security",
    # relays of duplicates, older revisions, stale or unpermitted origins are taken
    "accepts-stale-relays": "security",
    "relay-origin-unchecked": "security",
    # a beacon sent before the load-adapted interval allows ("beacon-load")
    "beacons-never-adapted": "security",
    # the send queue out of class order, or frames sent past their queue delay ("congestion")
    "no-prioritisation": "safety",
    "late-sends": "safety",
    # a neighbour at the adapted interval expired too early ("slow-neighbour")
    "neighbor-expiry-10hz": "strictness",
}


def test_differential_mode_has_an_expectation_for_every_shipped_fault() -> None:
    """No shipped faulty IUT escapes the CI profile: each is in the table
    above, so the test below finds it within ``count=100``."""
    assert set(DIFFERENTIAL_EXPECTED) == set(faulty.FAULTS)


@pytest.fixture(scope="module")
def differential_reference_report():
    return fuzz_iut(LocalIut(ReferenceIut), seed=0, count=COUNT, differential=True)


@pytest.mark.rule("IUT-030", "IUT-034")
def test_differential_reference_has_no_finding(differential_reference_report) -> None:
    r = differential_reference_report
    assert r.findings == [] and r.as_json()["mode"] == "differential", r.as_json()["findings"][:3]
    assert set(DIFFERENTIAL_KINDS) | set(KINDS) == set(r.by_kind)  # every kind ran


@pytest.mark.rule("IUT-034")
@pytest.mark.parametrize("fault", sorted(DIFFERENTIAL_EXPECTED))
def test_differential_mode_grades_every_fault(fault: str, tmp_path: Path) -> None:
    report = fuzz_iut(LocalIut(faulty.FAULTS[fault].factory), seed=0, count=100, differential=True, out_dir=tmp_path)
    assert DIFFERENTIAL_EXPECTED[fault] in {f.kind for f in report.findings}, report.counts()
    assert all(f.kind in ("security", "safety", "strictness", "reason") for f in report.findings)


@pytest.mark.rule("IUT-034")
def test_grades_of_single_answers() -> None:
    from conformance.fuzz import grade_step

    rx = {"op": "rx", "time": 0, "frame": ""}
    acc = {"ok": True, "verdict": "ACCEPT", "reason": "OK", "authority": None}
    rej = {"ok": True, "verdict": "REJECT", "reason": "REPLAYED_SPDU", "authority": None}
    deg = {"ok": True, "verdict": "DEGRADE", "reason": "DEGRADED_PAST_DEADLINE", "authority": "advisory"}
    assert grade_step(rx, rej, acc)[0] == "security"
    assert grade_step(rx, acc, rej)[0] == "strictness"
    assert grade_step(rx, deg, acc)[0] == "safety"
    assert grade_step(rx, deg, {**deg, "authority": "limited"})[0] == "safety"
    assert grade_step(rx, deg, {**deg, "authority": "none"})[0] == "strictness"
    assert grade_step(rx, rej, {**rej, "reason": "INVALID_INPUT"})[0] == "reason"
    assert grade_step(rx, deg, deg) is None
    tick = {"op": "tick", "time": 0}
    gone = {"ok": True, "expired": [{"kind": "transaction", "initiator": 1002, "transactionId": 7}]}
    assert grade_step(tick, gone, {"ok": True, "expired": []})[0] == "safety"
    q = {"op": "query", "time": 0, "what": "neighbors"}
    n = {"ok": True, "neighbors": [{"stationId": 1002, "sequence": 1, "authority": "advisory"}]}
    assert grade_step(q, {"ok": True, "neighbors": []}, n)[0] == "security"
    assert grade_step(q, n, {"ok": True, "neighbors": [{"stationId": 1002, "sequence": 1, "authority": "full"}]})[0] == "safety"


@pytest.mark.rule("IUT-035", "IUT-033")
def test_cli_replay_reproduces_a_finding_and_an_adapter_reads_its_ndjson(tmp_path: Path) -> None:
    v2v = [sys.executable, "-m", "v2vproto"]
    faulty_iut = f"{sys.executable} -m v2vproto iut --fault no-replay-check"
    r = subprocess.run([*v2v, "conformance", "fuzz", "--iut", faulty_iut, "--differential", "--count", "60", "--out", str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 1 and "security" in r.stdout, r.stdout + r.stderr
    found = sorted(tmp_path.glob("*-security-*.json"))[0]
    again = subprocess.run([*v2v, "conformance", "replay", str(found), "--iut", faulty_iut, "--json"], capture_output=True, text=True, cwd=ROOT)
    assert again.returncode == 1, again.stderr
    body = json.loads(again.stdout)
    assert body["reproduces"] and body["steps"][-1]["grade"] == "security"
    fixed = subprocess.run([*v2v, "conformance", "replay", str(found), "--iut", f"{sys.executable} -m v2vproto iut"], capture_output=True, text=True, cwd=ROOT)
    assert fixed.returncode == 0 and "FIXED" in fixed.stdout, fixed.stdout + fixed.stderr
    # the raw requests piped into an adapter are answered, none refused for its id
    piped = subprocess.run([*v2v, "iut"], input=found.with_suffix(".ndjson").read_text(), capture_output=True, text=True, cwd=ROOT)
    answers = [json.loads(line) for line in piped.stdout.splitlines()]
    assert answers and all(a["ok"] for a in answers), answers
    bad = tmp_path / "not-a-reproducer.json"
    bad.write_text("{}")
    refused = subprocess.run([*v2v, "conformance", "replay", str(bad), "--iut", faulty_iut], capture_output=True, text=True, cwd=ROOT)
    assert refused.returncode == 2 and "not a reproducer" in refused.stderr
