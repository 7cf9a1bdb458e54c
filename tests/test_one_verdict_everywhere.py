"""One frame, one verdict, one rule, whichever tool asks [RCV-001], [RCV-020].

The same frames -- valid ones, and one for each way a frame can fail a check
that needs no receive time and no station memory -- go through the reference
station (``receive``), ``v2v verify`` and ``v2v decode --trust``, each fresh
per frame; all three must give the same verdict, reason code and rule, and
the rule the table names.  ``TrustStore.verify_frame`` runs the
envelope-and-trust checks only and must agree wherever one of those decides.
"""

from __future__ import annotations

import json

import pytest

from v2vproto import messages
from v2vproto.cli import main
from v2vproto.codec import encode_pdu
from v2vproto.security import _oer
from v2vproto.security.certificates import Credential, issue_certificate
from v2vproto.security.crypto import private_key_from_seed, sign_1609
from v2vproto.security.envelope import DEFAULT_PSID, sign_data
from v2vproto.security.pki import build_pki, init_pki
from v2vproto.security.ssp import BASIC_FUNCTIONS, make_ssp
from v2vproto.security.trust import TrustStore
from v2vproto.station import ReferenceStation, StationConfig
from v2vproto.station.checks import RECEIVE_CHECKS

from .conftest import MS, PKI_START, T0

