"""The runner end to end, against real subprocesses: the reference IUT
passes every case; reports (JUnit, JSON, HTML); -k selection; exit codes;
the TCP transport; a crashing or hanging IUT costs one case (ERROR) and is
restarted; the worked example adapter passes."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conformance.adapter import ProcessIut, TcpIut
from conformance.cases import catalog, configure_for, tx_checker
from conformance.model import Verdict
from conformance.runner import run_cases, select_cases

from .conformance_helpers import ROOT, env, iut_command, iut_command_text, v2v

pytestmark = pytest.mark.rule("IUT-002", "IUT-020")


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    """One full CLI run against the reference IUT, shared by the assertions."""
    d = tmp_path_factory.mktemp("ref")
    t0 = time.monotonic()
    proc = v2v("conformance", "run", "--iut", iut_command_text(), "--junit", str(d / "r.xml"), "--json", str(d / "r.json"), "--html", str(d / "r.html"))
    return proc, d, time.monotonic() - t0


def test_reference_iut_passes_every_case_and_exits_0(reference_run):
    proc, d, _ = reference_run
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    report = json.loads((d / "r.json").read_text())
    assert report["summary"]["total"] == len(catalog())
    assert report["summary"]["PASS"] == len(catalog()) and report["summary"]["ok"] is True
    assert "PASSED" in proc.stdout
    assert "Traceback" not in proc.stderr


def test_the_family_summary_shows_every_family_name_whole_in_80_columns(reference_run):
    # the subprocess's stdout is not a terminal: rich lays it out in 80 columns
    proc, _, _ = reference_run
    table = proc.stdout[proc.stdout.index("by family"):]
    rows = {line.split("│")[1].strip() for line in table.splitlines() if line.startswith("│")}
    assert rows == {c.family for c in catalog()}
    assert "INCONCLUSIVE" not in table  # a column no case of this run has is left out
    assert max(len(line) for line in table.splitlines() if line[:1] in "┏┃┡│└") <= 80


def test_junit_is_valid_and_counts_match(reference_run):
    _, d, _ = reference_run
    root = ET.parse(d / "r.xml").getroot()
    assert root.tag == "testsuites"
    cases = root.findall("./testsuite/testcase")
    assert len(cases) == int(root.get("tests")) == len(catalog())
    assert root.get("failures") == "0" and root.get("errors") == "0"
    for suite in root.findall("testsuite"):
        assert int(suite.get("tests")) == len(suite.findall("testcase"))
    names = {c.get("name") for c in cases}
    assert "RPL-001-a" in names and all(c.get("classname", "").startswith("conformance.") for c in cases)


def test_html_report_is_one_page(reference_run):
    _, d, _ = reference_run
    text = (d / "r.html").read_text()
    assert text.startswith("<!DOCTYPE html>") and "RPL-001-a" in text and "PASSED" in text


def test_fault_run_writes_failures_with_evidence(tmp_path):
    proc = v2v("conformance", "run", "--iut", iut_command_text("--fault", "no-replay-check"), "-k", "RPL-001-a", "--junit", str(tmp_path / "f.xml"), "--json", str(tmp_path / "f.json"))
    assert proc.returncode == 1
    (result,) = json.loads((tmp_path / "f.json").read_text())["results"]
    assert result["verdict"] == "FAIL" and "RPL-001" in result["evidence"]["violated"]
    sent = [e["request"] for e in result["evidence"]["exchanges"] if e["request"]["op"] == "rx"]
    assert sent[0]["frame"] == sent[1]["frame"]  # the frames sent
    last = result["evidence"]["exchanges"][-1]
    assert last["expected"]["reason"] == "REPLAYED_SPDU" and last["observed"]["verdict"] == "ACCEPT"
    root = ET.parse(tmp_path / "f.xml").getroot()
    (failure,) = root.iter("failure")
    assert "REPLAYED_SPDU" in failure.text


def test_k_selects_by_id_glob_family_and_rule():
    cases = catalog()
    assert [c.id for c in select_cases(cases, ["RPL-001-a"])] == ["RPL-001-a"]
    assert {c.family for c in select_cases(cases, ["degrade"])} == {"degrade"}
    assert all(c.id.startswith("SEQ-") for c in select_cases(cases, ["SEQ-*"]))
    by_rule = select_cases(cases, ["GEN-003"])
    assert by_rule and all("GEN-003" in c.rules for c in by_rule)
    assert not any(c.family == "scenario" for c in select_cases(cases, ["not scenario"]))
    proc = v2v("conformance", "list", "-k", "RPL-*", "--json")
    ids = [json.loads(line)["id"] for line in proc.stdout.splitlines()]
    assert proc.returncode == 0 and ids and all(i.startswith("RPL-") for i in ids)


def test_usage_errors_exit_2_without_traceback():
    for args in (("conformance", "list", "-k", "NOPE-999-z"), ("conformance", "run", "--iut-tcp", "localhost"), ("iut", "--fault", "no-such-fault")):
        proc = v2v(*args)
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        assert "error:" in proc.stderr and "Traceback" not in proc.stderr


def test_report_files_are_not_overwritten_without_force(tmp_path):
    target = tmp_path / "r.json"
    target.write_text("keep")
    proc = v2v("conformance", "run", "--iut", iut_command_text(), "-k", "SEC-030-a", "--json", str(target))
    assert proc.returncode == 2 and target.read_text() == "keep"


@pytest.mark.rule("IUT-002")
def test_tcp_transport_on_loopback():
    server = subprocess.Popen(iut_command("--listen", "127.0.0.1:0"), stderr=subprocess.PIPE, text=True, env=env(), cwd=ROOT)
    try:
        line = server.stderr.readline()
        assert line.startswith("listening on 127.0.0.1:"), line
        port = int(line.rsplit(":", 1)[1])
        cases = select_cases(catalog(), ["replay"])
        run = run_cases(cases, TcpIut("127.0.0.1", port), configure=configure_for, tx_checker=tx_checker)
        assert [r.verdict for r in run.results] == [Verdict.PASS] * len(cases)
        proc = v2v("conformance", "run", "--iut-tcp", f"127.0.0.1:{port}", "-k", "SEC-030-a")
        assert proc.returncode == 0, proc.stdout
    finally:
        server.kill()
        server.wait()


MISBEHAVING = textwrap.dedent(
    """
    import json, sys, time
    from conformance.iut import ReferenceIut

    mode = sys.argv[1]
    iut = ReferenceIut()
    for line in sys.stdin:
        req = json.loads(line)
        if mode == "slow" and req["op"] == "rx" and req["frame"] != FRAME:
            time.sleep(1.5)
        if req["op"] == "rx" and req["frame"] == FRAME:
            if mode == "crash":
                sys.stderr.write("boom: simulated crash\\n"); sys.stderr.flush()
                sys.exit(3)
            if mode == "hang":
                time.sleep(3600)
            if mode == "garbage":
                sys.stdout.write("this is not json\\n"); sys.stdout.flush(); continue
        sys.stdout.write(json.dumps(iut.handle(req)) + "\\n"); sys.stdout.flush()
    """
)


@pytest.mark.rule("IUT-006")
@pytest.mark.parametrize("mode", ["crash", "hang", "garbage"])
def test_a_crashing_hanging_or_garbling_iut_gets_error_and_is_restarted(tmp_path, mode):
    cases = select_cases(catalog(), ["SEC-030-a", "SEC-030-b", "RPL-001-a"])
    victim = next(c for c in cases if c.id == "SEC-030-b")
    frame = victim.steps[0].fields["frame"]
    script = tmp_path / "bad_iut.py"
    script.write_text(f"FRAME = {frame!r}\n" + MISBEHAVING)
    # Bounds that hold on a loaded machine and still fail on the bug: every
    # request of the cases that behave has the default 5 s and every case 60 s
    # (they need milliseconds), and the hang is an hour, so only the request
    # timeout can end it: its message names the 5 s.
    iut = ProcessIut([sys.executable, str(script), mode], request_timeout=5.0, cwd=str(ROOT), env=env())
    run = run_cases(cases, iut, configure=configure_for, tx_checker=tx_checker, case_timeout=60.0)
    verdicts = {r.case_id: r.verdict for r in run.results}
    assert verdicts == {"SEC-030-a": Verdict.PASS, "SEC-030-b": Verdict.ERROR, "RPL-001-a": Verdict.PASS}, [r.message for r in run.results]
    assert run.restarts == 1
    err = next(r for r in run.results if r.verdict is Verdict.ERROR)
    assert {"crash": "crash", "hang": "timeout: no response within 5 s", "garbage": "protocol"}[mode] in err.message
    if mode == "crash":
        assert "boom: simulated crash" in err.stderr and "exit status 3" in err.message
    # the request in flight when the IUT died is the last exchange of the evidence
    in_flight = err.to_json()["evidence"]["exchanges"][-1]
    assert in_flight["request"]["op"] == "rx" and in_flight["request"]["frame"] == frame
    assert in_flight["observed"] is None and in_flight["outcome"] == "error"
    assert not iut.pid  # the last process was shut down


@pytest.mark.rule("IUT-006")
def test_the_per_case_timeout_bounds_a_slow_iut(tmp_path):
    cases = select_cases(catalog(), ["RPL-004-a", "SEC-030-a"])  # 9 frames, then 1
    quick_frame = next(c for c in cases if c.id == "SEC-030-a").steps[0].fields["frame"]
    script = tmp_path / "slow_iut.py"
    script.write_text(f"FRAME = {quick_frame!r}\n" + MISBEHAVING)  # 1.5 s per frame, but the quick case's
    iut = ProcessIut([sys.executable, str(script), "slow"], request_timeout=5.0, cwd=str(ROOT), env=env())
    run = run_cases(cases, iut, configure=configure_for, tx_checker=tx_checker, case_timeout=4.0)
    by_id = {r.case_id: r for r in run.results}
    slow, quick = by_id["RPL-004-a"], by_id["SEC-030-a"]
    assert slow.verdict is Verdict.ERROR and "timeout" in slow.message, slow.message
    # bounded by the 4 s case timeout: without it the nine frames take 13.5 s
    # (no request reaches its 5 s); 6 s of slack absorb a loaded machine
    assert slow.duration < 10.0
    # the quick case has no sleep and 4 s for three requests of milliseconds
    assert quick.verdict is Verdict.PASS, quick.message


def test_a_missing_iut_command_is_one_line_not_traceback():
    proc = v2v("conformance", "run", "--iut", "/nonexistent/iut-binary", "-k", "SEC-030-a")
    assert proc.returncode == 2 and "command not found" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.rule("IUT-011")
def test_undeclared_capabilities_make_cases_unsupported(tmp_path):
    script = tmp_path / "rx_only.py"
    script.write_text(
        "import sys\nfrom conformance.iut import ReferenceIut, serve_stdio\n"
        "class RxOnly(ReferenceIut):\n    capabilities = ('rx.beacon', 'rx.coordination', 'query.neighbors', 'query.transactions')\n"
        "sys.exit(serve_stdio(RxOnly))\n"
    )
    cases = select_cases(catalog(), ["TX-003-a", "SEC-030-a", "DEG-001-a"])
    run = run_cases(cases, ProcessIut([sys.executable, str(script)], cwd=str(ROOT), env=env()), configure=configure_for, tx_checker=tx_checker)
    assert {r.case_id: r.verdict for r in run.results} == {"TX-003-a": Verdict.UNSUPPORTED, "SEC-030-a": Verdict.PASS, "DEG-001-a": Verdict.UNSUPPORTED}
    assert run.ok


@pytest.mark.rule("IUT-010", "IUT-011")
def test_a_case_requires_what_its_steps_need_and_is_skipped_before_any_request(tmp_path):
    # every case requires the capability of each of its steps, whatever its builder declared
    for case in catalog():
        for step in case.steps:
            if step.op == "query":
                assert f"query.{step.fields['what']}" in case.requires, case.id
            if step.op == "tick":
                assert "timers" in case.requires, case.id
    log = tmp_path / "requests.log"
    script = tmp_path / "no_query.py"
    script.write_text(
        "import sys\nfrom conformance.iut import ReferenceIut, serve_stdio\n"
        "class NoQuery(ReferenceIut):\n    capabilities = ('rx.beacon', 'rx.coordination')\n"
        "    def handle(self, msg):\n"
        f"        open({str(log)!r}, 'a').write(msg.get('op', '?') + '\\n')\n"
        "        return super().handle(msg)\n"
        "sys.exit(serve_stdio(NoQuery))\n"
    )
    (case,) = select_cases(catalog(), ["SEC-002-a"])  # a REJECT, then the neighbour table is read
    assert [s.op for s in case.steps][-1] == "query" and "query.neighbors" in case.requires
    run = run_cases([case], ProcessIut([sys.executable, str(script)], cwd=str(ROOT), env=env()), configure=configure_for, tx_checker=tx_checker)
    (result,) = run.results
    assert result.verdict is Verdict.UNSUPPORTED and "query.neighbors" in result.message
    assert "rx" not in log.read_text().split()  # skipped up front: no frame was sent


@pytest.mark.rule("IUT-014")
def test_strict_turns_a_different_reason_into_fail():
    # no-replay-check rejects a replayed PROPOSE by the lifecycle instead: NON-STRICT, FAIL with --strict
    cases = select_cases(catalog(), ["RPL-001-c"])
    verdicts = []
    for strict in (False, True):
        iut = ProcessIut(iut_command("--fault", "no-replay-check"), env=env(), cwd=str(ROOT))
        run = run_cases(cases, iut, configure=configure_for, tx_checker=tx_checker, strict=strict)
        verdicts.append((run.results[0].verdict, run.ok))
    assert verdicts == [(Verdict.NON_STRICT, True), (Verdict.FAIL, False)]


def test_the_example_vendor_adapter_passes(tmp_path):
    adapter = ROOT / "conformance" / "examples" / "adapter_example.py"
    run = run_cases(catalog(), ProcessIut([sys.executable, str(adapter)], cwd=str(tmp_path), env=env()), configure=configure_for, tx_checker=tx_checker)
    bad = [(r.case_id, r.verdict.value, r.message) for r in run.results if r.verdict is not Verdict.PASS]
    assert bad == []


@pytest.mark.rule("IUT-020", "IUT-014")
def test_a_run_whose_only_deviation_is_non_strict_passes_and_lists_both_reasons(tmp_path):
    """NON-STRICT alone: exit 0, PASSED, and the case listed with the reason
    received and the reason expected; with --strict the same run fails."""
    from .conformance_helpers import iut_command_text, v2v

    faulty = iut_command_text("--fault", "psid-ignored")
    report = tmp_path / "r.json"
    lenient = v2v("conformance", "run", "--iut", faulty, "-k", "SEC-030-c", "--no-progress", "--json", str(report))
    assert lenient.returncode == 0, lenient.stdout + lenient.stderr
    assert "PASSED" in lenient.stdout and "NON-STRICT" in lenient.stdout and "SEC-030-c" in lenient.stdout
    (result,) = json.loads(report.read_text())["results"]
    assert result["verdict"] == "NON-STRICT"
    assert "CRYPTO_VERIFICATION_FAILURE" in result["message"] and "UNAUTHORIZED_PSID" in result["message"]
    strict = v2v("conformance", "run", "--iut", faulty, "-k", "SEC-030-c", "--no-progress", "--strict")
    assert strict.returncode == 1 and "FAILED" in strict.stdout


def test_the_readme_example_adapter_runs_from_any_directory(tmp_path):
    # the README's command, from a directory that is not the checkout and
    # without the checkout on PYTHONPATH (the installed package is enough)
    e = {k: v for k, v in env().items() if k != "PYTHONPATH"}
    cmd = [sys.executable, "-m", "v2vproto.cli", "conformance", "run", "--iut", f"{sys.executable} -m conformance.examples.adapter_example", "-k", "SEC-030-a", "-k", "RPL-001-a"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=e, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0 and "PASSED: 2 cases" in proc.stdout, proc.stdout[-2000:] + proc.stderr[-2000:]
    copy = subprocess.run([sys.executable, "-m", "conformance.examples.adapter_example", "--print-source"], capture_output=True, text=True, env=e, cwd=tmp_path, timeout=60)
    (tmp_path / "my_adapter.py").write_text(copy.stdout)
    proc = subprocess.run([*cmd[:6], f"{sys.executable} my_adapter.py", *cmd[7:]], capture_output=True, text=True, env=e, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
