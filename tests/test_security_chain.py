"""Certificates, SSPs, chains and the trust store (spec/security.md PKI-*)."""

from __future__ import annotations

import copy
from functools import cache

import pytest

from v2vproto.reasons import Reason
from v2vproto.security import (
    DEFAULT_PSID,
    Certificate,
    CertificateError,
    Credential,
    SecurityError,
    TrustStore,
    group_permissions,
    issue_certificate,
    make_ssp,
    sign_data,
    ssp_functions,
    ssp_permits,
)
from v2vproto.security import _oer
from v2vproto.security.crypto import private_key_from_seed
from v2vproto.security.pki import build_pki
from v2vproto.security.ssp import BASIC_FUNCTIONS, FUNCTIONS, make_ssp_range

T0 = 700_000_000
AT = T0 + 86_400  # Time32 inside every validity period


@cache
def pki():
    return build_pki(n_aircraft=3, start=T0, operators=[1001])


def key(label: str):
    return private_key_from_seed("chain-tests", label)


def store(max_chain_length: int = 3) -> TrustStore:
    s = TrustStore(max_chain_length=max_chain_length)
    s.add_anchor(pki().root.certificate)
    s.add_certificate(pki().aa.certificate)
    return s


def ticket(issuer: Credential, *, functions=BASIC_FUNCTIONS, start=T0, duration=("years", 1), psid=DEFAULT_PSID, label="t"):
    k = key(label)
    cert = issue_certificate(
        subject_key=k.public_key(), issuer=issuer, start=start, duration=duration, station_id=42, app_permissions={psid: make_ssp(functions)}
    )
    return Credential(cert, k)


def ca(issuer: Credential, *, label="ca", start=T0, duration=("years", 3), psids=None, min_chain_length=1, chain_length_range=0):
    k = key(label)
    perms = group_permissions({DEFAULT_PSID: None} if psids is None else psids, min_chain_length=min_chain_length, chain_length_range=chain_length_range)
    cert = issue_certificate(subject_key=k.public_key(), issuer=issuer, start=start, duration=duration, name=label, cert_issue_permissions=[perms])
    return Credential(cert, k)


def check(result, reason, rule):
    assert not result.ok
    assert result.reason == reason, result
    assert result.rule == rule


# -- certificate profile --------------------------------------------------------------


@pytest.mark.rule("PKI-001", "PKI-003")
def test_ticket_profile_fields():
    c = pki().aircraft[1002].certificate
    v = c.value
    assert v["version"] == 3 and v["type"] == "explicit"
    assert v["issuer"] == ("sha256AndDigest", pki().aa.hashed_id8)
    tbs = v["toBeSigned"]
    assert tbs["id"] == ("binaryId", (1002).to_bytes(4, "big")) and c.station_id == 1002
    assert tbs["cracaId"] == b"\x00\x00\x00" and tbs["crlSeries"] == 0
    assert tbs["verifyKeyIndicator"][1][1][0] in ("compressed-y-0", "compressed-y-1")
    assert c.psid_ssps == {DEFAULT_PSID: bytes.fromhex("01f9")}
    assert c.tbs_octets.endswith(bytes((0x80, 0x80, 0x82 if tbs["verifyKeyIndicator"][1][1][0] == "compressed-y-0" else 0x83)) + tbs["verifyKeyIndicator"][1][1][1])
    assert c.coer.endswith(c.signature[0] + c.signature[1]) and c.coer[-66:-64] == b"\x80\x80"
    assert Certificate.from_bytes(c.coer).hashed_id8 == c.hashed_id8
    root = pki().root.certificate
    assert root.is_self_signed and root.value["issuer"] == ("self", "sha256") and root.name


@pytest.mark.rule("PKI-001")
def test_malformed_certificates_are_invalid_certificate():
    c = pki().aircraft[1002].certificate.coer
    for bad in (c + b"\x00", c[:-1], b"", b"\x00" * 10):
        with pytest.raises(CertificateError) as info:
            Certificate.from_bytes(bad)
        assert info.value.reason == Reason.INVALID_CERTIFICATE and info.value.rule == "PKI-001"
    implicit = bytearray(c)
    implicit[2] = 1  # type: implicit
    with pytest.raises(CertificateError):
        Certificate.from_bytes(bytes(implicit))
    # no extension component (its octets would follow the key the profile ends toBeSigned with)
    extended = copy.deepcopy(pki().aircraft[1002].certificate.value)
    extended["toBeSigned"]["flags"] = (b"\x00", 8)
    with pytest.raises(CertificateError, match="extension") as info:
        Certificate.from_bytes(_oer.encode("Certificate", extended))
    assert info.value.reason == Reason.INVALID_CERTIFICATE and info.value.rule == "PKI-001"


