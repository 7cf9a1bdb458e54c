"""Decisions the spec had left open, through the public interfaces:

- CNG-020's beacon floor is the station's configured TX-001 interval, and
  that interval is bounded to 1..100 ms (spec/congestion.md, spec/station.md);
- a PSID listed twice in a certificate's appPermissions is INVALID_CERTIFICATE
  (PKI-006) wherever the certificate comes from, and the toolkit's issuing
  never returns one.

The conformance side of both is the spec-gaps family
(conformance/cases/spec_gaps.py)."""

from __future__ import annotations

import copy
import json
from collections.abc import Iterator, Mapping
from pathlib import Path

import pytest

from conformance.cases.mut_security import reissue, signed
from conformance.iut import ReferenceIut, config_parameters
from v2vproto.reasons import Reason
from v2vproto.security import Certificate, _oer, issue_certificate, parse_envelope
from v2vproto.security.errors import CertificateError
from v2vproto.security.pki import load_ca_credential, load_credential
from v2vproto.station import LocalProtocolError, SendScheduler, StationConfig
from v2vproto.station.scheduler import CongestionConfig, congestion_config_for

from .conformance_helpers import v2v

MS = 1000
T0 = 700_000_000_000_000


# -- CNG-020 / TX-001 ------------------------------------------------------------------


@pytest.mark.rule("TX-001")
@pytest.mark.parametrize("interval", [0, 101, 1000])
def test_a_tx001_interval_outside_1_to_100_ms_is_refused(interval: int) -> None:
    with pytest.raises(ValueError, match=r"beacon_min_interval_ms must be within 1\.\.100 \[TX-001\]"):
        StationConfig(beacon_min_interval_ms=interval)
    with pytest.raises(ValueError, match=r"beacon_floor_ms must be"):
        CongestionConfig(beacon_floor_ms=interval)


@pytest.mark.rule("TX-001")
def test_the_adapter_refuses_such_a_configuration_naming_the_field() -> None:
    from conformance.cases import configure_for
    from conformance.model import Case

    iut = ReferenceIut()
    for interval, ok in ((1, True), (100, True), (101, False), (0, False)):
        req = {"id": 1, "op": "configure", **configure_for(Case("X-1", "x", (), "", ()))}
        req["parameters"] = {**config_parameters(), "beacon_min_interval_ms": interval}
        answer = iut.handle(req)
        assert answer["ok"] is ok, (interval, answer)
        if not ok:
            assert answer["error"]["code"] == "BAD_REQUEST" and "beacon_min_interval_ms" in answer["error"]["message"]


def _refusal(s: SendScheduler, now: int) -> str | None:
    try:
        s.admit_beacon(now)
    except LocalProtocolError as exc:
        assert exc.reason is Reason.BEACON_RATE_EXCEEDED
        return exc.rule
    return None


@pytest.mark.rule("CNG-020", "TX-001")
@pytest.mark.parametrize("interval", [1, 20, 50, 80, 100])
def test_the_beacon_floor_follows_the_configured_tx001_interval(interval: int) -> None:
    """The scheduler refuses what the load holds back (CNG-020); sooner than the
    floor is the station's TX-001 refusal, each refusal one check and one rule."""
    cfg = congestion_config_for(StationConfig(beacon_min_interval_ms=interval))
    assert cfg.beacon_floor_ms == interval
    s = SendScheduler(cfg)
    s.observe_load(0.29, T0)  # below 0.30: the interval is the floor, nothing for the load to refuse
    s.beacon_sent(T0)
    assert s.next_beacon(T0) == T0 + interval * MS
    for dt in (0, interval * MS - 1, interval * MS):
        assert _refusal(s, T0 + dt) is None
    s.observe_load(0.30, T0)  # from 0.30: the load's 100 ms, whatever the floor
    assert s.next_beacon(T0) == T0 + 100 * MS
    assert _refusal(s, T0 + interval * MS - 1) is None  # TX-001's, not the scheduler's
    assert _refusal(s, T0 + 100 * MS - 1) == (None if interval == 100 else "CNG-020")
    if interval < 100:
        assert _refusal(s, T0 + interval * MS) == "CNG-020"
    assert _refusal(s, T0 + 100 * MS) is None


