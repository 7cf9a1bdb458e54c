"""The trace reader: the same frames and labels as the mcap library's reader
with Label.from_json, from this toolkit's traces and from other writers' MCAP
files; typed errors on damaged files; the replay's counts are the station's
verdicts frame by frame (spec/traces.md TRC-001, TRC-004, TRC-030, TRC-061)."""

from __future__ import annotations

import dataclasses
import json
import struct
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import NonSeekingReader
from mcap.writer import CompressionType, Writer

from v2vproto.station import ReferenceStation, StationConfig
from v2vproto.traces import FaultConfig, Label, ScenarioConfig, TraceConfig, TraceError, generate_trace, iter_trace, read_metadata
from v2vproto.traces.mcap_io import TraceTruncated, unix_ns_to_time64
from v2vproto.traces.replay import replay_trace, trust_store_for


def reference_read(path: Path) -> list[tuple[int, int, int, bytes, Label | None, int]]:
    """What iter_trace yields, computed with the mcap library's reader and
    Label.from_json: frames paired with their labels by (receiver, sequence),
    in the order the pairs complete, unpaired frames at the end."""
    frames: dict[tuple[int, int], tuple[int, int, bytes]] = {}
    labels: dict[tuple[int, int], Label] = {}
    table: dict[int, Label] = {}  # version 2: the label table, by id
    out = []
    with path.open("rb") as fh:
        for _schema, channel, m in NonSeekingReader(fh).iter_messages(log_time_order=False):
            if channel.topic == "/v2v/labels":
                entry = json.loads(m.data)
                table[entry.pop("id")] = Label.from_json(json.dumps({"seq": 0, **entry}))[1]
                continue
            if channel.message_encoding == "cdr":  # version 2: the frame names its label
                dist, lid, n = struct.unpack_from("<dII", m.data, 4)
                label = table.get(lid)
                if label is not None and dist == dist:
                    label = dataclasses.replace(label, distance_m=dist)
                out.append((int(channel.topic.split("/")[3]), m.log_time, m.publish_time, bytes(m.data[20 : 20 + n]), label, m.sequence))
                continue
            parts = channel.topic.split("/")
            if len(parts) != 5 or parts[:3] != ["", "v2v", "rx"] or parts[4] not in ("frames", "labels"):
                continue
            key = (int(parts[3]), m.sequence)
            if parts[4] == "frames":
                if key in labels:
                    out.append((key[0], m.log_time, m.publish_time, bytes(m.data), labels.pop(key), m.sequence))
                else:
                    frames[key] = (m.log_time, m.publish_time, bytes(m.data))
            else:
                label = Label.from_json(m.data)[1]
                if key in frames:
                    rx, tx, data = frames.pop(key)
                    out.append((key[0], rx, tx, data, label, m.sequence))
                else:
                    labels[key] = label
    out.extend((rid, rx, tx, data, None, seq) for (rid, seq), (rx, tx, data) in sorted(frames.items()))
    return out


def read(path: Path, **kwargs) -> list[tuple[int, int, int, bytes, Label | None, int]]:
    return [(i.receiver, i.rx_ns, i.tx_ns, i.frame, i.label, i.index) for i in iter_trace(path, **kwargs)]


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("reader") / "t.mcap"
    cfg = TraceConfig(scenario=ScenarioConfig(n_aircraft=12, duration_s=12, seed=3), faults=FaultConfig(rates={"mixed": 0.5}), receivers=4)
    # a small chunk, so that the trace spans many chunks
    generate_trace(cfg, path, chunk_size=32 * 1024)
    return path


@pytest.mark.rule("TRC-001", "TRC-004", "TRC-030")
def test_the_reader_reads_what_the_mcap_library_reads(trace: Path) -> None:
    want = reference_read(trace)
    assert len(want) > 1000
    assert {item[4].kind for item in want} > {"genuine", "spoof", "replay", "tamper"}
    assert read(trace) == want
    some = sorted({item[0] for item in want})[1:3]
    assert read(trace, receivers=some) == [item for item in want if item[0] in some]


def _label(seq: int, **fields) -> bytes:
    return json.dumps({"seq": seq, **fields}, separators=(",", ":")).encode()


