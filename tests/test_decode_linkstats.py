"""The shared link-figure accumulator (v2vproto.linkstats): sequence gaps with
wrap and reorder, the information-age integral, latency bins and deadline."""

from __future__ import annotations

import pytest

from v2vproto.linkstats import LinkStats

MS = 1000  # Time64 µs


@pytest.mark.rule("DEC-022")
def test_prr_from_sequence_gaps_unwraps_and_ignores_reorders():
    s = LinkStats()
    for seq in (65534, 65535, 1, 0, 2):  # wrap, one reorder (0 after 1)
        s.beacon_sequence(("rx", 7), seq)
    t = s.totals()
    assert (t.seq_received, t.seq_expected) == (5, 5)
    s2 = LinkStats()
    for seq in (10, 11, 15):
        s2.beacon_sequence(("rx", 8), seq)
    assert s2.totals().prr_sequence == pytest.approx(3 / 6)


@pytest.mark.rule("DEC-022")
def test_information_age_is_the_exact_time_average():
    s = LinkStats()
    # beacons generated at 0, 100, 300 ms, each received 10 ms later
    for gen in (0, 100, 300):
        s.beacon("k", gen // 100, gen * MS, (gen + 10) * MS)
    # age rises from 10 to 110 ms over [10, 110], then from 10 to 210 over [110, 310]
    expected = ((10 + 110) / 2 * 100 + (10 + 210) / 2 * 200) / 300
    assert s.totals().information_age_ms == pytest.approx(expected)


@pytest.mark.rule("DEC-021")
def test_latency_bins_quantiles_and_deadline():
    s = LinkStats(deadline_ms=250)
    for ms in [10] * 90 + [100] * 9 + [300]:
        s.latency(ms * 1_000_000, 0)
    t = s.totals()
    assert t.latency_count == 100 and t.deadline_misses == 1 and t.deadline_miss_rate == 0.01
    assert t.latency_quantile_ms(0.5) == 11.0 and t.latency_quantile_ms(0.95) == 101.0
    assert t.figures()["latencyP99Ms"] == 101.0
    merged = s.totals().merge(t)
    assert merged.latency_count == 200 and merged.deadline_misses == 2
