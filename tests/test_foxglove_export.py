"""The Foxglove export (``v2v trace export --format foxglove``) [TRC-080]..[TRC-084]:
read back with the mcap library's reader, every message parsed with the
protobuf schema its channel names (the FileDescriptorSet the file carries,
which must be the one Foxglove's own SDK publishes), and encoded exactly as
the SDK's own message classes encode it."""

from __future__ import annotations

import json
import re
from collections import Counter
from pathlib import Path
from typing import Any

import foxglove.messages as sdk
import pytest
from google.protobuf.message import DecodeError
from google.protobuf.unknown_fields import UnknownFieldSet
from mcap.reader import make_reader

from v2vproto.cli import main
from v2vproto.codec import decode_pdu
from v2vproto.foxglove import SCHEMA_NAMES, FoxgloveWriter, SchemaError, encode, message_class, to_plain
from v2vproto.security.envelope import parse_envelope
from v2vproto.traces import FaultConfig, ScenarioConfig, TraceConfig, generate_trace, iter_trace
from v2vproto.traces.replay import replay_trace

TOPIC_SCHEMA = [
    (re.compile(r"/v2v/aircraft/\d+/fix"), "foxglove.LocationFix"),
    (re.compile(r"/v2v/scene"), "foxglove.SceneUpdate"),
    (re.compile(r"/tf"), "foxglove.FrameTransform"),
    (re.compile(r"/v2v/verdicts"), "foxglove.Log"),
]


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # two receivers, every fault family, and the contingency episode (it
    # starts at 3 s and needs 10 s) with its hazard zone
    path = tmp_path_factory.mktemp("fox") / "t.mcap"
    cfg = TraceConfig(scenario=ScenarioConfig(n_aircraft=8, duration_s=13.5, seed=5), faults=FaultConfig(rates={"mixed": 0.1}), receivers=2)
    generate_trace(cfg, path)
    return path


@pytest.fixture(scope="module")
def exported(trace: Path) -> tuple[Path, dict[str, Any]]:
    out = trace.with_name("t-foxglove.mcap")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["trace", "export", str(trace), "--format", "foxglove", "-o", str(out), "--json"]) == 0
    return out, json.loads(buf.getvalue())


def _no_unknown_fields(msg: Any) -> bool:
    """No field the schema does not define, at any depth."""
    if len(UnknownFieldSet(msg)):
        return False
    for field, value in msg.ListFields():
        if field.message_type is not None:
            values = value if isinstance(value, (list, tuple)) or hasattr(value, "add") else [value]
            if not all(_no_unknown_fields(v) for v in values):
                return False
    return True


def _read(path: Path) -> tuple[Any, list[tuple[Any, Any, Any, dict[str, Any]]]]:
    """The summary and every message, parsed with the schema the file itself
    carries for its channel (and checked to be that schema's canonical form)."""
    classes: dict[int, Any] = {}
    out = []
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=False):  # file order
            cls = classes.get(schema.id)
            if cls is None:
                cls = classes[schema.id] = message_class(schema.name, schema.data)
            msg = cls.FromString(message.data)
            assert _no_unknown_fields(msg), (schema.name, message.data.hex())
            assert msg.SerializeToString() == message.data
            out.append((schema, channel, message, to_plain(msg)))
    return summary, out


@pytest.mark.rule("TRC-080", "TRC-081")
def test_channels_name_foxglove_schemas_as_the_sdk_publishes_them(exported: tuple[Path, dict[str, Any]]) -> None:
    out, _ = exported
    summary, _messages = _read(out)
    names = {s.name for s in summary.schemas.values()}
    assert names == set(SCHEMA_NAMES)
    for s in summary.schemas.values():
        assert s.encoding == "protobuf"
        published = getattr(sdk, s.name.removeprefix("foxglove.")).get_schema()
        assert (published.name, published.encoding, bytes(published.data)) == (s.name, "protobuf", s.data)
    topics = set()
    for ch in summary.channels.values():
        assert ch.message_encoding == "protobuf"
        want = next(name for pattern, name in TOPIC_SCHEMA if pattern.fullmatch(ch.topic))
        assert summary.schemas[ch.schema_id].name == want, ch.topic
        topics.add(ch.topic)
    assert {"/v2v/scene", "/tf", "/v2v/verdicts"} <= topics
    assert sum(1 for t in topics if t.startswith("/v2v/aircraft/")) >= 6


@pytest.mark.rule("TRC-081", "TRC-083")
def test_every_message_parses_with_the_schema_it_names_and_log_times_are_in_order(exported: tuple[Path, dict[str, Any]]) -> None:
    out, doc = exported
    summary, messages = _read(out)  # parses and checks every message
    last = -1
    per_schema: Counter[str] = Counter()
    for schema, _channel, message, _value in messages:
        assert message.log_time >= last
        last = message.log_time
        per_schema[schema.name] += 1
    assert len(messages) == doc["messages"] == summary.statistics.message_count
    assert set(per_schema) == set(SCHEMA_NAMES)


