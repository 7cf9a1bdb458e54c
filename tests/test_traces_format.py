"""The trace file: MCAP layout, pcap round trip, tshark, streaming memory
(spec/traces.md TRC-001..TRC-005, TRC-051, TRC-070..TRC-073)."""

from __future__ import annotations

import gc
import json
import os
import shutil
import struct
import subprocess
import tracemalloc
from pathlib import Path

import pytest
from mcap.reader import make_reader

from v2vproto._resources import resource_path
from v2vproto.capture import read_capture
from v2vproto.security.envelope import DEFAULT_PSID
from v2vproto.traces import FaultConfig, ScenarioConfig, TraceConfig, TraceError, generate_trace, iter_trace, read_metadata
from v2vproto.traces.mcap_io import time64_to_unix_ns, unix_ns_to_time64
from v2vproto.traces.pcap import export_capture, import_capture, sender_mac

TSHARK = shutil.which("tshark")


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("fmt") / "t.mcap"
    cfg = TraceConfig(scenario=ScenarioConfig(n_aircraft=16, duration_s=6, seed=8), faults=FaultConfig(rates={"mixed": 0.1}), receivers=2)
    generate_trace(cfg, path)
    return path


@pytest.mark.rule("TRC-001", "TRC-002", "TRC-004", "TRC-006")
def test_plain_mcap_reader_sees_the_documented_topics_and_schemas(trace: Path) -> None:
    """The mcap library's own reader reads a version 2 trace: every channel
    has a schema, every JSON message validates against its jsonschema, and
    every frame is a CDR RxFrame naming a label defined before it."""
    jsonschema = pytest.importorskip("jsonschema")
    with trace.open("rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "v2vproto"
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert set(meta) == {"v2v.trace", "v2v.trace.summary"}
        assert json.loads(meta["v2v.trace"]["format"]) == "v2v-trace/2"
        receivers = json.loads(meta["v2v.trace"]["receivers"])
        assert len(receivers) == 2
        topics: dict[str, tuple[str, str, str, int]] = {}
        last: dict[str, int] = {}
        labels: set[int] = set()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema is not None, channel.topic
            n = topics.get(channel.topic, ("", "", "", 0))[3]
            topics[channel.topic] = (channel.message_encoding, schema.encoding, schema.name, n + 1)
            if schema.encoding == "jsonschema":
                jsonschema.validate(json.loads(message.data), json.loads(schema.data))
            if channel.topic == "/v2v/labels":
                entry = json.loads(message.data)
                assert entry["id"] == message.sequence == len(labels)  # ids in order of first use
                labels.add(entry["id"])
            elif channel.topic.endswith("/frames"):
                assert message.log_time >= last.get(channel.topic, 0)  # receive-time order
                assert message.publish_time <= message.log_time
                last[channel.topic] = message.log_time
                assert "struct RxFrame" in schema.data.decode()
                assert message.data[:4] == b"\x00\x01\x00\x00"  # CDR, little-endian
                _dist, lid, length = struct.unpack_from("<dII", message.data, 4)
                assert lid in labels and len(message.data) == 20 + length
    expect = {"/v2v/scenario": ("json", "jsonschema", "v2v.TraceMetadata"), "/v2v/labels": ("json", "jsonschema", "v2v.Label")}
    for rid in receivers:
        expect[f"/v2v/rx/{rid}/frames"] = ("cdr", "omgidl", "v2v::RxFrame")
    assert {t: v[:3] for t, v in topics.items()} == expect
    for rid in receivers:
        assert topics[f"/v2v/rx/{rid}/frames"][3] > 100
    assert 3 <= len(labels) < sum(topics[f"/v2v/rx/{rid}/frames"][3] for rid in receivers) / 10


@pytest.mark.rule("TRC-003")
def test_time_base_round_trips() -> None:
    t64 = 707_400_005_123_456
    ns = time64_to_unix_ns(t64, 5)
    assert unix_ns_to_time64(ns, 5) == t64
    assert ns == 1_780_315_200_123_456_000  # 2026-06-01T12:00:00.123456Z


@pytest.mark.rule("TRC-070", "TRC-071", "TRC-072")
def test_pcapng_export_import_round_trip(trace: Path, tmp_path: Path) -> None:
    cap = tmp_path / "t.pcapng"
    n = export_capture(trace, cap)
    records = list(read_capture(cap))
    assert len(records) == n
    assert all(r.psid == DEFAULT_PSID for r in records)
    back = tmp_path / "back.mcap"
    assert import_capture(cap, back) == n
    a, b = list(iter_trace(trace)), list(iter_trace(back))
    assert [(x.receiver, x.rx_ns, x.tx_ns, x.frame, x.label) for x in a] == [(y.receiver, y.rx_ns, y.tx_ns, y.frame, y.label) for y in b]
    assert read_metadata(back)[0] == read_metadata(trace)[0]
    assert records[0].meta.src == sender_mac(a[0].label.sender)


@pytest.mark.rule("TRC-072")
def test_plain_pcap_needs_metadata(trace: Path, tmp_path: Path) -> None:
    cap = tmp_path / "t.pcap"
    n = export_capture(trace, cap)
    with pytest.raises(TraceError, match="no v2v trace metadata"):
        import_capture(cap, tmp_path / "x.mcap")
    meta = read_metadata(trace)[0]
    out = tmp_path / "y.mcap"
    assert import_capture(cap, out, metadata=meta) == n
    items = list(iter_trace(out))
    assert {i.label.kind for i in items} == {"unlabelled"}
    assert [i.frame for i in items] == [i.frame for i in iter_trace(trace)]


@pytest.mark.rule("TRC-073")
@pytest.mark.skipif(TSHARK is None, reason="tshark is not installed")
def test_tshark_shows_no_malformed_frame(trace: Path, tmp_path: Path) -> None:
    cap = tmp_path / "t.pcapng"
    n = export_capture(trace, cap)
    plugin = resource_path("tools", "wireshark", "v2vproto.lua")
    env = dict(os.environ, HOME=str(tmp_path), XDG_CONFIG_HOME=str(tmp_path / ".config"))
    base = [TSHARK, "-n", "-X", f"lua_script:{plugin}", "-r", str(cap)]
    rows = subprocess.run([*base, "-T", "fields", "-e", "frame.number", "-e", "_ws.col.Protocol"], capture_output=True, text=True, env=env, timeout=120)
    assert rows.returncode == 0, rows.stderr
    assert "Lua Error" not in rows.stderr
    lines = rows.stdout.strip().splitlines()
    assert len(lines) == n
    assert all(line.split("\t")[1] == "V2V" for line in lines)
    bad = subprocess.run([*base, "-Y", "_ws.malformed || _ws.expert.severity >= error", "-T", "fields", "-e", "frame.number"], capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode == 0, bad.stderr
    assert bad.stdout.strip() == ""


@pytest.mark.rule("TRC-051")
def test_generation_and_replay_memory_does_not_grow_with_length(tmp_path: Path) -> None:
    from v2vproto.traces.replay import replay_trace

    gen_peaks, rep_peaks = [], []
    counts = []
    paths = []
    for duration in (3.0, 12.0):
        # no episodes: the short trace would have none (an episode needs 10 s)
        scn = ScenarioConfig(n_aircraft=8, duration_s=duration, seed=1, episodes=())
        cfg = TraceConfig(scenario=scn, faults=FaultConfig(rates={"mixed": 0.05}))
        paths.append(tmp_path / f"{duration}.mcap")
        gc.collect()
        tracemalloc.start()
        # a small chunk, so that both traces span several chunks of the writer's buffer
        counts.append(generate_trace(cfg, paths[-1], chunk_size=16 * 1024).frames)
        gen_peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    for path in paths:
        gc.collect()
        tracemalloc.start()
        # station memory is bounded by its retention windows (station.md); shorten
        # them so that both traces outlast every window
        replay_trace(path, station_overrides={"transaction_retention_ms": 2000, "sequence_memory_ms": 2000, "neighbor_expiry_ms": 2000})
        rep_peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert counts[1] > 3.5 * counts[0]
    assert gen_peaks[1] < gen_peaks[0] * 1.6, gen_peaks
    assert rep_peaks[1] < rep_peaks[0] * 1.6, rep_peaks


@pytest.mark.rule("TRC-001")
def test_reader_errors_are_typed(tmp_path: Path) -> None:
    with pytest.raises(TraceError, match="no such file"):
        read_metadata(tmp_path / "missing.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap at all")
    with pytest.raises(TraceError, match="not an MCAP"):
        read_metadata(junk)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(b"\x89MCAP0\r\n" + os.urandom(64))
    with pytest.raises(TraceError, match="corrupt"):
        list(iter_trace(cut))


@pytest.mark.rule("TRC-002", "DEC-040")
def test_read_metadata_reads_what_the_mcap_library_reads(trace: Path) -> None:
    meta, summary, stats = read_metadata(trace)
    with trace.open("rb") as fh:
        reader = make_reader(fh)
        lib = {m.name: {k: json.loads(v) for k, v in m.metadata.items()} for m in reader.iter_metadata()}
        st = reader.get_summary().statistics
        channels = reader.get_summary().channels
    assert meta == lib["v2v.trace"] and summary == lib["v2v.trace.summary"]
    assert stats["messages"] == st.message_count and stats["chunks"] == st.chunk_count
    assert stats["perChannel"] == {channels[c].topic: n for c, n in st.channel_message_counts.items()}
