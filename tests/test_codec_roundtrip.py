"""Every message type, CHOICE alternative and ENUMERATED value survives
encode -> decode; the PDU has one type for any message [MSG-001]."""

from __future__ import annotations

import pytest

from v2vproto import codec, messages

from .helpers import parsed_module, types_of_kind

APP = "V2V-Tactical.asn"


@pytest.mark.rule("MSG-001", "ENC-001")
@pytest.mark.parametrize("name", sorted(messages.examples()))
def test_every_example_round_trips_through_the_one_pdu(name):
    message = messages.examples()[name]
    data = codec.encode_pdu(message)
    assert codec.decode_pdu(data) == message


@pytest.mark.rule("ENC-001")
@pytest.mark.parametrize(
    "enum_type,value",
    [(name, v) for name, t in sorted(types_of_kind(APP, "ENUMERATED").items()) for v, _ in filter(None, t["values"])],
)
def test_every_enumerated_value_round_trips(enum_type, value):
    spec = codec.application()
    assert spec.decode(enum_type, spec.encode(enum_type, value)) == value


def test_the_example_builders_know_every_enumerated_function_and_lifecycle():
    enums = types_of_kind(APP, "ENUMERATED")
    assert [v for v, _ in filter(None, enums["Lifecycle"]["values"])] == list(messages.LIFECYCLES)
    assert [v for v, _ in filter(None, enums["TacticalFunction"]["values"])] == list(messages.FUNCTIONS)


def _choice_alternatives():
    zone_circle = messages.example_parameters("hazardClear")[1]["hazardZone"]
    zone_polygon = (
        "polygon",
        {
            "vertices": [{"latitude": 473_990_000 + i * 1000, "longitude": 85_480_000 + (i % 2) * 1000} for i in range(4)],
            "floor": 0,
            "ceiling": 9000,
        },
    )
    samples = {
        "V2vMessage": {"beacon": messages.example_beacon(), "coordination": messages.example_coordination()},
        "FunctionParameters": {f: messages.example_parameters(f) for f in messages.FUNCTIONS},
        "ResourceRef": {alt: (alt, 77) for alt in ("pad", "corridor", "crossing", "zone")},
        "HazardZone": {"circle": zone_circle, "polygon": zone_polygon},
    }
    for name, descriptor in sorted(types_of_kind(APP, "CHOICE").items()):
        for member in descriptor["members"]:
            if member is None or member == "...":
                continue
            yield name, member["name"], samples[name][member["name"]]


@pytest.mark.rule("ENC-001")
@pytest.mark.parametrize("choice,alternative,value", list(_choice_alternatives()))
def test_every_choice_alternative_round_trips(choice, alternative, value):
    spec = codec.application()
    assert value[0] == alternative
    assert spec.decode(choice, spec.encode(choice, value)) == value


def test_every_choice_of_the_module_is_sampled():
    sampled = {(c, a) for c, a, _ in _choice_alternatives()}
    declared = {
        (name, m["name"])
        for name, d in types_of_kind(APP, "CHOICE").items()
        for m in d["members"]
        if m not in (None, "...")
    }
    assert sampled == declared


@pytest.mark.rule("ENC-006")
@pytest.mark.parametrize("name", sorted(messages.examples()))
def test_json_form_round_trips(name):
    value = {"protocolVersion": 1, "message": messages.examples()[name]}
    import json

    text = json.dumps(codec.to_json("V2vPdu", value))
    assert codec.from_json("V2vPdu", text) == value


def test_module_types_all_compile():
    assert set(parsed_module(APP)) <= set(codec.application().types)
