"""``-`` is standard input for the trace and campaign commands too, as the
README says of every command: ``trace info / replay / export / import /
integrity`` and ``campaign report`` read a stream (spooled to a temporary
file, since MCAP and pcapng are read with seeks) and give exactly what they
give for the file."""

from __future__ import annotations

import io
import json
import subprocess
import sys

import pytest

from v2vproto.cli import _common
from v2vproto.cli._common import CliError, input_path

from .conformance_helpers import ROOT, env


def v2v(*args: str, stdin: bytes | None = None) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run([sys.executable, "-m", "v2vproto.cli", *args], input=stdin, capture_output=True, env=env(), cwd=ROOT, timeout=300)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("stdin")
    mcap, pcapng = d / "t.mcap", d / "t.pcapng"
    assert v2v("trace", "generate", "-o", str(mcap), "--faults", "mixed", "--seed", "3", "--duration", "3", "--aircraft", "6").returncode == 0
    assert v2v("trace", "export", str(mcap), "-o", str(pcapng)).returncode == 0
    return d, mcap, pcapng


def _json(proc: subprocess.CompletedProcess[bytes]) -> dict:
    assert proc.returncode == 0, proc.stderr.decode()[-2000:]
    return json.loads(proc.stdout)


def _without(doc: dict, *keys: str) -> dict:
    return {k: v for k, v in doc.items() if k not in keys}


@pytest.mark.parametrize("command", [("trace", "info"), ("trace", "replay", "--workers", "1"), ("trace", "replay", "--workers", "2")])
def test_trace_info_and_replay_read_standard_input(files, command):
    _, mcap, _ = files
    from_file = _json(v2v(*command[:2], str(mcap), *command[2:], "--json"))
    from_stdin = _json(v2v(*command[:2], "-", *command[2:], "--json", stdin=mcap.read_bytes()))
    assert from_stdin["trace"] == "-"
    assert _without(from_stdin, "trace") == _without(from_file, "trace")


def test_trace_export_and_import_read_standard_input(files, tmp_path):
    _, mcap, pcapng = files
    a, b = tmp_path / "a.pcapng", tmp_path / "b.pcapng"
    assert v2v("trace", "export", str(mcap), "-o", str(a)).returncode == 0
    proc = v2v("trace", "export", "-", "-o", str(b), stdin=mcap.read_bytes())
    assert proc.returncode == 0, proc.stderr.decode()
    assert a.read_bytes() == b.read_bytes()
    m1, m2 = tmp_path / "1.mcap", tmp_path / "2.mcap"
    assert v2v("trace", "import", str(pcapng), "-o", str(m1)).returncode == 0
    proc = v2v("trace", "import", "-", "-o", str(m2), stdin=pcapng.read_bytes())
    assert proc.returncode == 0, proc.stderr.decode()
    info1, info2 = (_json(v2v("trace", "info", str(m), "--json")) for m in (m1, m2))
    assert _without(info1, "trace") == _without(info2, "trace")


def test_trace_integrity_reads_one_trace_from_standard_input(files):
    _, mcap, _ = files
    from_file = _json(v2v("trace", "integrity", str(mcap), "--json"))
    from_stdin = _json(v2v("trace", "integrity", "-", "--json", stdin=mcap.read_bytes()))
    assert [r["trace"] for r in from_stdin["rows"]] == ["-"]
    assert [_without(r, "trace") for r in from_stdin["rows"]] == [_without(r, "trace") for r in from_file["rows"]]
    twice = v2v("trace", "integrity", "-", "-", stdin=mcap.read_bytes())
    assert twice.returncode == 2 and b"given twice" in twice.stderr


def test_campaign_report_reads_standard_input(tmp_path):
    table = tmp_path / "s.csv"
    assert v2v("campaign", "run", "--example", "smoke", "-o", str(table), "--workers", "2").returncode == 0
    from_file = _json(v2v("campaign", "report", str(table), "--json"))
    from_stdin = _json(v2v("campaign", "report", "-", "--json", stdin=table.read_bytes()))
    assert from_stdin["results"] == "-" and _without(from_stdin, "results") == _without(from_file, "results")


def test_empty_or_garbage_standard_input_is_one_line(files):
    for args in (("trace", "info", "-"), ("campaign", "report", "-")):
        proc = v2v(*args, stdin=b"")
        assert proc.returncode == 2 and b"standard input is empty" in proc.stderr and b"Traceback" not in proc.stderr
    proc = v2v("trace", "replay", "-", stdin=b"not a trace at all\n" * 100)
    assert proc.returncode != 0 and b"Traceback" not in proc.stderr and proc.stderr.startswith(b"error:"), proc.stderr


def test_the_spool_is_bounded_and_removed(monkeypatch):
    class Stdin:
        buffer = io.BytesIO(b"x" * 5000)

    monkeypatch.setattr(sys, "stdin", Stdin)
    monkeypatch.setattr(_common, "STDIN_SPOOL_LIMIT", 4096)
    with pytest.raises(CliError, match="longer than"):
        with input_path("-", "trace"):
            pass
    Stdin.buffer = io.BytesIO(b"y" * 100)
    monkeypatch.setattr(_common, "STDIN_SPOOL_LIMIT", 1 << 20)
    with input_path("-", "trace") as path:
        assert open(path, "rb").read() == b"y" * 100
    import os

    assert not os.path.exists(path)