@pytest.mark.rule("CNG-020", "TX-001")
def test_each_refusal_names_the_check_that_made_it() -> None:
    """Through the adapter: sooner than the station's 20 ms is TX-001 at any
    load; at CBR 0.30, 20..99.999 ms is CNG-020."""
    from conformance.cases import configure_for
    from conformance.cases.families import _own_state
    from conformance.cases.env import environment
    from conformance.model import Case

    env = environment()
    iut = ReferenceIut()
    assert iut.handle({"id": 1, "op": "configure", **configure_for(Case("X-1", "x", (), "", (), parameters={"beacon_min_interval_ms": 20}))})["ok"]

    def beacon(dt_ms: float, cbr: float) -> dict:
        now = T0 + round(dt_ms * MS)
        return iut.handle({"id": 2, "op": "trigger", "action": "beacon", "time": now, "cbr": cbr, "state": _own_state(env, now)})

    assert beacon(0, 0.30)["ok"]
    for dt, rule in ((10, "TX-001"), (19.999, "TX-001"), (20, "CNG-020"), (99.999, "CNG-020")):
        answer = beacon(dt, 0.30)
        assert not answer["ok"] and answer["error"]["code"] == "BAD_REQUEST", answer
        assert "BEACON_RATE_EXCEEDED" in answer["error"]["message"] and answer["error"]["message"].endswith(f"[{rule}]"), (dt, answer)
    assert beacon(100, 0.30)["ok"]


@pytest.mark.rule("CNG-020")
def test_the_adapter_scheduler_takes_the_station_interval() -> None:
    from conformance.cases import configure_for
    from conformance.model import Case

    iut = ReferenceIut()
    req = {"id": 1, "op": "configure", **configure_for(Case("X-1", "x", (), "", (), parameters={"beacon_min_interval_ms": 20}))}
    assert iut.handle(req)["ok"]
    assert iut.scheduler.config.beacon_floor_ms == 20
    assert iut.scheduler.config == congestion_config_for(iut.station.config)


# -- PKI-006 ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("pki") / "pki"
    r = v2v("pki", "init", str(d), "--start", "2026-01-01T00:00:00Z")
    assert r.returncode == 0, r.stderr
    return d


def _with_permissions(pki: Path, perms: list[dict]) -> bytes:
    """Ticket 1001 with ``perms`` as its appPermissions, re-signed by the PKI's CA."""
    me = load_credential(pki, 1001)
    value = copy.deepcopy(me.certificate.value["toBeSigned"])
    value["appPermissions"] = perms
    return reissue(_oer.encode("ToBeSignedCertificate", value), load_ca_credential(pki, "aa"))


def _own(pki: Path) -> dict:
    return dict(load_credential(pki, 1001).certificate.value["toBeSigned"]["appPermissions"][0])


@pytest.mark.rule("PKI-006")
def test_a_certificate_listing_a_psid_twice_is_refused_when_read(pki: Path) -> None:
    own = _own(pki)
    for perms in (
        [own, dict(own)],  # the same SSP twice
        [own, {"psid": own["psid"], "ssp": ("bitmapSsp", b"\x01\xf9")}],  # two SSPs
        [own, {"psid": 0x20}, dict(own)],  # not adjacent
        [own, {"psid": 0x20}, {"psid": 0x20}],  # another application's PSID
    ):
        with pytest.raises(CertificateError) as info:
            Certificate.from_bytes(_with_permissions(pki, perms))
        assert (info.value.reason, info.value.rule) == (Reason.INVALID_CERTIFICATE, "PKI-006")
        assert "appears twice in appPermissions" in info.value.detail
    assert Certificate.from_bytes(_with_permissions(pki, [own, {"psid": own["psid"] + 1}])).psid_ssps.keys() == {own["psid"], own["psid"] + 1}


