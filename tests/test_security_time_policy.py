"""Time base (TIM-*) and the signer inclusion policy (SEC-022)."""

from __future__ import annotations

import pytest

from v2vproto.security import SignerInclusionPolicy
from v2vproto.security import time as t


@pytest.mark.rule("TIM-001", "TIM-002")
def test_epoch_and_leap_seconds():
    assert t.unix_to_time64(t.EPOCH_UNIX) == 0
    assert t.unix_to_time32(t.EPOCH_UNIX + 10) == 10
    # the first leap second after 2004: 2005-12-31T23:59:60
    before = 1_136_073_599  # 2005-12-31T23:59:59 UTC
    assert t.unix_to_time32(before) == before - t.EPOCH_UNIX
    assert t.unix_to_time32(before + 1) == before + 1 - t.EPOCH_UNIX + 1
    # 2026-01-01: five leap seconds since 2004
    jan2026 = 1_767_225_600
    assert t.unix_to_time32(jan2026) == jan2026 - t.EPOCH_UNIX + 5
    assert len(t.LEAP_SECONDS) == 5 and t.leap_seconds_before(jan2026) == 5
    with pytest.raises(ValueError):
        t.unix_to_time64(0)


@pytest.mark.rule("TIM-002")
def test_the_wireshark_plugin_mirrors_the_leap_second_table():
    # Lua cannot read LEAP_SECONDS, so the plugin keeps a copy; it must not drift
    import re
    from pathlib import Path

    lua = (Path(__file__).resolve().parent.parent / "tools" / "wireshark" / "v2vproto.lua").read_text(encoding="utf-8")
    (table,) = re.findall(r"^local LEAPS = \{(.*)\}$", lua, flags=re.M)
    pairs = [(int(u), int(n)) for u, n in re.findall(r"\{\s*(\d+),\s*(\d+)\s*\}", table)]
    assert pairs == [(u, i + 1) for i, u in enumerate(t.LEAP_SECONDS)]


@pytest.mark.rule("TIM-001", "TIM-002")
@pytest.mark.parametrize("unix", [t.EPOCH_UNIX, 1_136_073_600, 1_230_767_999, 1_483_228_800, 1_767_225_600.25])
def test_round_trips(unix):
    assert t.time64_to_unix(t.unix_to_time64(unix)) == pytest.approx(unix)
    assert t.time32_to_unix(t.unix_to_time32(int(unix))) == int(unix)


@pytest.mark.rule("TIM-002")
def test_the_leap_second_itself_maps_onto_the_next_unix_second():
    # Time32 of 2005-12-31T23:59:60 is one more than 23:59:59 and one less than 2006-01-01
    t59 = t.unix_to_time32(1_136_073_599)
    assert t.time32_to_unix(t59 + 1) == 1_136_073_600
    assert t.time32_to_unix(t59 + 2) == 1_136_073_600


@pytest.mark.rule("TIM-003", "TIM-004")
def test_ms_and_time32_relations():
    t64 = t.unix_to_time64(1_767_225_600.123456)
    assert t.time64_to_ms(t64) == t64 // 1000
    assert t.ms_to_time64(t.time64_to_ms(t64)) == t64 - t64 % 1000
    assert t.time64_to_time32(t64) == t64 // 1_000_000 == t.unix_to_time32(1_767_225_600)
    assert t.time32_to_time64(5) == 5_000_000


@pytest.mark.rule("TIM-001")
def test_iso_conversions_and_now():
    t64 = t.iso_to_time64("2026-01-01T00:00:00.5Z")
    assert t64 == t.unix_to_time64(1_767_225_600) + 500_000
    assert t.time64_to_iso(t64) == "2026-01-01T00:00:00.500000Z"
    # the two clock reads may be seconds apart on a loaded machine; a missing
    # TAI - UTC offset (37 s) still fails
    assert abs(t.now_time64() - t.unix_to_time64(__import__("time").time())) < 20_000_000
    with pytest.raises(ValueError):
        t.iso_to_time64("yesterday")


@pytest.mark.rule("SEC-022")
def test_certificate_at_least_once_per_period_and_on_demand():
    p = SignerInclusionPolicy()
    assert p.certificate_period_ms == 1000
    kinds = [p.choose(ms) for ms in range(0, 3000, 100)]  # 10 Hz for 3 s
    assert kinds[0] == "certificate"
    assert kinds.count("certificate") == 3 and kinds.count("digest") == 27
    cert_times = [ms for ms, k in zip(range(0, 3000, 100), kinds) if k == "certificate"]
    assert all(b - a <= 1000 for a, b in zip(cert_times, cert_times[1:]))
    assert p.choose(3050) == "certificate"  # 1050 ms after the last
    assert p.choose(3100) == "digest"
    assert p.choose(3150, force=True) == "certificate"
    p.request_certificate()
    assert p.choose(3160) == "certificate"
    assert p.choose(100) == "certificate"  # clock went backwards: be safe


@pytest.mark.rule("SEC-022")
def test_policy_is_configurable():
    p = SignerInclusionPolicy(certificate_period_ms=250)
    kinds = [p.choose(ms) for ms in range(0, 1000, 50)]
    assert kinds.count("certificate") == 4
    always = SignerInclusionPolicy(certificate_period_ms=0)
    assert {always.choose(ms) for ms in range(10)} == {"certificate"}
    with pytest.raises(ValueError):
        SignerInclusionPolicy(-1)
