"""Invalid values and invalid bytes give the codec's typed errors, naming the
field path and the rule [ENC-002] [ENC-003] [ENC-004] [ENC-005] [ENC-006]."""

from __future__ import annotations

import pytest

from v2vproto import codec, messages

from .helpers import with_trailers


def _beacon_pdu(**overrides):
    return {"protocolVersion": 1, "message": messages.example_beacon(**overrides)}


def _encode_error(value) -> codec.EncodeError:
    with pytest.raises(codec.EncodeError) as info:
        codec.application().encode("V2vPdu", value)
    return info.value


@pytest.mark.rule("ENC-004")
def test_oversize_waypoint_list_is_refused_naming_the_field():
    beacon = messages.example_beacon()[1]
    wp = beacon["intent"]["waypoints"][0]
    intent = dict(beacon["intent"], waypoints=[dict(wp, timeOffsetMs=i) for i in range(9)])
    exc = _encode_error(_beacon_pdu(intent=intent))
    assert exc.rule == "ENC-004"
    assert exc.path == "V2vPdu.message.beacon.intent.waypoints"


@pytest.mark.rule("ENC-004")
def test_oversize_participant_list_is_refused():
    msg = messages.example_coordination(participants=list(range(17)))
    exc = _encode_error({"protocolVersion": 1, "message": msg})
    assert exc.path.endswith("coordination.participants")


@pytest.mark.rule("ENC-004")
@pytest.mark.parametrize(
    "field,value",
    [("sequenceNumber", 65536), ("validityMs", 0), ("stationId", -1), ("generationTime", 2**42)],
)
def test_out_of_range_values_are_refused(field, value):
    exc = _encode_error(_beacon_pdu(**{field: value}))
    assert exc.path == f"V2vPdu.message.beacon.{field}"
    assert str(value) in exc.detail


@pytest.mark.rule("ENC-004")
def test_unknown_enumeration_is_refused():
    exc = _encode_error(_beacon_pdu(operatingState="cruising"))
    assert exc.path.endswith("beacon.operatingState")


@pytest.mark.rule("ENC-004")
def test_missing_mandatory_member_is_refused():
    body = messages.example_beacon()[1]
    del body["authority"]
    exc = _encode_error({"protocolVersion": 1, "message": ("beacon", body)})
    assert "authority" in str(exc)


@pytest.mark.rule("ENC-002")
@pytest.mark.parametrize("name", ["beacon", "propose", "abort"])
def test_every_truncation_of_a_valid_pdu_is_a_decode_error(name):
    data = codec.encode_pdu(messages.examples()[name])
    for cut in range(len(data)):
        with pytest.raises(codec.DecodeError) as info:
            codec.decode_pdu(data[:cut])
        assert info.value.rule == "ENC-002"


@pytest.mark.rule("ENC-003")
@pytest.mark.parametrize("name", sorted(messages.examples()))
def test_every_pdu_whole_decodes_and_with_garbage_appended_fails(name):
    data = codec.encode_pdu(messages.examples()[name])
    for label, fed in with_trailers(data):
        if label == "whole":
            assert codec.decode_pdu(fed) == messages.examples()[name]
        else:
            with pytest.raises(codec.DecodeError) as info:
                codec.decode_pdu(fed)
            assert info.value.rule == "ENC-003", label


@pytest.mark.rule("ENC-003")
def test_non_zero_padding_bits_are_a_decode_error():
    spec = codec.application()
    # A Lifecycle is 3 bits in UPER (extension bit + 2 bits): 5 padding bits.
    data = spec.encode("Lifecycle", "clear")
    assert len(data) == 1
    spec.decode("Lifecycle", data)
    with pytest.raises(codec.DecodeError) as info:
        spec.decode("Lifecycle", bytes([data[0] | 0x01]))
    assert info.value.rule == "ENC-003"


@pytest.mark.rule("ENC-005")
@pytest.mark.parametrize("version", [0, 2, 255])
def test_unknown_protocol_version_is_an_error(version):
    value = {"protocolVersion": version, "message": messages.example_beacon()}
    data = codec.application().encode("V2vPdu", value)
    with pytest.raises(codec.DecodeError) as info:
        codec.decode_pdu(data)
    assert info.value.rule == "ENC-005"
    assert info.value.path == "V2vPdu.protocolVersion"


@pytest.mark.rule("ENC-002")
@pytest.mark.parametrize("data", [b"", b"\x01", b"\x01\xff", b"\x01" + b"\xff" * 200])
def test_garbage_is_a_decode_error(data):
    with pytest.raises(codec.DecodeError):
        codec.decode_pdu(data)


@pytest.mark.rule("ENC-006")
@pytest.mark.parametrize(
    "text,fragment",
    [("{not json", "not JSON"), ('{"protocolVersion": 1, "message": {"beacon": {"stationId": "x"}}}', "")],
)
def test_bad_json_is_an_encode_error(text, fragment):
    with pytest.raises(codec.EncodeError) as info:
        codec.from_json("V2vPdu", text)
    assert info.value.rule == "ENC-006"
    assert fragment in str(info.value)


def test_error_messages_are_one_line_naming_field_and_rule():
    exc = _encode_error(_beacon_pdu(sequenceNumber=70000))
    text = str(exc)
    assert "\n" not in text
    assert "V2vPdu.message.beacon.sequenceNumber" in text and "[ENC-004]" in text


def test_unknown_type_is_a_typed_error():
    with pytest.raises(codec.DecodeError):
        codec.application().decode("NoSuchType", b"\x00")
    with pytest.raises(codec.EncodeError):
        codec.application().encode("NoSuchType", 1)


@pytest.mark.rule("ENC-007")
def test_unknown_extension_alternative_is_a_decode_error():
    # 01: version 1; then V2vMessage's extension bit set, a normally-small
    # choice index 0 (not defined in version 1) and an empty open type.
    with pytest.raises(codec.DecodeError) as info:
        codec.decode_pdu(bytes.fromhex("01800100"))
    assert info.value.rule == "ENC-007" and info.value.path == "V2vPdu.message"


@pytest.mark.rule("ENC-007")
def test_unknown_extension_enumeration_is_a_decode_error():
    # Lifecycle: extension bit set, then a normally-small index 0 for a value
    # after the marker, which version 1 does not define.
    with pytest.raises(codec.DecodeError) as info:
        codec.application().decode("Lifecycle", bytes([0b1000_0000]))
    assert info.value.rule == "ENC-007"


def test_only_null_free_modules_read_a_bare_none_as_an_unknown_enumeration():
    from v2vproto.codec import _has_null

    assert not _has_null(tuple(codec.application()._files))
    assert _has_null(tuple(codec.security()._files))  # CertificateId none NULL
