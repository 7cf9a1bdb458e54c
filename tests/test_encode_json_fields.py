"""``v2v encode`` reads JSON strictly [ENC-006], [ENC-020]: an unknown or
misspelled field is an error naming its path (it used to be dropped with
exit status 0), and every other field error is one line naming the field,
without Python's internals (dict reprs, ``'>=' not supported ...``)."""

from __future__ import annotations

import copy
import json

import pytest

from v2vproto import codec
from v2vproto.codec import EncodeError

from .conformance_helpers import v2v


@pytest.fixture(scope="module")
def beacon() -> dict:
    proc = v2v("encode", "--example", "beacon", "--emit-json")
    assert proc.returncode == 0
    return json.loads(proc.stdout)


def _encode(tmp_path, value) -> tuple[int, str]:
    path = tmp_path / "m.json"
    path.write_text(json.dumps(value))
    proc = v2v("encode", str(path))
    return proc.returncode, proc.stderr


def edit(value: dict, fn) -> dict:
    v = copy.deepcopy(value)
    fn(v)
    return v


CASES = {
    "unknown field": (
        lambda v: v["message"]["beacon"].update(bogusField=1),
        "V2vPdu.message.beacon.bogusField: unknown field", "ENC-020",
    ),
    "misspelled field": (
        lambda v: v["message"]["beacon"].update(sequenceNumbr=v["message"]["beacon"].pop("sequenceNumber")),
        "V2vPdu.message.beacon.sequenceNumbr: unknown field (did you mean 'sequenceNumber'?)", "ENC-020",
    ),
    "nested unknown field": (
        lambda v: v["message"]["beacon"]["kinematics"]["position"].update(alt=5),
        "V2vPdu.message.beacon.kinematics.position.alt: unknown field (did you mean 'altitude'?)", "ENC-020",
    ),
    "unknown field in a list element": (
        lambda v: v["message"]["beacon"]["intent"]["waypoints"][1].update(speed=3),
        "V2vPdu.message.beacon.intent.waypoints[1].speed: unknown field", "ENC-020",
    ),
    "misspelled alternative": (
        lambda v: v.update(message={"beakon": v["message"]["beacon"]}),
        "V2vPdu.message.beakon: unknown alternative (did you mean 'beacon'?)", "ENC-020",
    ),
    "misspelled protocolVersion": (
        lambda v: v.update(protocolVersoin=v.pop("protocolVersion")),
        "V2vPdu.protocolVersoin: unknown field (did you mean 'protocolVersion'?)", "ENC-020",
    ),
    "string for an integer": (
        lambda v: v["message"]["beacon"].update(sequenceNumber="7"),
        'V2vPdu.message.beacon.sequenceNumber: expected an integer, got a string "7"', "ENC-006",
    ),
    "missing required field": (
        lambda v: v["message"]["beacon"]["kinematics"].pop("heading"),
        "V2vPdu.message.beacon.kinematics.heading: missing (a required field)", "ENC-006",
    ),
    "number for an object": (
        lambda v: v["message"]["beacon"].update(kinematics=5),
        "V2vPdu.message.beacon.kinematics: expected an object (a SEQUENCE), got a number 5", "ENC-006",
    ),
    "bad hex": (
        lambda v: v["message"]["beacon"]["awareness"].update(sensorHealth="zz"),
        "V2vPdu.message.beacon.awareness.sensorHealth: expected a hex string", "ENC-006",
    ),
    "boolean for an integer": (
        lambda v: v["message"]["beacon"].update(validityMs=True),
        "V2vPdu.message.beacon.validityMs: expected an integer, got a boolean true", "ENC-006",
    ),
}


@pytest.mark.rule("ENC-006", "ENC-020")
@pytest.mark.parametrize("name", list(CASES))
def test_field_errors_are_one_line_naming_the_path_and_rule(tmp_path, beacon, name):
    change, says, rule = CASES[name]
    code, stderr = _encode(tmp_path, edit(beacon, change))
    assert code == 1, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and lines[0].endswith(f"[{rule}]"), stderr
    assert "Traceback" not in stderr and "not supported between" not in stderr and "{'" not in stderr
    assert len(lines[0]) < 400


@pytest.mark.rule("ENC-020")
def test_the_message_alone_and_the_whole_pdu_still_encode(tmp_path, beacon):
    whole = v2v("encode", "--example", "beacon").stdout
    path = tmp_path / "m.json"
    path.write_text(json.dumps(beacon["message"]))
    assert v2v("encode", str(path)).stdout == whole
    path.write_text(json.dumps(beacon))
    assert v2v("encode", str(path)).stdout == whole


@pytest.mark.rule("ENC-020")
def test_the_api_raises_the_typed_error(beacon):
    bad = edit(beacon, lambda v: v["message"]["beacon"].update(bogus=1))
    with pytest.raises(EncodeError) as info:
        codec.from_json("V2vPdu", json.dumps(bad))
    assert info.value.path == "V2vPdu.message.beacon.bogus" and info.value.rule == "ENC-020"