@pytest.mark.rule("PKI-002")
def test_certificate_signatures_use_the_issuer_certificate_as_signer_input():
    t, aa, root = pki().aircraft[1002].certificate, pki().aa.certificate, pki().root.certificate
    assert t.verify_signed_by(aa) and aa.verify_signed_by(root) and root.verify_signed_by(None)
    assert not t.verify_signed_by(root) and not aa.verify_signed_by(None)


# -- SSP ------------------------------------------------------------------------------------


@pytest.mark.rule("PKI-010", "PKI-011")
def test_ssp_bits_and_operator_functions():
    assert make_ssp(FUNCTIONS) == bytes.fromhex("01ff")
    assert make_ssp(["yieldPass"]) == bytes.fromhex("0180") and make_ssp(["hazardClear"]) == bytes.fromhex("0101")
    assert make_ssp(["priority", "contingency"]) == bytes.fromhex("0106")
    op, plain = pki().aircraft[1001].certificate, pki().aircraft[1002].certificate
    assert ssp_permits(op.psid_ssps[DEFAULT_PSID], "priority") and ssp_permits(op.psid_ssps[DEFAULT_PSID], "contingency")
    assert not ssp_permits(plain.psid_ssps[DEFAULT_PSID], "priority")
    assert not ssp_permits(plain.psid_ssps[DEFAULT_PSID], "contingency")
    assert ssp_functions(plain.psid_ssps[DEFAULT_PSID]) == BASIC_FUNCTIONS
    with pytest.raises(ValueError):
        make_ssp(["teleport"])


@pytest.mark.rule("PKI-012")
def test_unknown_ssp_version_or_length_grants_nothing():
    for ssp in (None, b"", b"\x02\xff", b"\x01", b"\x01\xff\x00"):
        assert not ssp_permits(ssp, "yieldPass")
        assert ssp_functions(ssp) == frozenset()


# -- chains ---------------------------------------------------------------------------------


@pytest.mark.rule("PKI-020", "PKI-025")
def test_valid_chain_root_aa_ticket():
    r = store().validate_chain(pki().aircraft[1001].certificate, AT)
    assert r.ok and r.reason == Reason.OK
    assert [c.hashed_id8 for c in r.chain] == [pki().aircraft[1001].hashed_id8, pki().aa.hashed_id8, pki().root.hashed_id8]


@pytest.mark.rule("PKI-020")
def test_broken_link_unknown_issuer():
    s = TrustStore()
    s.add_anchor(pki().root.certificate)  # AA not known
    check(s.validate_chain(pki().aircraft[1001].certificate, AT), Reason.CERTIFICATE_NOT_FOUND, "PKI-020")
    s.add_certificate(pki().aa.certificate)  # not a cached negative result
    assert s.validate_chain(pki().aircraft[1001].certificate, AT).ok


@pytest.mark.rule("PKI-023")
def test_broken_link_bad_signature():
    # a ticket whose issuer digest names the AA but which another key signed
    impostor = Credential(pki().aa.certificate, key("impostor"))
    t = ticket(impostor)
    check(store().validate_chain(t.certificate, AT), Reason.CRYPTO_VERIFICATION_FAILURE, "PKI-023")


@pytest.mark.rule("PKI-024", "TIM-004")
def test_expired_and_not_yet_valid():
    t = ticket(pki().aa, start=T0 + 1000, duration=("hours", 1))
    s = store()
    assert s.validate_chain(t.certificate, T0 + 1000).ok
    assert s.validate_chain(t.certificate, T0 + 1000 + 3600).ok
    check(s.validate_chain(t.certificate, T0 + 999), Reason.CERTIFICATE_NOT_YET_VALID, "PKI-024")
    check(s.validate_chain(t.certificate, T0 + 1000 + 3601), Reason.CERTIFICATE_EXPIRED, "PKI-024")
    # through a frame, whose Time64 generationTime is converted (div 1000000)
    f = sign_data(b"\x01", credential=t, generation_time=(T0 + 999) * 1_000_000, signer="certificate")
    assert s.verify_frame(f).reason == Reason.CERTIFICATE_NOT_YET_VALID
    last = sign_data(b"\x01", credential=t, generation_time=(T0 + 1000 + 3600) * 1_000_000 + 999_999, signer="certificate")
    assert s.verify_frame(last).ok  # truncated to the last valid Time32 second


