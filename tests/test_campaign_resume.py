"""Running and resuming a campaign with the real replay task on a local
process pool [CMP-003], [CMP-004]; and the command line around it."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from v2vproto.campaign.backends import LocalBackend
from v2vproto.campaign.results import read_results
from v2vproto.campaign.runner import run_campaign
from v2vproto.campaign.spec import parse_spec
from v2vproto.cli import main

#: Real generator and station, kept tiny: 4 aircraft, 1 s of traffic.
TINY = """
[campaign]
name = "tiny"
duration = 1.0
aircraft = 4
[grid]
scenario = ["crossing"]
density = [100, 200]
impairment = ["N1", "N3"]
fault = ["spoof"]
auth = [true, false]
seeds = 1
"""


@pytest.fixture(scope="module")
def spec():
    return parse_spec(TINY)


class StopAfter:
    """Ctrl-C after ``n`` rows were written."""

    def __init__(self, n):
        self.n = n
        self.seen = 0

    def __call__(self, cell, row):
        self.seen += 1
        if self.seen == self.n:
            raise KeyboardInterrupt


@pytest.mark.rule("CMP-003")
def test_an_interrupted_campaign_resumes_with_only_the_missing_cells(tmp_path, spec):
    path = tmp_path / "r.csv"
    first = run_campaign(spec, path, LocalBackend(2), on_row=StopAfter(3))
    assert first.interrupted and first.ran == 3
    assert len(read_results(path)[1]) == 3

    ran: list[str] = []
    second = run_campaign(spec, path, LocalBackend(2), on_row=lambda cell, row: ran.append(cell.key))
    assert not second.interrupted and second.skipped == 3 and second.ran == len(spec) - 3
    _, rows = read_results(path, dedupe=False)
    assert sorted(r["cell"] for r in rows) == sorted(c.key for c in spec.cells())
    assert all(r["status"] == "ok" for r in rows)
    # authentication off lets the spoofs through; on rejects them
    assert all((r["bad_accepts"] > 0) != r["auth"] for r in rows if r["faults_injected"])

    third = run_campaign(spec, path, LocalBackend(2))
    assert third.ran == 0 and third.skipped == len(spec)


@pytest.mark.rule("CMP-003")
def test_a_half_written_row_is_dropped_and_its_cell_run_again(tmp_path, spec):
    path = tmp_path / "r.csv"
    run_campaign(spec, path, LocalBackend(2), on_row=StopAfter(2))
    with path.open("a") as fh:
        fh.write("replay/crossing/d200/N3/spoof/auth/s0/t1/a4/calibrated,abc")  # killed mid-write
    summary = run_campaign(spec, path, LocalBackend(1))
    assert summary.dropped_partial and summary.ran == len(spec) - 2
    assert len(read_results(path, dedupe=False)[1]) == len(spec)


@pytest.mark.rule("CMP-002")
def test_rows_do_not_depend_on_the_number_of_workers(tmp_path, spec):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    run_campaign(spec, a, LocalBackend(1))
    run_campaign(spec, b, LocalBackend(2))
    strip = lambda rows: {r["cell"]: {k: v for k, v in r.items() if k != "elapsed_s"} for r in rows}  # noqa: E731
    assert strip(read_results(a)[1]) == strip(read_results(b)[1])


def test_a_failing_cell_is_an_error_row_not_a_crash(tmp_path):
    # 2 aircraft at 1 vehicle/km² is a valid grid point; an impossible
    # one for the generator (density above its 1000 limit) fails inside the task.
    bad = parse_spec(TINY.replace("density = [100, 200]", "density = [5000]").replace("auth = [true, false]", "auth = [true]"))
    path = tmp_path / "r.csv"
    summary = run_campaign(bad, path, LocalBackend(1))
    assert summary.errors == summary.ran == len(bad)
    (row, *_) = read_results(path)[1]
    assert row["status"] == "error" and "density" in row["error"]
    # not run again on resume, unless asked
    assert run_campaign(bad, path, LocalBackend(1)).ran == 0
    assert run_campaign(bad, path, LocalBackend(1), retry_errors=True).ran == len(bad)


def test_cli_dry_run_shows_what_a_run_would_skip(tmp_path, capsys):
    text = TINY.replace("density = [100, 200]", "density = [5000]").replace("auth = [true, false]", "auth = [true]")
    c, path = write_spec(tmp_path, text), tmp_path / "r.csv"
    run_campaign(parse_spec(text), path, LocalBackend(1))  # every cell an error row
    for extra, done in (([], True), (["--retry-errors"], False)):
        assert main(["campaign", "run", str(c), "-o", str(path), "--dry-run", "--json", *extra]) == 0
        cells = json.loads(capsys.readouterr().out)["cells"]
        assert cells and all(x["done"] is done for x in cells), (extra, cells)


# -- the command line ---------------------------------------------------------------


def write_spec(tmp_path, text=TINY):
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


@pytest.mark.rule("CMP-004")
def test_cli_refuses_a_changed_spec_then_force_and_new_work(tmp_path, capsys):
    c = write_spec(tmp_path, TINY.replace('impairment = ["N1", "N3"]', 'impairment = ["N1"]'))
    out = tmp_path / "r.csv"
    assert main(["campaign", "run", str(c), "-o", str(out), "--workers", "2"]) == 0
    c.write_text(TINY)
    capsys.readouterr()
    assert main(["campaign", "run", str(c), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "different campaign spec" in err and "--force" in err and "Traceback" not in err
    assert main(["campaign", "run", str(c), "-o", str(out), "--force", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["skipped"] == 4 and summary["ran"] == 4 and summary["other_specs"]
    assert main(["campaign", "run", str(c), "-o", str(out), "--new", "--json", "--workers", "2"]) == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 8


def test_cli_report_gives_json_and_plots_and_never_overwrites_them(tmp_path, capsys):
    c = write_spec(tmp_path)
    out = tmp_path / "r.csv"
    assert main(["campaign", "run", str(c), "-o", str(out), "--workers", "2"]) == 0
    capsys.readouterr()
    figs = tmp_path / "figs"
    assert main(["campaign", "report", str(out), "--json", "-o", str(figs)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] == 8 and len(report["cells"]) == 8
    assert {(c["factor"], c["a"], c["b"]) for c in report["comparisons"]} == {("auth", True, False), ("impairment", "N1", "N3")}
    pooled = next(c for c in report["comparisons"] if c["factor"] == "auth" and c["metric"] == "bad_accepts" and c["stratum"] is None)
    assert pooled["n"] == 4 and pooled["mean_diff"] > 0
    names = sorted(p.name for p in figs.iterdir())
    assert names == ["deadline_miss_vs_density.png", "faults.png", "latency_p95_vs_density.png", "prr_vs_density.png"]
    assert all((figs / n).read_bytes().startswith(b"\x89PNG") for n in names)
    assert main(["campaign", "report", str(out), "-o", str(figs)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["campaign", "report", str(out), "--compare", "fault:none:spoof"]) == 2
    assert "not in the table" in capsys.readouterr().err


def test_cli_dry_run_lists_cells_and_bad_files_are_one_line(tmp_path, capsys):
    c = write_spec(tmp_path)
    assert main(["campaign", "run", str(c), "-o", str(tmp_path / "r.csv"), "--dry-run", "--json"]) == 0
    cells = json.loads(capsys.readouterr().out)["cells"]
    assert len(cells) == 8 and not any(x["done"] for x in cells)
    c.write_text(TINY.replace("seeds = 1", "seeds = -1"))
    assert main(["campaign", "run", str(c)]) == 2
    assert capsys.readouterr().err.strip().endswith("grid.seeds: a count must be at least 1, got -1")


def test_cli_example_prints_a_runnable_file():
    result = subprocess.run([sys.executable, "-m", "v2vproto", "campaign", "example", "smoke"], capture_output=True, text=True)
    assert result.returncode == 0
    assert parse_spec(result.stdout).name == "smoke"
