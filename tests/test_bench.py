"""``v2v bench`` runs and its JSON has the documented shape.

No speeds are asserted here (no timed unit tests): only that every path is
measured, that the valid paths are accepted with one verify per frame and
that the early-reject paths reject without a verify [RCV-006].
"""

from __future__ import annotations

import json

import pytest

from v2vproto.bench import EARLY_REJECT_PATHS, SCHEMA, VALID_PATHS, _scaling_point, run_bench
from v2vproto.cli import main


@pytest.fixture(scope="module")
def doc():
    return run_bench(quick=True, multicore=False).to_dict()


def test_the_json_has_the_documented_shape(doc):
    assert doc["schema"] == SCHEMA
    assert doc["verifyLimitPerSecond"] > 0
    names = {r["name"] for r in doc["rows"]}
    assert {"crypto.verify", *VALID_PATHS, *EARLY_REJECT_PATHS} <= names
    assert {"codec.decode.beacon.fast", "codec.decode.beacon.asn1tools", "codec.encode.beacon.fast"} <= names
    for r in doc["rows"]:
        assert set(r) >= {"name", "group", "perSecond", "usPerOp", "ops", "ratioToVerify", "target", "meetsTarget"}
        assert r["perSecond"] > 0 and r["ops"] > 0
        if r["group"] in ("receive", "early-reject"):
            # paired: the median pass against a verify pass right after it
            assert r["ratioPaired"] is True and r["ratioToVerify"] > 0
        else:
            assert r["ratioPaired"] is False
            assert r["ratioToVerify"] == pytest.approx(r["perSecond"] / doc["verifyLimitPerSecond"], rel=1e-3, abs=1e-4)
    assert "median" in doc["environment"]["ratios"]
    json.dumps(doc)


def test_a_verify_pass_lasts_as_long_as_the_pass_it_follows(monkeypatch):
    """The paired limit: verifies until as much CPU time as the pass took has
    gone (a fake clock: each verify costs 3 units), at least 32 of them."""
    from v2vproto import bench

    now = [0.0]
    monkeypatch.setattr(bench, "_clock", lambda: now[0])
    calls = []

    def one(i):
        calls.append(i)
        now[0] += 3.0

    assert bench._verify_pass(one, 300.0) == 3.0
    assert 100 <= len(calls) < 100 + 16 and calls[:3] == [0, 1, 2]
    calls.clear()
    assert bench._verify_pass(one, 0.0) == 3.0 and len(calls) == 32


def test_the_targets_are_issue_17s_and_the_run_says_what_ran_compiled(doc):
    rows = {r["name"]: r for r in doc["rows"]}
    assert doc["targets"]["valid"] == 0.8 and doc["targets"]["early_reject"] == 8.0
    assert all(rows[n]["target"] == 0.8 for n in VALID_PATHS)
    assert all(rows[n]["target"] == 8.0 for n in EARLY_REJECT_PATHS)
    assert isinstance(doc["environment"]["compiledModules"], list)


def test_valid_paths_are_accepted_with_one_verify_each(doc):
    rows = {r["name"]: r for r in doc["rows"]}
    for name in VALID_PATHS:
        assert rows[name]["verifiesPerFrame"] == 1.0
        assert set(rows[name]["verdicts"]) == {"ACCEPT:OK"}, rows[name]["verdicts"]


def test_early_rejects_reject_without_a_verify(doc):
    rows = {r["name"]: r for r in doc["rows"]}
    expected = {
        "rx.reject.replayed": {"REJECT:REPLAYED_SPDU"},
        "rx.reject.stale": {"REJECT:GENERATION_TIME_TOO_FAR_IN_PAST"},
        "rx.reject.future": {"REJECT:GENERATION_TIME_TOO_FAR_IN_FUTURE"},
        "rx.reject.unknown-signer": {"REJECT:CERTIFICATE_NOT_FOUND"},
    }
    for name in EARLY_REJECT_PATHS:
        assert rows[name]["verifiesPerFrame"] == 0.0
        assert all(v.startswith("REJECT:") for v in rows[name]["verdicts"])
        if name in expected:
            assert set(rows[name]["verdicts"]) == expected[name]


def test_a_scaling_point_reports_time_and_memory():
    p = _scaling_point(5, 300, pool=100)
    assert p["frames"] == 300 and p["neighbors"] == 5
    assert p["usPerFrame"] > 0 and p["peakRssMiB"] > 0
    assert p["verdicts"] == {"ACCEPT": 300}
    assert p["stationMemory"]["neighbors"] == 5


def test_the_cli_writes_json_and_refuses_to_overwrite(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--no-multicore", "--json", str(path)]) == 0
    doc = json.loads(path.read_text())
    assert doc["schema"] == SCHEMA
    assert "verify limit" in capsys.readouterr().out
    assert main(["bench", "--quick", "--no-multicore", "--json", str(path)]) != 0
    assert main(["bench", "--scaling-frames", "x"]) != 0


def test_the_multicore_figure_replays_identically():
    from v2vproto.bench import _multicore

    mc = _multicore(quick=True)
    n = mc["cores"]
    assert mc["identical"] is True
    assert mc["frames"] > 0 and mc["wallSeconds1"] > 0 and mc[f"wallSeconds{n}"] > 0
    assert len(mc[f"cpuSecondsPerWorker{n}"]) >= 1 and mc["speedupCpuBound"] > 0


def test_the_json_records_the_machine_the_ratios_were_measured_on(doc):
    # #17 item 3: CPU model, cores, versions, load average, OpenSSL verify rate
    import platform
    import shutil
    import subprocess

    import cryptography

    env = doc["environment"]
    assert isinstance(env["cpuModel"], str) and env["cpuModel"]
    assert env["cpuCount"] >= 1 and 1 <= env["usableCores"] <= env["cpuCount"]
    assert env["python"] == platform.python_version()
    assert env["cryptography"] == cryptography.__version__
    assert env["openssl"] and env["openssl"].startswith(("OpenSSL", "LibreSSL", "BoringSSL"))
    assert env["opensslVerifyPerSecond"] == pytest.approx(doc["verifyLimitPerSecond"], rel=1e-6)
    for key in ("loadAverage", "loadAverageEnd"):
        assert env[key] is None or (len(env[key]) == 3 and all(x >= 0 for x in env[key]))
    if shutil.which("lscpu"):
        got = subprocess.run(["lscpu"], capture_output=True, text=True, env={"LC_ALL": "C", "PATH": "/usr/bin:/bin"})
        names = [line.split(":", 1)[1].strip() for line in got.stdout.splitlines() if line.startswith("Model name:")]
        if names:
            assert env["cpuModel"] == names[0]


def test_the_verify_rate_is_a_rate():
    from v2vproto.perf.machine import verify_rate

    assert verify_rate(0.05) > 0