T0_ISO = "2026-06-01T12:00:00Z"  # T0 as ISO 8601 UTC (the receive time of every frame)
OTHER_PSID = 0x20


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A PKI directory whose authorization CA may also grant PSID 0x20, and
    tickets outside it: one without our PSID, one expired, one of another PKI."""
    info = init_pki(
        tmp_path_factory.mktemp("pki"),
        station_ids=(1001, 1002),
        operators=[1001],
        start=PKI_START,
        aa_psids={DEFAULT_PSID: None, OTHER_PSID: None},
    )

    def ticket(label, station_id, perms, start=PKI_START, duration=("years", 1)):
        key = private_key_from_seed("one-verdict", label)
        cert = issue_certificate(subject_key=key.public_key(), issuer=info.aa, app_permissions=perms, station_id=station_id, start=start, duration=duration)
        return Credential(cert, key)

    t32 = T0 // 1_000_000
    creds = {
        1001: info.aircraft[1001],
        1002: info.aircraft[1002],
        "no-psid": ticket("no-psid", 1009, {OTHER_PSID: None}),
        "expired": ticket("expired", 1007, {DEFAULT_PSID: make_ssp(BASIC_FUNCTIONS)}, start=t32 - 7200, duration=("hours", 1)),
        "stranger": build_pki(seed="not-trusted-here", station_ids=[1001], start=PKI_START).aircraft[1001],
    }
    return info, creds


def _beacon(sender=1001, seq=1, **fields):
    _, body = messages.example_beacon(generationTime=T0 // MS)
    body.update(stationId=sender, sequenceNumber=seq, **fields)
    return encode_pdu(("beacon", body))


def _propose(sender=1001, function="yieldPass", window=(T0 // MS, T0 // MS + 5000), participants=(1001, 1002)):
    _, body = messages.example_coordination(
        "propose",
        function,
        sender=sender,
        generationTime=T0 // MS,
        sequenceNumber=1,
        initiator=participants[0],
        transactionId=7,
        participants=list(participants),
        validity={"notBefore": window[0], "notAfter": window[1]},
    )
    return encode_pdu(("coordination", body))


def _by_hand(cred, payload, header):
    """A digest-signed frame with the header given (what sign_data refuses to build)."""
    tbs = _oer.encode("ToBeSignedData", {"payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", payload)}}, "headerInfo": header})
    r, s = sign_1609(cred.private_key, tbs, cred.certificate.coer)
    return b"\x03\x81\x00" + tbs + b"\x80" + cred.hashed_id8 + b"\x80\x80" + r + s


def _cases(creds):
    """name -> (frame, expected (verdict, reason, rule))."""
    a, b = creds[1001], creds[1002]

    def sign(payload, cred=a, **kw):
        kw.setdefault("generation_time", T0)
        return sign_data(payload, credential=cred, **kw)

    good = sign(_beacon())
    flipped = bytearray(good)
    flipped[-1] ^= 0x01
    cut = _beacon()[:40]
    return {
        "valid, digest signer": (good, ("ACCEPT", "OK", "RCV-001")),
        "valid, certificate signer": (sign(_beacon(1002), b, signer="certificate"), ("ACCEPT", "OK", "RCV-001")),
        "valid PROPOSE": (sign(_propose()), ("ACCEPT", "OK", "RCV-001")),
        "trailing octet": (good + b"\x00", ("REJECT", "INVALID_INPUT", "SEC-002")),
        "another PSID": (sign(_beacon(), psid=OTHER_PSID), ("REJECT", "UNAUTHORIZED_PSID", "RCV-003")),
        "no generationTime": (_by_hand(a, _beacon(), {"psid": DEFAULT_PSID}), ("REJECT", "INVALID_INPUT", "RCV-004")),
        "payload version 2": (sign(b"\x02" + _beacon()[1:]), ("REJECT", "UNSUPPORTED_PROTOCOL_VERSION", "ENC-005")),
        "payload time is not the header's": (sign(_beacon(), generation_time=T0 - 50 * MS), ("REJECT", "INCONSISTENT_PAYLOAD", "MSG-013")),
        "header expiry at generation": (
            _by_hand(a, _beacon(), {"psid": DEFAULT_PSID, "generationTime": T0, "expiryTime": T0}),
            ("REJECT", "EXPIRY_TIME_BEFORE_GENERATION_TIME", "RLV-004"),
        ),
        "unknown digest signer": (sign(_beacon(), creds["stranger"]), ("REJECT", "CERTIFICATE_NOT_FOUND", "TRU-001")),
        "self signer": (sign(_beacon(), signer="self"), ("REJECT", "CERTIFICATE_NOT_FOUND", "TRU-001")),
        "untrusted root": (sign(_beacon(), creds["stranger"], signer="certificate"), ("REJECT", "CERTIFICATE_NOT_FOUND", "TRU-002")),
        "expired ticket": (sign(_beacon(1007), creds["expired"], signer="certificate"), ("REJECT", "CERTIFICATE_EXPIRED", "TRU-003")),
        "ticket without the PSID": (sign(_beacon(1009), creds["no-psid"], signer="certificate"), ("REJECT", "UNAUTHORIZED_PSID", "TRU-004")),
        "signature bit flipped": (bytes(flipped), ("REJECT", "CRYPTO_VERIFICATION_FAILURE", "TRU-005")),
        "payload cut short": (sign(cut), ("REJECT", "INVALID_PAYLOAD", "ENC-002")),
        "authority ends before generation": (
            sign(_beacon(authority={"level": "limited", "lateralBoundM": 50, "verticalBoundM": 15, "validUntil": T0 // MS - 1})),
            ("REJECT", "INCONSISTENT_PAYLOAD", "MSG-015"),
        ),
        "validity ends at generation": (
            sign(_propose(window=(T0 // MS - 5000, T0 // MS))),
            ("REJECT", "EXPIRY_TIME_BEFORE_GENERATION_TIME", "RLV-004"),
        ),
        "sender is not the ticket's": (sign(_beacon(1002)), ("REJECT", "STATION_CERTIFICATE_MISMATCH", "TRU-006")),
        "SSP does not grant the function": (
            sign(_propose(1002, "priority", participants=(1002, 1001)), b),
            ("REJECT", "FUNCTION_NOT_PERMITTED_BY_SSP", "TRU-007"),
        ),
    }


def _cli_json(capsys, argv):
    capsys.readouterr()
    main(argv)
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.rule("RCV-001", "RCV-020", "SEC-030", "DEC-012")
def test_station_verify_and_decode_give_one_verdict_reason_and_rule(world, capsys, tmp_path):
    info, creds = world
    seen = {}
    for name, (frame, expected) in _cases(creds).items():
        station = ReferenceStation(StationConfig(), TrustStore.from_pki_dir(info.path))
        v = station.receive(frame, T0)
        by_station = (v.outcome.value, v.reason.name, v.rule)
        path = tmp_path / "frame.hex"
        path.write_text(frame.hex() + "\n")
        rec = _cli_json(capsys, ["verify", str(path), "--pki", str(info.path), "--json"])
        by_verify = (rec["verdict"], rec["reason"], rec["rule"])
        rec = _cli_json(capsys, ["decode", str(path), "--trust", str(info.path), "--now", T0_ISO, "--json"])
        by_decode = (rec["verdict"]["outcome"], rec["verdict"]["reason"], rec["verdict"]["rule"])
        seen[name] = (by_station, by_verify, by_decode)
        assert by_station == by_verify == by_decode == expected, (name, v.detail)
    # one case per check of the frame scopes that can fail on its own
    rules = {exp[2] for _, (_, exp) in _cases(creds).items()}
    frame_checks = {c.rule for c in RECEIVE_CHECKS if c.scope != "receiver" and c.name not in ("envelope", "payload-header", "decode", "semantics")}
    assert frame_checks <= rules, frame_checks - rules


@pytest.mark.rule("SEC-030", "RCV-020")
def test_trust_store_verify_frame_runs_the_envelope_and_trust_prefix(world):
    info, creds = world
    # the cases decided by a check of the payload scope
    by_payload = {"payload version 2", "payload time is not the header's", "payload cut short", "authority ends before generation", "validity ends at generation", "sender is not the ticket's", "SSP does not grant the function"}
    assert {c.scope for c in RECEIVE_CHECKS if c.rule in {"RCV-005", "MSG-013", "TRU-006", "TRU-007"}} == {"payload"}
    for name, (frame, expected) in _cases(creds).items():
        store = TrustStore.from_pki_dir(info.path)
        v = store.verify_frame(frame, require_psid=DEFAULT_PSID)
        if name not in by_payload:
            assert (v.ok, v.reason.name, v.rule) == (expected[0] == "ACCEPT", expected[1], "RCV-001" if v.ok else expected[2]), name
        else:  # decided by a payload check, which the security layer does not run
            assert v.ok, (name, v)


@pytest.mark.rule("RCV-020", "MSG-013")
def test_verify_and_decode_agree_on_a_frame_whose_payload_time_is_not_the_header(world, capsys, tmp_path):
    """The frame of issue 14: verify said ACCEPT where decode --trust said MSG-013."""
    info, creds = world
    frame = sign_data(_beacon(), credential=creds[1001], generation_time=T0 + 2 * MS)
    path = tmp_path / "f.hex"
    path.write_text(frame.hex() + "\n")
    assert main(["verify", str(path), "--pki", str(info.path)]) == 1
    assert "MSG-013" in capsys.readouterr().out
    rec = _cli_json(capsys, ["decode", str(path), "--trust", str(info.path), "--now", T0_ISO, "--json"])
    assert rec["verdict"]["rule"] == "MSG-013"
