"""Codec and WSMP framing errors are rule errors: ``(reason, rule, detail)``
in one order, like every other refusal of the protocol [RCV-002], and the
tools read those fields, never the text [ENC-002], [ENC-005], [WSM-001].

``str()`` of an error stays the one line people read (field path or octet,
and the rule); ``v2v decode`` and ``v2v verify`` put the fields in their
records."""

from __future__ import annotations

import json
import pickle
import sys

import pytest

from v2vproto import codec
from v2vproto.cli import main
from v2vproto.codec import CodecError, DecodeError, EncodeError
from v2vproto.errors import RuleError
from v2vproto.frameio.errors import FrameError
from v2vproto.reasons import Reason
from v2vproto.security.envelope import DEFAULT_PSID, sign_data
from v2vproto.wsmp import FramingError, unwrap_wsm, wrap_wsm

from .conftest import T0

CODEC_ERRORS = [CodecError, DecodeError, EncodeError]


@pytest.mark.rule("RCV-002", "ENC-002")
@pytest.mark.parametrize("cls", CODEC_ERRORS, ids=lambda c: c.__name__)
def test_codec_errors_are_rule_errors_built_reason_rule_detail(cls):
    exc = cls(Reason.INVALID_PAYLOAD, "ENC-002", "out of data", type_name="V2vPdu", path="V2vPdu.message")
    assert isinstance(exc, RuleError)
    assert (exc.reason, exc.rule, exc.detail, exc.type_name, exc.path) == (Reason.INVALID_PAYLOAD, "ENC-002", "out of data", "V2vPdu", "V2vPdu.message")
    assert str(exc) == f"{cls.direction} error at V2vPdu.message: out of data [ENC-002]"
    back = pickle.loads(pickle.dumps(exc))  # process pools carry them whole
    assert type(back) is cls and (back.reason, back.rule, back.detail, back.type_name, back.path) == (exc.reason, exc.rule, exc.detail, exc.type_name, exc.path)
    with pytest.raises(TypeError, match="not a Reason"):  # the old (text, *, type_name, rule) call
        cls("out of data", type_name="V2vPdu", rule="ENC-002")
    with pytest.raises(TypeError, match="not a rule ID"):  # (reason, detail, rule)
        cls(Reason.INVALID_PAYLOAD, "out of data", "ENC-002", type_name="V2vPdu")


@pytest.mark.rule("RCV-002", "WSM-001")
@pytest.mark.parametrize("cls", [FramingError, FrameError], ids=lambda c: c.__name__)
def test_framing_errors_are_rule_errors_built_reason_rule_detail(cls):
    exc = cls(Reason.UNSUPPORTED_PROTOCOL_VERSION, "WSM-001", "WSMP version 2", offset=0)
    assert isinstance(exc, RuleError) and isinstance(exc, ValueError)
    assert (exc.reason, exc.rule, exc.detail, exc.offset) == (Reason.UNSUPPORTED_PROTOCOL_VERSION, "WSM-001", "WSMP version 2", 0)
    assert exc.message == exc.detail  # the older name reads the same field
    assert str(exc).endswith("at octet 0: WSMP version 2 [WSM-001]")
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is cls and (back.reason, back.rule, back.detail, back.offset) == (exc.reason, exc.rule, exc.detail, exc.offset)
    with pytest.raises(TypeError, match="not a Reason"):
        cls("WSMP version 2", rule="WSM-001")


@pytest.mark.rule("ENC-002", "ENC-003", "ENC-004", "ENC-005", "ENC-020")
def test_the_codec_names_the_reason_rule_and_field():
    with pytest.raises(DecodeError) as e:
        codec.decode_pdu(b"\x02\x01")
    assert (e.value.reason, e.value.rule, e.value.path) == (Reason.UNSUPPORTED_PROTOCOL_VERSION, "ENC-005", "V2vPdu.protocolVersion")
    assert e.value.detail == "unknown protocol version 2 (this implementation speaks 1)"
    with pytest.raises(DecodeError) as e:
        codec.decode_pdu(b"\x01\x00")
    assert (e.value.reason, e.value.rule) == (Reason.INVALID_PAYLOAD, "ENC-002") and e.value.path.startswith("V2vPdu.message")
    good = codec.encode_pdu(("beacon", _beacon_body()))
    with pytest.raises(DecodeError) as e:
        codec.decode_pdu(good + b"\x00")
    assert (e.value.reason, e.value.rule) == (Reason.INVALID_PAYLOAD, "ENC-003")
    with pytest.raises(EncodeError) as e:
        codec.encode_pdu(("beacon", {**_beacon_body(), "sequenceNumber": 70_000}))
    assert (e.value.reason, e.value.rule, e.value.path) == (Reason.INVALID_PAYLOAD, "ENC-004", "V2vPdu.message.beacon.sequenceNumber")
    with pytest.raises(EncodeError) as e:
        codec.from_json("V2vPdu", json.dumps({"protocolVersion": 1, "message": {"beakon": {}}}))
    assert (e.value.reason, e.value.rule, e.value.path) == (Reason.INVALID_PAYLOAD, "ENC-020", "V2vPdu.message.beakon")
    # the security codec's errors are the envelope's: INVALID_INPUT
    with pytest.raises(DecodeError) as e:
        codec.security().decode("Ieee1609Dot2Data", b"\x03")
    assert (e.value.reason, e.value.rule) == (Reason.INVALID_INPUT, "ENC-002")


