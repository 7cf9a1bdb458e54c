"""Report files are written whole or not at all [IUT-043]: a run stopped by
SIGINT (Ctrl-C) or SIGTERM leaves no report, partial or empty, and an
existing one as it was; a failure while writing leaves no temporary file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from v2vproto.cli import _common
from v2vproto.cli._common import CliError, write_output

from .conformance_helpers import ROOT, env

SLOW_IUT = textwrap.dedent(
    """
    import json, sys, time
    from conformance.iut import ReferenceIut

    marker = sys.argv[1]
    iut = ReferenceIut()
    for line in sys.stdin:
        req = json.loads(line)
        if req["op"] == "rx":
            open(marker, "a").close()   # the run is under way
            time.sleep(0.2)
        sys.stdout.write(json.dumps(iut.handle(req)) + "\\n"); sys.stdout.flush()
    """
)


@pytest.mark.rule("IUT-043")
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("existing", [False, True])
def test_a_signal_during_a_run_leaves_no_partial_report(tmp_path, sig, code, existing):
    script = tmp_path / "slow_iut.py"
    script.write_text(SLOW_IUT)
    marker = tmp_path / "started"
    reports = {name: tmp_path / f"r.{name}" for name in ("xml", "json", "html")}
    if existing:
        for p in reports.values():
            p.write_text("an earlier report\n")
    cmd = [
        sys.executable, "-m", "v2vproto.cli", "conformance", "run", "--iut", f"{sys.executable} {script} {marker}",
        "--workers", "2", "--no-progress",
        "--junit", str(reports["xml"]), "--json", str(reports["json"]), "--html", str(reports["html"]),
    ] + (["--force"] if existing else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(), cwd=ROOT)
    try:
        deadline = time.monotonic() + 120
        while not marker.exists():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run did not start"
            time.sleep(0.05)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=120)  # the case in progress ends, the adapters stop
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == code, stderr[-2000:]
    assert "no report written" in stderr and "Traceback" not in stderr, stderr[-2000:]
    for p in reports.values():
        if existing:
            assert p.read_text() == "an earlier report\n"
        else:
            assert not p.exists()
    assert sorted(os.listdir(tmp_path)) == sorted(["slow_iut.py", "started", *(p.name for p in reports.values() if existing)])


def test_write_output_is_whole_or_nothing(tmp_path, monkeypatch):
    target = tmp_path / "out.json"
    write_output(str(target), b"first\n", force=False)
    assert target.read_bytes() == b"first\n"
    assert oct(target.stat().st_mode & 0o777) == oct(0o666 & ~_common._umask())
    with pytest.raises(CliError, match="already exists"):
        write_output(str(target), b"second\n", force=False)

    def crash(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", crash)
    with pytest.raises(KeyboardInterrupt):
        write_output(str(target), b"second, cut short\n", force=True)
    assert target.read_bytes() == b"first\n"
    assert os.listdir(tmp_path) == ["out.json"]  # no temporary file left
