"""The reference station classifies whatever arrives: one verdict, never an
exception, never a hang [RCV-002], [GEN-002].

h11's fuzz invariant, for the receive side: arbitrary bytes, mutations of
valid signed frames (bit flips, truncation, extension, length-field edits,
splices of two frames) and schema-derived payloads signed with the test PKI
all get a well-formed :class:`~v2vproto.station.Verdict`.  ``receive`` itself
catches every exception and reports it as an ``internal error`` REJECT: that
safety net must never be what answered -- it would be a bug hidden as a
verdict.

With authentication on [ABL-001], nothing that was not signed as received is
used: a mutation is accepted (or degraded) only when the signed octets and
the signer are exactly the original's [SEC-011], [TRU-005], and nothing from
a signer outside the trust store ever is [TRU-002].
"""

from __future__ import annotations

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from fuzz.profiles import fuzz_settings, hard_timeout
from fuzz.station_env import (
    SENDERS,
    T0,
    Mutant,
    factory,
    make_station,
    mutated_frames,
    schema_frames,
    signed_part,
    untrusted_frames,
    valid_frames,
)
from v2vproto.reasons import Outcome, Reason
from v2vproto.station import AUTHORITY_LEVELS, Verdict

_DEGRADE_REASONS = {r for r in Reason if 500 <= r.value < 600}


def check_verdict(v: object, *, authenticate: bool = True) -> Verdict:
    """A verdict as spec/station.md defines it; returns it."""
    assert isinstance(v, Verdict), type(v)
    assert isinstance(v.outcome, Outcome) and isinstance(v.reason, Reason)
    assert not v.detail.startswith("internal error"), f"receive's safety net answered: {v.detail} [{v.rule}]"
    assert v.rule and v.rule[:3].isalpha() and v.rule[3] == "-", v.rule
    assert v.authority in AUTHORITY_LEVELS and 0.0 <= v.authority_factor <= 1.0
    if v.outcome is Outcome.REJECT:
        assert v.reason is not Reason.OK and v.reason not in _DEGRADE_REASONS, v
        assert (v.authority, v.authority_factor) == ("none", 0.0)
    elif v.outcome is Outcome.DEGRADE:
        assert v.reason in _DEGRADE_REASONS and v.degrade_causes and v.degrade_causes[0] is v.reason, v
        assert v.authority_factor < 1.0
    else:
        assert v.reason in (Reason.OK, Reason.OUT_OF_ORDER_BEACON), v
        assert not v.degrade_causes
    if v.accepted:
        assert v.kind in ("beacon", "coordination") and v.sender is not None
        assert v.authenticated is authenticate  # ABL-001
    return v


def _receive(frame: bytes, now: int, authenticate: bool = True) -> Verdict:
    station = make_station(authenticate=authenticate)
    with hard_timeout(what="ReferenceStation.receive"):
        return check_verdict(station.receive(frame, now), authenticate=authenticate)


_NOW = st.one_of(st.integers(T0 - 10**9, T0 + 10**10), st.sampled_from([0, 1, 2**63 - 1, 2**64 - 1]))


@pytest.mark.rule("RCV-002", "GEN-002")
@fuzz_settings(60)
@given(data=st.binary(max_size=400), now=_NOW, authenticate=st.booleans())
@example(data=b"", now=T0, authenticate=True)
@example(data=b"\x03\x81\x00", now=T0, authenticate=True)
@example(data=b"\x03\x81\x00\x01\x03\x80\xff", now=T0, authenticate=False)
def test_arbitrary_bytes_get_a_verdict(data: bytes, now: int, authenticate: bool) -> None:
    v = _receive(data, now, authenticate)
    assert v.outcome is Outcome.REJECT  # random bytes are never a signed frame