@pytest.mark.rule("TRC-081")
def test_messages_are_encoded_as_the_sdks_own_classes_encode_them(exported: tuple[Path, dict[str, Any]]) -> None:
    # an encoder independent of ours: foxglove-sdk's message classes
    out, _ = exported
    _summary, messages = _read(out)
    logs = [(m, v) for s, _c, m, v in messages if s.name == "foxglove.Log"][:200]
    levels = {int(level): level for level in (sdk.LogLevel.Info, sdk.LogLevel.Warning, sdk.LogLevel.Error)}
    for message, v in logs:
        theirs = sdk.Log(
            timestamp=sdk.Timestamp(sec=v["timestamp"]["sec"], nsec=v["timestamp"]["nsec"]),
            level=levels[v["level"]], message=v["message"], name=v["name"], file=v["file"], line=v["line"],
        )
        assert theirs.encode() == message.data
    transforms = [(m, v) for s, _c, m, v in messages if s.name == "foxglove.FrameTransform"][:200]
    assert transforms
    for message, v in transforms:
        theirs = sdk.FrameTransform(
            timestamp=sdk.Timestamp(sec=v["timestamp"]["sec"], nsec=v["timestamp"]["nsec"]),
            parent_frame_id=v["parent_frame_id"], child_frame_id=v["child_frame_id"],
            translation=sdk.Vector3(**v["translation"]), rotation=sdk.Quaternion(**v["rotation"]),
        )
        assert theirs.encode() == message.data


@pytest.mark.rule("TRC-081")
def test_a_message_that_does_not_fit_its_schema_is_refused(exported: tuple[Path, dict[str, Any]]) -> None:
    # the checks above can fail: a misspelled field, a Log level Foxglove does
    # not define, a wrong kind of value; and cut bytes do not parse
    out, _ = exported
    _summary, messages = _read(out)
    fix = next(v for s, _c, _m, v in messages if s.name == "foxglove.LocationFix")
    log_schema, _c, log_message, log = next((s, c, m, v) for s, c, m, v in messages if s.name == "foxglove.Log")
    encode("foxglove.LocationFix", fix)  # as read back: fits
    with pytest.raises(SchemaError, match=r"foxglove\.LocationFix\.position_covarianse_type: .*no field"):
        encode("foxglove.LocationFix", {**{k: v for k, v in fix.items() if k != "position_covariance_type"}, "position_covarianse_type": 1})
    with pytest.raises(SchemaError, match=r"foxglove\.Log\.level: 9 is not a value"):
        encode("foxglove.Log", {**log, "level": 9})
    with pytest.raises(SchemaError, match=r"foxglove\.Log\.message: expected a string"):
        encode("foxglove.Log", {**log, "message": 5})
    with pytest.raises(DecodeError):
        message_class(log_schema.name, log_schema.data).FromString(log_message.data[:-3])


def _genuine_beacons(trace: Path) -> dict[tuple[int, int, int], tuple[int, int]]:
    """(station, sequence, generation ms) -> (latitude, longitude) of every genuine beacon."""
    got = {}
    for item in iter_trace(trace):
        if item.label is None or item.label.kind not in ("genuine", "reorder"):
            continue
        kind, body = decode_pdu(parse_envelope(item.frame).payload)
        if kind == "beacon":
            p = body["kinematics"]["position"]
            got[(body["stationId"], body["sequenceNumber"], body["generationTime"])] = (p["latitude"], p["longitude"])
    return got


@pytest.mark.rule("TRC-082")
def test_positions_come_only_from_accepted_frames_once_per_transmission(trace: Path, exported: tuple[Path, dict[str, Any]]) -> None:
    out, doc = exported
    _summary, messages = _read(out)
    genuine = _genuine_beacons(trace)
    fixes = []
    for schema, channel, _message, v in messages:
        if schema.name != "foxglove.LocationFix":
            continue
        meta = {kv["key"]: kv["value"] for kv in v["metadata"]}
        sid, seq = int(meta["stationId"]), int(meta["sequence"])
        assert channel.topic == f"/v2v/aircraft/{sid}/fix"
        gen_ms = (v["timestamp"]["sec"] * 10**9 + v["timestamp"]["nsec"]) // 10**6
        fixes.append((sid, seq, gen_ms, v["latitude"], v["longitude"]))
    keys = [(sid, seq) for sid, seq, *_ in fixes]
    assert len(keys) == len(set(keys))  # once per transmission, two receivers or not
    by_key = {(sid, seq): latlon for (sid, seq, _gen), latlon in genuine.items()}
    for sid, seq, _gen_ms, lat, lon in fixes:
        # a genuine beacon's position: never a spoof's edited one
        assert (sid, seq) in by_key
        assert (lat, lon) == pytest.approx((by_key[(sid, seq)][0] * 1e-7, by_key[(sid, seq)][1] * 1e-7), abs=1e-9)
    assert len(fixes) >= 0.9 * len({(s, q) for s, q, _ in genuine})


