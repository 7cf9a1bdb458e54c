"""Self-test: every faulty IUT is caught, by exactly the cases declared
beside it in conformance/faulty.py.

The exact sets are checked in process (the real runner over an in-process
transport, fast); the subprocess check runs each faulty ``v2v iut --fault``
on its expected-failing cases plus a few it must pass, and checks the exit
status."""

from __future__ import annotations

import json

import pytest

from conformance.adapter import LocalIut, ProcessIut
from conformance.cases import catalog, configure_for, tx_checker
from conformance.faulty import FAULTS
from conformance.iut import ReferenceIut
from conformance.model import Verdict
from conformance.runner import run_cases, select_cases

from .conformance_helpers import ROOT, env, iut_command, iut_command_text, v2v


def test_there_are_at_least_eight_faults_each_breaking_named_rules():
    from v2vproto.spec_rules import load_rules

    rules = load_rules()
    ids = {c.id for c in catalog()}
    assert len(FAULTS) >= 8
    for fault in FAULTS.values():
        assert fault.expected_failures and set(fault.expected_failures) <= ids, fault.name
        assert all(r in rules for r in fault.rules), fault.name


def test_reference_passes_every_case_in_process():
    run = run_cases(catalog(), LocalIut(ReferenceIut), configure=configure_for, tx_checker=tx_checker)
    assert [r.case_id for r in run.results if r.verdict is not Verdict.PASS] == []


@pytest.mark.parametrize("name", list(FAULTS))
def test_fault_fails_exactly_its_expected_cases(name):
    fault = FAULTS[name]
    run = run_cases(catalog(), LocalIut(fault.factory), configure=configure_for, tx_checker=tx_checker)
    failed = sorted(r.case_id for r in run.results if r.verdict is Verdict.FAIL)
    assert failed == sorted(fault.expected_failures)
    assert not run.ok
    assert not any(r.verdict is Verdict.ERROR for r in run.results)


@pytest.mark.parametrize("name", list(FAULTS))
def test_fault_subprocess_fails_its_expected_cases(name):
    """``v2v iut --fault NAME`` as a real subprocess, on its expected-failing
    cases plus two it must pass."""
    fault = FAULTS[name]
    cases = select_cases(catalog(), [*fault.expected_failures, "SEC-030-a", "LIF-001-a"])
    run = run_cases(cases, ProcessIut(iut_command("--fault", name), env=env(), cwd=str(ROOT)), configure=configure_for, tx_checker=tx_checker)
    verdicts = {r.case_id: r.verdict for r in run.results}
    assert {c for c, v in verdicts.items() if v is Verdict.FAIL} == set(fault.expected_failures)
    assert verdicts["SEC-030-a"] is Verdict.PASS and verdicts["LIF-001-a"] is Verdict.PASS
    assert run.restarts == 0


@pytest.mark.parametrize("name", ["commitments-never-expire", "always-digest"])
def test_faulty_iut_makes_the_cli_exit_non_zero(name, tmp_path):
    fault = FAULTS[name]
    proc = v2v("conformance", "run", "--iut", iut_command_text("--fault", name), *[a for c in fault.expected_failures for a in ("-k", c)], "--json", str(tmp_path / "r.json"))
    assert proc.returncode == 1, proc.stdout[-2000:]
    results = {r["id"]: r["verdict"] for r in json.loads((tmp_path / "r.json").read_text())["results"]}
    assert {c for c, v in results.items() if v == "FAIL"} == set(fault.expected_failures)


def test_list_faults_shows_every_fault_and_its_cases():
    proc = v2v("iut", "--list-faults", "--json")
    assert proc.returncode == 0
    listed = {json.loads(line)["name"]: json.loads(line)["expectedFailures"] for line in proc.stdout.splitlines()}
    assert listed == {f.name: list(f.expected_failures) for f in FAULTS.values()}