@pytest.mark.rule("RCV-002", "GEN-002")
@fuzz_settings(40)
@given(valid_frames(), st.booleans())
def test_valid_frames_are_accepted(sample: tuple[bytes, int], authenticate: bool) -> None:
    frame, now = sample
    v = _receive(frame, now, authenticate)
    assert v.accepted, v  # the baseline the mutation properties build on


@pytest.mark.rule("RCV-002", "GEN-002", "SEC-011", "TRU-005")
@fuzz_settings(80)
@given(mutated_frames())
def test_mutated_frames_get_a_verdict_and_only_signed_octets_are_used(m: Mutant) -> None:
    v = _receive(m.frame, m.now, authenticate=True)
    if v.accepted:
        assert signed_part(m.frame)[:2] == signed_part(m.original)[:2], (  # type: ignore[index]
            f"{m.how} changed the signed octets or the signer and was {v.outcome.value}: {m.frame.hex()}"
        )


@pytest.mark.rule("RCV-002", "GEN-002", "ABL-001")
@fuzz_settings(40)
@given(mutated_frames())
def test_mutated_frames_without_authentication_get_a_verdict(m: Mutant) -> None:
    _receive(m.frame, m.now, authenticate=False)


@pytest.mark.rule("RCV-002", "GEN-002", "RCV-007")
@fuzz_settings(60)
@given(schema_frames(), st.booleans())
def test_schema_derived_payloads_get_a_verdict(sample: tuple[bytes, int], authenticate: bool) -> None:
    frame, now = sample
    _receive(frame, now, authenticate)


@pytest.mark.rule("RCV-002", "SEC-011", "TRU-005")
@fuzz_settings(30)
@given(schema_frames().flatmap(lambda s: mutated_frames(st.just(s))))
def test_mutated_schema_payloads_use_only_signed_octets(m: Mutant) -> None:
    v = _receive(m.frame, m.now, authenticate=True)
    if v.accepted:
        assert signed_part(m.frame)[:2] == signed_part(m.original)[:2], m.frame.hex()  # type: ignore[index]


@pytest.mark.rule("TRU-002", "TRU-001")
@fuzz_settings(30)
@given(untrusted_frames())
def test_untrusted_signers_are_never_accepted(sample: tuple[bytes, int]) -> None:
    frame, now = sample
    v = _receive(frame, now, authenticate=True)
    assert v.outcome is Outcome.REJECT, v
    assert v.reason in (Reason.CERTIFICATE_NOT_FOUND, Reason.CHAIN_ENDED_AT_UNTRUSTED_ROOT), v


@pytest.mark.rule("TRU-002", "TRU-001", "SEC-011")
@fuzz_settings(20)
@given(mutated_frames(untrusted_frames()))
def test_mutated_untrusted_frames_are_never_accepted(m: Mutant) -> None:
    v = _receive(m.frame, m.now, authenticate=True)
    assert v.outcome is Outcome.REJECT, (m.how, v)


@pytest.mark.rule("TRU-005", "SEC-011")
@fuzz_settings(30)
@given(valid_frames(), st.data())
def test_untrusted_key_over_trusted_payload_is_rejected(sample: tuple[bytes, int], data: st.DataObject) -> None:
    """The trusted frame's payload re-signed by the untrusted PKI's ticket of
    the same station (a certificate signer naming the untrusted chain), or
    the trusted frame with the untrusted signature spliced in."""
    from fuzz.station_env import UNTRUSTED
    from v2vproto.security.envelope import parse_envelope

    frame, now = sample
    sf = parse_envelope(frame)
    sender = data.draw(st.sampled_from(SENDERS))
    forged = factory(UNTRUSTED).sign(
        sf.payload, credential=UNTRUSTED.aircraft[sender], at=sf.generation_time, signer=data.draw(st.sampled_from(["digest", "certificate"]))
    )
    spliced = frame[: len(frame) - 64] + forged[-64:]  # r and s of the untrusted key
    for f in (forged, spliced):
        v = _receive(f, now, authenticate=True)
        assert v.outcome is Outcome.REJECT, v
