"""``v2v pki``, ``v2v sign``, ``v2v verify`` and ``v2v decode`` of signed frames."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from v2vproto.cli import main

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture()
def pki(tmp_path):
    d = tmp_path / "pki"
    assert main(["pki", "init", str(d), "--aircraft", "3", "--operators", "1001,1003", "--start", "2026-01-01T00:00:00Z"]) == 0
    return d


def sign(capsys, pki, *extra) -> str:
    capsys.readouterr()
    assert main(["sign", "--example", "beacon", "--pki", str(pki), "--station", "1001", "--generation-time", "2026-03-01T12:00:00Z", *extra]) == 0
    return capsys.readouterr().out.strip()


@pytest.mark.rule("PKI-031", "PKI-011")
def test_pki_init_writes_manifest_and_refuses_overwrite(pki, capsys):
    m = json.loads((pki / "pki.json").read_text())
    assert m["format"] == "v2vproto-pki/1" and m["psid"] == 0x4040
    assert [a["stationId"] for a in m["aircraft"]] == [1001, 1002, 1003]
    assert [a["operator"] for a in m["aircraft"]] == [True, False, True]
    assert m["aircraft"][1]["ssp"] == "01f9" and "priority" not in m["aircraft"][1]["functions"]
    for entry in [m["root"], *m["cas"], *m["aircraft"]]:
        assert (pki / entry["certificate"]).is_file() and (pki / entry["key"]).read_text().startswith("-----BEGIN PRIVATE KEY-----")
    capsys.readouterr()
    assert main(["pki", "init", str(pki)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert main(["pki", "init", str(pki), "--force", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["aircraft"][0]["stationId"] == 1001


@pytest.mark.rule("PKI-030")
def test_pki_is_deterministic_from_the_seed(tmp_path):
    for name in ("a", "b"):
        assert main(["pki", "init", str(tmp_path / name), "--seed", "s1", "--start", "700000000"]) == 0
    assert (tmp_path / "a" / "aircraft" / "1002.oer").read_bytes() == (tmp_path / "b" / "aircraft" / "1002.oer").read_bytes()
    assert main(["pki", "init", str(tmp_path / "c"), "--seed", "s2", "--start", "700000000"]) == 0
    assert (tmp_path / "a" / "root.oer").read_bytes() != (tmp_path / "c" / "root.oer").read_bytes()


@pytest.mark.rule("SEC-030", "SEC-020", "SEC-031")
def test_sign_then_verify_accepts(pki, capsys, tmp_path):
    cert_hex = sign(capsys, pki, "--signer", "certificate", "--expiry-ms", "500")
    digest_hex = sign(capsys, pki)
    frames = tmp_path / "frames.hex"
    frames.write_text(cert_hex + "\n" + digest_hex + "\n")
    assert main(["verify", str(frames), "--pki", str(pki), "--json"]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["verdict"] for r in records] == ["ACCEPT", "ACCEPT"]
    assert all(r["reason"] == "OK" and r["code"] == 0 and r["stationId"] == 1001 for r in records)


@pytest.mark.rule("SEC-011", "SEC-030")
def test_verify_rejects_a_tampered_frame_with_its_reason(pki, capsys, tmp_path):
    frame = bytearray.fromhex(sign(capsys, pki))
    frame[12] ^= 0x40
    f = tmp_path / "bad.bin"
    f.write_bytes(bytes(frame))
    assert main(["verify", str(f), "--binary", "--pki", str(pki)]) == 1
    text = capsys.readouterr().out
    assert "REJECT" in text and "CRYPTO_VERIFICATION_FAILURE (208)" in text and "TRU-005" in text
    g = tmp_path / "trail.hex"
    g.write_text(sign(capsys, pki) + "00\n")
    assert main(["verify", str(g), "--pki", str(pki), "--json"]) == 1
    r = json.loads(capsys.readouterr().out)
    assert r["verdict"] == "REJECT" and r["reason"] == "INVALID_INPUT" and r["rule"] == "SEC-002"
    # a line that is not hex: the same record shape, the registry's code
    g.write_text("abc\n")
    assert main(["verify", str(g), "--hex", "--pki", str(pki), "--json"]) == 1
    bad = json.loads(capsys.readouterr().out)
    assert (bad["reason"], bad["code"], bad["rule"]) == ("INVALID_INPUT", 100, "SEC-002") and set(bad) == set(r)


@pytest.mark.rule("SEC-031")
def test_verify_digest_frame_of_a_foreign_pki_is_certificate_not_found(pki, capsys, tmp_path):
    other = tmp_path / "other"
    assert main(["pki", "init", str(other), "--seed", "foreign", "--start", "2026-01-01T00:00:00Z"]) == 0
    capsys.readouterr()
    assert main(["sign", "--example", "beacon", "--pki", str(other), "--station", "1001", "--generation-time", "2026-03-01T12:00:00Z"]) == 0
    f = tmp_path / "f.hex"
    f.write_text(capsys.readouterr().out)
    assert main(["verify", str(f), "--pki", str(pki), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["reason"] == "CERTIFICATE_NOT_FOUND"


@pytest.mark.rule("SEC-002")
def test_decode_shows_the_envelope_and_the_payload(pki, capsys, tmp_path):
    f = tmp_path / "f.hex"
    f.write_text(sign(capsys, pki, "--signer", "certificate"))
    assert main(["decode", str(f), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["ok"] and r["type"] == "Ieee1609Dot2Data" and r["message"] == "beacon"
    env = r["value"]["envelope"]
    assert env["psid"] == 0x4040 and env["signer"]["kind"] == "certificate" and env["signature"]["form"] == "x-only"
    assert r["value"]["payload"]["message"]["beacon"]["stationId"] == 1001
    assert main(["decode", str(f)]) == 0
    text = capsys.readouterr().out
    assert "envelope" in text and "signature" in text and "beacon" in text
    bad = tmp_path / "bad.hex"
    bad.write_text(f.read_text().strip() + "ff\n")
    assert main(["decode", str(bad), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["error"]["rule"] == "SEC-002"


@pytest.mark.rule("PKI-031")
def test_user_errors_are_one_line_not_tracebacks(tmp_path, capsys):
    assert main(["sign", "--example", "beacon", "--pki", str(tmp_path / "none"), "--station", "1"]) == 2
    e = capsys.readouterr().err
    assert "error:" in e and "Traceback" not in e
    assert main(["verify", "-", "--pki", str(tmp_path / "none")]) == 2
    e = capsys.readouterr().err
    assert "pki.json" in e and "[PKI-031]" in e and "Traceback" not in e


@pytest.mark.rule("SEC-030")
def test_subprocess_pipeline(tmp_path):
    d = tmp_path / "pki"
    run = lambda *a, **kw: subprocess.run([sys.executable, "-m", "v2vproto.cli", *a], capture_output=True, text=True, cwd=ROOT, timeout=120, **kw)
    assert run("pki", "init", str(d)).returncode == 0
    signed = run("sign", "--example", "beacon", "--pki", str(d), "--station", "1002")
    assert signed.returncode == 0, signed.stderr
    verified = run("verify", "-", "--pki", str(d), input=signed.stdout)
    assert verified.returncode == 0 and "ACCEPT" in verified.stdout
    bad = signed.stdout.strip()[:-2] + ("00" if not signed.stdout.strip().endswith("00") else "11")
    rejected = run("verify", "-", "--pki", str(d), input=bad)
    assert rejected.returncode == 1 and "REJECT" in rejected.stdout
    assert "examples:" in run("sign", "--help").stdout and "examples:" in run("pki", "init", "--help").stdout