@pytest.mark.rule("TIM-004")
def test_a_small_time64_is_not_mistaken_for_a_time32():
    # 3600 s after the epoch is a Time64 below 2**32: a frame's time is always a
    # Time64, whatever its magnitude (not guessed at as Time32 seconds)
    early = build_pki(n_aircraft=1, start=0)
    s = TrustStore()
    s.add_anchor(early.root.certificate)
    s.add_certificate(early.aa.certificate)
    f = sign_data(b"\x01", credential=early.aircraft[1001], generation_time=3600 * 1_000_000, signer="certificate")
    assert s.verify_frame(f).ok


@pytest.mark.rule("PKI-024")
def test_validity_must_nest_in_the_issuer():
    t = ticket(pki().aa, start=T0, duration=("years", 6))  # AA is valid 5 years
    check(store().validate_chain(t.certificate, AT), Reason.INCONSISTENT_CHAIN_VALIDITY, "PKI-024")
    early = ticket(pki().aa, start=T0 - 10, duration=("hours", 1))
    check(store().validate_chain(early.certificate, T0), Reason.INCONSISTENT_CHAIN_VALIDITY, "PKI-024")


@pytest.mark.rule("PKI-022", "PKI-011")
def test_permission_escalation_is_refused():
    # an AA that may not grant PRIORITY / CONTINGENCY
    value, mask = make_ssp_range(BASIC_FUNCTIONS)
    restricted = ca(pki().root, label="restricted", psids={DEFAULT_PSID: (value, mask)})
    s = store()
    s.add_certificate(restricted.certificate)
    assert s.validate_chain(ticket(restricted, label="ok").certificate, AT).ok
    check(s.validate_chain(ticket(restricted, functions=FUNCTIONS, label="esc").certificate, AT), Reason.INCONSISTENT_CHAIN_PERMISSIONS, "PKI-022")
    # a PSID the AA does not hold
    check(s.validate_chain(ticket(pki().aa, psid=0x4041, label="psid").certificate, AT), Reason.INCONSISTENT_CHAIN_PERMISSIONS, "PKI-022")
    # a ticket cannot issue
    t = ticket(pki().aa, label="issuer")
    s5 = store(max_chain_length=5)
    s5.add_certificate(t.certificate)
    check(s5.validate_chain(ticket(t, label="child").certificate, AT), Reason.INCONSISTENT_CHAIN_PERMISSIONS, "PKI-022")
    # a sub-CA asking for more than its issuer holds
    greedy = ca(pki().root, label="greedy", psids={DEFAULT_PSID: None, 0x4041: None})
    sub = ca(greedy, label="sub")
    s4 = store(max_chain_length=5)
    s4.add_certificate(greedy.certificate)
    s4.add_certificate(sub.certificate)
    check(s4.validate_chain(ticket(sub, label="deep").certificate, AT), Reason.INCONSISTENT_CHAIN_PERMISSIONS, "PKI-022")


@pytest.mark.rule("PKI-025", "PKI-022")
def test_chain_too_long():
    sub = ca(pki().aa, label="sub-of-aa")  # root -> AA -> sub -> ticket
    t = ticket(sub, label="deep")
    s = store()
    s.add_certificate(sub.certificate)
    check(s.validate_chain(t.certificate, AT), Reason.CHAIN_WAS_TOO_LONG, "PKI-025")
    # a longer limit lets the chain be built, and the CAs' chain lengths then refuse it
    s5 = store(max_chain_length=5)
    s5.add_certificate(sub.certificate)
    check(s5.validate_chain(t.certificate, AT), Reason.INCONSISTENT_CHAIN_PERMISSIONS, "PKI-022")


