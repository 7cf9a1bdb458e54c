"""The Wireshark plugin, checked by running tshark on captures we write.

Skipped only when tshark is not installed (CI installs it, see .ci/run).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from v2vproto._resources import resource_path
from v2vproto.capture import LINKTYPE_ETHERNET, LINKTYPE_IEEE802_11_RADIOTAP, CaptureWriter
from v2vproto.codec import encode_pdu
from v2vproto.messages import EXAMPLE_TIME_MS, example_beacon, example_coordination
from v2vproto.security import DEFAULT_PSID, hashed_id8, parse_envelope, sign_data
from v2vproto.security.pki import build_pki
from v2vproto.security.time import ms_to_time64
from v2vproto.wsmp import wrap_wsm

TSHARK = shutil.which("tshark")
pytestmark = [
    pytest.mark.skipif(TSHARK is None, reason="tshark is not installed (apt-get install tshark); the plugin can only be checked by running it"),
    pytest.mark.rule("WSM-013"),
]

PLUGIN = resource_path("tools", "wireshark", "v2vproto.lua")
T0 = 1_780_315_200_000_000_000
OTHER_PSID = 0x20408A


def _unsecured(payload: bytes) -> bytes:
    """Ieee1609Dot2Data { protocolVersion 3, content unsecuredData } in COER, by hand."""
    n = len(payload)
    length = bytes([n]) if n < 0x80 else bytes([0x81, n]) if n < 0x100 else b"\x82" + n.to_bytes(2, "big")
    return b"\x03\x80" + length + payload


def tshark(path: Path, home: Path, *options: str, fmt: str = "pdml") -> str:
    env = dict(os.environ, HOME=str(home), XDG_CONFIG_HOME=str(home / ".config"))
    cmd = [TSHARK, "-n", "-X", f"lua_script:{PLUGIN}", "-r", str(path), *options]
    if fmt:
        cmd += ["-T", fmt]
    result = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "Lua Error" not in result.stderr and "lua_script" not in result.stderr, result.stderr
    return result.stdout


class Packet:
    """The fields of one PDML packet: name -> [attributes], in tree order."""

    def __init__(self, element: ET.Element) -> None:
        self.fields: dict[str, list[dict[str, str]]] = {}
        for node in element.iter():
            name = node.get("name")
            if name is not None:
                self.fields.setdefault(name, []).append(dict(node.attrib))

    def shows(self, name: str) -> list[str]:
        return [f.get("show", "") for f in self.fields.get(name, [])]

    def show(self, name: str) -> str:
        values = self.shows(name)
        assert values, f"{name} is not in the packet (have: {sorted(self.fields)})"
        return values[0]

    def value(self, name: str) -> str:
        return self.fields[name][0]["value"]

    def problems(self) -> list[str]:
        """Malformed-packet markers, Lua errors and expert items of warning or error severity."""
        found = [n for n in self.fields if n == "_ws.malformed" or n.startswith("_ws.lua.error")]
        for expert in self.fields.get("_ws.expert", []):
            label = expert.get("showname", "")
            if "(Error/" in label or "(Warning/" in label:
                found.append(label)
        for field in self.fields.values():
            for attrs in field:
                if "Lua Error" in attrs.get("showname", "") or "Lua Error" in attrs.get("show", ""):
                    found.append(attrs.get("showname", ""))
        return found


def packets(pdml: str) -> list[Packet]:
    return [Packet(p) for p in ET.fromstring(pdml).iter("packet")]


@pytest.fixture(scope="module")
def pki():
    return build_pki()


@pytest.fixture(scope="module")
def written(tmp_path_factory, pki):
    """A pcap of digest-signed, certificate-signed and unsecured frames, and what went in."""
    base = tmp_path_factory.mktemp("ws")
    (base / "home").mkdir()
    station_id, cred = sorted(pki.aircraft.items())[0]
    g1 = ms_to_time64(EXAMPLE_TIME_MS)
    g2 = g1 + 250_000
    beacon = encode_pdu(example_beacon(stationId=station_id, sequenceNumber=42))
    commit = encode_pdu(example_coordination("commit", "sequencing", sender=station_id, initiator=station_id, sequenceNumber=43, transactionId=7))
    frames = [
        # (envelope, wrap options, udp)
        (sign_data(beacon, credential=cred, generation_time=g1, psid=DEFAULT_PSID, signer="digest"), {}, False),
        (sign_data(commit, credential=cred, generation_time=g2, psid=DEFAULT_PSID, signer="certificate"), {"channel": 172, "tx_power": 20}, False),
        (sign_data(commit, credential=cred, generation_time=g2 + 1, psid=DEFAULT_PSID, signer="digest"), {}, True),
        (_unsecured(encode_pdu(example_beacon(stationId=4242, sequenceNumber=7))), {}, False),
    ]
    path = base / "frames.pcap"
    with CaptureWriter(path, linktype=LINKTYPE_ETHERNET) as w:
        for i, (envelope, opts, udp) in enumerate(frames):
            w.write_wsm(wrap_wsm(envelope, DEFAULT_PSID, **opts), T0 + i * 100_000_000, udp=udp)
    return {"path": path, "home": base / "home", "frames": frames, "station_id": station_id, "pki": pki, "cred": cred, "base": base}


def test_plugin_is_shipped_as_a_resource():
    assert PLUGIN.name == "v2vproto.lua" and PLUGIN.is_file()
    text = PLUGIN.read_text(encoding="utf-8")
    assert "ieee1609dot2.psid" in text and "0x4040" in text and "51609" in text


def test_signed_and_unsecured_frames_decode_cleanly(written):
    pkts = packets(tshark(written["path"], written["home"]))
    assert len(pkts) == 4
    for i, pkt in enumerate(pkts):
        assert pkt.problems() == [], f"frame {i + 1}: {pkt.problems()}"
        assert int(pkt.show("wsmp.psid"), 16) == DEFAULT_PSID
        assert pkt.show("ieee1609dot2.protocolVersion") == "3"
        assert pkt.show("v2vproto.version") == "1"
    digest_beacon, cert_commit, udp_commit, unsecured = pkts
    env = [parse_envelope(f[0]) for f in written["frames"][:3]]

    # 1: digest-signed beacon -- psid, generation time, signer digest, payload
    assert digest_beacon.show("ieee1609dot2.psid") == str(DEFAULT_PSID)
    assert digest_beacon.show("ieee1609dot2.generationTime") == str(env[0].generation_time)
    assert digest_beacon.show("ieee1609dot2.signer") == "0"  # digest
    assert digest_beacon.value("ieee1609dot2.digest") == env[0].signer_digest.hex() == written["cred"].hashed_id8.hex()
    assert digest_beacon.show("v2vproto.message_name") == "beacon"
    assert digest_beacon.show("v2vproto.station_id") == str(written["station_id"])
    assert digest_beacon.show("v2vproto.sequence") == "42"
    assert digest_beacon.show("v2vproto.generation_time") == str(EXAMPLE_TIME_MS)
    assert digest_beacon.show("v2vproto.validity_ms") == "1000"

    # 2: certificate-signed coordination with N-header extensions
    assert cert_commit.show("wsmp.N_header_opt_ind") == "1"
    assert cert_commit.show("ieee1609dot2.psid") == str(DEFAULT_PSID)  # headerInfo comes first
    assert cert_commit.show("ieee1609dot2.generationTime") == str(env[1].generation_time)
    assert cert_commit.show("ieee1609dot2.signer") == "1"  # certificate
    sequence_of_cert = bytes.fromhex(cert_commit.value("ieee1609dot2.certificate"))
    assert sequence_of_cert[:2] == b"\x01\x01"  # quantity 1
    assert hashed_id8(sequence_of_cert[2:]) == env[1].signer_digest
    assert cert_commit.value("ieee1609dot2.sha256AndDigest") == written["pki"].aa.hashed_id8.hex()  # issuer
    assert cert_commit.show("v2vproto.message_name") == "coordination"
    assert cert_commit.show("v2vproto.sender") == str(written["station_id"])
    assert cert_commit.show("v2vproto.transaction_id") == "7"
    assert cert_commit.fields["v2vproto.lifecycle"][0]["showname"].startswith("Lifecycle: commit")
    assert cert_commit.fields["v2vproto.function"][0]["showname"].startswith("Function: sequencing")

    # 3: the same over UDP
    assert udp_commit.show("udp.dstport") == "51609"
    assert udp_commit.show("ieee1609dot2.generationTime") == str(env[2].generation_time)
    assert udp_commit.value("ieee1609dot2.digest") == env[2].signer_digest.hex()
    assert udp_commit.show("v2vproto.message_name") == "coordination"

    # 4: unsecuredData: no PSID in 1609.2, the plugin takes it from WSMP
    assert unsecured.show("ieee1609dot2.content") == "0"
    assert unsecured.show("v2vproto.message_name") == "beacon"
    assert unsecured.show("v2vproto.station_id") == "4242" and unsecured.show("v2vproto.sequence") == "7"


def test_summary_columns(written):
    text = tshark(written["path"], written["home"], "-T", "fields", "-e", "_ws.col.Protocol", "-e", "_ws.col.Info", fmt="")
    rows = [line.split("\t") for line in text.strip().splitlines()]
    sid = written["station_id"]
    assert rows == [
        ["V2V", f"V2V beacon station={sid} seq=42"],
        ["V2V", f"V2V coordination station={sid} seq=43 txn=7 commit sequencing"],
        ["V2V", f"V2V coordination station={sid} seq=43 txn=7 commit sequencing"],
        ["V2V", "V2V beacon station=4242 seq=7"],
    ]


@pytest.mark.rule("WSM-008", "WSM-012")
def test_radiotap_pcapng_with_comment_and_psid_preference(written):
    cred = written["cred"]
    beacon = encode_pdu(example_beacon(stationId=written["station_id"]))
    ours = sign_data(beacon, credential=cred, generation_time=ms_to_time64(EXAMPLE_TIME_MS), psid=DEFAULT_PSID)
    other = sign_data(beacon, credential=cred, generation_time=ms_to_time64(EXAMPLE_TIME_MS), psid=OTHER_PSID)
    path = written["base"] / "radio.pcapng"
    with CaptureWriter(path, linktype=LINKTYPE_IEEE802_11_RADIOTAP) as w:
        w.write_wsm(wrap_wsm(ours, DEFAULT_PSID), T0, comments=["verdict: ACCEPT"])
        w.write_wsm(wrap_wsm(other, OTHER_PSID), T0 + 1000)
    ours_pkt, other_pkt = packets(tshark(path, written["home"]))
    assert ours_pkt.problems() == [] and other_pkt.problems() == []
    assert ours_pkt.show("frame.comment") == "verdict: ACCEPT"
    assert ours_pkt.show("v2vproto.message_name") == "beacon"
    # another application's PSID is left to Wireshark: no 1609.2 hand-off
    assert int(other_pkt.show("wsmp.psid"), 16) == OTHER_PSID
    assert "ieee1609dot2.protocolVersion" not in other_pkt.fields and "v2vproto" not in other_pkt.fields
    # ...unless the preference says it is ours
    _, other_pkt = packets(tshark(path, written["home"], "-o", f"v2vproto.psid:{OTHER_PSID}"))
    assert other_pkt.problems() == []
    assert other_pkt.show("ieee1609dot2.psid") == str(OTHER_PSID)
    assert other_pkt.show("v2vproto.message_name") == "beacon"


def test_udp_port_preference(written):
    path = written["base"] / "port.pcap"
    with CaptureWriter(path) as w:
        w.write_wsm(wrap_wsm(_unsecured(encode_pdu(example_beacon())), DEFAULT_PSID), T0, udp=True, sport=40000, dport=40001)
    (pkt,) = packets(tshark(path, written["home"]))
    assert "v2vproto" not in pkt.fields
    (pkt,) = packets(tshark(path, written["home"], "-o", "v2vproto.udp_port:40001"))
    assert pkt.problems() == [] and pkt.show("v2vproto.message_name") == "beacon"


def test_the_checks_can_fail(written):
    """Broken frames are reported: a cut signature, a truncated payload, an unknown version."""
    cred = written["cred"]
    signed = sign_data(encode_pdu(example_beacon()), credential=cred, generation_time=ms_to_time64(EXAMPLE_TIME_MS))
    path = written["base"] / "broken.pcap"
    with CaptureWriter(path) as w:
        w.write_wsm(wrap_wsm(signed[:-20], DEFAULT_PSID), T0)  # 1609.2 ends inside the signature
        w.write_wsm(wrap_wsm(_unsecured(b"\x01"), DEFAULT_PSID), T0 + 1000)  # V2vPdu cut after the version
        w.write_wsm(wrap_wsm(_unsecured(b"\x02\x00\x00"), DEFAULT_PSID), T0 + 2000)  # protocolVersion 2
        w.write(bytes(12) + b"\x88\xdc" + b"\x03\x05\x20\x01x", T0 + 3000)  # TPID 5: not for us
    cut_sig, cut_pdu, version2, tpid5 = packets(tshark(path, written["home"]))
    assert any("not a well-formed IEEE 1609.2" in p for p in cut_sig.problems())
    assert any("V2vPdu ends before" in p for p in cut_pdu.problems())
    assert any("Unknown V2vPdu protocol version" in p for p in version2.problems())
    assert any("WSMP headers do not parse" in p for p in tpid5.problems())
    for pkt in (cut_sig, cut_pdu, version2, tpid5):
        assert not any("Lua Error" in p for p in pkt.problems()), pkt.problems()
