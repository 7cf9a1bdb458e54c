"""``v2v trace`` through ``v2vproto.cli.main`` (spec/traces.md)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from v2vproto.cli import main


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "t.mcap"
    assert main(["trace", "generate", "-o", str(path), "--aircraft", "16", "--duration", "5", "--faults", "spoof,replay", "--fault-rate", "0.1", "--seed", "4", "--json"]) == 0
    return path


@pytest.mark.rule("TRC-002", "TRC-061")
def test_generate_info_replay(generated: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, "trace", "info", str(generated), "--json")
    assert code == 0 and err == ""
    info = json.loads(out)
    assert info["metadata"]["faults"]["rates"] == {"spoof": 0.1, "replay": 0.1}
    code, out, _ = _run(capsys, "trace", "replay", str(generated), "--json")
    on = json.loads(out)
    assert code == 0 and on["badAccepts"] == 0 and on["invalid"] == on["invalidRejected"] > 0
    assert {"prr", "latencyP95Ms", "deadlineMissRate", "informationAgeMs"} <= set(on["link"])
    code, out, _ = _run(capsys, "trace", "replay", str(generated), "--no-auth", "--json")
    off = json.loads(out)
    assert off["authenticate"] is False and off["badAccepts"] > 0
    code, out, _ = _run(capsys, "trace", "replay", str(generated))
    assert code == 0 and "bad accepts" in out and "invalid messages rejected" in out and "PRR" in out
    code, out, _ = _run(capsys, "trace", "info", str(generated))
    assert code == 0 and "spoof=0.1" in out


@pytest.mark.rule("TRC-070", "TRC-072")
def test_export_and_import(generated: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cap = tmp_path / "t.pcapng"
    code, out, _ = _run(capsys, "trace", "export", str(generated), "-o", str(cap), "--json")
    assert code == 0
    n = json.loads(out)["frames"]
    back = tmp_path / "back.mcap"
    code, out, _ = _run(capsys, "trace", "import", str(cap), "-o", str(back), "--json")
    assert code == 0 and json.loads(out)["frames"] == n


@pytest.mark.rule("TRC-031")
def test_integrity_over_given_traces(generated: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, "trace", "integrity", str(generated), "--json")
    assert code == 0
    (row,) = json.loads(out)["rows"]
    assert row["authBadAccepts"] == 0 and row["noAuthBadAccepts"] > 0 and row["density"] == 50.0
    code, out, _ = _run(capsys, "trace", "integrity", str(generated))
    assert code == 0 and "Integrity under attack" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["trace", "replay", "{tmp}/missing.mcap"], "no such file"),
        (["trace", "info", "{tmp}/garbage.mcap"], "not an MCAP file"),
        (["trace", "replay", "{tmp}/cut.mcap"], "corrupt MCAP"),
        (["trace", "export", "{tmp}/garbage.mcap", "-o", "{tmp}/x.pcapng"], "not an MCAP file"),
        (["trace", "import", "{tmp}/missing.pcapng", "-o", "{tmp}/x.mcap"], "no such file"),
        (["trace", "import", "{tmp}/garbage.mcap", "-o", "{tmp}/x.mcap"], "pcap"),
        (["trace", "generate", "-o", "{tmp}/exists.mcap"], "already exists"),
        (["trace", "generate", "-o", "{tmp}/y.mcap", "--density", "20"], "50..250"),
        (["trace", "generate", "-o", "{tmp}/y.mcap", "--impairment", "N9"], "unknown impairment class"),
        (["trace", "generate", "-o", "{tmp}/y.mcap", "--faults", "jamming"], "unknown fault family"),
        (["trace", "generate", "-o", "{tmp}/y.mcap", "--scenario", "parade"], "unknown episode"),
    ],
)
def test_bad_input_gives_one_clean_error_line(argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "garbage.mcap").write_bytes(b"garbage, not a trace\n" * 10)
    (tmp_path / "cut.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)))
    (tmp_path / "exists.mcap").write_bytes(b"")
    code, out, err = _run(capsys, *[a.format(tmp=tmp_path) for a in argv])
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], err
    assert "Traceback" not in err
    assert not (tmp_path / "y.mcap").exists()
