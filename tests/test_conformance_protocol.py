"""The IUT adapter protocol (spec/iut-protocol.md): message validation,
framing, and the reference IUT's answers to good and bad requests."""

from __future__ import annotations

import json

import pytest

from conformance.iut import ReferenceIut
from conformance.protocol import (
    PROTOCOL_VERSION,
    ProtocolError,
    b64decode,
    decode_line,
    encode_line,
    validate_request,
    validate_response,
)


@pytest.mark.rule("IUT-001")
def test_a_line_is_one_json_object_and_round_trips():
    msg = {"id": 1, "op": "hello", "version": PROTOCOL_VERSION}
    line = encode_line(msg)
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    assert decode_line(line) == msg
    for bad in (b"\n", b"{not json}\n", b"\xff\xfe\n"):
        with pytest.raises(ProtocolError):
            decode_line(bad)


@pytest.mark.rule("IUT-003")
@pytest.mark.parametrize(
    "request_, fragment",
    [
        ([], "JSON object"),
        ({"op": "hello", "version": "1.0"}, "request.id"),
        ({"id": 1, "op": "dance"}, "unknown operation"),
        ({"id": 1, "op": "rx", "time": 5}, "missing field 'frame'"),
        ({"id": 1, "op": "rx", "time": "soon", "frame": ""}, "rx.time: expected an integer"),
        ({"id": 1, "op": "query", "what": "weather", "time": 0}, "not one of"),
        ({"id": 1, "op": "trigger", "time": 0, "action": "jump"}, "not one of"),
    ],
)
def test_bad_requests_are_refused_with_the_field_named(request_, fragment):
    with pytest.raises(ProtocolError) as info:
        validate_request(request_)
    assert fragment in str(info.value)


@pytest.mark.rule("IUT-004")
def test_base64_is_strict():
    assert b64decode("AAE=") == b"\x00\x01"
    for bad in ("AAE", "A*E=", 12):
        with pytest.raises(ProtocolError):
            b64decode(bad)  # type: ignore[arg-type]
    with pytest.raises(ProtocolError, match="rx.frame"):
        validate_request({"id": 1, "op": "rx", "time": 0, "frame": "not base64!"})


@pytest.mark.rule("IUT-001", "IUT-003", "IUT-013")
def test_responses_are_validated_against_their_request():
    req = {"id": 7, "op": "rx", "time": 0, "frame": ""}
    validate_response({"id": 7, "ok": True, "verdict": "REJECT", "reason": "INVALID_INPUT"}, req)
    with pytest.raises(ProtocolError, match="does not answer"):
        validate_response({"id": 8, "ok": True, "verdict": "REJECT", "reason": "X"}, req)
    with pytest.raises(ProtocolError, match="verdict"):
        validate_response({"id": 7, "ok": True, "verdict": "MAYBE", "reason": "X"}, req)
    with pytest.raises(ProtocolError, match="missing field 'reason'"):
        validate_response({"id": 7, "ok": True, "verdict": "ACCEPT"}, req)
    with pytest.raises(ProtocolError, match="error"):
        validate_response({"id": 7, "ok": False, "error": {"code": "OOPS"}}, req)
    validate_response({"id": 7, "ok": False, "error": {"code": "UNSUPPORTED", "message": "no"}}, req)


@pytest.mark.rule("IUT-010", "IUT-018")
def test_reference_iut_hello_declares_version_and_capabilities_and_needs_configure():
    iut = ReferenceIut()
    hello = iut.handle({"id": 1, "op": "hello", "version": PROTOCOL_VERSION})
    assert hello["ok"] and hello["version"] == PROTOCOL_VERSION
    assert {"rx.beacon", "tx.beacon", "timers"} <= set(hello["capabilities"])
    answer = iut.handle({"id": 2, "op": "rx", "time": 0, "frame": ""})
    assert answer == {"id": 2, "ok": False, "error": {"code": "NOT_CONFIGURED", "message": "configure first"}}
    bad = iut.handle({"id": 3, "op": "rx", "time": 0})
    assert bad["error"]["code"] == "BAD_REQUEST" and "frame" in bad["error"]["message"]


