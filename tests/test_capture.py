"""Capture I/O: pcap / pcapng streaming read and write, link types, truncation."""

from __future__ import annotations

import struct
import tracemalloc

import pytest

from v2vproto.capture import (
    LINKTYPE_ETHERNET,
    LINKTYPE_IEEE802_11,
    LINKTYPE_IEEE802_11_RADIOTAP,
    LINKTYPE_IPV4,
    LINKTYPE_IPV6,
    LINKTYPE_LINUX_SLL,
    LINKTYPE_LINUX_SLL2,
    LINKTYPE_LOOP,
    LINKTYPE_NULL,
    LINKTYPE_RAW,
    CaptureCorrupt,
    CaptureError,
    CaptureReader,
    CaptureTruncated,
    CaptureWriter,
    FrameError,
    WsmRecord,
    encapsulate,
    read_capture,
    unwrap_link,
)
from v2vproto.wsmp import WSM_UDP_PORT, wrap_wsm

T0 = 1_780_315_200_123_456_000  # 2026-06-01T12:00:00.123456Z in ns
DATA = b"\x03\x80\x05hello"
WSM = wrap_wsm(DATA, 0x4040, channel=172)


def _items(path):
    return list(read_capture(path))


def _records(items):
    return [i for i in items if isinstance(i, WsmRecord)]


