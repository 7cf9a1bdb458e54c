"""Resuming a campaign after its link profile's values changed [CMP-006]:
rows that ran with other values are stale, their cells run again, the run
says so, and the stale rows stay in the table.  Through ``v2v campaign``.

The profile's values are changed the way ``tools/calibrate_link.py`` does it
(the ``CALIBRATED`` table in place); the local pool's workers fork after the
change, as they do for that tool.
"""

from __future__ import annotations

import json
import re

import pytest

from v2vproto.campaign import calibration
from v2vproto.campaign.results import read_results
from v2vproto.campaign.spec import key_link_fingerprint, parse_spec, run_key
from v2vproto.campaign.tasks import execute
from v2vproto.cli import main

#: Two tiny replay cells (4 aircraft, 1 s each) and one conformance-free grid.
TINY = """
[campaign]
name = "tiny-link"
duration = 1.0
aircraft = 4
link = "calibrated"
[grid]
scenario = ["crossing"]
density = [150]
impairment = ["N1", "N3"]
seeds = 1
"""


def _run(capsys, *argv):
    code = main(list(argv))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


@pytest.fixture
def campaign(tmp_path):
    spec = tmp_path / "c.toml"
    spec.write_text(TINY)
    return str(spec), str(tmp_path / "r.csv")


@pytest.mark.rule("CMP-002", "CMP-006")
def test_a_recalibrated_profile_reruns_the_stale_rows_and_keeps_them(campaign, capsys, monkeypatch):
    spec, results = campaign
    code, out, err = _run(capsys, "campaign", "run", spec, "-o", results, "--workers", "1", "--json")
    assert code == 0 and json.loads(out)["ran"] == 2
    before = open(results, encoding="utf-8").read()
    keys = [r["cell"] for r in read_results(results)[1]]
    assert all(re.search(r"/calibrated/link[0-9a-f]{10}$", k) for k in keys), keys

    # unchanged profile: nothing runs again, nothing is called stale
    code, out, err = _run(capsys, "campaign", "run", spec, "-o", results, "--workers", "1", "--json")
    summary = json.loads(out)
    assert code == 0 and summary["ran"] == 0 and summary["skipped"] == 2 and summary["stale"] == 0
    assert "stale" not in err and "other values" not in err

    # the profile is recalibrated: same name, other values
    monkeypatch.setitem(calibration.CALIBRATED, "floor_loss", 0.5)
    code, out, err = _run(capsys, "campaign", "run", spec, "-o", results, "--dry-run")
    listed = [line.split() for line in out.splitlines()]
    assert code == 0 and [mark for mark, _ in listed] == ["stale", "stale"]
    assert [run_key(k) for _, k in listed] == [run_key(k) for k in keys]
    assert not {k for _, k in listed} & set(keys)  # the keys name the new values
    assert "has 2 stale rows" in err and "would run again" in err and "2 of them stale" in err

    code, out, err = _run(capsys, "campaign", "run", spec, "-o", results, "--workers", "1", "--json")
    summary = json.loads(out)
    assert code == 0 and summary["ran"] == 2 and summary["skipped"] == 0
    assert summary["stale"] == 2 and summary["stale_rows"] == 2 and summary["stale_unfingerprinted"] == 0
    assert f"{results} has 2 stale rows: 2 ran with other values of their link profile" in err
    assert "recalibrated" in err and "stale rows stay in the file" in err

    # the old rows are still there, byte for byte, and the new ones follow
    after = open(results, encoding="utf-8").read()
    assert after.startswith(before)
    _, rows = read_results(results, dedupe=False)
    assert len(rows) == 4
    old, new = rows[:2], rows[2:]
    assert [run_key(r["cell"]) for r in old] == [run_key(r["cell"]) for r in new]
    assert all(key_link_fingerprint(a["cell"]) != key_link_fingerprint(b["cell"]) for a, b in zip(old, new))
    assert sum(r["prr"] for r in new) < sum(r["prr"] for r in old)  # half the frames lost on top

    # the report counts the new rows once per run, and calls none stale
    code, out, err = _run(capsys, "campaign", "report", results, "--json")
    report = json.loads(out)
    assert code == 0 and report["runs"] == 2 and report["ok"] == 2 and report["stale_link"] == 0
    by_class = {c["impairment"]: c["metrics"]["prr"]["mean"] for c in report["cells"]}
    assert by_class == {r["impairment"]: r["prr"] for r in new}

    # and a further resume has nothing to do
    code, out, err = _run(capsys, "campaign", "run", spec, "-o", results, "--workers", "1", "--json")
    assert json.loads(out)["ran"] == 0 and json.loads(out)["stale"] == 0

    # back to the original values: their rows are current again, nothing runs,
    # and the report counts them (not the newer rows made with other values)
    monkeypatch.undo()
    code, out, err = _run(capsys, "campaign", "run", spec, "-o", results, "--workers", "1", "--json")
    assert json.loads(out)["ran"] == 0 and json.loads(out)["stale"] == 0
    code, out, err = _run(capsys, "campaign", "report", results, "--json")
    report = json.loads(out)
    assert report["runs"] == 2 and report["stale_link"] == 0
    assert {c["impairment"]: c["metrics"]["prr"]["mean"] for c in report["cells"]} == {r["impairment"]: r["prr"] for r in old}