class _TwiceMapping(Mapping):
    """A hostile PSID -> SSP mapping whose items() name one PSID twice."""

    def __init__(self, psid: int, ssp: bytes) -> None:
        self.psid, self.ssp = psid, ssp

    def __getitem__(self, key: int) -> bytes:
        return self.ssp

    def __iter__(self) -> Iterator[int]:
        return iter([self.psid, self.psid])

    def __len__(self) -> int:
        return 2


@pytest.mark.rule("PKI-006")
def test_the_toolkit_never_issues_such_a_certificate(pki: Path) -> None:
    aa = load_ca_credential(pki, "aa")
    me = load_credential(pki, 1001)
    own = _own(pki)
    common = dict(subject_key=me.private_key.public_key(), issuer=aa, start=me.certificate.validity[0], duration=("years", 1), station_id=1001)
    ok = issue_certificate(app_permissions={own["psid"]: own["ssp"][1]}, **common)
    assert [e["psid"] for e in ok.value["toBeSigned"]["appPermissions"]] == [own["psid"]]
    # even handed a mapping that lists a PSID twice, issuing reads its output back and refuses it
    with pytest.raises(CertificateError) as info:
        issue_certificate(app_permissions=_TwiceMapping(own["psid"], own["ssp"][1]), **common)
    assert info.value.rule == "PKI-006"


@pytest.mark.rule("PKI-006", "RCV-020")
def test_v2v_verify_and_decode_refuse_it_with_the_rule(pki: Path, tmp_path: Path) -> None:
    r = v2v("sign", "--example", "beacon", "--pki", str(pki), "--station", "1001", "--signer", "certificate", "--generation-time", "2026-06-01T12:00:00Z")
    assert r.returncode == 0, r.stderr
    me = load_credential(pki, 1001)
    tbs = parse_envelope(bytes.fromhex(r.stdout.split()[0])).tbs_octets
    dup = _with_permissions(pki, [_own(pki), _own(pki)])
    frames = {
        "genuine": signed(me, tbs, signer=b"\x81\x01\x01" + me.certificate.coer, signer_input=me.certificate.coer),
        "twice": signed(me, tbs, signer=b"\x81\x01\x01" + dup, signer_input=dup),
    }
    for name, frame in frames.items():
        (tmp_path / f"{name}.hex").write_text(frame.hex() + "\n")
    good = v2v("verify", str(tmp_path / "genuine.hex"), "--pki", str(pki), "--json")
    assert good.returncode == 0 and json.loads(good.stdout)["verdict"] == "ACCEPT", good.stdout + good.stderr
    bad = v2v("verify", str(tmp_path / "twice.hex"), "--pki", str(pki), "--json")
    answer = json.loads(bad.stdout)
    assert bad.returncode == 1 and (answer["verdict"], answer["reason"], answer["rule"]) == ("REJECT", "INVALID_CERTIFICATE", "PKI-006")
    text = v2v("verify", str(tmp_path / "twice.hex"), "--pki", str(pki))
    assert text.returncode == 1 and "INVALID_CERTIFICATE" in text.stdout and "[PKI-006]" in text.stdout
    dec = v2v("decode", str(tmp_path / "twice.hex"), "--trust", str(pki), "--now", "2026-06-01T12:00:00Z", "--json")
    assert dec.returncode == 1 and json.loads(dec.stdout.splitlines()[0])["verdict"]["rule"] == "PKI-006", dec.stdout + dec.stderr
    # a certificate directory holding one: refused on loading, one line naming the rule, no traceback
    certs = tmp_path / "certs"
    certs.mkdir()
    (certs / "root.oer").write_bytes((pki / "root.oer").read_bytes())
    (certs / "twice.oer").write_bytes(dup)
    load = v2v("decode", str(tmp_path / "genuine.hex"), "--trust", str(certs), "--now", "2026-06-01T12:00:00Z")
    assert load.returncode != 0 and "[PKI-006]" in load.stderr and "Traceback" not in load.stderr
    assert len(load.stderr.strip().splitlines()) == 1
