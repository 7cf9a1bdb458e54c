"""Mutation analysis of the reference (``v2v conformance mutate``): mutants
are made by cosmic-ray, run in process against the suite, and only the IUT
ever runs mutated code.  CI runs a small bounded sample; the full run is the
documented command (README, "Mutation analysis")."""

from __future__ import annotations

import json
import sys

import pytest

pytest.importorskip("cosmic_ray")

from conformance import mutation
from conformance.adapter import LocalIut
from conformance.cases import catalog, configure_for, tx_checker
from conformance.iut import ReferenceIut
from conformance.model import Verdict
from conformance.runner import run_cases, select_cases

from .conformance_helpers import v2v


def _mutant(module: str, operator: str, original: str) -> mutation.Mutant:
    found = [m for m in mutation.enumerate_mutants([module]) if m.operator == operator and m.original == original]
    assert found, (module, operator, original)
    return found[0]


def test_a_mutant_runs_only_in_the_iut_never_in_the_oracle():
    """The replay check negated: the mutant IUT fails the replay case, the
    reference beside it (same process, same moment) passes, and the real
    module is back in sys.modules after every request."""
    real = sys.modules["v2vproto.station.replay"]
    m = _mutant("v2vproto.station.replay", "core/AddNot", "if (kind, generation_time, seq) in mem.keys:")
    source = mutation._mutated_source(mutation._source(m.module), m.operator, m.occurrence)
    assert "if not (kind, generation_time, seq) in mem.keys:" in source
    shadow = mutation.Shadow(m.module, source)
    assert "v2vproto.station.station" in shadow.names and "conformance.iut" in shadow.names
    cases = select_cases(catalog(), ["RPL-001-a"])
    mutant_run = run_cases(cases, mutation.MutantIut(shadow), configure=configure_for, tx_checker=tx_checker, strict=True)
    assert sys.modules["v2vproto.station.replay"] is real
    reference_run = run_cases(cases, LocalIut(ReferenceIut), configure=configure_for, tx_checker=tx_checker, strict=True)
    assert reference_run.results[0].verdict is Verdict.PASS
    assert mutant_run.results[0].verdict is Verdict.FAIL


def test_mutants_have_stable_keys_and_cite_rules():
    mutants = mutation.enumerate_mutants()
    assert len(mutants) > 500
    keys = [m.key for m in mutants]
    assert len(set(keys)) == len(keys)
    assert {m.path for m in mutants} >= {"v2vproto/station/station.py", "v2vproto/security/trust.py", "conformance/iut.py"}
    assert any(m.rules for m in mutants)


def test_every_equivalent_names_a_mutant_and_gives_a_reason():
    equivalents = mutation.load_equivalents()
    mutants = mutation.enumerate_mutants()
    stale = [e for e in equivalents.values() if not any(mutation._matches(e, m) for m in mutants)]
    assert stale == []
    assert all(len(e.reason) > 20 for e in equivalents.values())


def test_cli_sample_reports_per_file_and_rule_as_table_and_json(tmp_path):
    out = tmp_path / "m.json"
    p = v2v("conformance", "mutate", "--sample", "12", "--seed", "5", "--min-score", "0", "--no-progress", "--json", str(out), timeout=300)
    assert p.returncode == 0, p.stderr
    assert "mutants by file" in p.stdout and "mutants by rule" in p.stdout and "mutation score" in p.stdout
    report = json.loads(out.read_text())
    s = report["summary"]
    assert s["mutants"] == 12 and s["sampled"] is True and s["totalMutants"] > 500
    assert s["killed"] + s["survived"] + s["equivalent"] == 12
    assert sum(f["mutants"] for f in report["byFile"].values()) == 12
    for m in report["mutants"]:
        assert m["status"] in ("killed", "survived", "equivalent")
        if m["status"] == "killed":
            assert m["killedBy"]


def test_cli_one_mutant_killed_by_a_named_case(tmp_path):
    """The tactical deadline compared with >= instead of >: the boundary
    case at exactly the deadline kills it."""
    m = next(
        mm
        for mm in mutation.enumerate_mutants(["v2vproto.station.degrade"])
        if mm.operator.startswith("core/ReplaceComparisonOperator_Gt_GtE") and "deadline" in mm.original
    )
    out = tmp_path / "one.json"
    p = v2v("conformance", "mutate", "--mutant", m.ident, "--no-progress", "--json", str(out), timeout=300)
    report = json.loads(out.read_text())
    assert [r["status"] for r in report["mutants"]] == ["killed"], p.stdout
    assert p.returncode == 0


def test_cli_without_matching_file_is_a_usage_error():
    p = v2v("conformance", "mutate", "--file", "*/nothing.py")
    assert p.returncode == 2 and "no mutated file matches" in p.stderr
