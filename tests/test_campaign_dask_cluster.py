"""Dask as users run it [CMP-002]: a ``dask scheduler`` and a ``dask worker``
started as separate processes on 127.0.0.1 (the OS picks the free port, the
scheduler writes it to its scheduler file), a campaign run through the public
``v2v campaign run --scheduler tcp://...`` command, and its rows compared
with a local run of the same campaign (identical, but for the wall time).

Every wait is bounded and every process is killed at the end, whatever
happens."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from .conformance_helpers import ROOT, env  # noqa: E402

pytestmark = [pytest.mark.rule("CMP-002"), pytest.mark.slow]

START_BOUND_S = 90.0  # generous: two Python processes importing distributed on a loaded machine


def _dask(*args: str, log: Path) -> subprocess.Popen[bytes]:
    fh = log.open("wb")
    return subprocess.Popen(
        [sys.executable, "-m", "dask", *args], stdout=fh, stderr=subprocess.STDOUT, env=env(), cwd=str(log.parent),
        start_new_session=True,
    )


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=10)


def _wait_for(what: str, check, procs, logs) -> None:
    deadline = time.monotonic() + START_BOUND_S
    while time.monotonic() < deadline:
        if check():
            return
        for p, log in zip(procs, logs):
            if p.poll() is not None:
                pytest.fail(f"{what}: a dask process exited with {p.returncode}:\n{log.read_text()[-3000:]}")
        time.sleep(0.2)
    pytest.fail(f"{what}: not within {START_BOUND_S} s:\n" + "\n".join(log.read_text()[-2000:] for log in logs))


@pytest.fixture()
def cluster(tmp_path):
    """A real scheduler and one worker (two processes of one thread each)."""
    sched_file = tmp_path / "scheduler.json"
    logs = [tmp_path / "scheduler.log", tmp_path / "worker.log"]
    procs = [
        _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file), log=logs[0])
    ]
    try:
        _wait_for("the scheduler file", lambda: sched_file.exists() and sched_file.stat().st_size > 0, procs, logs[:1])
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(
            _dask(
                "worker", address, "--host", "127.0.0.1", "--nworkers", "2", "--nthreads", "1", "--no-dashboard",
                "--memory-limit", "0", "--local-directory", str(tmp_path / "dask-worker"), log=logs[1],
            )
        )

        def workers_up() -> bool:
            return logs[1].exists() and logs[1].read_text().count("Registered to:") >= 2

        _wait_for("two workers registered", workers_up, procs, logs)
        yield address
    finally:
        for p in reversed(procs):
            _stop(p)


def _rows(path: Path) -> dict[str, dict[str, str]]:
    with path.open(newline="") as fh:
        return {r["cell"]: {k: v for k, v in r.items() if k != "elapsed_s"} for r in csv.DictReader(fh)}


def test_a_campaign_on_a_real_scheduler_matches_a_local_run(tmp_path, cluster):
    def run(*extra: str, out: Path) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "v2vproto.cli", "campaign", "run", "--example", "smoke", "-o", str(out), *extra],
            capture_output=True, text=True, env=env(), cwd=ROOT, timeout=300,
        )

    dask_csv, local_csv = tmp_path / "d.csv", tmp_path / "l.csv"
    proc = run("--scheduler", cluster, out=dask_csv)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr and "No clients found" not in proc.stderr
    assert f"dask scheduler {cluster}, 2 workers, 2 threads" in proc.stderr
    local = run("--workers", "2", out=local_csv)
    assert local.returncode == 0, local.stderr[-3000:]
    dask_rows, local_rows = _rows(dask_csv), _rows(local_csv)
    assert len(dask_rows) == 16 and all(r["status"] == "ok" for r in dask_rows.values())
    assert dask_rows == local_rows
    # and resuming against the scheduler runs nothing
    again = run("--scheduler", cluster, out=dask_csv)
    assert again.returncode == 0 and "16 already done" in again.stderr, again.stderr[-2000:]