@pytest.mark.rule("CMP-006")
def test_a_table_without_link_fingerprints_is_stale_and_the_report_says_so(campaign, capsys):
    spec, results = campaign
    assert _run(capsys, "campaign", "run", spec, "-o", results, "--workers", "1")[0] == 0
    # as a toolkit from before link fingerprints wrote it
    text = open(results, encoding="utf-8").read()
    older = re.sub(r"/link[0-9a-f]{10}", "", text)
    assert older != text
    with open(results, "w", encoding="utf-8") as fh:
        fh.write(older)

    code, out, err = _run(capsys, "campaign", "report", results, "--json")
    assert code == 0 and json.loads(out)["stale_link"] == 2
    code, out, err = _run(capsys, "campaign", "report", results)
    assert code == 0 and "2 of the 2 runs reported are stale" in err

    code, out, err = _run(capsys, "campaign", "run", spec, "-o", results, "--workers", "1", "--json")
    summary = json.loads(out)
    assert summary["ran"] == 2 and summary["stale"] == 2 and summary["stale_unfingerprinted"] == 2
    assert "has 2 stale rows: 2 carry no link fingerprint" in err and "ran with other values" not in err
    assert open(results, encoding="utf-8").read().startswith(older)
    code, out, err = _run(capsys, "campaign", "report", results, "--json")
    assert json.loads(out)["runs"] == 2 and json.loads(out)["stale_link"] == 0


@pytest.mark.rule("CMP-006")
def test_a_worker_with_other_profile_values_makes_an_error_row(monkeypatch):
    (cell, _) = parse_spec(TINY).cells()
    monkeypatch.setitem(calibration.CALIBRATED, "queue_max_ms", 1.0)  # the worker's toolkit differs
    row = execute(cell)
    assert row["status"] == "error" and "other values here" in row["error"] and cell.link_fp in row["error"]


@pytest.mark.rule("CMP-002")
def test_the_link_fingerprint_is_the_documented_hash_of_every_field():
    import hashlib
    from dataclasses import asdict

    (n1, n3) = parse_spec(TINY).cells()
    model = calibration.cell_link_model("calibrated", "N1")
    blob = json.dumps(asdict(model), sort_keys=True, separators=(",", ":")).encode()
    assert n1.link_fp == hashlib.sha256(blob).hexdigest()[:10] == key_link_fingerprint(n1.key)
    assert n1.link_fp != n3.link_fp  # the impairment class's values are part of the model
    assert n1.run_key == n1.key.rsplit("/", 1)[0] and run_key(n1.run_key) == n1.run_key
    # a conformance key has no link fingerprint: the link model does not enter its runs
    conf = parse_spec(TINY.replace('duration = 1.0', 'duration = 1.0\ntask = "conformance"') + '[conformance]\niut = "x"\n')
    assert all(c.link_fp == "" and key_link_fingerprint(c.key) is None for c in conf.cells())


@pytest.mark.rule("CMP-006")
@pytest.mark.parametrize("task", ["congestion", "context"])
def test_the_report_calls_stale_the_rows_of_every_task_that_runs_the_link_model(tmp_path, capsys, monkeypatch, task):
    scenario = "context-C1" if task == "context" else "crossing"
    spec = tmp_path / "c.toml"
    spec.write_text(TINY.replace('name = "tiny-link"', f'name = "tiny-{task}"\ntask = "{task}"')
                    .replace('["crossing"]', f'["{scenario}"]').replace('density = [150]', 'density = [150]\nfault = ["none"]'))
    results = str(tmp_path / "r.csv")
    code, out, err = _run(capsys, "campaign", "run", str(spec), "-o", results, "--workers", "1")
    assert code == 0, err
    code, out, _ = _run(capsys, "campaign", "report", results, "--json")
    assert code == 0 and json.loads(out)["stale_link"] == 0
    monkeypatch.setitem(calibration.CALIBRATED, "floor_loss", 0.5)  # recalibrated since
    code, out, _ = _run(capsys, "campaign", "report", results, "--json")
    assert code == 0 and json.loads(out)["stale_link"] == 2