@pytest.mark.rule("ENC-007")
def test_an_unknown_extension_value_the_security_codec_decoded_is_named_on_encode():
    """asn1tools' OER decoder gives an unknown ENUMERATED as None and an unknown
    CHOICE alternative as (None, None): encoding such a value is refused
    under ENC-007 with its field (the fuzz tests read the rule, not the text),
    and None given for any other type stays ENC-004."""
    sec = codec.security()
    with pytest.raises(EncodeError) as e:
        sec.encode("Ieee1609Dot2Data", {"protocolVersion": 3, "content": (None, None)})
    assert (e.value.rule, e.value.path) == ("ENC-007", "Ieee1609Dot2Data.content")
    with pytest.raises(EncodeError) as e:
        sec.encode("HashAlgorithm", None)
    assert e.value.rule == "ENC-007"
    with pytest.raises(EncodeError) as e:
        sec.encode("SequenceOfHashedId3", None)
    assert e.value.rule == "ENC-004"


@pytest.mark.rule("WSM-001", "WSM-007")
def test_framing_errors_carry_their_reason_rule_and_octet():
    packet = wrap_wsm(b"\x03\x81\x00", psid=DEFAULT_PSID)
    with pytest.raises(FramingError) as e:
        unwrap_wsm(bytes([packet[0] & 0xF8 | 2]) + packet[1:])
    assert (e.value.reason, e.value.rule, e.value.offset) == (Reason.UNSUPPORTED_PROTOCOL_VERSION, "WSM-001", 0)
    with pytest.raises(FramingError) as e:
        unwrap_wsm(packet + b"\x00")
    assert (e.value.reason, e.value.rule, e.value.offset) == (Reason.INVALID_INPUT, "WSM-007", len(packet))
    assert e.value.detail == "1 trailing octet(s) after the WSM data"


def _beacon_body():
    from v2vproto import messages

    return messages.example_beacon()[1]


def _run(capsys, monkeypatch, argv, stdin: bytes):
    import io

    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(stdin)))
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.rule("ENC-005", "DEC-013")
def test_v2v_decode_puts_the_fields_in_its_records(capsys, monkeypatch):
    code, out, err = _run(capsys, monkeypatch, ["decode", "-"], b"0201\n")
    assert code == 1
    assert "decode error at V2vPdu.protocolVersion: unknown protocol version 2 (this implementation speaks 1) [ENC-005]" in out + err
    code, out, _ = _run(capsys, monkeypatch, ["decode", "-", "--json"], b"0201\n")
    err = json.loads(out.splitlines()[0])["error"]
    # the detail, not a class name or the line again: the rule and the path are fields of their own
    assert err == {"stage": "payload", "path": "V2vPdu.protocolVersion", "reason": "unknown protocol version 2 (this implementation speaks 1)", "rule": "ENC-005"}


@pytest.mark.rule("ENC-002", "DEC-013")
def test_v2v_decode_of_a_signed_frame_names_the_payload_field(capsys, monkeypatch, pki):
    frame = sign_data(b"\x01\x00", credential=pki.aircraft[1001], generation_time=T0, psid=DEFAULT_PSID)
    code, out, _ = _run(capsys, monkeypatch, ["decode", "-", "--json"], frame.hex().encode() + b"\n")
    rec = json.loads(out.splitlines()[0])
    assert code == 1 and rec["error"]["stage"] == "payload" and rec["error"]["rule"] == "ENC-002"
    assert rec["error"]["path"].startswith("Ieee1609Dot2Data.payload.V2vPdu.message")
    assert "[" not in rec["error"]["reason"] and "decode error" not in rec["error"]["reason"]


@pytest.mark.rule("RCV-007", "ENC-003")
def test_v2v_verify_rejects_an_undecodable_payload_with_the_encoding_rule(capsys, monkeypatch, pki, tmp_path):
    from v2vproto import messages

    body = messages.example_beacon(generationTime=T0 // 1000)[1]
    body["stationId"] = 1001
    payload = codec.encode_pdu(("beacon", body)) + b"\x00"  # a trailing octet [ENC-003]
    frame = sign_data(payload, credential=pki.aircraft[1001], generation_time=T0, psid=DEFAULT_PSID)
    code, out, _ = _run(capsys, monkeypatch, ["verify", "-", "--pki", str(pki.path), "--json"], frame.hex().encode() + b"\n")
    rec = json.loads(out.splitlines()[0])
    assert code == 1
    assert (rec["verdict"], rec["reason"], rec["rule"]) == ("REJECT", "INVALID_PAYLOAD", "ENC-003")
    assert "trailing" in rec["detail"]


@pytest.mark.rule("WSM-001")
def test_the_reference_iut_answers_a_framing_error_with_its_fields():
    from conformance.iut import ReferenceIut

    packet = wrap_wsm(b"\x03\x81\x00", psid=DEFAULT_PSID)
    answer = ReferenceIut().unwrap(None, bytes([packet[0] & 0xF8 | 2]) + packet[1:])
    assert (answer["verdict"], answer["reason"], answer["rule"]) == ("REJECT", "UNSUPPORTED_PROTOCOL_VERSION", "WSM-001")