def _udp_ipv4(payload: bytes, sport=WSM_UDP_PORT, dport=WSM_UDP_PORT, frag=0) -> bytes:
    udp = struct.pack("!HHHH", sport, dport, 8 + len(payload), 0) + payload
    ip = struct.pack("!BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), 1, frag, 64, 17, 0, bytes([10, 0, 0, 1]), bytes([10, 0, 0, 2]))
    return ip + udp


def _udp_ipv6(payload: bytes) -> bytes:
    udp = struct.pack("!HHHH", 40000, WSM_UDP_PORT, 8 + len(payload), 0) + payload
    return struct.pack("!IHBB", 6 << 28, len(udp), 17, 64) + bytes(15) + b"\x01" + bytes(15) + b"\x02" + udp


# -- round trips ---------------------------------------------------------------

LINKS = [
    (LINKTYPE_ETHERNET, False, "ethernet"),
    (LINKTYPE_ETHERNET, True, "ethernet/ipv4/udp"),
    (LINKTYPE_IEEE802_11_RADIOTAP, False, "radiotap/802.11/snap"),
    (LINKTYPE_IEEE802_11_RADIOTAP, True, "radiotap/802.11/snap/ipv4/udp"),
    (LINKTYPE_IEEE802_11, False, "802.11/snap"),
    (LINKTYPE_RAW, True, "ipv4/udp"),
    (LINKTYPE_IPV4, True, "ipv4/udp"),
]


@pytest.mark.rule("WSM-009", "WSM-010", "WSM-011", "WSM-012")
@pytest.mark.parametrize("fmt", ["pcap", "pcapng"])
@pytest.mark.parametrize("linktype,udp,encapsulation", LINKS)
def test_write_then_read_every_link(tmp_path, fmt, linktype, udp, encapsulation):
    path = tmp_path / f"c.{fmt}"
    with CaptureWriter(path, linktype=linktype) as w:
        w.write_wsm(WSM, T0, udp=udp)
        w.write_wsm(wrap_wsm(b"second", 0x20), T0 + 1_000, udp=udp)
    items = _items(path)
    assert len(items) == 2 and all(isinstance(i, WsmRecord) for i in items)
    first, second = items
    timestamp, wsm, meta = first
    assert wsm == WSM and meta.data == DATA and meta.psid == 0x4040 and first.psid == 0x4040
    assert meta.timestamp_ns == T0 and timestamp == pytest.approx(T0 / 1e9)
    assert meta.encapsulation == encapsulation and meta.linktype == linktype and meta.index == 0
    assert meta.header.channel == 172
    assert second.meta.timestamp_ns == T0 + 1_000 and second.data == b"second" and second.meta.index == 1
    if udp:
        assert meta.dst.endswith(f":{WSM_UDP_PORT}")
    if linktype == LINKTYPE_IEEE802_11_RADIOTAP:
        assert meta.radio == {"rate_500kbps": 12, "freq_mhz": 5890}


@pytest.mark.rule("WSM-012")
def test_pcapng_comments_round_trip(tmp_path):
    path = tmp_path / "c.pcapng"
    with CaptureWriter(path) as w:
        w.write_wsm(WSM, T0, comments=["verdict: ACCEPT [SEC-001]", "zweite Zeile äöü"])
        w.write_wsm(WSM, T0 + 5)
        w.write_wsm(WSM, T0 + 9, comments="one")
    recs = _items(path)
    assert [r.meta.comments for r in recs] == [("verdict: ACCEPT [SEC-001]", "zweite Zeile äöü"), (), ("one",)]


@pytest.mark.rule("WSM-012")
def test_pcap_refuses_comments(tmp_path):
    with CaptureWriter(tmp_path / "c.pcap") as w:
        with pytest.raises(CaptureError) as info:
            w.write_wsm(WSM, T0, comments=["x"])
    assert info.value.rule == "WSM-012"


@pytest.mark.rule("WSM-011", "WSM-012")
def test_nanosecond_pcap_keeps_nanoseconds(tmp_path):
    path = tmp_path / "c.pcap"
    with CaptureWriter(path, nano=True) as w:
        w.write_wsm(WSM, T0 + 789)
    (rec,) = _items(path)
    assert rec.meta.timestamp_ns == T0 + 789


@pytest.mark.rule("WSM-011")
def test_big_endian_pcap_is_read(tmp_path):
    frame = encapsulate(WSM)
    body = struct.pack(">IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1) + struct.pack(">IIII", 1780315200, 5, len(frame), len(frame)) + frame
    (tmp_path / "be.pcap").write_bytes(body)
    (rec,) = _items(tmp_path / "be.pcap")
    assert rec.wsm == WSM and rec.meta.timestamp_ns == 1780315200_000_005_000


# -- link types and unwrapping -------------------------------------------------


@pytest.mark.rule("WSM-009", "WSM-010", "WSM-011")
@pytest.mark.parametrize(
    "linktype,frame,encapsulation",
    [
        (LINKTYPE_ETHERNET, bytes(6) + bytes(6) + b"\x81\x00\x00\x05\x88\xdc" + WSM, "ethernet"),
        (LINKTYPE_ETHERNET, bytes(12) + struct.pack("!H", len(WSM) + 8) + b"\xaa\xaa\x03\x00\x00\x00\x88\xdc" + WSM, "ethernet/snap"),
        (LINKTYPE_IPV6, _udp_ipv6(WSM), "ipv6/udp"),
        (LINKTYPE_RAW, _udp_ipv6(WSM), "ipv6/udp"),
        (LINKTYPE_NULL, struct.pack("<I", 2) + _udp_ipv4(WSM), "loopback/ipv4/udp"),
        (LINKTYPE_NULL, struct.pack(">I", 2) + _udp_ipv4(WSM), "loopback/ipv4/udp"),
        (LINKTYPE_LOOP, struct.pack(">I", 24) + _udp_ipv6(WSM), "loopback/ipv6/udp"),
        (LINKTYPE_LINUX_SLL, struct.pack("!HHH8sH", 0, 1, 6, bytes(8), 0x88DC) + WSM, "linux-sll"),
        (LINKTYPE_LINUX_SLL2, struct.pack("!HHIHBB8s", 0x0800, 0, 1, 1, 0, 6, bytes(8)) + _udp_ipv4(WSM), "linux-sll2/ipv4/udp"),
        # QoS data frame with ToDS|FromDS (four addresses)
        (LINKTYPE_IEEE802_11, b"\x88\x03" + bytes(2) + bytes(18) + bytes(2) + bytes(6) + bytes(2) + b"\xaa\xaa\x03\x00\x00\x00\x88\xdc" + WSM, "802.11/snap"),
    ],
)
def test_unwrap_link_types(linktype, frame, encapsulation):
    wsm, psid, data, header, link = unwrap_link(linktype, frame)
    assert (wsm, psid, data) == (WSM, 0x4040, DATA)
    assert "/".join(link.parts) == encapsulation


@pytest.mark.rule("WSM-007", "WSM-009")
def test_ethernet_padding_and_radiotap_fcs_are_ignored():
    padded = encapsulate(wrap_wsm(b"x", 0x20)) + bytes(40)
    wsm, _, data, _, _ = unwrap_link(LINKTYPE_ETHERNET, padded)
    assert wsm == wrap_wsm(b"x", 0x20) and data == b"x"
    # radiotap with the FCS flag (0x10): four FCS octets end the frame
    dot11 = encapsulate(WSM, LINKTYPE_IEEE802_11)
    radiotap = struct.pack("<BBHIB", 0, 0, 9, 0x2, 0x10) + dot11 + b"\xde\xad\xbe\xef"
    assert unwrap_link(LINKTYPE_IEEE802_11_RADIOTAP, radiotap)[0] == WSM
    bad_fcs = struct.pack("<BBHIB", 0, 0, 9, 0x2, 0x50) + dot11 + b"\xde\xad\xbe\xef"
    with pytest.raises(FrameError, match="bad FCS") as info:
        unwrap_link(LINKTYPE_IEEE802_11_RADIOTAP, bad_fcs)
    assert info.value.not_wsmp


@pytest.mark.rule("WSM-007", "WSM-010")
def test_udp_payload_must_be_exactly_the_packet():
    with pytest.raises(FrameError, match="trailing") as info:
        unwrap_link(LINKTYPE_RAW, _udp_ipv4(WSM + b"\x00"))
    assert info.value.rule == "WSM-007" and not info.value.not_wsmp
    # but IP-level trailing octets (Ethernet padding after the IP packet) are fine
    assert unwrap_link(LINKTYPE_ETHERNET, bytes(12) + b"\x08\x00" + _udp_ipv4(WSM) + bytes(6))[0] == WSM


@pytest.mark.rule("WSM-010")
@pytest.mark.parametrize(
    "frame,why,not_wsmp",
    [
        (_udp_ipv4(WSM, sport=1000, dport=2000), "not the WSM port", True),
        (_udp_ipv4(WSM, frag=0x2000), "fragmented", False),
        (_udp_ipv4(WSM)[:24] + struct.pack("!H", 200) + _udp_ipv4(WSM)[26:], "UDP length 200 does not fit", False),
        (_udp_ipv4(WSM)[:24], "do not fit the frame", False),
    ],
)
def test_udp_problems(frame, why, not_wsmp):
    with pytest.raises(FrameError, match=why) as info:
        unwrap_link(LINKTYPE_RAW, frame)
    assert info.value.not_wsmp is not_wsmp and info.value.rule.startswith("WSM-")


@pytest.mark.rule("WSM-010")
def test_other_udp_port_is_configurable():
    frame = _udp_ipv4(WSM, sport=1000, dport=4000)
    assert unwrap_link(LINKTYPE_RAW, frame, udp_port=4000)[0] == WSM


@pytest.mark.rule("WSM-009")
@pytest.mark.parametrize(
    "linktype,frame,why",
    [
        (LINKTYPE_ETHERNET, bytes(12) + b"\x08\x06" + bytes(28), "ethertype 0x0806"),
        (LINKTYPE_IEEE802_11, b"\x80\x00" + bytes(22) + bytes(20), "not a data frame"),
        (LINKTYPE_IEEE802_11, b"\x08\x40" + bytes(22) + bytes(20), "protected"),
        (LINKTYPE_IEEE802_11, b"\x48\x00" + bytes(22), "null-data"),
        (LINKTYPE_ETHERNET, bytes(12) + b"\x00\x10" + b"\x42\x42\x03" + bytes(13), "not SNAP"),
        (147, b"\x03\x00\x20\x01x", "link type 147"),
    ],
)
def test_other_traffic_is_flagged_not_wsmp(linktype, frame, why):
    with pytest.raises(FrameError, match=why) as info:
        unwrap_link(linktype, frame)
    assert info.value.not_wsmp


@pytest.mark.rule("WSM-011")
def test_bad_frames_do_not_stop_the_iteration(tmp_path):
    path = tmp_path / "mixed.pcapng"
    with CaptureWriter(path) as w:
        w.write_wsm(WSM, T0)
        w.write(bytes(12) + b"\x08\x06" + bytes(28), T0 + 1000)  # ARP: not ours
        w.write(bytes(12) + b"\x88\xdc" + b"\x02\x00\x20\x01x", T0 + 2000)  # WSMP version 2
        w.write(bytes(12) + b"\x88\xdc" + WSM[:-3], T0 + 3000)  # cut inside the WSM data
        w.write(bytes(5), T0 + 4000)  # shorter than an Ethernet header
        w.write_wsm(WSM, T0 + 5000, comments=["after the bad ones"])
    items = _items(path)
    kinds = [type(i).__name__ for i in items]
    assert kinds == ["WsmRecord", "FrameError", "FrameError", "FrameError", "FrameError", "WsmRecord"]
    arp, v2, cut, short = items[1:5]
    assert arp.not_wsmp and arp.index == 1 and arp.timestamp_ns == T0 + 1000 and arp.linktype == LINKTYPE_ETHERNET
    assert not v2.not_wsmp and v2.rule == "WSM-001" and v2.offset == 14 and "frame 3" in str(v2)
    assert cut.rule == "WSM-007" and not short.not_wsmp
    assert items[-1].meta.comments == ("after the bad ones",) and items[-1].meta.index == 5


# -- truncation and corruption -------------------------------------------------


def _three_record_file(tmp_path, fmt):
    path = tmp_path / f"t.{fmt}"
    with CaptureWriter(path) as w:
        for i in range(3):
            w.write_wsm(WSM, T0 + 1000 * i, comments=[f"n{i}"] if fmt == "pcapng" else ())
    return path


@pytest.mark.rule("WSM-011")
@pytest.mark.parametrize("fmt", ["pcap", "pcapng"])
def test_every_cut_yields_the_whole_records_then_truncated(tmp_path, fmt):
    path = _three_record_file(tmp_path, fmt)
    full = path.read_bytes()
    assert len(_records(_items(path))) == 3
    header_len = 24 if fmt == "pcap" else None
    cut_path = tmp_path / f"cut.{fmt}"
    clean = []  # (cut, records) for cuts that read without a truncation result
    for cut in range(1, len(full) + 1):
        cut_path.write_bytes(full[:cut])
        items = list(read_capture(cut_path))
        if items and isinstance(items[-1], CaptureTruncated):
            head = items[:-1]
            assert items[-1].records == len(head) and "[WSM-011]" in str(items[-1])
        else:
            head = items
            clean.append((cut, len(items)))
        assert all(isinstance(i, WsmRecord) for i in head), f"cut at {cut}: {items}"
        assert [r.meta.timestamp_ns for r in head] == [T0 + 1000 * i for i in range(len(head))]
    # clean exactly at block / record boundaries: the end of the file header
    # (pcapng: of the SHB and of the IDB) and the end of each record
    expected_headers = 1 if header_len else 2
    assert [n for _, n in clean] == [0] * expected_headers + [1, 2, 3]
    assert clean[-1][0] == len(full)
    if header_len:
        assert clean[0][0] == header_len


@pytest.mark.rule("WSM-011")
@pytest.mark.parametrize("fmt", ["pcap", "pcapng"])
def test_cut_inside_the_file_header(tmp_path, fmt):
    full = _three_record_file(tmp_path, fmt).read_bytes()
    path = tmp_path / f"h.{fmt}"
    for cut in (0, 2, 10, 20):
        path.write_bytes(full[:cut])
        (only,) = list(read_capture(path))
        assert isinstance(only, CaptureTruncated) and only.records == 0
        with pytest.raises(CaptureTruncated):
            CaptureReader(path)


@pytest.mark.rule("WSM-011")
def test_trailing_non_packet_blocks_are_not_truncation(tmp_path):
    path = _three_record_file(tmp_path, "pcapng")
    # a custom block (type 0x00000BAD) and an interface statistics block
    custom = struct.pack("<II", 0x00000BAD, 16) + b"abcd" + struct.pack("<I", 16)
    isb = struct.pack("<III", 5, 24, 0) + bytes(8) + struct.pack("<I", 24)
    with open(path, "ab") as fh:
        fh.write(custom + isb)
    items = _items(path)
    assert len(items) == 3 and all(isinstance(i, WsmRecord) for i in items)


@pytest.mark.rule("WSM-011")
def test_broken_block_is_corruption(tmp_path):
    path = _three_record_file(tmp_path, "pcapng")
    with open(path, "ab") as fh:
        fh.write(struct.pack("<II", 0x00000BAD, 16) + b"abcd" + struct.pack("<I", 20))
    *records, last = _items(path)
    assert len(records) == 3 and isinstance(last, CaptureCorrupt) and "mismatched" in last.message


@pytest.mark.rule("WSM-011")
@pytest.mark.parametrize("blob", [b"not a capture at all", b"\x00" * 64, b"GIF89a" + bytes(40)])
def test_not_a_capture_raises_capture_error(tmp_path, blob):
    path = tmp_path / "x.pcap"
    path.write_bytes(blob)
    with pytest.raises(CaptureError) as info:
        list(read_capture(path))
    assert not isinstance(info.value, CaptureTruncated)


@pytest.mark.rule("WSM-011")
def test_missing_file_is_a_capture_error(tmp_path):
    with pytest.raises(CaptureError, match="cannot open"):
        CaptureReader(tmp_path / "absent.pcap")


@pytest.mark.rule("WSM-011")
def test_reads_from_an_open_file_object(tmp_path):
    path = _three_record_file(tmp_path, "pcapng")
    with open(path, "rb") as fh:
        assert len(_records(list(CaptureReader(fh)))) == 3


@pytest.mark.rule("WSM-011")
@pytest.mark.parametrize("fmt", ["pcap", "pcapng"])
def test_reading_streams_in_constant_memory(tmp_path, fmt):
    path = tmp_path / f"big.{fmt}"
    frame = encapsulate(wrap_wsm(bytes(400), 0x4040))
    n = 4000
    with CaptureWriter(path) as w:
        for i in range(n):
            w.write(frame, T0 + i)
    size = path.stat().st_size
    assert size > 1_700_000
    tracemalloc.start()
    try:
        count = 0
        for item in read_capture(path):
            assert isinstance(item, WsmRecord)
            count += 1
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert count == n
    assert peak < size / 10, f"peak {peak} bytes for a {size}-byte file"
