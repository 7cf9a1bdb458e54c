"""``v2v sign`` produces what the station accepts [MSG-013], [TRU-006], [RCV-020]:
the message's times follow the header's generation time and its station ID
the signing ticket, unless ``--as-is``; ``v2v verify`` and ``v2v decode
--trust`` then agree on the frame."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from v2vproto import messages
from v2vproto.cli import main

from .helpers import parsed_module

ROOT = Path(__file__).resolve().parent.parent
WHEN = "2026-03-01T12:00:00Z"


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    d = tmp_path_factory.mktemp("signpki") / "pki"
    assert main(["pki", "init", str(d), "--aircraft", "2", "--start", "2026-01-01T00:00:00Z"]) == 0
    return d


def _v2v(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "v2vproto.cli", *args], input=stdin, capture_output=True, text=True, cwd=ROOT, timeout=120)


@pytest.mark.rule("MSG-013", "RCV-020", "SEC-030")
def test_sign_example_beacon_piped_into_verify_and_decode_is_accept_in_both(pki):
    signed = _v2v("sign", "--example", "beacon", "--pki", str(pki), "--station", "1002", "--generation-time", WHEN)
    assert signed.returncode == 0, signed.stderr
    verified = _v2v("verify", "-", "--pki", str(pki), "--json", stdin=signed.stdout)
    decoded = _v2v("decode", "-", "--trust", str(pki), "--now", WHEN, "--json", stdin=signed.stdout)
    assert verified.returncode == 0 and decoded.returncode == 0, (verified.stdout, decoded.stdout, decoded.stderr)
    v, d = json.loads(verified.stdout), json.loads(decoded.stdout)
    assert (v["verdict"], v["reason"], v["rule"]) == ("ACCEPT", "OK", "RCV-001") == (d["verdict"]["outcome"], d["verdict"]["reason"], d["verdict"]["rule"])
    beacon = d["value"]["payload"]["message"]["beacon"]
    assert beacon["stationId"] == 1002 and beacon["generationTime"] * 1000 == d["value"]["envelope"]["generationTime"] // 1000 * 1000


@pytest.mark.rule("MSG-013", "TRU-006")
def test_as_is_signs_the_message_as_written_and_both_tools_reject_it_alike(pki, capsys, tmp_path):
    capsys.readouterr()
    assert main(["sign", "--example", "beacon", "--pki", str(pki), "--station", "1001", "--generation-time", WHEN, "--as-is"]) == 0
    f = tmp_path / "f.hex"
    f.write_text(capsys.readouterr().out)
    assert main(["verify", str(f), "--pki", str(pki), "--json"]) == 1
    v = json.loads(capsys.readouterr().out)
    assert main(["decode", str(f), "--trust", str(pki), "--now", WHEN, "--json"]) == 1
    d = json.loads(capsys.readouterr().out)["verdict"]
    assert (v["reason"], v["rule"]) == (d["reason"], d["rule"]) == ("INCONSISTENT_PAYLOAD", "MSG-013")


@pytest.mark.rule("MSG-013", "MSG-015", "RLV-004")
@pytest.mark.parametrize("example", sorted(messages.examples()))
def test_every_example_signed_now_verifies(pki, capsys, tmp_path, example):
    capsys.readouterr()
    assert main(["sign", "--example", example, "--pki", str(pki), "--station", "1001"]) == 0
    f = tmp_path / "f.hex"
    f.write_text(capsys.readouterr().out)
    assert main(["verify", str(f), "--pki", str(pki), "--json"]) == 0, capsys.readouterr().out
    assert json.loads(capsys.readouterr().out)["verdict"] == "ACCEPT"


def test_retime_moves_every_timestamp_field_and_the_list_is_the_schema_s():
    fields: set[str] = set()
    for t in parsed_module("V2V-Tactical.asn").values():
        for m in t.get("members") or []:
            if m and m.get("type") == "TimestampMs":
                fields.add(m["name"])
    assert fields == set(messages.TIMESTAMP_FIELDS)
    kind, body = messages.example_coordination("propose", "admission")
    _, moved = messages.retime((kind, body), body["generationTime"] + 60_000)
    assert moved["generationTime"] == body["generationTime"] + 60_000
    assert moved["validity"]["notAfter"] - moved["validity"]["notBefore"] == body["validity"]["notAfter"] - body["validity"]["notBefore"]
    assert moved["parameters"][1]["slotStart"] == body["parameters"][1]["slotStart"] + 60_000
    assert moved["participants"] == body["participants"] and body["generationTime"] == messages.EXAMPLE_TIME_MS  # the input is not changed