@pytest.mark.rule("PKI-021")
def test_untrusted_root_and_anchor_rules():
    other_root_key = key("other-root")
    other = issue_certificate(
        subject_key=other_root_key.public_key(), issuer=None, self_key=other_root_key, start=T0, duration=("years", 10), name="other",
        cert_issue_permissions=[group_permissions({DEFAULT_PSID: None}, min_chain_length=1)],
    )
    t = ticket(Credential(other, other_root_key), label="foreign")
    s = store()
    s.add_certificate(other)
    check(s.validate_chain(t.certificate, AT), Reason.CHAIN_ENDED_AT_UNTRUSTED_ROOT, "PKI-021")
    with pytest.raises(SecurityError) as info:
        TrustStore().add_anchor(pki().aa.certificate)
    assert info.value.rule == "PKI-021"
    s.add_anchor(other)
    assert s.validate_chain(t.certificate, AT).ok


@pytest.mark.rule("PKI-020")
def test_repeated_validation_is_served_from_the_cache():
    s = store()
    c = pki().aircraft[1002].certificate
    first = s.validate_chain(c, AT)
    assert s.validate_chain(c, AT) is first
    calls = []
    original = Certificate.verify_signed_by
    try:
        Certificate.verify_signed_by = lambda self, issuer: calls.append(1) or original(self, issuer)  # type: ignore[method-assign]
        for _ in range(100):
            assert s.validate_chain(c, AT).ok
    finally:
        Certificate.verify_signed_by = original  # type: ignore[method-assign]
    assert calls == []


@pytest.mark.rule("PKI-020")
def test_certificate_cache_is_bounded():
    s = TrustStore(cache_size=2)
    for cred in pki().aircraft.values():
        s.add_certificate(cred.certificate)
    assert len(s) == 2
    assert s.lookup(pki().aircraft[1001].hashed_id8) is None
    assert s.lookup(pki().aircraft[1003].hashed_id8) is pki().aircraft[1003].certificate


@pytest.mark.rule("PKI-020")
def test_only_validated_chains_enter_the_cache():
    s = store()
    before = len(s)
    other_root_key = key("junk-root")
    junk_root = issue_certificate(
        subject_key=other_root_key.public_key(), issuer=None, self_key=other_root_key, start=T0, duration=("years", 10), name="junk",
        cert_issue_permissions=[group_permissions({DEFAULT_PSID: None}, min_chain_length=1)],
    )
    junk = ticket(Credential(junk_root, other_root_key), label="junk-ticket").certificate
    # A certificate carried by a frame is decoded but not cached ...
    decoded = s.certificate_from_bytes(junk.coer)
    assert decoded.hashed_id8 == junk.hashed_id8 and s.lookup(junk.hashed_id8) is None
    # ... and a chain that fails, even with its root offered alongside, leaves no trace.
    check(s.validate_chain(decoded, AT, (junk_root,)), Reason.CHAIN_ENDED_AT_UNTRUSTED_ROOT, "PKI-021")
    assert len(s) == before and s.lookup(junk.hashed_id8) is None
    # A real ticket whose chain validates is remembered for digest-signed frames.
    real = s.certificate_from_bytes(pki().aircraft[1002].certificate.coer)
    assert s.validate_chain(real, AT).ok
    assert s.lookup(real.hashed_id8) is not None and len(s) == before + 1


# -- a broader authorization CA (aa_psids) ---------------------------------------------------

OTHER_PSID = 0x20


@cache
def wide_pki():
    return build_pki(n_aircraft=1, start=T0, aa_psids={DEFAULT_PSID: None, OTHER_PSID: None})


def wide_store() -> TrustStore:
    s = TrustStore()
    s.add_anchor(wide_pki().root.certificate)
    s.add_certificate(wide_pki().aa.certificate)
    return s


