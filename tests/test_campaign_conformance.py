"""The conformance task: the suite against an IUT command, verdicts counted
per run (the reference IUT passes, a deliberately faulty one is caught)."""

from __future__ import annotations

import sys

from v2vproto.campaign.tasks import execute
from v2vproto.campaign.spec import parse_spec


def cell(*iut_args):
    iut = ", ".join(repr(a) for a in [sys.executable, "-m", "v2vproto", "iut", *iut_args])
    spec = parse_spec(
        f"""
[campaign]
name = "c"
task = "conformance"
duration = 1.0
[grid]
scenario = ["mixed"]
density = [100]
impairment = ["N0"]
seeds = 1
[conformance]
iut = [{iut}]
cases = ["RPL-001-*"]
timeout = 10.0
"""
    )
    (only,) = spec.cells()
    return only


def test_reference_iut_passes_and_faulty_iut_is_caught():
    good = execute(cell())
    assert good["status"] == "ok", good["error"]
    assert good["cases"] >= 2 and good["passed"] == good["cases"] and good["failed"] == 0
    bad = execute(cell("--fault", "no-replay-check"))
    assert bad["status"] == "ok" and bad["cases"] == good["cases"]
    assert bad["failed"] >= 1


def test_no_matching_case_is_an_error_row():
    c = cell()
    from dataclasses import replace

    row = execute(replace(c, cases=("NO-SUCH-*",)))
    assert row["status"] == "error" and "no conformance case matches" in row["error"]