@pytest.mark.rule("IUT-012", "IUT-013")
def test_reference_iut_rejects_unknown_parameters_and_classifies_garbage():
    from conformance.cases import configure_for, catalog

    case = catalog()[0]
    iut = ReferenceIut()
    fields = configure_for(case)
    wrong = {**fields, "parameters": {**fields["parameters"], "warp_drive": 1}}
    assert iut.handle({"id": 1, "op": "configure", **wrong})["error"]["code"] == "BAD_REQUEST"
    assert iut.handle({"id": 2, "op": "configure", **fields})["ok"]
    answer = iut.handle({"id": 3, "op": "rx", "time": fields["time"], "frame": "A4E="})  # 03 81: too short
    assert answer["ok"] and answer["verdict"] == "REJECT" and answer["reason"] == "INVALID_INPUT"
    json.dumps(answer)  # JSON-ready


@pytest.mark.rule("IUT-005", "IUT-015", "IUT-016", "IUT-017")
def test_time_is_the_runners_and_trigger_query_tick_answer_as_specified():
    from conformance.cases import catalog, configure_for
    from conformance.protocol import b64decode
    from v2vproto import codec, messages
    from v2vproto.security import parse_envelope

    iut = ReferenceIut()
    fields = configure_for(catalog()[0])
    assert iut.handle({"id": 1, "op": "configure", **fields})["ok"]
    own = fields["identity"]["stationId"]
    t = fields["time"] + 12_345_678  # a time no clock would give: the runner's
    state = codec.to_json("TacticalBeacon", messages.example_beacon()[1])
    beacon = iut.handle({"id": 2, "op": "trigger", "time": t, "action": "beacon", "state": state})
    assert beacon["ok"] and len(beacon["frames"]) == 1
    assert parse_envelope(b64decode(beacon["frames"][0])).generation_time == t  # IUT-005
    # a proposal nobody answers: queried as proposed, then expired by a tick
    other = 1002 if own != 1002 else 1003
    params = codec.to_json("FunctionParameters", ("yieldPass", {**messages.example_parameters("yieldPass")[1], "yielder": own, "passer": other}))
    sent = iut.handle({"id": 3, "op": "trigger", "time": t, "action": "propose", "function": "yieldPass",
                       "participants": [own, other], "parameters": params, "durationMs": 5000})
    assert sent["ok"] and len(sent["frames"]) == 1, sent
    key = sent["transaction"]
    table = iut.handle({"id": 4, "op": "query", "what": "transactions", "time": t})
    assert [(x["initiator"], x["transactionId"], x["state"]) for x in table["transactions"]] == [(key["initiator"], key["transactionId"], "proposed")]
    assert iut.handle({"id": 5, "op": "tick", "time": t + 100_000})["expired"] == []
    later = iut.handle({"id": 6, "op": "tick", "time": t + 5_000_000})
    assert [(e["kind"], e["initiator"], e["transactionId"]) for e in later["expired"]] == [("transaction", key["initiator"], key["transactionId"])]
    neighbors = iut.handle({"id": 7, "op": "query", "what": "neighbors", "time": t})
    assert neighbors["ok"] and neighbors["neighbors"] == []  # its own beacon is not a neighbor


@pytest.mark.rule("IUT-019")
def test_shutdown_is_answered_then_the_adapter_exits_0():
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "v2vproto.cli", "iut"], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        proc.stdin.write(b'{"id": 1, "op": "shutdown"}\n')
        proc.stdin.flush()
        answer = json.loads(proc.stdout.readline())
        assert answer["id"] == 1 and answer["ok"]
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.rule("IUT-017", "MSG-035")
def test_a_propose_trigger_without_parameters_is_a_bad_request_naming_them():
    from conformance.cases import catalog, configure_for

    iut = ReferenceIut()
    fields = configure_for(catalog()[0])
    assert iut.handle({"id": 1, "op": "configure", **fields})["ok"]
    answer = iut.handle({"id": 2, "op": "trigger", "time": fields["time"], "action": "propose", "function": "yieldPass",
                         "participants": [fields["identity"]["stationId"], 1002]})
    assert answer["ok"] is False and answer["error"]["code"] == "BAD_REQUEST"
    assert "parameters" in answer["error"]["message"]
