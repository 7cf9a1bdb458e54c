"""Trust rules [TRU-001]..[TRU-007], [MSG-011] and the authentication-disabled
baseline [ABL-001], [ABL-002]."""

from __future__ import annotations

import pytest

from v2vproto.reasons import Outcome, Reason
from v2vproto.station import ReferenceStation, StationConfig
from tests.conftest import T0, tamper_signature


@pytest.mark.rule("TRU-001")
def test_an_unknown_digest_signer_is_rejected_and_a_certificate_signer_is_resolved(station, frames, special_credentials):
    cred = special_credentials["untrusted"]
    v = station.receive(frames.beacon(1001, credential=cred), T0)
    assert (v.reason, v.rule) == (Reason.CERTIFICATE_NOT_FOUND, "TRU-001")
    assert station.receive(frames.beacon(1002, signer="certificate"), T0).outcome is Outcome.ACCEPT


@pytest.mark.rule("TRU-001")
def test_a_self_signed_frame_is_rejected(station, frames):
    v = station.receive(frames.beacon(signer="self"), T0)
    assert (v.reason, v.rule) == (Reason.CERTIFICATE_NOT_FOUND, "TRU-001")


@pytest.mark.rule("TRU-002")
def test_a_certificate_that_does_not_chain_to_an_anchor_is_rejected(station, frames, special_credentials):
    v = station.receive(frames.beacon(1001, credential=special_credentials["untrusted"], signer="certificate"), T0)
    assert v.outcome is Outcome.REJECT and v.rule == "TRU-002"
    assert v.reason in (Reason.CERTIFICATE_NOT_FOUND, Reason.CHAIN_ENDED_AT_UNTRUSTED_ROOT)


@pytest.mark.rule("TRU-003")
@pytest.mark.parametrize("which,reason", [("expired", Reason.CERTIFICATE_EXPIRED), ("not_yet_valid", Reason.CERTIFICATE_NOT_YET_VALID)])
def test_the_certificate_must_be_valid_at_generation_time(station, frames, special_credentials, which, reason):
    cred = special_credentials[which]
    v = station.receive(frames.beacon(cred.station_id, credential=cred), T0)
    assert (v.reason, v.rule) == (reason, "TRU-003")


@pytest.mark.rule("TRU-004")
def test_the_certificate_must_grant_the_psid(trust_store, frames):
    station = ReferenceStation(StationConfig(psid=0x4041), trust_store)
    v = station.receive(frames.beacon(psid=0x4041), T0)
    assert (v.reason, v.rule) == (Reason.UNAUTHORIZED_PSID, "TRU-004")


@pytest.mark.rule("TRU-005")
def test_a_signature_that_does_not_verify_is_rejected(station, frames):
    v = station.receive(tamper_signature(frames.beacon()), T0)
    assert (v.outcome, v.reason, v.rule) == (Outcome.REJECT, Reason.CRYPTO_VERIFICATION_FAILURE, "TRU-005")
    assert station.neighbors() == {}


@pytest.mark.rule("TRU-006", "MSG-011")
def test_the_station_id_must_be_bound_to_the_signing_certificate(station, frames, special_credentials):
    v = station.receive(frames.beacon(1002, credential=frames.credential(1001)), T0)
    assert (v.reason, v.rule) == (Reason.STATION_CERTIFICATE_MISMATCH, "TRU-006")
    v = station.receive(frames.coordination("propose", sender=1003, participants=(1003, 1002), credential=frames.credential(1001)), T0)
    assert (v.reason, v.rule) == (Reason.STATION_CERTIFICATE_MISMATCH, "TRU-006")
    named = special_credentials["no_station"]
    v = station.receive(frames.beacon(1005, credential=named), T0)
    assert v.reason is Reason.STATION_CERTIFICATE_MISMATCH


@pytest.mark.rule("TRU-007")
def test_the_ssp_must_permit_the_coordination_function(station, frames, special_credentials):
    # 1002 holds the basic functions: no PRIORITY
    v = station.receive(frames.coordination("propose", sender=1002, participants=(1002, 1001), function="priority"), T0)
    assert (v.reason, v.rule) == (Reason.FUNCTION_NOT_PERMITTED_BY_SSP, "TRU-007")
    ok = station.receive(frames.coordination("propose", sender=1001, function="priority"), T0)
    assert ok.outcome is Outcome.ACCEPT
    cred = special_credentials["yield_only"]
    assert station.receive(frames.beacon(1009, credential=cred), T0).accepted  # beacons need no SSP bit
    v = station.receive(frames.coordination("propose", sender=1009, participants=(1009, 1001), function="admission", credential=cred), T0)
    assert v.reason is Reason.FUNCTION_NOT_PERMITTED_BY_SSP


@pytest.mark.rule("ABL-001")
def test_authentication_disabled_skips_trust_but_runs_everything_else(frames, special_credentials):
    station = ReferenceStation(StationConfig(authenticate=False))
    v = station.receive(frames.beacon(1002, credential=special_credentials["untrusted"]), T0)
    assert v.outcome is Outcome.ACCEPT and not v.authenticated
    assert station.neighbor(1002).authenticated is False
    assert station.verify_count == 0
    # replay, relevance and semantics still run
    frame = frames.beacon(1003)
    assert station.receive(frame, T0).accepted
    assert station.receive(frame, T0).reason is Reason.REPLAYED_SPDU
    assert station.receive(frames.beacon(1004, at=T0 + 10**6), T0).reason is Reason.GENERATION_TIME_TOO_FAR_IN_FUTURE
    with pytest.raises(ValueError):
        ReferenceStation(StationConfig())  # authenticating needs a trust store


@pytest.mark.rule("ABL-002")
def test_authentication_disabled_accepts_a_forgery_as_genuine(station, frames):
    forged = tamper_signature(frames.beacon(1002))
    baseline = ReferenceStation(StationConfig(authenticate=False))
    assert baseline.receive(forged, T0).outcome is Outcome.ACCEPT
    assert station.receive(forged, T0).reason is Reason.CRYPTO_VERIFICATION_FAILURE
