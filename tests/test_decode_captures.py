"""``v2v decode`` through the command line, as a field engineer uses it:
captures the project produces (a generated trace, exported), hand-made
pcap/pcapng records (Ethernet, radiotap/802.11, UDP), hex lines, truncated
files and garbage.  spec/decoding.md."""

from __future__ import annotations

import hashlib
import io
import json
import re
import struct
import sys
from pathlib import Path

import pytest

from tests.conftest import T0, FrameFactory
from v2vproto._resources import resource_path
from v2vproto.capture import LINKTYPE_ETHERNET, LINKTYPE_IEEE802_11_RADIOTAP, CaptureWriter, encapsulate, read_capture
from v2vproto.cli import main
from v2vproto.decoding import detect_format
from v2vproto.security.time import leap_seconds_before, time64_to_unix
from v2vproto.traces.mcap_io import time64_to_unix_ns
from v2vproto.security.envelope import DEFAULT_PSID
from v2vproto.wsmp import wrap_wsm

T0_NS = time64_to_unix_ns(T0, leap_seconds_before(time64_to_unix(T0)))
MS_NS = 1_000_000
VECTOR = resource_path("conformance", "vectors", "app", "beacon.hex")


def run(capsys, *argv, stdin: bytes | None = None, monkeypatch=None):
    if stdin is not None:
        monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(stdin)))
    code = main([str(a) for a in argv])
    c = capsys.readouterr()
    return code, c.out, c.err