GENUINE = {"kind": "genuine", "message": "beacon", "sender": 7, "invalid": False, "expect": {"outcomes": ["ACCEPT", "DEGRADE"], "reason": None}}
SPOOF = {"kind": "spoof", "variant": "forged", "message": "beacon", "sender": 7, "invalid": True, "expect": {"outcomes": ["REJECT"], "reason": "CRYPTO_VERIFICATION_FAILURE"}}


def _other_writer_labels() -> list[tuple[int, bytes | None, bytes | None]]:
    """(sequence, frame or None, label or None) on receiver 5, in file order:
    this toolkit's layout, then the same labels in the shapes another writer
    may give them."""
    rows: list[tuple[int, bytes | None, bytes | None]] = []
    for seq in range(6):  # the toolkit's own shape, twice per distinct label
        rows.append((seq, b"frame%d" % seq, _label(seq, **(GENUINE if seq % 2 else SPOOF), distanceM=100.5 + seq)))
    rows += [
        (6, b"f6", _label(6, **GENUINE)),  # no distance
        (7, b"f7", _label(7, **GENUINE, distanceM=250)),  # an integer distance
        (8, b"f8", _label(8, **GENUINE, distanceM=1.5e3)),  # an exponent
        (9, b"f9", _label(9, **GENUINE, distanceM=-0.0)),
        (10, b"f10", json.dumps({"seq": 10, **GENUINE, "distanceM": 3.0}).encode()),  # with spaces
        (11, b"f11", json.dumps({**GENUINE, "distanceM": 4.0, "seq": 11}, separators=(",", ":")).encode()),  # seq last
        (12, b"f12", json.dumps({"distanceM": 5.0, **SPOOF, "seq": 12}, separators=(",", ":")).encode()),
        (13, b"f13", _label(13, **{**GENUINE, "kind": "genuine", "sender": 8}, distanceM=6.0)),
        # a repeated key: the last one counts, as json.loads has it
        (14, b"f14", b'{"seq":14,' + json.dumps(GENUINE, separators=(",", ":")).encode()[1:-1] + b',"sender":9,"distanceM":7.0}'),
        (15, b"f15", b'{"seq":15,' + json.dumps(GENUINE, separators=(",", ":")).encode()[1:-1] + b',"distanceM":1.0,"distanceM":8.0}'),
        (16, None, _label(16, **SPOOF, distanceM=9.0)),  # a label before its frame ...
        (16, b"f16", None),  # ... and its frame
        (17, b"f17", None),  # a frame without a label
        (18, None, _label(18, **GENUINE, distanceM=1.0)),  # a label without a frame
        (19, b"f19", _label(19, **GENUINE, distanceM=2.0)),
    ]
    return rows


@pytest.mark.rule("TRC-001", "TRC-004", "TRC-030")
@pytest.mark.parametrize("layout", ["zstd", "lz4", "uncompressed", "unchunked"])
def test_an_mcap_file_of_another_writer_reads_as_the_mcap_library_reads_it(tmp_path: Path, layout: str) -> None:
    path = tmp_path / f"{layout}.mcap"
    compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}.get(layout, CompressionType.NONE)
    with path.open("wb") as fh:
        w = Writer(fh, chunk_size=200, compression=compression, use_chunking=layout != "unchunked")
        w.start(profile="v2vproto", library="another")
        other = w.register_channel("/somewhere/else", "json", 0)
        frames = w.register_channel("/v2v/rx/5/frames", "v2v-1609dot2", 0)
        labels = w.register_channel("/v2v/rx/5/labels", "json", 0)
        t = 1_780_315_200_000_000_000
        for seq, frame, label in _other_writer_labels():
            w.add_message(other, t, b"{}", t, seq)
            if frame is not None:
                w.add_message(frames, t + seq * 1000, frame, t, seq)
            if label is not None:
                w.add_message(labels, t + seq * 1000, label, t, seq)
        w.finish()
    want = reference_read(path)
    assert [item[5] for item in want] == list(range(17)) + [19, 17]
    assert read(path) == want


