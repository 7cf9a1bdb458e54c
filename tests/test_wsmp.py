"""WSMP v3 framing: p-encoding, length-and-count, wrap/unwrap, the scapy layer."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2vproto import wsmp
from v2vproto.reasons import Reason
from v2vproto.wsmp import (
    MAX_PSID,
    MAX_WSM_LENGTH,
    WSM_UDP_PORT,
    FramingError,
    decode_length,
    encode_length,
    p_decode_psid,
    p_encode_psid,
    unwrap_wsm,
    wrap_wsm,
)

from .helpers import with_trailers

# -- p-encoding -----------------------------------------------------------------

# (PSID, p-encoding): the boundaries of every width, from IEEE 1609.3 4.1.2.
P_VECTORS = [
    (0x00, "00"),
    (0x20, "20"),
    (0x7F, "7f"),
    (0x80, "8000"),
    (0x82, "8002"),
    (0x4040, "bfc0"),
    (0x407F, "bfff"),
    (0x4080, "c00000"),
    (0x20407F, "dfffff"),
    (0x204080, "e0000000"),
    (0x20408A, "e000000a"),
    (MAX_PSID, "efffffff"),
]


@pytest.mark.rule("WSM-004")
@pytest.mark.parametrize("psid,hexed", P_VECTORS)
def test_p_encoding_vectors(psid, hexed):
    assert p_encode_psid(psid).hex() == hexed
    assert p_decode_psid(bytes.fromhex(hexed)) == (psid, len(hexed) // 2)


@pytest.mark.rule("WSM-004")
@given(st.integers(0, MAX_PSID))
def test_p_encoding_roundtrips_and_is_minimal(psid):
    enc = p_encode_psid(psid)
    assert p_decode_psid(enc + b"\xff") == (psid, len(enc))
    assert len(enc) == 1 + (psid >= 0x80) + (psid >= 0x4080) + (psid >= 0x204080)


@pytest.mark.rule("WSM-004")
@pytest.mark.parametrize("psid", [-1, MAX_PSID + 1, 2**32, True, 1.0, "32"])
def test_p_encoding_refuses_what_it_cannot_carry(psid):
    with pytest.raises(FramingError) as info:
        p_encode_psid(psid)
    assert info.value.rule == "WSM-004" and info.value.reason is Reason.INVALID_INPUT


@pytest.mark.rule("WSM-004")
@pytest.mark.parametrize("first", range(0xF0, 0x100))
def test_p_decoding_rejects_1111_prefix(first):
    with pytest.raises(FramingError, match="1111xxxx"):
        p_decode_psid(bytes([first, 0, 0, 0, 0]))


@pytest.mark.rule("WSM-004")
@pytest.mark.parametrize("hexed", ["", "80", "c000", "e00000"])
def test_p_decoding_rejects_a_cut_psid(hexed):
    with pytest.raises(FramingError) as info:
        p_decode_psid(bytes.fromhex(hexed))
    assert info.value.rule == "WSM-004"


@pytest.mark.rule("WSM-008")
def test_default_psid_encoding_agrees_with_the_security_layer():
    from v2vproto.security import DEFAULT_PSID, DEFAULT_PSID_PENCODED

    assert p_encode_psid(DEFAULT_PSID) == DEFAULT_PSID_PENCODED
    assert wrap_wsm(b"x", DEFAULT_PSID)[2:4] == DEFAULT_PSID_PENCODED


# -- length and count -----------------------------------------------------------


@pytest.mark.rule("WSM-006")
@pytest.mark.parametrize("value,hexed", [(0, "00"), (127, "7f"), (128, "8080"), (300, "812c"), (16383, "bfff")])
def test_length_encoding_vectors(value, hexed):
    assert encode_length(value).hex() == hexed
    assert decode_length(bytes.fromhex(hexed), 0) == (value, len(hexed) // 2)


@pytest.mark.rule("WSM-006")
@pytest.mark.parametrize("value", [-1, 16384, 70000])
def test_length_encoding_refuses_out_of_range(value):
    with pytest.raises(FramingError):
        encode_length(value)


@pytest.mark.rule("WSM-006")
@pytest.mark.parametrize(
    "hexed,why",
    [("c000", "11xxxxxx"), ("ff", "11xxxxxx"), ("8005", "non-minimal"), ("807f", "non-minimal"), ("81", "two-octet"), ("", "before")],
)
def test_length_decoding_rejects_invalid_forms(hexed, why):
    with pytest.raises(FramingError, match=why):
        decode_length(bytes.fromhex(hexed), 0)


# -- whole packets --------------------------------------------------------------


@pytest.mark.rule("WSM-001", "WSM-003")
def test_minimal_packet_vector():
    # version 3, no extension; TPID 0; PSID 0x20; length 2; data
    assert wrap_wsm(b"\xaa\xbb", 0x20).hex() == "0300" "20" "02" "aabb"
    psid, data, header = unwrap_wsm(bytes.fromhex("03002002aabb"))
    assert (psid, data, header.version, header.subtype, header.tpid) == (0x20, b"\xaa\xbb", 3, 0, 0)
    assert header.header_length == 4 and header.wsm_length == 2 and header.n_extensions == ()


@pytest.mark.rule("WSM-002")
def test_extension_vector_and_accessors():
    frame = wrap_wsm(b"\xaa\xbb", 0x4040, channel=172, data_rate=12, tx_power=-3)
    # option indicator set; Count 3; channel 172; data rate 12; tx power -3 dBm
    assert frame.hex() == "0b" "03" "0f01ac" "10010c" "0401fd" "00" "bfc0" "02" "aabb"
    psid, data, header = unwrap_wsm(frame)
    assert (psid, data) == (0x4040, b"\xaa\xbb")
    assert (header.channel, header.data_rate, header.tx_power) == (172, 12, -3)
    assert header.n_extensions == ((15, b"\xac"), (16, b"\x0c"), (4, b"\xfd"))


@pytest.mark.rule("WSM-002")
def test_unknown_elements_are_kept_opaque():
    frame = wrap_wsm(b"d", 5, extra_elements=[(23, b"\x01\x02\x03"), (200, b"")])
    _, data, header = unwrap_wsm(frame)
    assert data == b"d" and header.n_extensions == ((23, b"\x01\x02\x03"), (200, b""))
    assert header.channel is None and header.tx_power is None


@pytest.mark.rule("WSM-002")
@pytest.mark.parametrize(
    "hexed,why",
    [
        ("0b02" "0f01ac", "ends inside the N-header extension"),  # Count 2, one element
        ("0b02" "0f01ac" "00" "2001aa", "runs past the packet"),  # the TPID read as a second element
        ("0b01" "0f05ac", "runs past the packet"),
        ("0b01" "0f02acac" "00" "2001aa", "must be one octet"),
        ("0b01" "0400" "00" "2001aa", "must be one octet"),
        ("0bc0", "11xxxxxx"),
    ],
)
def test_bad_n_header_extensions_are_rejected(hexed, why):
    with pytest.raises(FramingError, match=why) as info:
        unwrap_wsm(bytes.fromhex(hexed))
    assert info.value.rule == "WSM-002"


@pytest.mark.rule("WSM-002")
@pytest.mark.parametrize("kwargs", [{"channel": 256}, {"data_rate": -1}, {"tx_power": 128}, {"extra_elements": [(15, b"\x01\x02")]}])
def test_sender_refuses_bad_extension_values(kwargs):
    with pytest.raises(FramingError) as info:
        wrap_wsm(b"x", 1, **kwargs)
    assert info.value.rule == "WSM-002"


@pytest.mark.rule("WSM-001")
@pytest.mark.parametrize("first", [0x00, 0x01, 0x02, 0x04, 0x07, 0x0A])
def test_other_versions_are_rejected(first):
    with pytest.raises(FramingError) as info:
        unwrap_wsm(bytes([first]) + bytes.fromhex("002001aa"))
    assert info.value.reason is Reason.UNSUPPORTED_PROTOCOL_VERSION and info.value.rule == "WSM-001"


@pytest.mark.rule("WSM-001")
@pytest.mark.parametrize("subtype", [1, 2, 3, 15])
def test_other_subtypes_are_rejected(subtype):
    with pytest.raises(FramingError, match="subtype") as info:
        unwrap_wsm(bytes([subtype << 4 | 3]) + bytes.fromhex("002001aa"))
    assert info.value.reason is Reason.INVALID_INPUT


@pytest.mark.rule("WSM-001")
def test_empty_input_is_rejected():
    with pytest.raises(FramingError, match="empty"):
        unwrap_wsm(b"")


@pytest.mark.rule("WSM-003")
@pytest.mark.parametrize("tpid", [2, 3, 4, 5, 6, 0xFF])
def test_other_tpids_are_rejected(tpid):
    with pytest.raises(FramingError, match="TPID") as info:
        unwrap_wsm(bytes([3, tpid]) + bytes.fromhex("2001aa"))
    assert info.value.rule == "WSM-003"


@pytest.mark.rule("WSM-003", "WSM-005")
def test_tpid_1_t_header_extension_is_skipped():
    frame = bytes.fromhex("03" "01" "20" "02" "6302zzzz".replace("zzzz", "7a7a") + "0101ff" "03" "616263")
    psid, data, header = unwrap_wsm(frame)
    assert (psid, data, header.tpid) == (0x20, b"abc", 1)
    assert header.t_extensions == ((0x63, b"zz"), (0x01, b"\xff"))
    # wrap_wsm never emits TPID 1
    assert wrap_wsm(b"abc", 0x20)[1] == 0


@pytest.mark.rule("WSM-005")
@pytest.mark.parametrize("hexed", ["03012002" "6309", "030120" "05", "030120" "01" "0f0201"])
def test_bad_t_header_extensions_are_rejected(hexed):
    with pytest.raises(FramingError) as info:
        unwrap_wsm(bytes.fromhex(hexed))
    assert info.value.rule == "WSM-005"


@pytest.mark.rule("WSM-006")
def test_largest_wsm_fits_and_one_more_does_not():
    frame = wrap_wsm(bytes(MAX_WSM_LENGTH), 0x20)
    assert frame[3:5] == b"\xbf\xff" and unwrap_wsm(frame)[2].wsm_length == MAX_WSM_LENGTH
    with pytest.raises(FramingError) as info:
        wrap_wsm(bytes(MAX_WSM_LENGTH + 1), 0x20)
    assert info.value.rule == "WSM-006"


@pytest.mark.rule("WSM-006")
def test_non_minimal_wsm_length_is_rejected():
    with pytest.raises(FramingError, match="non-minimal"):
        unwrap_wsm(bytes.fromhex("0300" "20" "8002" "aabb"))


@pytest.mark.rule("WSM-007")
@pytest.mark.parametrize("channel", [None, 172])
def test_trailing_octets_rejected_unless_link_padding(channel):
    frame = wrap_wsm(b"\x03\x80\x01\x01", 0x4040, channel=channel)
    for label, data in with_trailers(frame):
        if label == "whole":
            assert unwrap_wsm(data)[1] == b"\x03\x80\x01\x01"
            continue
        with pytest.raises(FramingError, match="trailing") as info:
            unwrap_wsm(data)
        assert info.value.rule == "WSM-007" and info.value.offset == len(frame)
        psid, wsm_data, header = unwrap_wsm(data, allow_trailing=True)
        assert (psid, wsm_data) == (0x4040, b"\x03\x80\x01\x01")
        assert header.header_length + header.wsm_length == len(frame)


@pytest.mark.rule("WSM-001", "WSM-002", "WSM-004", "WSM-006", "WSM-007")
@pytest.mark.parametrize("channel", [None, 184])
def test_every_truncation_is_a_framing_error(channel):
    frame = wrap_wsm(bytes(range(200)), 0x20408A, channel=channel, tx_power=20)
    for cut in range(len(frame)):
        with pytest.raises(FramingError):
            unwrap_wsm(frame[:cut])
        with pytest.raises(FramingError):
            unwrap_wsm(frame[:cut], allow_trailing=True)


@pytest.mark.rule("WSM-001", "WSM-002", "WSM-004", "WSM-006", "WSM-007")
@settings(max_examples=300)
@given(
    data=st.binary(max_size=400),
    psid=st.integers(0, MAX_PSID),
    channel=st.none() | st.integers(0, 255),
    rate=st.none() | st.integers(0, 255),
    power=st.none() | st.integers(-128, 127),
)
def test_wrap_unwrap_roundtrip(data, psid, channel, rate, power):
    frame = wrap_wsm(data, psid, channel=channel, data_rate=rate, tx_power=power)
    got_psid, got_data, header = unwrap_wsm(frame)
    assert (got_psid, got_data) == (psid, data)
    assert (header.channel, header.data_rate, header.tx_power) == (channel, rate, power)
    assert bool(frame[0] & 0x08) == any(v is not None for v in (channel, rate, power))


@pytest.mark.rule("WSM-001")
@settings(max_examples=500)
@given(st.binary(max_size=64))
def test_arbitrary_bytes_only_ever_raise_framing_error(blob):
    try:
        unwrap_wsm(blob)
    except FramingError as exc:
        assert exc.rule.startswith("WSM-") and isinstance(exc.reason, Reason)


# -- the scapy layer --------------------------------------------------------------


@pytest.mark.rule("WSM-001", "WSM-002")
def test_scapy_layer_builds_the_same_bytes():
    W, E = wsmp.WSMP, wsmp.WaveElement
    assert bytes(W(psid=0x20, data=b"\xaa\xbb")) == wrap_wsm(b"\xaa\xbb", 0x20)
    pkt = W(
        n_ext=[E(element_id=15, value=b"\xac"), E(element_id=16, value=b"\x0c"), E(element_id=4, value=b"\xfd")],
        psid=0x4040,
        data=bytes(300),
    )
    assert bytes(pkt) == wrap_wsm(bytes(300), 0x4040, channel=172, data_rate=12, tx_power=-3)


@pytest.mark.rule("WSM-001", "WSM-005", "WSM-007")
def test_scapy_layer_dissects():
    W = wsmp.WSMP
    frame = wrap_wsm(b"payload", 0x20408A, channel=172)
    pkt = W(frame + b"\x00\x00\x00")  # Ethernet-style padding
    assert (pkt.version, pkt.opt_ind, pkt.n_count, pkt.tpid, pkt.psid, pkt.length, pkt.data) == (3, 1, 1, 0, 0x20408A, 7, b"payload")
    assert pkt.n_ext[0].element_id == 15 and pkt.n_ext[0].value == b"\xac"
    t = W(t_ext=[wsmp.WaveElement(element_id=0x63, value=b"zz")], psid=7, data=b"q")
    assert bytes(t)[1] == 1 and unwrap_wsm(bytes(t))[2].t_extensions == ((0x63, b"zz"),)
    assert W(bytes(t)).t_ext[0].value == b"zz"


@pytest.mark.rule("WSM-009", "WSM-010")
def test_scapy_bindings_ethertype_snap_and_udp():
    from scapy.layers.inet import IP, UDP
    from scapy.layers.l2 import LLC, SNAP, Ether

    W = wsmp.WSMP
    eth = Ether(bytes(Ether(src="02:00:00:00:00:01", dst="ff:ff:ff:ff:ff:ff") / W(psid=0x4040, data=b"abc")))
    assert eth.type == 0x88DC and eth[W].psid == 0x4040 and eth[W].data == b"abc"
    snap = LLC(bytes(LLC() / SNAP() / W(psid=1, data=b"z")))
    assert snap[SNAP].code == 0x88DC and snap[W].data == b"z"
    udp = IP(bytes(IP(dst="192.0.2.2") / UDP(sport=40000) / W(psid=5, data=b"x")))
    assert udp[UDP].dport == WSM_UDP_PORT and udp[W].psid == 5
    reply = IP(bytes(IP(dst="192.0.2.2") / UDP(sport=WSM_UDP_PORT, dport=40000) / bytes(W(psid=5, data=b"y"))))
    assert reply[W].data == b"y"
