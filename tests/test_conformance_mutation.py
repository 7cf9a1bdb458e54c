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


def test_every_scope_exclusion_leaves_out_something():
    """An exclusion naming a function that does not exist (renamed, deleted,
    misspelt) is refused, so SCOPE says what it really leaves out."""
    assert mutation.scope_problems() == []


def test_a_scope_exclusion_that_matches_nothing_is_refused(monkeypatch):
    module = "v2vproto.security.trust"
    monkeypatch.setitem(mutation.SCOPE, module, (*mutation.SCOPE[module], "TrustStore.from_directory"))
    with pytest.raises(mutation.ScopeError, match=r"'TrustStore\.from_directory' names no function of v2vproto/security/trust\.py"):
        mutation.enumerate_mutants([module])
    problems = mutation.scope_problems([module])
    assert len(problems) == 1 and "from_directory" in problems[0]
    # a text exclusion in a real function whose text matches no mutant
    monkeypatch.setitem(mutation.SCOPE, module, ("<module> | *no such text*",))
    with pytest.raises(mutation.ScopeError, match="matches no mutant"):
        mutation.enumerate_mutants([module])


def test_the_cli_refuses_a_scope_exclusion_that_matches_nothing(monkeypatch, capsys):
    from v2vproto.cli import main

    monkeypatch.setitem(mutation.SCOPE, "v2vproto.station.degrade", ("no_such_function",))
    assert main(["conformance", "mutate", "--list", "--file", "*/degrade.py"]) == 2
    assert "'no_such_function' names no function of v2vproto/station/degrade.py" in capsys.readouterr().err


def test_exclusions_leave_out_signature_defaults_and_single_arguments():
    """A function left out takes its parameters' defaults with it; a text
    exclusion takes only the mutants its glob names: the check table's step
    numbers, not the table; ChainResult's repr=False, not its init=False."""
    certs = mutation.enumerate_mutants(["v2vproto.security.certificates"])
    assert not [m for m in certs if m.original in ("crl_series: int = 0,", "deterministic: bool = True,")]
    everything = mutation.enumerate_mutants(["v2vproto.security.certificates"], exclude=False)
    assert [m for m in everything if m.original == "crl_series: int = 0,"]
    checks = mutation.enumerate_mutants(["v2vproto.station.checks"])
    assert not [m for m in checks if m.original.startswith('Check("')]
    assert [m for m in checks if m.function == "_commit"]
    trust = [m for m in mutation.enumerate_mutants(["v2vproto.security.trust"]) if m.original.startswith("cached_keys:")]
    assert sorted(m.nth for m in trust) == [0, 2]  # init=False and compare=False stay; repr=False is out


def test_a_per_file_run_reports_stale_equivalents_of_its_file(tmp_path):
    """The equivalents of the files a --file run mutates are checked there
    too (the full run checks all of them)."""
    eq = tmp_path / "eq.toml"
    eq.write_text(
        '[[equivalent]]\nfile = "v2vproto/station/lifecycle.py"\nfunction = "_refusal"\noperator = "core/AddNot"\n'
        'original = "if state in NO_SUCH_TEXT:"\nnth = 0\nmutated = "x"\nreason = "a stale entry: it names no mutant of the file"\n'
        '[[equivalent]]\nfile = "v2vproto/station/degrade.py"\nfunction = "nothing"\noperator = "core/AddNot"\n'
        'original = "nothing"\nnth = 0\nmutated = "x"\nreason = "stale, but of a file this run does not mutate"\n'
    )
    report = mutation.run_mutation(modules=["v2vproto.station.lifecycle"], equivalents_path=eq, case_patterns=["LIF-001-a"], sample=1)
    assert [e["original"] for e in report.stale_equivalents] == ["if state in NO_SUCH_TEXT:"]


@pytest.mark.slow
def test_what_scope_leaves_out_no_request_runs(monkeypatch):
    """SCOPE's claim, checked: no case's requests run a line of a function it
    leaves out (the baseline trace the tool uses for "reaches"), and the
    values it leaves out of module-level code (the check table's step
    numbers, the repr of certificates and chain results) are read by no
    request.  config.py's module body is left out for another reason: the
    defaults are the runner's, every configure request carries every
    parameter [IUT-012]."""
    from v2vproto.security import certificates, trust
    from v2vproto.station import checks

    reads: list[str] = []
    step = checks.Check.__dict__["step"]
    monkeypatch.setattr(checks.Check, "step", property(lambda self: reads.append("Check.step") or step.__get__(self, checks.Check)))
    for cls in (certificates.Certificate, certificates.Credential, trust.ChainResult):
        real = cls.__repr__
        monkeypatch.setattr(cls, "__repr__", lambda self, real=real, name=cls.__name__: reads.append(f"{name}.__repr__") or real(self))
    cases = catalog()
    modules = list(mutation.SCOPE)
    hits, _ = mutation.baseline(cases, modules)
    assert reads == []
    kept = {m.key for m in mutation.enumerate_mutants()}
    left_out = [m for m in mutation.enumerate_mutants(exclude=False) if m.key not in kept]
    fmaps = {m.module: mutation._FunctionMap.build(mutation._source(m.module)) for m in left_out}
    by_function: dict[tuple[str, str], set[int]] = {}
    for m in left_out:
        fmap = fmaps[m.module]
        owner = m.function if not m.import_time else fmap.signature_of(m.line)
        if owner is None:  # module-level code: a text exclusion, or config.py's defaults
            assert m.path == "v2vproto/station/config.py" or m.original.startswith('Check("') or "repr=False" in m.original, m.ident
            continue
        span = next(s for s in fmap.spans if s[2] == owner)
        by_function[(m.module, owner)] = set(range(span[0], span[1] + 1))
    assert len(by_function) >= 30
    run = {key for key, lines in by_function.items() if any(hits[c.id].get(key[0], set()) & lines for c in cases)}
    assert run == set()


def test_a_star_that_is_no_multiplication_makes_no_mutant():
    """parso calls a keyword-only marker's ``*`` an operator, and cosmic-ray
    would make it ``//``: source that does not compile, counted killed at
    import.  Only real multiplications are mutated, and each compiles."""
    stars = [m for m in mutation.enumerate_mutants() if m.operator == "core/ReplaceBinaryOperator_Mul_FloorDiv"]
    assert stars
    for m in stars:
        compile(mutation._mutated_source(mutation._source(m.module), m.operator, m.occurrence), m.path, "exec")
    trust = mutation.enumerate_mutants(["v2vproto.security.trust"])
    assert not [m for m in trust if m.operator == "core/ReplaceBinaryOperator_Mul_FloorDiv" and m.original == "*,"]