@pytest.mark.rule("TRC-082")
def test_every_verdict_is_a_log_line_at_its_level(trace: Path, exported: tuple[Path, dict[str, Any]]) -> None:
    out, doc = exported
    _summary, messages = _read(out)
    logs = [v for s, _c, _m, v in messages if s.name == "foxglove.Log"]
    result = replay_trace(trace, verify_memo=False)
    assert len(logs) == doc["frames"] == result.frames
    outcomes = Counter()
    for (_label, outcome), n in result.by_outcome.items():
        outcomes[outcome] += n
    levels = Counter(entry["level"] for entry in logs)
    assert levels == Counter({2: outcomes["ACCEPT"], 3: outcomes["DEGRADE"], 4: outcomes["REJECT"]}) - Counter()
    assert {entry["name"] for entry in logs} == {f"rx/{r}" for r in doc["receivers"]}
    rejected = [e["message"] for e in logs if e["level"] == 4]
    assert any(re.search(r"REJECT CRYPTO_VERIFICATION_FAILURE \[TRU-005\].*; label spoof/forged, as expected$", m) for m in rejected)
    assert not any("NOT as expected" in e["message"] for e in logs)


@pytest.mark.rule("TRC-082")
def test_the_scene_has_aircraft_intents_and_a_hazard_zone_that_goes(exported: tuple[Path, dict[str, Any]]) -> None:
    out, _ = exported
    _summary, messages = _read(out)
    made, deleted = {}, {}
    aircraft = set()
    with_intent = 0
    frames = set()
    for schema, _channel, message, v in messages:
        if schema.name == "foxglove.FrameTransform":
            assert v["parent_frame_id"] == "map"
            frames.add(v["child_frame_id"])
        if schema.name != "foxglove.SceneUpdate":
            continue
        for e in v["entities"]:
            assert e["frame_id"] == "map"
            if e["id"].startswith("aircraft/"):
                aircraft.add(e["id"])
                with_intent += bool(e["lines"]) and len(e["lines"][0]["points"]) >= 2
            elif e["id"].startswith("hazard/"):
                made.setdefault(e["id"], message.log_time)
                (cyl,) = e["cylinders"]
                assert cyl["size"]["x"] == pytest.approx(300.0)  # radius 150 m
        for d in v["deletions"]:
            deleted.setdefault(d["id"], message.log_time)
    assert len(aircraft) >= 6 and frames == aircraft
    assert with_intent > 0
    assert made and set(made) <= set(deleted)
    assert all(deleted[h] > made[h] for h in made)


@pytest.mark.rule("TRC-084")
def test_an_existing_output_is_kept_without_force(trace: Path, tmp_path: Path, capsys: Any) -> None:
    out = tmp_path / "x.mcap"
    out.write_bytes(b"precious")
    assert main(["trace", "export", str(trace), "--format", "foxglove", "-o", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert out.read_bytes() == b"precious"
    # an .mcap output means the Foxglove export; --force replaces the file whole
    assert main(["trace", "export", str(trace), "-o", str(out), "--force"]) == 0
    assert out.read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert [p.name for p in tmp_path.iterdir()] == ["x.mcap"]
    assert main(["trace", "export", str(trace), "--format", "foxglove", "-o", str(trace), "--force"]) == 2


@pytest.mark.rule("TRC-084")
def test_a_failed_export_leaves_nothing_behind(trace: Path, tmp_path: Path, monkeypatch: Any) -> None:
    from v2vproto.foxglove import FoxgloveExporter, export_trace

    real = FoxgloveExporter.add

    def failing(self: Any, *args: Any, **kwargs: Any) -> None:
        if self.frames >= 300:
            raise RuntimeError("disk on fire")
        real(self, *args, **kwargs)

    monkeypatch.setattr(FoxgloveExporter, "add", failing)
    out = tmp_path / "y.mcap"
    with pytest.raises(RuntimeError):
        export_trace(trace, out)
    assert list(tmp_path.iterdir()) == []
    out.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        export_trace(trace, out, force=True)
    assert out.read_bytes() == b"old" and list(tmp_path.iterdir()) == [out]


@pytest.mark.rule("TRC-084")
def test_the_writer_refuses_a_directory_and_keeps_the_umask_mode(tmp_path: Path) -> None:
    import os

    from v2vproto.foxglove import FoxgloveError

    with pytest.raises(FoxgloveError):
        FoxgloveWriter(tmp_path)
    out = tmp_path / "z.mcap"
    with FoxgloveWriter(out) as w:
        w.write("/v2v/verdicts", "foxglove.Log", 5, {"timestamp": {"sec": 0, "nsec": 5}, "level": 2, "message": "m", "name": "rx", "file": "", "line": 0})
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask
