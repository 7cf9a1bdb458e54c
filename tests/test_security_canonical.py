"""One encoding per value: the strict canonical reader of the envelope and of
certificates [SEC-001], [SEC-002], [SEC-006], [SEC-012], [PKI-004], [PKI-005],
checked against asn1tools' OER codec over the standard's ASN.1 (asn1/), and
the opaque SSP [PKI-010]."""

from __future__ import annotations

import copy
import json
from functools import cache

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conformance.cases.canonical import forms
from conformance.cases.env import OPERATOR, T0, environment
from v2vproto import messages
from v2vproto.codec import encode_pdu, security
from v2vproto.reasons import Reason
from v2vproto.security import Certificate, CertificateError, Credential, EnvelopeError, TrustStore, parse_envelope, sign_data
from v2vproto.security.crypto import hashed_id8, private_key_from_seed, sign_1609
from v2vproto.security.pki import build_pki
from v2vproto.security.ssp import OpaqueSsp, make_ssp, ssp_functions, ssp_permits
from v2vproto.station import ReferenceStation, StationConfig
from v2vproto.station.verdict import Outcome

MS = 1000


@cache
def env():
    return environment()


def _store() -> TrustStore:
    s = TrustStore()
    s.add_anchor(env().main.root.certificate)
    s.add_certificate(env().main.aa.certificate)
    return s


def _station() -> ReferenceStation:
    return ReferenceStation(StationConfig(psid=env().main.psid), _store(), env().credentials[1001])


# -- every named form: REJECT, one rule, wherever it is judged ---------------------------


@pytest.mark.rule("SEC-001", "SEC-002", "SEC-006", "SEC-012", "PKI-004")
@pytest.mark.parametrize("form", forms(environment()), ids=lambda f: f[0])
def test_each_non_canonical_form_is_rejected_with_its_rule_everywhere(form):
    cid, rules, text, frame = form
    rule = rules[0]
    reason = Reason.INVALID_CERTIFICATE if rule.startswith("PKI") else Reason.INVALID_INPUT
    with pytest.raises(EnvelopeError) as info:
        parse_envelope(frame)
    assert (info.value.reason, info.value.rule) == (reason, rule), text
    verdict = _station().receive(frame, T0)
    assert (verdict.outcome, verdict.reason, verdict.rule) == (Outcome.REJECT, reason, rule)
    v = _store().verify_frame(frame)
    assert (v.ok, v.reason, v.rule) == (False, reason, rule)


@pytest.mark.rule("SEC-001", "PKI-004")
def test_the_canonical_twins_of_the_forms_are_accepted():
    """The control: the same beacon, canonically encoded, digest- and
    certificate-signed, is ACCEPT; so each form's only fault is its encoding."""
    station = _station()
    for seq, signer in enumerate(("certificate", "digest"), 1):
        t = T0 + seq * 100 * MS
        assert station.receive(env().beacon(OPERATOR, t, seq, signer=signer), t).outcome is Outcome.ACCEPT


@pytest.mark.rule("SEC-001", "PKI-004")
def test_asn1tools_decodes_the_forms_that_strictness_rejects():
    """The flaw this guards against: asn1tools' OER decoder tolerates these
    encodings (so it cannot judge canonical form); its re-encoding differs."""
    tolerated = 0
    # the canonical encodings of values outside the profile (neither data nor
    # extDataHash, both, a header extension, an rSig point) are not
    # re-encoding questions: the profile forbids the value
    values_outside = {"SEC-001-f", "SEC-002-f", "SEC-006-a", "SEC-012-a", "SEC-012-b", "PKI-004-b", "PKI-005-a"}
    for cid, _, _, frame in forms(env()):
        if cid in values_outside:
            assert security().encode("Ieee1609Dot2Data", security().spec.decode("Ieee1609Dot2Data", frame)) == frame
            continue
        try:
            value = security().spec.decode("Ieee1609Dot2Data", frame)
        except Exception:
            continue
        tolerated += 1
        assert security().encode("Ieee1609Dot2Data", value) != frame, cid
    assert tolerated >= 10


# -- the reader accepts exactly what the canonical encoder produces ----------------------

_octets = st.binary(min_size=0, max_size=12)
_psid = st.integers(0, 2**32 - 1)
_ssp = st.one_of(st.none(), st.tuples(st.just("opaque"), _octets), st.tuples(st.just("bitmapSsp"), st.binary(max_size=31)))
_range = st.one_of(
    st.none(),
    st.just(("all", None)),
    st.tuples(st.just("opaque"), st.lists(_octets, max_size=2)),
    st.tuples(st.just("bitmapSspRange"), st.fixed_dictionaries({"sspValue": st.binary(min_size=1, max_size=4), "sspBitmask": st.binary(min_size=1, max_size=4)})),
)


def _opt(d, key, value):
    if value is not None:
        d[key] = value
    return d


@st.composite
def _group(draw):
    subject = draw(st.one_of(st.just(("all", None)), st.tuples(st.just("explicit"), st.lists(st.builds(lambda p, r: _opt({"psid": p}, "sspRange", r), _psid, _range), max_size=3))))
    g = {"subjectPermissions": subject}
    mcl = draw(st.integers(-(2**31), 2**31 - 1))
    clr = draw(st.integers(-(2**31), 2**31 - 1))
    ee = draw(st.sampled_from([b"\x80", b"\x00", b"\x40", b"\xc0"]))
    if mcl != 1:  # canonical: a DEFAULT value is absent
        g["minChainLength"] = mcl
    if clr != 0:
        g["chainLengthRange"] = clr
    if ee != b"\x80":
        g["eeType"] = (ee, 8)
    return g


_point = st.tuples(st.sampled_from(["compressed-y-0", "compressed-y-1"]), st.binary(min_size=32, max_size=32))


@st.composite
def certificate_values(draw):
    tbs = {
        "id": draw(
            st.one_of(
                st.tuples(st.just("binaryId"), st.binary(min_size=4, max_size=4)),
                st.tuples(st.just("name"), st.text(max_size=20)),
                st.just(("none", None)),
                st.tuples(st.just("linkageData"), st.builds(lambda i, lv, g: _opt({"iCert": i, "linkage-value": lv}, "group-linkage-value", g), st.integers(0, 65535), st.binary(min_size=9, max_size=9), st.one_of(st.none(), st.fixed_dictionaries({"jValue": st.binary(min_size=4, max_size=4), "value": st.binary(min_size=9, max_size=9)})))),
            )
        ),
        "cracaId": draw(st.binary(min_size=3, max_size=3)),
        "crlSeries": draw(st.integers(0, 65535)),
        "validityPeriod": {"start": draw(st.integers(0, 2**32 - 1)), "duration": (draw(st.sampled_from(["microseconds", "milliseconds", "seconds", "minutes", "hours", "sixtyHours", "years"])), draw(st.integers(0, 65535)))},
        "verifyKeyIndicator": ("verificationKey", ("ecdsaNistP256", draw(_point))),
    }
    if draw(st.booleans()):
        tbs["assuranceLevel"] = draw(st.binary(min_size=1, max_size=1))
    app = draw(st.lists(st.builds(lambda p, s: _opt({"psid": p}, "ssp", s), _psid, _ssp), max_size=4, unique_by=lambda e: e["psid"]))
    issue = draw(st.lists(_group(), max_size=2))
    if not issue or draw(st.booleans()):
        tbs["appPermissions"] = app
    if issue:
        tbs["certIssuePermissions"] = issue
    if draw(st.booleans()):
        tbs["certRequestPermissions"] = draw(st.lists(_group(), max_size=1))
    if draw(st.booleans()):
        tbs["canRequestRollover"] = None
    if draw(st.booleans()):
        tbs["encryptionKey"] = {"supportedSymmAlg": "aes128Ccm", "publicKey": (draw(st.sampled_from(["eciesNistP256", "eciesBrainpoolP256r1"])), draw(_point))}
    issuer = draw(st.one_of(st.just(("self", "sha256")), st.tuples(st.just("sha256AndDigest"), st.binary(min_size=8, max_size=8))))
    sig = ("ecdsaNistP256Signature", {"rSig": ("x-only", draw(st.binary(min_size=32, max_size=32))), "sSig": draw(st.binary(min_size=32, max_size=32))})
    return {"version": 3, "type": "explicit", "issuer": issuer, "toBeSigned": tbs, "signature": sig}


def _elements(value) -> int:
    tbs = value["toBeSigned"]
    n = len(tbs.get("appPermissions", ()))
    for key in ("certIssuePermissions", "certRequestPermissions"):
        for g in tbs.get(key, ()):
            n += 1
            if g["subjectPermissions"][0] == "explicit":
                for r in g["subjectPermissions"][1]:
                    n += 1 + (len(r["sspRange"][1]) if r.get("sspRange", ("", None))[0] == "opaque" else 0)
    return n


@pytest.mark.rule("PKI-004", "PKI-001")
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(certificate_values())
def test_reader_accepts_every_canonical_certificate_and_reads_asn1tools_value(value):
    coer = security().spec.encode("Certificate", value)  # asn1tools' OER over asn1/
    assert security().encode("Certificate", value) == coer or "eeType" not in str(value)
    coer = security().encode("Certificate", value)
    cert = Certificate.from_bytes(coer)
    assert cert.value == security().spec.decode("Certificate", coer)
    assert cert.coer == coer and cert.hashed_id8 == hashed_id8(coer)
    assert coer.endswith(cert.tbs_octets + b"\x80\x80" + cert.signature[0] + cert.signature[1])
    assert _elements(value) <= 32


@st.composite
def frame_values(draw):
    header = {"psid": draw(_psid)}
    for key in ("generationTime", "expiryTime"):
        if draw(st.booleans()):
            header[key] = draw(st.integers(0, 2**64 - 1))
    if draw(st.booleans()):
        header["generationLocation"] = {"latitude": draw(st.integers(-900000000, 900000001)), "longitude": draw(st.integers(-1799999999, 1800000001)), "elevation": draw(st.integers(0, 65535))}
    if draw(st.booleans()):
        header["p2pcdLearningRequest"] = draw(st.binary(min_size=3, max_size=3))
    if draw(st.booleans()):
        header["missingCrlIdentifier"] = {"cracaId": draw(st.binary(min_size=3, max_size=3)), "crlSeries": draw(st.integers(0, 65535))}
    if draw(st.booleans()):
        header["encryptionKey"] = draw(st.one_of(st.tuples(st.just("symmetric"), st.tuples(st.just("aes128Ccm"), st.binary(min_size=16, max_size=16))), st.tuples(st.just("public"), st.fixed_dictionaries({"supportedSymmAlg": st.just("aes128Ccm"), "publicKey": st.tuples(st.just("eciesNistP256"), _point)}))))
    payload = draw(st.binary(max_size=300))
    signer = draw(st.one_of(st.tuples(st.just("digest"), st.binary(min_size=8, max_size=8)), st.just(("self", None)), st.tuples(st.just("certificate"), st.lists(certificate_values(), min_size=1, max_size=2))))
    sig = ("ecdsaNistP256Signature", {"rSig": ("x-only", draw(st.binary(min_size=32, max_size=32))), "sSig": draw(st.binary(min_size=32, max_size=32))})
    tbs = {"payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", payload)}}, "headerInfo": header}
    return {"protocolVersion": 3, "content": ("signedData", {"hashId": "sha256", "tbsData": tbs, "signer": signer, "signature": sig})}


@pytest.mark.rule("SEC-001", "SEC-002", "SEC-006")
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frame_values())
def test_reader_accepts_every_canonical_frame_of_the_profile(value):
    frame = security().encode("Ieee1609Dot2Data", value)
    sd = value["content"][1]
    if sd["signer"][0] == "certificate" and sum(_elements(c) for c in sd["signer"][1]) > 16:
        with pytest.raises(EnvelopeError) as info:  # over the frame's element budget [PKI-005]
            parse_envelope(frame)
        assert info.value.rule == "PKI-005"
        return
    sf = parse_envelope(frame)
    header = sd["tbsData"]["headerInfo"]
    assert sf.psid == header["psid"] and sf.generation_time == header.get("generationTime")
    assert sf.payload == sd["tbsData"]["payload"]["data"]["content"][1]
    assert sf.tbs_octets == security().encode("ToBeSignedData", sd["tbsData"])
    assert sf.signer_kind == sd["signer"][0]
    if sf.signer_kind == "certificate":
        assert [c.value for c in sf.certificates] == [security().spec.decode("Certificate", c.coer) for c in sf.certificates]
        assert sf.signer_digest == hashed_id8(sf.certificates[0].coer)


def _is_canonical(type_name: str, data: bytes) -> bool:
    """asn1tools' judgement: the octets decode whole and re-encode to themselves."""
    try:
        value, used = security().decode_prefix(type_name, data)
        return used == len(data) and security().encode(type_name, value) == data
    except Exception:
        return False


@st.composite
def _mutated(draw, octets: bytes):
    b = bytearray(octets)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["set", "xor-bit", "insert", "delete"]))
        i = draw(st.integers(0, len(b) - 1))
        if op == "set":
            b[i] = draw(st.integers(0, 255))
        elif op == "xor-bit":
            b[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "insert":
            b.insert(i, draw(st.sampled_from([0x00, 0x01, 0x80, 0x81, 0xFF])))
        elif len(b) > 1:
            del b[i]
    return bytes(b)


@cache
def _rich_frame() -> bytes:
    """A frame touching most of the grammar: a certificate signer carrying a
    ticket and a CA certificate with every DEFAULT-able component, a header
    with the tolerated root components."""
    e = env()
    ca = e.main.aa.certificate.value
    tbs = {
        "payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", b"\x01\x02\x03")}},
        "headerInfo": {"psid": 0x4040, "generationTime": 5, "expiryTime": 9, "generationLocation": {"latitude": 1, "longitude": -2, "elevation": 3}, "p2pcdLearningRequest": b"abc"},
    }
    ca2 = copy.deepcopy(ca)
    ca2["toBeSigned"]["certIssuePermissions"].append({"subjectPermissions": ("explicit", [{"psid": 300, "sspRange": ("opaque", [b"", b"xy"])}, {"psid": 7}]), "minChainLength": 2, "chainLengthRange": -1, "eeType": (b"\xc0", 8)})
    certs = [e.credentials[OPERATOR].certificate.value, ca2]
    value = {"protocolVersion": 3, "content": ("signedData", {"hashId": "sha256", "tbsData": tbs, "signer": ("certificate", certs), "signature": ("ecdsaNistP256Signature", {"rSig": ("x-only", b"\x01" * 32), "sSig": b"\x02" * 32})})}
    return security().encode("Ieee1609Dot2Data", value)


@pytest.mark.rule("SEC-001", "PKI-004")
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_any_mutation_the_reader_accepts_is_canonical(data):
    """Whatever a mutation makes of a rich frame, the strict reader accepts it
    only if it is the canonical encoding of its value (asn1tools decodes it
    and re-encodes the same octets): every non-canonical mutation is rejected."""
    frame = data.draw(_mutated(_rich_frame()))
    try:
        sf = parse_envelope(frame)
    except EnvelopeError:
        return
    assert _is_canonical("Ieee1609Dot2Data", frame), frame.hex()
    for cert in sf.certificates:
        assert _is_canonical("Certificate", cert.coer)


@pytest.mark.rule("PKI-004")
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_any_certificate_mutation_the_reader_accepts_is_canonical(data):
    e = env()
    octets = data.draw(st.sampled_from([e.main.aa.certificate.coer, e.credentials[OPERATOR].certificate.coer, e.main.root.certificate.coer]))
    mutated = data.draw(_mutated(octets))
    try:
        Certificate.from_bytes(mutated)
    except CertificateError as exc:
        assert exc.reason is Reason.INVALID_CERTIFICATE and exc.rule in ("PKI-001", "PKI-003", "PKI-004", "PKI-005")
        return
    assert _is_canonical("Certificate", mutated), mutated.hex()


@pytest.mark.rule("PKI-005")
def test_a_certificate_over_the_element_budget_is_refused_at_its_count():
    ca = copy.deepcopy(env().main.aa.certificate.value)
    group = ca["toBeSigned"]["certIssuePermissions"][0]
    ca["toBeSigned"]["certIssuePermissions"] = [group] * 16  # 16 groups + 16 ranges = 32
    Certificate.from_bytes(security().encode("Certificate", ca))
    ca["toBeSigned"]["certIssuePermissions"] = [group] * 17
    with pytest.raises(CertificateError) as info:
        Certificate.from_bytes(security().encode("Certificate", ca))
    assert info.value.rule == "PKI-005"


# -- the opaque SSP [PKI-010] ---------------------------------------------------------------


def _ticket_with_ssp(pki, sid: int, ssp: tuple[str, bytes]) -> Credential:
    """A ticket of ``pki``'s CA whose SSP for our PSID is ``ssp`` (kind, octets)."""
    key = private_key_from_seed("opaque-ssp", f"aircraft-{sid}")
    template = pki.aircraft[next(iter(pki.aircraft))].certificate.value["toBeSigned"]
    tbs = copy.deepcopy(template)
    tbs["id"] = ("binaryId", sid.to_bytes(4, "big"))
    tbs["appPermissions"] = [{"psid": pki.psid, "ssp": ssp}]
    from v2vproto.security.crypto import compress_point

    tbs["verifyKeyIndicator"] = ("verificationKey", ("ecdsaNistP256", compress_point(key.public_key())))
    tbs_octets = security().encode("ToBeSignedCertificate", tbs)
    r, s = sign_1609(pki.aa.private_key, tbs_octets, pki.aa.certificate.coer)
    value = {"version": 3, "type": "explicit", "issuer": ("sha256AndDigest", pki.aa.hashed_id8), "toBeSigned": tbs, "signature": ("ecdsaNistP256Signature", {"rSig": ("x-only", r), "sSig": s})}
    return Credential(Certificate.from_bytes(security().encode("Certificate", value)), key)


@pytest.mark.rule("PKI-010", "TRU-007")
def test_an_opaque_ssp_grants_nothing_even_from_a_ca_that_allows_any_ssp():
    start = T0 // 1_000_000
    pki = build_pki(n_aircraft=1, start=start - 86_400, aa_psids={0x4040: None})  # a sloppy CA: any SSP
    opaque = _ticket_with_ssp(pki, 77, ("opaque", b"\x01\xff"))
    bitmap = _ticket_with_ssp(pki, 78, ("bitmapSsp", b"\x01\xff"))
    ssp = opaque.certificate.psid_ssps[pki.psid]
    assert isinstance(ssp, OpaqueSsp) and ssp_functions(ssp) == frozenset() and not ssp_permits(ssp, "priority")
    assert ssp_functions(bitmap.certificate.psid_ssps[pki.psid]) == ssp_functions(make_ssp(["priority", "yieldPass", "admission", "sequencing", "rejoin", "release", "contingency", "hazardClear"]))
    verdicts = {}
    for cred in (opaque, bitmap):
        store = TrustStore()
        store.add_anchor(pki.root.certificate)
        store.add_certificate(pki.aa.certificate)
        station = ReferenceStation(StationConfig(psid=pki.psid), store, pki.aircraft[next(iter(pki.aircraft))])
        sid = cred.station_id
        kind, body = messages.example_coordination("propose", "priority", generationTime=T0 // MS)
        body.update(sender=sid, initiator=sid, participants=[sid, station.station_id], sequenceNumber=1, validity={"notBefore": T0 // MS, "notAfter": T0 // MS + 5000})
        frame = sign_data(encode_pdu((kind, body)), credential=cred, generation_time=T0, signer="certificate")
        verdicts[sid] = station.receive(frame, T0)
    assert verdicts[77].outcome is Outcome.REJECT and verdicts[77].reason is Reason.FUNCTION_NOT_PERMITTED_BY_SSP
    assert verdicts[78].reason is not Reason.FUNCTION_NOT_PERMITTED_BY_SSP  # the control: a bitmap grants it


@pytest.mark.rule("PKI-010", "PKI-022")
def test_an_opaque_ssp_is_not_within_a_bitmap_range():
    from v2vproto.security.certificates import IssuePermission

    grant = IssuePermission(psids={0x4040: ("bitmap", b"\x01\x00", b"\xff\x00")})
    assert grant.permits_ssp(0x4040, b"\x01\xf9")
    assert not grant.permits_ssp(0x4040, OpaqueSsp(b"\x01\xf9"))
    opaque_range = IssuePermission(psids={0x4040: ("opaque", (b"\x01\xf9",))})
    assert opaque_range.permits_ssp(0x4040, OpaqueSsp(b"\x01\xf9")) and not opaque_range.permits_ssp(0x4040, b"\x01\xf9")


@pytest.mark.rule("SEC-001", "PKI-004", "SEC-030")
def test_v2v_verify_gives_the_same_verdicts_and_rules(tmp_path, capsys):
    """Through the command: a ``v2v pki init`` directory, frames signed with its
    ticket, then re-encoded non-canonically and re-signed over what is sent."""
    from conformance.cases.canonical import _frame
    from v2vproto.cli import main
    from v2vproto.security import load_credential

    d = tmp_path / "pki"
    assert main(["pki", "init", str(d), "--aircraft", "1", "--start", "2026-01-01T00:00:00Z"]) == 0
    cred = load_credential(d, 1001)
    gen = T0 + 86_400_000_000
    kind, body = messages.example_beacon(generationTime=gen // 1000)  # its other times follow
    body["stationId"] = 1001
    pdu = encode_pdu((kind, body))
    good = sign_data(pdu, credential=cred, generation_time=gen, signer="certificate")
    sf = parse_envelope(good)
    tbs, cert = sf.tbs_octets, cred.certificate.coer
    padded = bytes([cert[0] | 0x01]) + cert[1:]
    h = 3 + (1 if len(pdu) < 128 else 2) + len(pdu)
    frames = {
        "canonical": (good, "ACCEPT", None),
        "count 02 00 01": (_frame(cred, tbs, signer=b"\x81\x02\x00\x01" + cert), "REJECT", "SEC-001"),
        "header padding": (_frame(cred, tbs[:h] + bytes([tbs[h] | 0x01]) + tbs[h + 1 :]), "REJECT", "SEC-001"),
        "certificate padding": (_frame(cred, tbs, signer=b"\x81\x01\x01" + padded, signer_input=padded), "REJECT", "PKI-004"),
    }
    assert tbs[h] == 0x40  # 40 03 80 <length> <V2vPdu> | headerInfo's preamble
    path = tmp_path / "frames.hex"
    path.write_text("".join(f.hex() + "\n" for f, _, _ in frames.values()))
    capsys.readouterr()
    assert main(["verify", str(path), "--pki", str(d), "--json"]) == 1
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    for (name, (_, verdict, rule)), record in zip(frames.items(), records):
        assert record["verdict"] == verdict, (name, record)
        assert rule is None or record["rule"] == rule, (name, record)