@pytest.mark.rule("PKI-030")
def test_aa_psids_absent_or_empty_leaves_the_pki_byte_identical():
    for other in (build_pki(n_aircraft=3, start=T0, operators=[1001], aa_psids=None), build_pki(n_aircraft=3, start=T0, operators=[1001], aa_psids={})):
        assert other.root.certificate.coer == pki().root.certificate.coer
        assert other.aa.certificate.coer == pki().aa.certificate.coer
        assert [c.certificate.coer for c in other.aircraft.values()] == [c.certificate.coer for c in pki().aircraft.values()]
        assert other.aa_psids == {}
    # issue_ticket with the default permissions is the PKI's own ticket
    from v2vproto.security.pki import issue_ticket

    assert issue_ticket(pki(), 1002).certificate.coer == pki().aircraft[1002].certificate.coer
    wide = wide_pki()
    assert wide.root.certificate.coer != pki().root.certificate.coer
    (aa_grant,) = wide.aa.certificate.issue_permissions
    assert aa_grant.psids == {DEFAULT_PSID: None, OTHER_PSID: None}
    (root_grant,) = wide.root.certificate.issue_permissions
    assert root_grant.psids == {DEFAULT_PSID: None, OTHER_PSID: None} and root_grant.min_chain_length == 2
    (default_grant,) = pki().aa.certificate.issue_permissions
    assert default_grant.psids == {DEFAULT_PSID: ("bitmap", b"\x01\x00", b"\xff\x00")}
    # the PKI's own tickets are as usual, and validate under the wide CA
    assert wide.aircraft[1001].certificate.psid_ssps == {DEFAULT_PSID: make_ssp(FUNCTIONS)}
    assert wide_store().validate_chain(wide.aircraft[1001].certificate, AT).ok


@pytest.mark.rule("SEC-032", "PKI-022")
def test_a_ticket_without_the_psid_passes_the_chain_of_a_wide_ca_and_fails_sec_032():
    from v2vproto.security.pki import issue_ticket

    no_psid = issue_ticket(wide_pki(), 1009, {OTHER_PSID: None})
    s = wide_store()
    assert s.validate_chain(no_psid.certificate, AT).ok
    frame = sign_data(b"\x00\x01", credential=no_psid, generation_time=AT * 1_000_000, signer="certificate")
    v = s.verify_frame(frame, require_psid=DEFAULT_PSID)
    assert (v.ok, v.reason, v.rule) == (False, Reason.UNAUTHORIZED_PSID, "TRU-004")  # the station's rule [SEC-030]
    # the same permissions from the default CA: refused earlier, by the chain
    narrow = issue_ticket(pki(), 1009, {OTHER_PSID: None})
    check(store().validate_chain(narrow.certificate, AT), Reason.INCONSISTENT_CHAIN_PERMISSIONS, "PKI-022")
    # and a ticket granting ours among others verifies
    multi = issue_ticket(wide_pki(), 1011, {DEFAULT_PSID: make_ssp(BASIC_FUNCTIONS), OTHER_PSID: None})
    frame = sign_data(b"\x00\x01", credential=multi, generation_time=AT * 1_000_000, signer="certificate")
    assert s.verify_frame(frame, require_psid=DEFAULT_PSID).ok
    with pytest.raises(SecurityError):
        issue_ticket(wide_pki(), 1012, {})


@pytest.mark.rule("PKI-012", "PKI-022")
def test_an_ssp_of_another_version_or_length_chains_under_a_wide_ca_and_grants_nothing():
    from v2vproto.security.pki import issue_ticket

    s = wide_store()
    for sid, ssp in ((1012, b"\x02\xff"), (1013, b"\x01\xf9\x00")):
        cert = issue_ticket(wide_pki(), sid, {DEFAULT_PSID: ssp}).certificate
        assert s.validate_chain(cert, AT).ok
        assert ssp_functions(cert.psid_ssps[DEFAULT_PSID]) == frozenset()
        check(store().validate_chain(issue_ticket(pki(), sid, {DEFAULT_PSID: ssp}).certificate, AT), Reason.INCONSISTENT_CHAIN_PERMISSIONS, "PKI-022")


@pytest.mark.rule("PKI-031")
def test_init_pki_records_a_wide_ca_in_the_manifest(tmp_path):
    import json

    from v2vproto.security import init_pki

    default = init_pki(tmp_path / "a", n_aircraft=1, start=T0)
    assert "psids" not in default.manifest["cas"][0]
    wide = init_pki(tmp_path / "b", n_aircraft=1, start=T0, aa_psids={OTHER_PSID: (b"\x01\x00", b"\xff\x00")})
    m = json.loads((tmp_path / "b" / "pki.json").read_text())
    assert m["cas"][0]["psids"] == {str(OTHER_PSID): {"sspValue": "0100", "sspBitmask": "ff00"}, str(DEFAULT_PSID): {"sspValue": "0100", "sspBitmask": "ff00"}}
    assert wide.aa.certificate.coer == (tmp_path / "b" / "aa.oer").read_bytes()
    with pytest.raises(SecurityError):
        build_pki(n_aircraft=1, start=T0, aa_psids={OTHER_PSID: (b"\x01", b"\xff\x00")})
