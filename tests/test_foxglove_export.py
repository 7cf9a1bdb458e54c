"""The Foxglove export (``v2v trace export --format foxglove``) [TRC-080]..[TRC-084]:
read back with the mcap library's reader, every message validated with the
jsonschema library against the published Foxglove schema its channel names."""

from __future__ import annotations

import hashlib
import json
import re
from collections import Counter
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from mcap.reader import make_reader

from v2vproto.cli import main
from v2vproto.codec import decode_pdu
from v2vproto.foxglove import SCHEMA_FILES, FoxgloveWriter, schema_data
from v2vproto.security.envelope import parse_envelope
from v2vproto.traces import FaultConfig, ScenarioConfig, TraceConfig, generate_trace, iter_trace
from v2vproto.traces.replay import replay_trace

SCHEMA_DIR = Path(__file__).resolve().parent.parent / "v2vproto" / "foxglove" / "schemas"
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


def _read(path: Path) -> tuple[Any, list[tuple[Any, Any, Any]]]:
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        messages = list(reader.iter_messages(log_time_order=False))  # file order
    return summary, messages


def _strict(schema: Any) -> Any:
    """The schema with ``additionalProperties: false`` on every object that
    lists its properties: our messages must use only the names Foxglove
    defines (the published files allow extras, which would hide a typo)."""
    if isinstance(schema, dict):
        out = {k: _strict(v) for k, v in schema.items()}
        if out.get("type") == "object" and "properties" in out:
            out.setdefault("additionalProperties", False)
        return out
    if isinstance(schema, list):
        return [_strict(v) for v in schema]
    return schema


@pytest.mark.rule("TRC-080", "TRC-081")
def test_channels_name_the_published_foxglove_schemas(exported: tuple[Path, dict[str, Any]]) -> None:
    out, _ = exported
    summary, _messages = _read(out)
    names = {s.name for s in summary.schemas.values()}
    assert names == set(SCHEMA_FILES)
    for s in summary.schemas.values():
        assert s.encoding == "jsonschema"
        # the published file, verbatim (its digest pinned beside it)
        assert s.data == (SCHEMA_DIR / SCHEMA_FILES[s.name][0]).read_bytes() == schema_data(s.name)
        assert hashlib.sha256(s.data).hexdigest() == SCHEMA_FILES[s.name][1]
        assert json.loads(s.data)["title"] == s.name
    topics = set()
    for ch in summary.channels.values():
        assert ch.message_encoding == "json"
        want = next(name for pattern, name in TOPIC_SCHEMA if pattern.fullmatch(ch.topic))
        assert summary.schemas[ch.schema_id].name == want, ch.topic
        topics.add(ch.topic)
    assert {"/v2v/scene", "/tf", "/v2v/verdicts"} <= topics
    assert sum(1 for t in topics if t.startswith("/v2v/aircraft/")) >= 6


@pytest.mark.rule("TRC-081", "TRC-083")
def test_every_message_validates_against_the_schema_it_names_and_log_times_are_in_order(exported: tuple[Path, dict[str, Any]]) -> None:
    out, doc = exported
    summary, messages = _read(out)
    validators = {}
    for sid, s in summary.schemas.items():
        schema = json.loads(s.data)
        jsonschema.Draft202012Validator.check_schema(schema)
        validators[sid] = (jsonschema.Draft202012Validator(schema), jsonschema.Draft202012Validator(_strict(schema)))
    last = -1
    per_schema: Counter[str] = Counter()
    for schema, channel, message in messages:
        value = json.loads(message.data)
        loose, strict = validators[schema.id]
        loose.validate(value)
        strict.validate(value)
        assert message.log_time >= last
        last = message.log_time
        per_schema[schema.name] += 1
    assert len(messages) == doc["messages"] == summary.statistics.message_count
    assert set(per_schema) == set(SCHEMA_FILES)


@pytest.mark.rule("TRC-080")
def test_a_broken_message_fails_its_schema(exported: tuple[Path, dict[str, Any]]) -> None:
    # the validation above can fail: a LocationFix without its covariance type,
    # a Log with a level Foxglove does not define
    out, _ = exported
    summary, messages = _read(out)
    fix = next(json.loads(m.data) for s, _c, m in messages if s.name == "foxglove.LocationFix")
    log = next(json.loads(m.data) for s, _c, m in messages if s.name == "foxglove.Log")
    del fix["position_covariance_type"]
    log["level"] = 9
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(fix, json.loads(schema_data("foxglove.LocationFix")))
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(log, json.loads(schema_data("foxglove.Log")))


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
    for schema, channel, message in messages:
        if schema.name != "foxglove.LocationFix":
            continue
        v = json.loads(message.data)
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
    logs = [json.loads(m.data) for s, _c, m in messages if s.name == "foxglove.Log"]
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
    for schema, _channel, message in messages:
        v = json.loads(message.data)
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
