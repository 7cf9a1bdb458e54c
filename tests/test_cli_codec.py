"""``v2v encode`` and ``v2v decode`` through the command line: JSON in, bytes
out and back; one readable error line and a non-zero exit on bad input."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from v2vproto import codec, messages
from v2vproto._resources import resource_path
from v2vproto.cli import main

VECTOR = resource_path("conformance", "vectors", "app", "beacon.hex")


def run(capsys, *argv, stdin: bytes | None = None, monkeypatch=None):
    if stdin is not None:
        import io

        monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(stdin)))
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_encode_example_gives_the_vector_hex(capsys):
    code, out, _ = run(capsys, "encode", "--example", "beacon")
    assert code == 0
    assert out.strip() == VECTOR.read_text().strip()


def test_decode_vector_prints_the_beacon_tree(capsys):
    code, out, _ = run(capsys, "decode", str(VECTOR))
    assert code == 0
    assert "beacon" in out and "stationId: 1001" in out and "sequenceNumber: 42" in out


def test_decode_json_is_one_object_per_frame_with_stable_keys(capsys, tmp_path):
    f = tmp_path / "two.hex"
    f.write_text(VECTOR.read_text() + "\n" + codec.encode_pdu(messages.example_coordination("commit")).hex() + "\n")
    code, out, _ = run(capsys, "decode", str(f), "--json")
    assert code == 0
    records = [json.loads(line) for line in out.splitlines()]
    assert [r["frame"] for r in records] == [0, 1]
    assert [r["message"] for r in records] == ["beacon", "coordination"]
    assert all(r["ok"] and r["type"] == "V2vPdu" for r in records)
    assert records[1]["value"]["message"]["coordination"]["lifecycle"] == "commit"


def test_encode_emit_json_then_encode_round_trips(capsys, tmp_path):
    code, out, _ = run(capsys, "encode", "--example", "propose", "--emit-json")
    assert code == 0
    f = tmp_path / "m.json"
    f.write_text(out)
    code, out2, _ = run(capsys, "encode", str(f))
    assert code == 0
    assert bytes.fromhex(out2.strip()) == codec.encode_pdu(messages.examples()["propose"])


def test_encode_accepts_a_bare_message_and_writes_binary(capsys, tmp_path):
    bare = {"beacon": codec.to_json("V2vMessage", messages.example_beacon())["beacon"]}
    f = tmp_path / "bare.json"
    f.write_text(json.dumps(bare))
    out_file = tmp_path / "b.uper"
    code, _, _ = run(capsys, "encode", str(f), "--binary", "-o", str(out_file))
    assert code == 0
    assert codec.decode_pdu(out_file.read_bytes()) == messages.example_beacon()
    code, out, _ = run(capsys, "decode", str(out_file), "--binary", "--json")
    assert code == 0 and json.loads(out)["ok"]


def test_encode_refuses_to_overwrite_without_force(capsys, tmp_path):
    target = tmp_path / "exists.hex"
    target.write_text("keep me")
    code, _, err = run(capsys, "encode", "--example", "beacon", "-o", str(target))
    assert code == 2 and "already exists" in err
    assert target.read_text() == "keep me"
    code, _, _ = run(capsys, "encode", "--example", "beacon", "-o", str(target), "--force")
    assert code == 0 and target.read_text().strip() == VECTOR.read_text().strip()


@pytest.mark.rule("ENC-004", "ENC-006")
def test_encode_error_is_one_line_naming_field_and_rule(capsys, tmp_path):
    obj = codec.to_json("V2vPdu", {"protocolVersion": 1, "message": messages.example_beacon()})
    obj["message"]["beacon"]["sequenceNumber"] = 70000
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(obj))
    code, out, err = run(capsys, "encode", str(f))
    assert code == 1 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert "V2vPdu.message.beacon.sequenceNumber" in lines[0] and "[ENC-006]" in lines[0]


@pytest.mark.rule("ENC-002", "ENC-003")
def test_decode_reports_each_bad_frame_and_goes_on(capsys, tmp_path):
    good = VECTOR.read_text().strip()
    f = tmp_path / "mixed.hex"
    f.write_text(f"{good}\n0102\n{good}00\nabc\n{good}\n")
    code, out, err = run(capsys, "decode", str(f), "--json")
    assert code == 1
    records = [json.loads(line) for line in out.splitlines()]
    assert [r["ok"] for r in records] == [True, False, False, False, True]
    assert records[2]["error"]["rule"] == "ENC-003"
    assert records[3]["error"]["rule"] == "ENC-002"


@pytest.mark.parametrize(
    "argv,fragment",
    [
        (["decode", "/nonexistent/frame.hex"], "no such file"),
        (["decode", "."], "is a directory"),
        (["encode"], "give a JSON file"),
        (["encode", "--example", "nope"], "unknown example"),
        (["decode", "-", "--type", "Nope"], "unknown ASN.1 type"),
    ],
)
def test_usage_errors_are_one_line_with_exit_2(capsys, argv, fragment):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert fragment in err and "Traceback" not in err


def test_decode_garbage_from_stdin_fails_cleanly(capsys, monkeypatch):
    code, out, err = run(capsys, "decode", "-", stdin=b"\x01\xff\xfe garbage", monkeypatch=monkeypatch)
    assert code == 1
    assert "decode error" in err and "Traceback" not in err


def test_help_teaches_with_examples(capsys):
    with pytest.raises(SystemExit) as info:
        main(["decode", "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "examples:" in out and "--json" in out


def _installed_v2v() -> str | None:
    """The console script, when the package is installed (as in CI)."""
    exe = shutil.which("v2v") or shutil.which("v2v", path=os.path.dirname(sys.executable))
    return exe


def test_installed_command_works_from_any_directory(tmp_path):
    exe = _installed_v2v()
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("CI installs the package, but the v2v console script is missing")
        pytest.skip("v2v is not installed in this environment (CI installs it)")
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(b"\x01\xde\xad\xbe\xef")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    ok = subprocess.run([exe, "decode", str(VECTOR)], cwd="/tmp", capture_output=True, text=True, env=env)
    assert ok.returncode == 0, ok.stderr
    assert "stationId: 1001" in ok.stdout
    bad = subprocess.run([exe, "decode", str(garbage)], cwd="/tmp", capture_output=True, text=True, env=env)
    assert bad.returncode != 0
    assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr


@pytest.mark.parametrize("hidden", ["distributed", "scipy.stats"])
def test_a_missing_optional_extra_is_one_line_naming_it(capsys, monkeypatch, tmp_path, hidden):
    # A None entry in sys.modules makes the import fail as if the package
    # were not installed (a plain `pip install .` has no [campaign] extra).
    monkeypatch.setitem(sys.modules, hidden, None)
    if hidden == "distributed":
        argv = ["campaign", "run", "--example", "smoke", "-o", str(tmp_path / "r.csv"), "--scheduler", "tcp://127.0.0.1:1"]
    else:
        results = tmp_path / "r.csv"
        assert main(["campaign", "run", "--example", "smoke", "-o", str(results)]) == 0
        capsys.readouterr()
        argv = ["campaign", "report", str(results)]
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert "pip install 'v2vproto[campaign]'" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
