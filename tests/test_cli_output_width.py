"""Output people read (issue 16): a file gets whole lines (``decode
--verbose`` is not cropped at 80 columns), an 80-column terminal gets
tables whose headers and reasons are whole (folded, never cut with an
ellipsis), ``conformance fuzz`` shows progress, and the HTML report lists
what needs attention first with its evidence wrapped to the page."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from conformance.model import Result, Verdict
from conformance.report import render_html
from conformance.runner import RunResult

from .conformance_helpers import ROOT, env

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def run(*args: str, terminal: bool = False, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    e = env()
    if terminal:  # rich draws for an 80-column terminal
        e.update(FORCE_COLOR="1", NO_COLOR="1", COLUMNS="80", LINES="40")
    else:
        e.pop("FORCE_COLOR", None)
        e.pop("COLUMNS", None)
    proc = subprocess.run([sys.executable, "-m", "v2vproto.cli", *args], capture_output=True, text=True, env=e, cwd=ROOT, timeout=timeout)
    proc.stdout = ANSI.sub("", proc.stdout)
    proc.stderr = ANSI.sub("", proc.stderr)
    return proc


@pytest.fixture(scope="module")
def trace(tmp_path_factory):
    d = tmp_path_factory.mktemp("width")
    mcap, pcapng = d / "t.mcap", d / "t.pcapng"
    assert run("trace", "generate", "-o", str(mcap), "--faults", "mixed", "--seed", "7", "--duration", "4", "--aircraft", "8").returncode == 0
    assert run("trace", "export", str(mcap), "-o", str(pcapng)).returncode == 0
    return mcap, pcapng


def _table_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip() and set(line) & set("│┃─━ ")]


def test_decode_verbose_to_a_file_has_whole_lines(trace):
    _, pcapng = trace
    proc = run("decode", str(pcapng), "--trust", "embedded", "--verbose", "--until", "+0.5")
    assert proc.returncode in (0, 1), proc.stderr
    sigs = [line for line in proc.stdout.splitlines() if re.search(r"\b[rs]: '", line)]
    assert sigs, proc.stdout[:2000]
    for line in sigs:  # a 64-digit hex value and its closing quote, on one line
        assert re.search(r"[rs]: '[0-9a-f]{64}'$", line), line


def test_decode_summary_at_80_columns_cuts_nothing(trace):
    _, pcapng = trace
    proc = run("decode", str(pcapng), "--trust", "embedded", "--summary", terminal=True)
    table = proc.stdout.split("per sender", 1)[1].split("verdicts ", 1)[0]
    assert "…" not in table, table
    assert all(len(line) <= 80 for line in table.splitlines()), table
    for header in ("sender", "frames", "ACCEPT", "REJECT", "PRR", "latency", "deadline", "misses", "main reason"):
        assert header in table


def test_trace_replay_reasons_are_whole_at_80_columns(trace):
    mcap, _ = trace
    proc = run("trace", "replay", str(mcap), "--workers", "1", terminal=True)
    table = proc.stdout.split("invalid messages rejected", 1)[0]
    assert "…" not in table and all(len(line) <= 80 for line in table.splitlines()), table
    # folded reasons read back whole: join each row's last cell across lines
    cells = "".join(line.rsplit("│", 2)[-2].strip() for line in table.splitlines() if line.count("│") >= 3)
    assert "GENERATION_TIME_TOO_FAR_IN_PAST" in cells or "GENERATION_TIME_TOO_FAR_IN_FUTURE" in cells, cells


def test_campaign_report_headers_are_whole_at_80_columns(tmp_path):
    out = tmp_path / "s.csv"
    assert run("campaign", "run", "--example", "smoke", "-o", str(out), "--workers", "2").returncode == 0
    proc = run("campaign", "report", str(out), terminal=True)
    assert proc.returncode == 0, proc.stderr
    assert "…" not in proc.stdout, proc.stdout
    assert all(len(line) <= 80 for line in proc.stdout.splitlines() if "comparisons" not in line and "means" not in line), proc.stdout
    for word in ("density", "impairment", "deadline", "miss", "rate", "bad", "accepts", "latency", "p95"):
        assert re.search(rf"\b{word}\b", proc.stdout), word


def test_conformance_fuzz_shows_progress_on_a_terminal(tmp_path):
    proc = run("conformance", "fuzz", "--iut", f"{sys.executable} -m v2vproto.cli iut", "--count", "20", "--out", str(tmp_path / "f"), terminal=True)
    assert proc.returncode == 0, proc.stderr
    assert "fuzz" in proc.stderr and "20/20" in proc.stderr and "findings" in proc.stderr, proc.stderr[-2000:]


def test_html_lists_what_needs_attention_first_with_evidence_wrapped():
    results = [Result(f"PASS-{i:03d}-a", "f", ("PASS-001",), "ok", Verdict.PASS) for i in range(50)]
    results.insert(30, Result("BAD-001-a", "f", ("BAD-001",), "broken", Verdict.FAIL, "x" * 5000))
    results.insert(10, Result("ERR-001-a", "f", ("ERR-001",), "crashed", Verdict.ERROR, "boom"))
    page = render_html(RunResult("iut", {}, [], False, results))
    order = [m.group(1) for m in re.finditer(r"<tr id='([^']+)'>", page)]
    assert order[:2] == ["ERR-001-a", "BAD-001-a"] and order[2:] == [r.case_id for r in results if r.verdict is Verdict.PASS]
    assert "white-space:pre-wrap" in page and "overflow-wrap:anywhere" in page
    assert "<details open>" in page and page.count("<details open>") == 1
