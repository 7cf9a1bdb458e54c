"""Known-answer vectors (conformance/vectors/app, made by
tools/regen_app_vectors.py): the checked-in value encodes to exactly the
checked-in bytes, and the bytes decode to exactly the value."""

from __future__ import annotations

import pytest

from v2vproto import codec
from v2vproto._resources import resource_path

VECTORS = resource_path("conformance", "vectors", "app")
NAMES = ["beacon", "propose", "commit", "abort", "clear"]


def _load(name):
    text = (VECTORS / f"{name}.json").read_text()
    data = bytes.fromhex((VECTORS / f"{name}.hex").read_text().strip())
    return codec.from_json("V2vPdu", text), data


@pytest.mark.rule("ENC-001", "MSG-001")
@pytest.mark.parametrize("name", NAMES)
def test_vector_value_encodes_to_the_vector_bytes(name):
    value, data = _load(name)
    assert codec.application().encode("V2vPdu", value) == data


@pytest.mark.rule("ENC-001")
@pytest.mark.parametrize("name", NAMES)
def test_vector_bytes_decode_to_the_vector_value(name):
    value, data = _load(name)
    assert codec.decode_pdu(data) == value["message"]


def test_coordination_vectors_cover_every_lifecycle_state():
    states = {_load(n)[0]["message"][1]["lifecycle"] for n in NAMES if n != "beacon"}
    assert states == {"propose", "commit", "abort", "clear"}


def test_beacon_vector_prefix_is_stable():
    # protocolVersion 1 (0x01), then three zero bits (V2vMessage extension
    # bit, choice index 0 = beacon, TacticalBeacon extension bit), then
    # stationId 1001 in 32 bits: the next four octets are 1001 >> 3 = 0x7d.
    _, data = _load("beacon")
    assert data[0] == 0x01
    assert data[1:5] == bytes.fromhex("0000 007d")