@pytest.mark.rule("TRC-030")
def test_a_label_that_is_not_a_label_is_refused_after_good_ones(tmp_path: Path) -> None:
    good = _label(0, **SPOOF, distanceM=1.0)
    rest = good[len(b'{"seq":0,') : good.rindex(b',"distanceM":')]
    bad = [
        b'{"seq":01,' + rest + b',"distanceM":1.0}',  # a leading zero is not JSON
        b'{"seq":1,' + rest + b',"distanceM":1.}',
        b'{"seq":1,' + rest + b',"distanceM":1.0',
        b'{"seq":1,' + rest + b',}',
        b'{"seq":1,' + rest[:-1] + b'}',
        b'{"seq":,' + rest + b"}",
        b'{"seq":1,"message":"beacon"}',
    ]
    for n, label in enumerate(bad):
        path = tmp_path / f"bad{n}.mcap"
        with path.open("wb") as fh:
            w = Writer(fh)
            w.start(profile="v2vproto", library="another")
            frames = w.register_channel("/v2v/rx/5/frames", "v2v-1609dot2", 0)
            labels = w.register_channel("/v2v/rx/5/labels", "json", 0)
            for seq, data in ((0, good), (1, label)):
                w.add_message(frames, 1000 + seq, b"frame", 1000, seq)
                w.add_message(labels, 1000 + seq, data, 1000, seq)
            w.finish()
        with pytest.raises((ValueError, KeyError)):
            reference_read(path)
        with pytest.raises(TraceError, match="not a label|corrupt"):
            read(path)


@pytest.mark.rule("TRC-001", "DEC-042")
def test_a_cut_trace_reads_up_to_the_cut(trace: Path, tmp_path: Path) -> None:
    data = trace.read_bytes()
    whole = read(trace)
    seen = []
    for cut in (100, len(data) // 3, len(data) // 2, len(data) - 40, len(data) - 1):
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(data[:cut])
        got = []
        with pytest.raises(TraceTruncated) as info:
            for i in iter_trace(path):
                got.append((i.receiver, i.rx_ns, i.tx_ns, i.frame, i.label, i.index))
        assert got == whole[: len(got)] and info.value.frames == len(got) and info.value.rule == "DEC-042"
        seen.append(len(got))
    assert seen[0] == 0 and 0 < seen[1] < seen[2] < len(whole) and seen[-1] == len(whole)
    path = tmp_path / "cut9.mcap"
    path.write_bytes(data[:9])
    with pytest.raises(TraceError):
        read(path)
    flipped = bytearray(data)
    for i in range(200, len(data), len(data) // 7):
        flipped[i] ^= 0xFF
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(flipped))
    try:
        read(path)
    except TraceError:
        pass


@pytest.mark.rule("TRC-060", "TRC-061")
def test_the_replay_counts_the_station_verdicts_frame_by_frame(trace: Path) -> None:
    meta = read_metadata(trace)[0]
    faults, leaps = meta["faults"], int(meta["timeBase"]["leapSeconds"])
    config = StationConfig(
        max_age_beacon_ms=int(faults["max_age_beacon_ms"]),
        max_age_coordination_ms=int(faults["max_age_coordination_ms"]),
        future_tolerance_ms=int(faults["future_tolerance_ms"]),
    )
    store = trust_store_for(meta)
    stations = {int(r): ReferenceStation(config, store) for r in meta["receivers"]}
    by_outcome, by_reason, bad = Counter(), Counter(), Counter()
    invalid = rejected = genuine = genuine_rejected = 0
    for item in iter_trace(trace):
        v = stations[item.receiver].receive(item.frame, unix_ns_to_time64(item.rx_ns, leaps))
        key = item.label.key
        by_outcome[(key, v.outcome.value)] += 1
        by_reason[(key, v.reason.name)] += 1
        if item.label.invalid:
            invalid += 1
            if v.outcome.value == "REJECT":
                rejected += 1
            else:
                bad[key] += 1
        elif item.label.kind == "genuine":
            genuine += 1
            genuine_rejected += v.outcome.value == "REJECT"
    res = replay_trace(trace)
    assert res.frames == sum(by_outcome.values())
    assert res.by_outcome == by_outcome
    assert res.by_reason == by_reason
    assert (res.invalid, res.invalid_rejected, res.bad_accepts, res.bad_accepts_by_label) == (invalid, rejected, sum(bad.values()), bad)
    assert (res.genuine, res.genuine_rejected) == (genuine, genuine_rejected)
    assert res.invalid > 100 and res.genuine > 100
