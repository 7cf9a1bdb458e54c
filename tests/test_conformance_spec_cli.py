"""``v2v spec coverage`` (rules x conformance cases) and ``v2v spec rules``."""

from __future__ import annotations

import json

from .conformance_helpers import v2v


def test_coverage_json_lists_uncovered_rules():
    proc = v2v("spec", "coverage", "--json")
    assert proc.returncode == 0
    cov = json.loads(proc.stdout)
    assert "ABL-001" in cov["uncovered"] and cov["unknown"] == []
    assert "RPL-001-a" in cov["rules"]["RPL-001"]["cases"]
    assert cov["summary"]["covered"] + cov["summary"]["uncovered"] == cov["summary"]["rules"]


def test_coverage_counts_each_party_apart():
    cov = json.loads(v2v("spec", "coverage", "--json").stdout)
    by_party = cov["summary"]["byParty"]
    assert set(by_party) == {"implementation", "adapter", "toolkit"}
    assert sum(p["rules"] for p in by_party.values()) == cov["summary"]["rules"]
    assert cov["rules"]["ABL-001"]["binds"] == "toolkit" and cov["rules"]["IUT-001"]["binds"] == "adapter"
    assert cov["rules"]["RPL-001"]["binds"] == "implementation"
    # what --check fails on: implementation rules without a case, and only those
    assert cov["uncoveredImplementation"] == [r for r in cov["uncovered"] if cov["rules"][r]["binds"] == "implementation"]
    assert "ABL-001" in cov["uncovered"] and "ABL-001" not in cov["uncoveredImplementation"]


def test_coverage_text_lists_implementation_gaps_and_all_lists_every_gap():
    cov = json.loads(v2v("spec", "coverage", "--json").stdout)
    plain = v2v("spec", "coverage", "--check")
    assert plain.returncode == (1 if cov["uncoveredImplementation"] else 0)
    assert "ABL-001" not in plain.stdout and "implementation:" in plain.stdout and "toolkit:" in plain.stdout
    for rid in cov["uncoveredImplementation"]:
        assert rid in plain.stdout
    every = v2v("spec", "coverage", "--all")
    assert every.returncode == 0 and "ABL-001" in every.stdout and "no case" in every.stdout


def test_coverage_matrix_names_cases():
    from v2vproto.cli import main

    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        from v2vproto.cli import _common

        _common.out.file = buf
        try:
            assert main(["spec", "coverage", "--matrix"]) == 0
        finally:
            _common.out.file = None  # back to sys.stdout
    assert "RPL-001-a" in buf.getvalue()


def test_spec_rules_lists_rules():
    proc = v2v("spec", "rules", "IUT-*", "--json")
    ids = [json.loads(line)["id"] for line in proc.stdout.splitlines()]
    assert proc.returncode == 0 and "IUT-001" in ids and all(i.startswith("IUT-") for i in ids)


def test_spec_rules_filters_by_party():
    proc = v2v("spec", "rules", "--binds", "adapter", "--json")
    rows = [json.loads(line) for line in proc.stdout.splitlines()]
    assert proc.returncode == 0 and rows and {r["binds"] for r in rows} == {"adapter"}
    assert {r["id"][:3] for r in rows} == {"IUT"}
