"""Foreign 1609.2 traffic in ``v2v decode`` (spec/decoding.md DEC-016): a
real deployment's signed frame is shown with its envelope and why it is not
ours in every output, counted apart from our own decode errors."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from v2vproto.capture import CaptureWriter
from v2vproto.wsmp import wrap_wsm

# A signed SPaT (PSID 130 = 0x82) as broadcast by a USDOT V2X-Hub roadside
# unit at Turner-Fairbank (generation location 38.955 N, 77.150 W), signed
# with an implicit certificate.  Source: usdot-fhwa-OPS/V2X-Hub,
# src/v2i-hub/MessageReceiverPlugin/test/TestUtils.cpp (testDecodeSpduSigned),
# licensed Apache-2.0; its annotation there gives psid 130, generationTime
# 701461006605818 and the 109-octet unsecured SPaT payload checked below.
SPAT = bytes.fromhex(
    "0381004003806d00136a003842be5e7d1049ddd32f2e7971f4d3bf7097b4080000e8c4513f05800820809c7c00810d0508e508e02c08"
    "6028470030410138f80202320a0a4a0a406010c04e3e00a0820271f00604341423942380d02180a11c01c10d052e652e601008c82829"
    "282901c0430138f850018200027df99e1f5dfa1738128fd203e9ae11f3810101000301801631afb5fc255d0f50820838ca0cf8a2890d"
    "5c5e6f5b000329cf3cb58400a9830101800348010680032040978007008101205ff4100001828001838005008001f040000127000187"
    "0002bfee81821212260959f3b3abf3ad90388bf779fec9d2c8b44078bd32ad9eb4e7feaaa9b88083741bc528c5c7ece6f1f0f2d6ddd0"
    "1f61517e717402eb08609741285557cc65054f51ef089c3e267d71e23d56ac088ef0b01d95161b21a90465cbfd9d0efa798b"
)
PAYLOAD_START = "00136a003842be5e7d1049dd"
T0 = 1_774_375_000_000_000_000


def v2v(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["v2v", *map(str, args)], capture_output=True, text=True)


@pytest.fixture
def capture(tmp_path: Path) -> Path:
    """The SPaT on the air (WSMP, its own PSID), then one of our beacons."""
    ours = bytes.fromhex(v2v("encode", "--example", "beacon").stdout.strip())
    path = tmp_path / "mixed.pcapng"
    with CaptureWriter(path) as w:
        w.write_wsm(wrap_wsm(SPAT, 0x82), T0)
        w.write_wsm(wrap_wsm(ours, 0x4040), T0 + 1_000_000)
        w.write_wsm(wrap_wsm(b"\x03\x81\x00garbage", 0x4040), T0 + 2_000_000)  # ours, and broken
    return path


@pytest.mark.rule("DEC-016", "DEC-014")
def test_foreign_frame_in_json(capture: Path) -> None:
    proc = v2v("decode", capture, "--json")
    spat, beacon, broken = [json.loads(line) for line in proc.stdout.splitlines()]
    assert proc.returncode == 1  # the broken frame of ours, not the SPaT
    f = spat["foreign"]
    assert f["rule"] == "DEC-016" and "0x82" in f["reason"] and "0x4040" in f["reason"]
    env = f["envelope"]
    assert env["protocolVersion"] == 3 and env["psid"] == 130 and env["generationTime64"] == 701461006605818
    assert env["signer"]["kind"] == "certificate" and env["signer"]["certificate"].startswith("0003018016")
    assert env["payloadLength"] == 109 and env["payloadHex"].startswith(PAYLOAD_START)
    assert spat["error"] is None and spat["psid"] == 130 and spat["generationTime"].startswith("2026-03-24T18:16:41")
    assert beacon["foreign"] is None and beacon["ok"] is True
    assert broken["foreign"] is None and broken["ok"] is False and broken["error"]["stage"] == "envelope"


@pytest.mark.rule("DEC-016")
def test_foreign_frame_in_table_verbose_and_summary(capture: Path) -> None:
    table = v2v("decode", capture)
    row = next(line for line in table.stdout.splitlines() if line.strip().startswith("0 "))
    assert "FOREIGN" in row and "foreign" in row and "0x82" in row
    verbose = v2v("decode", capture, "--verbose")
    assert "FOREIGN" in verbose.stdout and "psid: 130" in verbose.stdout and "payloadLength: 109" in verbose.stdout
    doc = json.loads(v2v("decode", capture, "--summary", "--json").stdout)
    assert doc["foreign"] == 1 and doc["verdicts"]["FOREIGN"] == 1 and doc["verdicts"]["ERROR"] == 1 and doc["failed"] == 1
    text = v2v("decode", capture, "--summary").stdout
    assert "foreign traffic" in text and "FOREIGN 1" in text


@pytest.mark.rule("DEC-016", "DEC-015")
def test_only_foreign_traffic_is_not_a_failure(tmp_path: Path) -> None:
    path = tmp_path / "spat.hex"
    path.write_text(SPAT.hex() + "\n")
    proc = v2v("decode", path, "--json")
    (rec,) = [json.loads(line) for line in proc.stdout.splitlines()]
    assert proc.returncode == 0 and rec["foreign"]["envelope"]["signer"]["digest"] == "1434c0d7806425f3"
    # with a trust store the station still sees it (and refuses it); it stays someone else's
    assert v2v("pki", "init", tmp_path / "pki", "--aircraft", "1").returncode == 0
    proc = v2v("decode", path, "--trust", tmp_path / "pki", "--now", "2026-03-24T18:16:42Z", "--json")
    (rec,) = [json.loads(line) for line in proc.stdout.splitlines()]
    assert proc.returncode == 0 and rec["verified"] is True and rec["verdict"]["outcome"] == "REJECT"
    assert rec["foreign"]["rule"] == "DEC-016"