def jsonl(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


# -- a trace the project generates, exported -----------------------------------------


@pytest.fixture(scope="module")
def trace(tmp_path_factory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("trace")
    mcap, pcapng = d / "t.mcap", d / "t.pcapng"
    argv = ["trace", "generate", "-o", mcap, "--aircraft", "12", "--duration", "3", "--faults", "mixed", "--fault-rate", "0.08", "--impairment", "N2", "--seed", "11"]
    assert main([str(a) for a in argv]) == 0
    assert main(["trace", "export", str(mcap), "-o", str(pcapng)]) == 0
    return mcap, pcapng


def _replay(capsys, mcap: Path) -> dict:
    code, out, _ = run(capsys, "trace", "replay", mcap, "--json")
    assert code == 0
    return json.loads(out)


_SAME = ("prrSequence", "meanSenderPrr", "latencyMeanMs", "latencyP50Ms", "latencyP95Ms", "latencyP99Ms", "deadlineMissRate", "informationAgeMs")


@pytest.mark.rule("DEC-023", "DEC-012", "DEC-020")
def test_summary_of_the_export_matches_the_trace_replay(trace, capsys):
    mcap, pcapng = trace
    replay = _replay(capsys, mcap)
    code, out, _ = run(capsys, "decode", pcapng, "--trust", "embedded", "--summary", "--json")
    assert code == 1  # the injected faults are rejected
    s = json.loads(out)
    assert s["verified"] and s["input"]["complete"] and s["frames"] == replay["frames"]
    for key in _SAME:
        assert s["link"][key] == replay["link"][key], key
    outcomes = {k: sum(r[k] for r in replay["byLabel"]) for k in ("ACCEPT", "DEGRADE", "REJECT")}
    assert {k: s["verdicts"][k] for k in outcomes} == outcomes
    assert s["verdicts"]["REJECT"] > 0 and s["link"]["latencyP95Ms"] is not None
    assert s["link"]["deadlineMisses"] == round(replay["link"]["deadlineMissRate"] * s["link"]["latencyFrames"])
    # per sender: the frames add up, and each sender's figures are its own
    assert sum(x["frames"] for x in s["senders"]) == s["frames"]
    assert all(0 < x["prrSequence"] <= 1 for x in s["senders"] if x["prrSequence"] is not None)


@pytest.mark.rule("DEC-023", "DEC-002")
def test_the_mcap_trace_itself_decodes_to_the_same_summary(trace, capsys):
    mcap, pcapng = trace
    code, out, _ = run(capsys, "decode", mcap, "--trust", mcap, "--summary", "--json")
    from_mcap = json.loads(out)
    code2, out2, _ = run(capsys, "decode", pcapng, "--trust", mcap, "--summary", "--json")
    from_pcap = json.loads(out2)
    assert from_mcap["input"]["format"] == "mcap" and from_pcap["input"]["format"] == "pcapng"
    for key in ("frames", "verdicts", "reasons", "link", "senders"):
        got = dict(from_mcap[key]) if key == "link" else from_mcap[key]
        if key == "link":
            assert got.pop("prr") is not None  # ground truth, only an MCAP trace records it
        assert got == from_pcap[key], key


@pytest.mark.rule("DEC-011", "DEC-014")
def test_without_trust_frames_are_decoded_and_marked_unverified(trace, capsys):
    _, pcapng = trace
    code, out, _ = run(capsys, "decode", pcapng, "--json")
    records = jsonl(out)
    assert records and all(r["verified"] is False and r["verdict"] is None for r in records)
    good = [r for r in records if r["ok"]]
    assert good and all(r["station"] is not None and r["signer"]["digest"] for r in good)
    assert all(r["link"]["encapsulation"] == "ethernet" and r["receiver"] is not None and r["txTimeNs"] for r in good)
    assert all(r["label"]["kind"] for r in records)
    # tampered payloads fail to decode, and say where
    bad = [r for r in records if not r["ok"]]
    assert all(r["error"]["stage"] in ("envelope", "payload") and r["error"]["rule"] for r in bad)
    assert code == (1 if bad else 0)


def _spec_keys() -> list[str]:
    text = resource_path("spec", "decoding.md").read_text(encoding="utf-8")
    table = text.split("**[DEC-014]**", 1)[1].split("**[DEC-015]**", 1)[0]
    keys = []
    for line in table.splitlines():
        m = re.match(r"\| (`[^|]+`) \|", line)
        if m:
            keys += re.findall(r"`(\w+)`", m.group(1))
    return keys


@pytest.mark.rule("DEC-014")
def test_every_documented_json_key_is_in_every_record_and_in_help(trace, capsys):
    _, pcapng = trace
    keys = _spec_keys()
    assert len(keys) >= 25
    code, out, _ = run(capsys, "decode", pcapng, "--trust", "embedded", "--json")
    records = jsonl(out)
    signed = [r for r in records if r["ok"]]
    for r in records:
        missing = [k for k in keys if k not in r and k not in ("envelope", "value")]
        assert not missing, (r["frame"], missing)
    assert all("envelope" in r and "value" in r for r in signed)
    with pytest.raises(SystemExit):
        main(["decode", "--help"])
    help_text = capsys.readouterr().out
    assert all(k in help_text for k in keys)
    coordination = [r for r in records if r["message"] == "coordination"]
    assert coordination and all(r["lifecycle"] and r["function"] and len(r["transaction"]) == 2 for r in coordination)


@pytest.mark.rule("DEC-012", "DEC-015")
def test_trust_gives_the_protocols_own_verdicts_and_the_table_shows_them(trace, capsys):
    _, pcapng = trace
    code, out, _ = run(capsys, "decode", pcapng, "--trust", "embedded", "--json")
    records = jsonl(out)
    assert code == 1
    for r in records:
        label = r["label"]
        assert r["verdict"]["outcome"] in label["expect"]["outcomes"], r["frame"]
        if label["expect"]["reason"]:
            assert r["verdict"]["reason"] == label["expect"]["reason"]
    code, table, _ = run(capsys, "decode", pcapng, "--trust", "embedded")
    lines = table.splitlines()
    assert lines[0].split()[:3] == ["#", "rx", "time"] and "verdict" in lines[0]
    assert len(lines) == len(records) + 2
    assert sum("REJECT" in ln for ln in lines) == sum(r["verdict"]["outcome"] == "REJECT" for r in records)


@pytest.mark.rule("DEC-012")
def test_filters_select_without_changing_verdicts(trace, capsys):
    _, pcapng = trace
    _, out, _ = run(capsys, "decode", pcapng, "--trust", "embedded", "--json")
    every = jsonl(out)
    sender = every[0]["station"]
    _, out, _ = run(capsys, "decode", pcapng, "--trust", "embedded", "--json", "--sender", sender, "--message", "beacon")
    mine = jsonl(out)
    assert mine and all(r["station"] == sender and r["message"] == "beacon" for r in mine)
    want = [r for r in every if r["station"] == sender and r["message"] == "beacon"]
    assert [(r["frame"], r["verdict"]) for r in mine] == [(r["frame"], r["verdict"]) for r in want]
    code, out, _ = run(capsys, "decode", pcapng, "--trust", "embedded", "--json", "--verdict", "accept,degrade")
    assert code == 0 and all(r["verdict"]["outcome"] != "REJECT" for r in jsonl(out))
    _, out, _ = run(capsys, "decode", pcapng, "--json", "--since", "+1", "--until", "+2")
    window = jsonl(out)
    t0 = every[0]["rxTimeNs"]
    assert window and all(t0 + 1e9 <= r["rxTimeNs"] <= t0 + 2e9 for r in window)
    assert len(window) == sum(t0 + 1e9 <= r["rxTimeNs"] <= t0 + 2e9 for r in every)
    coord = {r["function"] for r in every if r["function"]}
    fn = sorted(coord)[0]
    _, out, _ = run(capsys, "decode", pcapng, "--json", "--function", fn)
    assert {r["function"] for r in jsonl(out)} == {fn}
    code, _, err = run(capsys, "decode", pcapng, "--verdict", "maybe")
    assert code == 2 and "unknown maybe" in err


@pytest.mark.rule("DEC-030", "DEC-031")
def test_annotate_writes_a_commented_copy_and_never_touches_the_input(trace, capsys, tmp_path):
    _, pcapng = trace
    before = hashlib.sha256(pcapng.read_bytes()).hexdigest()
    out_file = tmp_path / "annotated.pcapng"
    code, _, err = run(capsys, "decode", pcapng, "--trust", "embedded", "--annotate", out_file, "--summary")
    assert code == 1 and "annotated" in err
    original = [r for r in read_capture(pcapng)]
    annotated = [r for r in read_capture(out_file)]
    assert len(annotated) == len(original)
    for a, o in zip(annotated, original):
        assert a.wsm == o.wsm and a.meta.timestamp_ns == o.meta.timestamp_ns
        assert a.meta.comments[: len(o.meta.comments)] == o.meta.comments  # labels kept
        assert a.meta.comments[-1].startswith("v2v-decode ")
    assert any(": REJECT " in a.meta.comments[-1] for a in annotated)
    assert any(": ACCEPT OK" in a.meta.comments[-1] for a in annotated)
    assert hashlib.sha256(pcapng.read_bytes()).hexdigest() == before
    # refusals: the input itself, an existing file, a non-capture input
    code, _, err = run(capsys, "decode", pcapng, "--annotate", pcapng, "--force")
    assert code == 2 and "the input is never modified" in err
    code, _, err = run(capsys, "decode", pcapng, "--annotate", out_file)
    assert code == 2 and "already exists" in err
    out_file.write_bytes(b"stale")
    code, _, _ = run(capsys, "decode", pcapng, "--trust", "embedded", "--verdict", "accept,degrade", "--annotate", out_file, "--force")
    assert code == 0 and len(list(read_capture(out_file))) == len(original)  # filters never drop records from OUT
    code, _, err = run(capsys, "decode", VECTOR, "--annotate", tmp_path / "x.pcapng")
    assert code == 2 and "not pcap or pcapng" in err and not (tmp_path / "x.pcapng").exists()
    assert hashlib.sha256(pcapng.read_bytes()).hexdigest() == before
    assert not list(tmp_path.glob("*.part"))


@pytest.mark.rule("DEC-013", "DEC-015")
def test_a_truncated_capture_decodes_up_to_the_cut_and_says_so(trace, capsys, tmp_path):
    _, pcapng = trace
    data = pcapng.read_bytes()
    cut = tmp_path / "cut.pcapng"
    cut.write_bytes(data[: len(data) * 2 // 3])
    full = len(list(read_capture(pcapng)))
    code, out, err = run(capsys, "decode", cut, "--json")
    records = jsonl(out)
    assert code == 1 and "cut short" in err and "Traceback" not in err
    assert 0 < len(records) < full
    assert [r["frame"] for r in records] == list(range(len(records)))
    code, out, _ = run(capsys, "decode", cut, "--summary", "--json")
    s = json.loads(out)
    assert s["input"]["complete"] is False and "ends inside" in s["input"]["problem"]
    # cut inside the section header: nothing to decode, still one clean line
    head = tmp_path / "head.pcapng"
    head.write_bytes(data[:10])
    code, out, err = run(capsys, "decode", head)
    assert code == 1 and out == "" and "cut short" in err and "Traceback" not in err


@pytest.mark.rule("DEC-001")
def test_standard_input_is_detected_like_a_file(trace, capsys, monkeypatch):
    _, pcapng = trace
    code, out, _ = run(capsys, "decode", "-", "--summary", "--json", stdin=pcapng.read_bytes(), monkeypatch=monkeypatch)
    s = json.loads(out)
    assert s["input"]["format"] == "pcapng" and s["frames"] == len(list(read_capture(pcapng)))


# -- hand-made captures ------------------------------------------------------------------


def _pcap_with(tmp_path: Path, name: str, records: list[tuple[bytes, int]], linktype: int = LINKTYPE_ETHERNET) -> Path:
    p = tmp_path / name
    with CaptureWriter(p, linktype=linktype) as w:
        for frame, ts in records:
            w.write(frame, ts)
    return p


@pytest.mark.rule("DEC-002", "DEC-013", "DEC-012")
def test_hand_made_records_bad_ones_shown_and_decoding_goes_on(pki, tmp_path, capsys):
    frames = FrameFactory(pki)
    good = [frames.beacon(1001, at=T0 + i * 100_000, seq=i) for i in range(3)]
    wsm = [wrap_wsm(f, DEFAULT_PSID) for f in good]
    arp = bytes.fromhex("ffffffffffff020000000001" "0806") + bytes(28)
    bad_wsmp = bytes.fromhex("ffffffffffff020000000001" "88dc") + b"\x07\x00\x01"  # WSMP version 7
    tampered = bytearray(good[2])
    tampered[-5] ^= 0xFF  # inside the signature
    records = [
        (encapsulate(wsm[0]), T0_NS + 10 * MS_NS),
        (arp, T0_NS + 20 * MS_NS),
        (bad_wsmp, T0_NS + 30 * MS_NS),
        (encapsulate(wsm[1], udp=True), T0_NS + 110 * MS_NS),
        (encapsulate(wrap_wsm(bytes(tampered), DEFAULT_PSID)), T0_NS + 210 * MS_NS),
    ]
    cap = _pcap_with(tmp_path, "mixed.pcap", records)
    code, out, err = run(capsys, "decode", cap, "--trust", pki.path, "--json")
    recs = jsonl(out)
    assert code == 1 and "Traceback" not in err
    assert [r["frame"] for r in recs] == [0, 2, 3, 4]  # the ARP record is skipped
    assert recs[0]["verdict"]["outcome"] == "ACCEPT" and recs[0]["link"]["encapsulation"] == "ethernet"
    assert recs[1]["ok"] is False and recs[1]["error"]["stage"] == "link" and recs[1]["error"]["rule"].startswith("WSM-")
    assert recs[2]["verdict"]["outcome"] == "ACCEPT" and recs[2]["link"]["encapsulation"] == "ethernet/ipv4/udp"
    assert recs[3]["verdict"]["reason"] == "CRYPTO_VERIFICATION_FAILURE"
    assert abs(recs[0]["ageMs"] - 10.0) < 0.01 and recs[2]["sequence"] == 1
    code, out, err = run(capsys, "decode", cap, "--trust", pki.path)
    assert "1 record(s) are not WSMP" in err and "WSMP version 7" in err


@pytest.mark.rule("DEC-002", "DEC-020")
def test_radiotap_pcapng_with_a_pki_directory(pki, tmp_path, capsys):
    frames = FrameFactory(pki)
    seqs = [0, 1, 2, 4, 5]  # sequence 3 lost
    recs = [(encapsulate(wrap_wsm(frames.beacon(1002, at=T0 + s * 100_000, seq=s), DEFAULT_PSID), LINKTYPE_IEEE802_11_RADIOTAP), T0_NS + s * 100 * MS_NS + 5 * MS_NS) for s in seqs]
    p = tmp_path / "air.pcapng"
    with CaptureWriter(p, linktype=LINKTYPE_IEEE802_11_RADIOTAP) as w:
        for frame, ts in recs:
            w.write(frame, ts)
    code, out, _ = run(capsys, "decode", p, "--trust", pki.path, "--summary", "--json")
    s = json.loads(out)
    assert code == 0 and s["verdicts"]["ACCEPT"] == 5
    assert s["link"]["prrSequence"] == round(5 / 6, 4)
    assert s["link"]["latencyFrames"] == 0 and s["link"]["latencyP95Ms"] is None  # no transmit time in a capture
    # age: always 5 ms right after a beacon; the gap of sequence 3 lets it grow to 205 ms
    assert s["senders"][0]["station"] == 1002 and s["link"]["informationAgeMs"] == pytest.approx(
        ((5 + 105) / 2 * 100 * 3 + (5 + 205) / 2 * 200) / 500, abs=0.01
    )
    code, out, _ = run(capsys, "decode", p, "--json")
    assert jsonl(out)[0]["link"]["encapsulation"] == "radiotap/802.11/snap"


@pytest.mark.rule("DEC-001", "DEC-003", "DEC-010", "DEC-013")
def test_hex_lines_and_raw_bytes(pki, tmp_path, capsys):
    frames = FrameFactory(pki)
    signed = frames.beacon(1003, at=T0, seq=9)
    f = tmp_path / "lines.hex"
    f.write_text(f"# two frames and a bad line\n{signed.hex()}\nzz\n{wrap_wsm(signed, DEFAULT_PSID).hex(':')}\n")
    code, out, err = run(capsys, "decode", f, "--trust", pki.path, "--now", "2026-06-01T12:00:00.050Z", "--json")
    recs = jsonl(out)
    assert code == 1 and [r["ok"] for r in recs] == [True, False, True]
    assert recs[0]["verdict"]["outcome"] == "ACCEPT" and recs[0]["ageMs"] == 50.0 and recs[0]["rxTime"] is None
    assert recs[1]["error"]["rule"] == "ENC-002"
    assert recs[2]["link"] == {"encapsulation": "wsmp", "psid": 0x4040}
    assert recs[2]["verdict"]["reason"] == "REPLAYED_SPDU"  # the same frame again: the station's own answer
    raw = tmp_path / "one.bin"
    raw.write_bytes(signed)
    code, out, _ = run(capsys, "decode", raw)
    assert code == 0 and "envelope" in out and "stationId: 1003" in out  # one frame: its tree
    code, out, _ = run(capsys, "decode", raw, "--format", "hex")
    assert code == 1


@pytest.mark.rule("DEC-001", "DEC-013")
@pytest.mark.parametrize(
    "blob,fmt,code,fragment",
    [
        (b"\x00\x01\x02garbage\xff" * 50, None, 1, "decode error"),
        (b"\xa1\xb2\xc3\xd4" + b"\x00" * 10, None, 1, "cut short"),
        (b"\x89MCAP0\r\n" + b"\x00" * 40, None, 2, "MCAP"),
        (b"not a capture at all", "pcapng", 2, "not a pcap or pcapng"),
        (b"", None, 2, "empty"),
    ],
)
def test_garbage_is_one_line_never_a_traceback(tmp_path, capsys, blob, fmt, code, fragment):
    p = tmp_path / "g.bin"
    p.write_bytes(blob)
    argv = ["decode", p] + (["--format", fmt] if fmt else [])
    got, out, err = run(capsys, *argv)
    assert got == code and fragment in err and "Traceback" not in err


def test_format_detection_from_magic_numbers():
    assert detect_format(b"\xa1\xb2\xc3\xd4rest") == "pcap"
    assert detect_format(b"\xd4\xc3\xb2\xa1rest") == "pcap"
    assert detect_format(b"\x4d\x3c\xb2\xa1rest") == "pcap"
    assert detect_format(b"\x0a\x0d\x0d\x0arest") == "pcapng"
    assert detect_format(b"\x89MCAP0\r\nrest") == "mcap"
    assert detect_format(b"0x0102\n# note\nab:cd\n") == "hex"
    assert detect_format(b"\x01\x02\x03") == "raw"
    assert detect_format(b"hello") == "raw"


def test_usage_errors(capsys, tmp_path):
    for argv, fragment in [
        (["decode", VECTOR, "--trust", tmp_path / "none"], "no such file"),
        (["decode", VECTOR, "--trust", tmp_path], "no pki.json"),
        (["decode", VECTOR, "--trust", "embedded"], "carries no v2v trace metadata"),
        (["decode", VECTOR, "--since", "yesterday"], "not a time"),
        (["decode", VECTOR, "--sender", "x"], "not a list of station IDs"),
    ]:
        code, _, err = run(capsys, *argv)
        assert code == 2 and fragment in err and "Traceback" not in err, argv


# -- streaming and progress (DEC-004, DEC-032) ------------------------------------------


def _repeat_capture(source: Path, target: Path, times: int) -> int:
    """A pcapng made of ``source``'s records repeated ``times`` times."""
    from v2vproto.capture import WsmRecord

    records = [r for r in read_capture(source) if isinstance(r, WsmRecord)]
    n = 0
    with CaptureWriter(target) as writer:
        for k in range(times):
            for r in records:
                writer.write_wsm(r.wsm, r.meta.timestamp_ns + k * 10_000 * MS_NS)
                n += 1
    return n


@pytest.mark.rule("DEC-004")
def test_decoding_memory_does_not_grow_with_the_number_of_frames(trace, tmp_path, capsys):
    import gc
    import tracemalloc

    _, pcapng = trace
    small, large = tmp_path / "small.pcapng", tmp_path / "large.pcapng"
    n_small = _repeat_capture(pcapng, small, 1)
    n_large = _repeat_capture(pcapng, large, 8)
    assert n_large == 8 * n_small and n_small > 100

    def peak(path: Path) -> int:
        main(["decode", str(small), "--summary", "--json"])  # warm caches and imports
        capsys.readouterr()
        gc.collect()
        tracemalloc.start()
        try:
            code = main(["decode", str(path), "--summary", "--json"])
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
            capsys.readouterr()
            assert code in (0, 1)

    p_small, p_large = peak(small), peak(large)
    # eight times the frames, well under twice the memory: per-sender state only
    assert p_large < 2 * p_small + 512 * 1024, (p_small, p_large)


@pytest.mark.rule("DEC-032")
def test_progress_goes_to_a_terminal_stderr_only_and_never_to_stdout(trace, capsys, monkeypatch):
    from rich.console import Console

    from v2vproto.cli import cmd_decode

    _, pcapng = trace
    # Not a terminal (as under pytest): no progress at all, stdout pure JSON.
    code, out, err = run(capsys, "decode", pcapng, "--json")
    assert "decoding" not in err
    assert all(json.loads(line) for line in out.splitlines())
    # A terminal stderr: the progress bar is drawn there, stdout stays pure JSON.
    screen = io.StringIO()
    monkeypatch.setattr(cmd_decode, "err", Console(file=screen, force_terminal=True, width=100))
    code2, out2, _ = run(capsys, "decode", pcapng, "--json")
    assert code2 == code
    assert "decoding" in screen.getvalue()
    assert out2 == out
