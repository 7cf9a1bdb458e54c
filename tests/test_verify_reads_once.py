"""One parse per frame: ``TrustStore.verify_frame`` of a parsed
:class:`~v2vproto.security.envelope.SignedFrame` and ``v2v verify`` read each
carried certificate once, the envelope parse's read [SEC-030], [SEC-008],
with the verdict the bytes get [RCV-020].

The strict certificate reader (``_coer.read_certificate``) is counted: it is
the one place a certificate's octets are read."""

from __future__ import annotations

import dataclasses
import json
import sys

import pytest

from v2vproto import messages
from v2vproto.cli import main
from v2vproto.codec import encode_pdu
from v2vproto.security import _coer, certificates
from v2vproto.security.envelope import DEFAULT_PSID, parse_envelope, sign_data
from v2vproto.security.trust import TrustStore

from .conftest import T0


@pytest.fixture
def reads(monkeypatch):
    counted: list[int] = []
    real = _coer.read_certificate
    monkeypatch.setattr(certificates._coer, "read_certificate", lambda *a: counted.append(1) or real(*a))
    return counted


def _frames(pki):
    """A ticket-signed beacon carrying its ticket, and one carrying [ticket, AA]."""
    cred = pki.aircraft[1001]
    body = messages.example_beacon(generationTime=T0 // 1000)[1]
    body["stationId"] = 1001
    one = sign_data(encode_pdu(("beacon", body)), credential=cred, generation_time=T0, psid=DEFAULT_PSID, signer="certificate")
    at = 3 + len(parse_envelope(one).tbs_octets)
    # the signer input is the first certificate's, so the signature stays valid
    two = one[:at] + b"\x81\x01\x02" + cred.certificate.coer + pki.aa.certificate.coer + one[-66:]
    return one, two


def _store(pki) -> TrustStore:
    store = TrustStore()
    store.add_anchor(pki.root.certificate)
    return store


@pytest.mark.rule("SEC-030", "SEC-008", "RCV-020")
def test_verify_frame_of_a_parsed_frame_reads_no_certificate_again(pki, reads):
    one, two = _frames(pki)
    for frame, carried in ((one, 1), (two, 2)):
        by_bytes = _store(pki).verify_frame(frame, require_psid=DEFAULT_PSID)
        reads.clear()
        sf = parse_envelope(frame)
        assert len(reads) == carried
        v = _store(pki).verify_frame(sf, require_psid=DEFAULT_PSID)
        assert len(reads) == carried, "verify_frame read a certificate the parse had read"
        assert (v.ok, v.reason, v.rule) == (by_bytes.ok, by_bytes.reason, by_bytes.rule)
        assert v.frame is sf and v.certificate is sf.certificates[0]
    # the store knows the root only: the AA must come with the frame
    assert _store(pki).verify_frame(parse_envelope(two), require_psid=DEFAULT_PSID).ok


@pytest.mark.rule("SEC-030", "RCV-020")
def test_a_signed_frame_built_without_its_certificates_is_still_judged(pki):
    """A :class:`SignedFrame` made by hand (``certificates`` left empty) gets
    the verdict of its bytes: the trust step reads what it must itself."""
    one, two = _frames(pki)
    for frame in (one, two):
        bare = dataclasses.replace(parse_envelope(frame), certificates=())
        v = _store(pki).verify_frame(bare, require_psid=DEFAULT_PSID)
        by_bytes = _store(pki).verify_frame(frame, require_psid=DEFAULT_PSID)
        assert (v.ok, v.reason, v.rule) == (by_bytes.ok, by_bytes.reason, by_bytes.rule), v
    # with only the root known, the ticket alone names an unknown issuer; with the AA carried it verifies
    assert _store(pki).verify_frame(dataclasses.replace(parse_envelope(one), certificates=()), require_psid=DEFAULT_PSID).reason.name == "CERTIFICATE_NOT_FOUND"
    assert _store(pki).verify_frame(dataclasses.replace(parse_envelope(two), certificates=()), require_psid=DEFAULT_PSID).ok


@pytest.mark.rule("SEC-030", "SEC-008")
def test_v2v_verify_reads_each_carried_certificate_once(pki, reads, capsys, monkeypatch):
    import io

    one, two = _frames(pki)
    reads.clear()
    TrustStore.from_pki_dir(pki.path)
    directory = len(reads)  # loading the PKI directory reads its certificates once each
    reads.clear()
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(f"{one.hex()}\n{two.hex()}\n".encode())))
    code = main(["verify", "-", "--pki", str(pki.path), "--json"])
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert code == 0 and [r["verdict"] for r in records] == ["ACCEPT", "ACCEPT"]
    assert len(reads) - directory == 1 + 2  # the frames carry three certificates
