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


def test_coverage_text_and_check_exit_status():
    proc = v2v("spec", "coverage", "--check")
    assert proc.returncode == 1 and "ABL-001" in proc.stdout and "no case" in proc.stdout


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
