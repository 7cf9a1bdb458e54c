"""The case-ID scheme [IUT-021]: ``<RULE>-<suffix>``, the suffix bijective
base 26 over a..z (``z``, then ``aa``), one allocator for every builder, the
catalog's check, and selection by the new form through the command line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conformance.caseids import CaseIdError, CaseIds, case_id, check_case_ids, is_case_id, parse_case_id, sort_key, suffix, suffix_number
from conformance.cases import catalog
from conformance.model import Case, Step
from conformance.runner import select_cases

from .conformance_helpers import v2v

DATA = Path(__file__).resolve().parent / "data"
pytestmark = pytest.mark.rule("IUT-021")


def test_suffixes_are_bijective_base_26():
    assert [suffix(n) for n in (1, 2, 26, 27, 28, 52, 53, 702, 703, 18278, 18279)] == ["a", "b", "z", "aa", "ab", "az", "ba", "zz", "aaa", "zzz", "aaaa"]
    for n in range(1, 20_000):
        s = suffix(n)
        assert suffix_number(s) == n, (n, s)
    # every string of letters is the spelling of exactly one number
    for s in ("a", "q", "zz", "abc", "zzzz"):
        assert suffix(suffix_number(s)) == s
    for bad in (0, -1, True, 1.0):
        with pytest.raises(CaseIdError, match="IUT-021"):
            suffix(bad)  # type: ignore[arg-type]
    for bad in ("", "A", "a1", "ä", " a"):
        with pytest.raises(CaseIdError, match="IUT-021"):
            suffix_number(bad)


def test_ids_parse_and_sort_in_the_schemes_order():
    assert parse_case_id("PKI-001-aa") == ("PKI-001", 27)
    assert parse_case_id("TX-001-c") == ("TX-001", 3)
    assert case_id("SEC-001", 27) == "SEC-001-aa"
    for bad in ("PKI-001", "PKI-001-", "PKI-001-A", "pki-001-a", "PKI-01-a", "PKI-001-a1", "PKI-001-a-b", 7):
        assert not is_case_id(bad)  # type: ignore[arg-type]
        with pytest.raises(CaseIdError, match="not a case ID"):
            parse_case_id(bad)  # type: ignore[arg-type]
    with pytest.raises(CaseIdError):
        case_id("pki-1", 1)
    ids = ["PKI-001-b", "PKI-001-aa", "PKI-001-z", "PKI-001-ba", "PKI-001-a", "PKI-001-az", "PKI-002-a"]
    assert sorted(ids, key=sort_key) == ["PKI-001-a", "PKI-001-b", "PKI-001-z", "PKI-001-aa", "PKI-001-az", "PKI-001-ba", "PKI-002-a"]
    assert sorted(ids) != sorted(ids, key=sort_key)  # plain string order is not the scheme's


def test_the_allocator_never_runs_out():
    ids = CaseIds({"PKI-001": "y"}, taken={"PKI-001-ab"})
    assert [ids("PKI-001") for _ in range(5)] == ["PKI-001-y", "PKI-001-z", "PKI-001-aa", "PKI-001-ac", "PKI-001-ad"]
    assert ids("RPL-001") == "RPL-001-a"  # each rule apart, from the default
    fresh = CaseIds()
    got = [fresh("SEC-001") for _ in range(800)]
    assert got[:3] == ["SEC-001-a", "SEC-001-b", "SEC-001-c"] and got[25:28] == ["SEC-001-z", "SEC-001-aa", "SEC-001-ab"]
    assert got[701:703] == ["SEC-001-zz", "SEC-001-aaa"] and len(set(got)) == 800
    assert check_case_ids(got) == []
    again = CaseIds({"SEC-002": "c"})
    again.start_at("SEC-002", "g")
    assert again("SEC-002") == "SEC-002-g"


def test_the_downward_allocator_keeps_the_old_ids_and_stops_at_a():
    down = CaseIds({"PKI-022": "n"}, default="z", downward=True, taken={"TRU-001-y"})
    assert [down("TRU-001") for _ in range(3)] == ["TRU-001-z", "TRU-001-x", "TRU-001-w"]
    assert down("PKI-022") == "PKI-022-n"
    low = CaseIds({"TRU-002": "b"}, downward=True)
    assert [low("TRU-002"), low("TRU-002")] == ["TRU-002-b", "TRU-002-a"]
    with pytest.raises(CaseIdError, match="number new cases upward"):
        low("TRU-002")


def test_the_catalog_check_finds_what_breaks_the_scheme():
    letters = [f"PKI-001-{suffix(n)}" for n in range(1, 27)]
    assert check_case_ids([*letters, "PKI-001-aa", "PKI-001-ab"]) == []
    assert check_case_ids(["PKI-001-a", "PKI-001-A"]) and "not a case ID" in check_case_ids(["PKI-001-A"])[0]
    assert "duplicate case ID PKI-001-a" in check_case_ids(["PKI-001-a", "PKI-001-a"])[0]
    # past z only once a..z are all taken
    (early,) = check_case_ids(["SEC-001-a", "SEC-001-aa"])
    assert "SEC-001-aa" in early and "b, c" in early
    # ... and aa, ab, ... in order, none skipped
    (skip,) = check_case_ids([*letters, "PKI-001-ab"])
    assert "the next ID of PKI-001 past z is PKI-001-aa" in skip
    (order,) = check_case_ids([*letters, "PKI-001-ab", "PKI-001-aa"])
    assert "PKI-001-ab" in order
    # a withdrawn ID counts as taken
    assert check_case_ids([*letters[1:], "PKI-001-aa"], withdrawn=["PKI-001-a"]) == []
    assert check_case_ids([*letters[1:], "PKI-001-aa"]) != []


def test_the_catalog_keeps_every_id_it_ever_gave():
    """The IDs of main before the scheme was widened are all still there, each
    naming its rule (vendors' result files and CI baselines name them)."""
    ids = [c.id for c in catalog()]
    before = (DATA / "case-ids-611.txt").read_text(encoding="utf-8").split()
    assert len(before) == 611 and all(len(cid.rsplit("-", 1)[1]) == 1 for cid in before)
    assert set(before) <= set(ids), sorted(set(before) - set(ids))
    assert check_case_ids(ids) == []
    # the catalog uses the new form where a rule's letters ran out
    assert "PKI-001-aa" in ids and all(f"PKI-001-{suffix(n)}" in ids for n in range(1, 27))


def _case(cid: str, family: str = "f") -> Case:
    return Case(cid, family, (cid.rsplit("-", 1)[0],), "d", (Step("query", {"what": "neighbors", "time": 0}, "check", expect="neighbors: none"),))


def test_selecting_a_whole_id_selects_that_case_only():
    cases = [_case(c) for c in ("PKI-001-a", "PKI-001-aa", "PKI-001-ab", "PKI-001-b", "SEC-001-ba")]
    names = lambda pats: [c.id for c in select_cases(cases, pats)]  # noqa: E731
    assert names(["PKI-001-a"]) == ["PKI-001-a"]
    assert names(["PKI-001-aa"]) == ["PKI-001-aa"]
    assert names(["PKI-001"]) == ["PKI-001-a", "PKI-001-aa", "PKI-001-ab", "PKI-001-b"]  # the rule
    assert names(["PKI-001-a*"]) == ["PKI-001-a", "PKI-001-aa", "PKI-001-ab"]
    assert names(["PKI-001-??"]) == ["PKI-001-aa", "PKI-001-ab"]
    assert names(["PKI-001", "not PKI-001-a"]) == ["PKI-001-aa", "PKI-001-ab", "PKI-001-b"]
    assert names(["-b"]) == ["PKI-001-b", "SEC-001-ba"]  # a piece of an ID is still a substring
    assert names(["01-a"]) == ["PKI-001-a", "PKI-001-aa", "PKI-001-ab"]


def _listed(*pattern: str) -> list[str]:
    proc = v2v("conformance", "list", *pattern, "--json")
    assert proc.returncode == 0, proc.stderr
    return [json.loads(line)["id"] for line in proc.stdout.splitlines()]


def test_the_command_line_selects_the_new_form():
    assert _listed("-k", "PKI-001-aa") == ["PKI-001-aa"]
    assert _listed("-k", "PKI-001-a") == ["PKI-001-a"]
    assert _listed("-k", "PKI-001-??") == ["PKI-001-aa"]
    every = [c.id for c in select_cases(catalog(), ["PKI-001-*"])]  # as the command line selects
    assert len(every) == 27 and "PKI-001-aa" in every
    assert [c.id for c in select_cases(catalog(), ["PKI-001-*", "not PKI-001-aa"])] == [c for c in every if c != "PKI-001-aa"]
    missing = v2v("conformance", "list", "-k", "PKI-001-zz")
    assert missing.returncode == 2 and "no case matches" in missing.stderr


def test_a_run_names_the_new_form_in_its_reports(tmp_path: Path):
    from .conformance_helpers import iut_command_text

    report = tmp_path / "r.json"
    proc = v2v("conformance", "run", "--iut", iut_command_text(), "-k", "PKI-001-aa", "-k", "PKI-001-a", "--strict", "--json", str(report), "--no-progress", "--workers", "1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    body = json.loads(report.read_text(encoding="utf-8"))
    ids = [c["id"] for c in body["results"]]
    assert sorted(ids) == ["PKI-001-a", "PKI-001-aa"]
    assert all(c["verdict"] == "PASS" for c in body["results"])


def test_the_summary_lists_cases_in_the_schemes_order():
    import io

    from rich.console import Console

    from conformance.model import Result, Verdict
    from conformance.report import print_summary
    from conformance.runner import RunResult

    run = RunResult("iut", {}, [], True)
    for cid in ("PKI-001-aa", "PKI-001-b", "PKI-001-z", "PKI-001-ab"):
        run.results.append(Result(cid, "f", ("PKI-001",), "d", Verdict.FAIL, "m"))
    buf = io.StringIO()
    print_summary(run, Console(file=buf, width=120, color_system=None))
    text = buf.getvalue()
    assert [text.index(c + " ") for c in ("PKI-001-b", "PKI-001-z", "PKI-001-aa", "PKI-001-ab")] == sorted(text.index(c + " ") for c in ("PKI-001-b", "PKI-001-z", "PKI-001-aa", "PKI-001-ab"))
