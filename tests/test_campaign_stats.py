"""Aggregation arithmetic [CMP-005]: Student-t intervals checked against
hand-computed values, and paired comparisons matched on seed."""

from __future__ import annotations

import math

import pytest

from v2vproto.campaign import stats

pytestmark = pytest.mark.rule("CMP-005")

#: t quantiles from a printed Student-t table (two-sided 95 %).
T975_DF2 = 4.302653
T975_DF3 = 3.182446


def row(seed, prr, *, auth=True, density=50.0, impairment="N0", status="ok", **extra):
    r = {
        "task": "replay", "scenario": "crossing", "density": density, "impairment": impairment,
        "fault": "none", "auth": auth, "duration": 5.0, "aircraft": 40, "link": "calibrated",
        "seed": seed, "status": status, "prr": prr,
    }
    r.update(extra)
    return r


def test_mean_ci_matches_a_hand_computation():
    # 1, 2, 3, 4: mean 2.5, sample sd sqrt(5/3), half-width t(.975, 3) * sd / 2
    e = stats.mean_ci([1, 2, 3, 4])
    sd = math.sqrt(5 / 3)
    half = T975_DF3 * sd / 2
    assert e.n == 4 and e.mean == pytest.approx(2.5)
    assert e.sd == pytest.approx(sd)
    assert e.ci_low == pytest.approx(2.5 - half, abs=1e-5)
    assert e.ci_high == pytest.approx(2.5 + half, abs=1e-5)
    assert e.half_width == pytest.approx(2.054260, abs=1e-5)


def test_mean_ci_skips_missing_values_and_has_no_interval_for_one_run():
    assert stats.mean_ci([None, float("nan"), 3.0]) == stats.Estimate(1, 3.0, None, None, None)
    assert stats.mean_ci([]).mean is None
    e = stats.mean_ci([5.0, 5.0, 5.0])
    assert (e.ci_low, e.ci_high) == (5.0, 5.0)


def test_other_confidence_levels_use_the_matching_quantile():
    # t(0.95, 3) = 2.353363 from the table: a 90 % interval
    e = stats.mean_ci([1, 2, 3, 4], confidence=0.90)
    assert e.half_width == pytest.approx(2.353363 * math.sqrt(5 / 3) / 2, abs=1e-5)


def test_summarize_groups_by_every_factor_but_the_seed_and_ignores_failed_runs():
    rows = [
        row(0, 0.8), row(1, 0.9), row(2, 0.7),
        row(0, 0.5, density=100.0), row(1, 0.6, density=100.0),
        row(3, 0.0, status="error"),
    ]
    cells = stats.summarize(rows, ["prr"])
    assert [(c["density"], c["runs"]) for c in cells] == [(50.0, 3), (100.0, 2)]
    e50 = cells[0]["metrics"]["prr"]
    assert e50.mean == pytest.approx(0.8)
    assert e50.half_width == pytest.approx(T975_DF2 * 0.1 / math.sqrt(3), abs=1e-5)


def test_paired_comparison_matches_on_seed_within_each_stratum():
    rows = [
        row(0, 0.90), row(1, 0.80), row(2, 0.85), row(3, 0.95),            # auth on, seed 3 unpaired
        row(0, 0.70, auth=False), row(1, 0.75, auth=False), row(2, 0.60, auth=False),
        # another stratum: same seeds, another density; must not pair with the above
        row(0, 0.40, density=100.0), row(0, 0.10, density=100.0, auth=False),
    ]
    result = stats.compare(rows, "auth", True, False, ["prr"])
    pooled, *per = result
    assert pooled.stratum is None
    # stratum d=50: diffs -0.20, -0.05, -0.25; stratum d=100: -0.30
    assert pooled.estimate.n == 4 and pooled.unmatched == 1
    assert pooled.estimate.mean == pytest.approx((-0.20 - 0.05 - 0.25 - 0.30) / 4)
    d50 = next(c for c in per if c.stratum["density"] == 50.0)
    assert d50.estimate.n == 3 and d50.unmatched == 1
    mean = (-0.20 - 0.05 - 0.25) / 3
    sd = math.sqrt(sum((d - mean) ** 2 for d in (-0.20, -0.05, -0.25)) / 2)
    assert d50.estimate.mean == pytest.approx(mean)
    assert d50.estimate.sd == pytest.approx(0.104083, abs=1e-6)
    assert d50.estimate.half_width == pytest.approx(T975_DF2 * sd / math.sqrt(3), abs=1e-5)
    d100 = next(c for c in per if c.stratum["density"] == 100.0)
    assert d100.estimate.n == 1 and d100.estimate.ci_low is None


def test_pairing_is_not_the_same_as_comparing_means():
    # Large seed-to-seed spread, a constant per-seed effect: the paired interval
    # is a point; an unpaired one would be wide.
    rows = [row(s, base, impairment="N0") for s, base in enumerate([0.2, 0.5, 0.9])]
    rows += [row(s, base - 0.1, impairment="N2") for s, base in enumerate([0.2, 0.5, 0.9])]
    (pooled, *_) = stats.compare(rows, "impairment", "N0", "N2", ["prr"])
    assert pooled.estimate.mean == pytest.approx(-0.1)
    assert pooled.estimate.half_width == pytest.approx(0.0, abs=1e-12)


def test_default_comparisons_are_auth_and_impairment_against_the_lowest_class():
    rows = [row(0, 1, auth=a, impairment=i) for a in (True, False) for i in ("N3", "N0", "N1")]
    assert stats.default_comparisons(rows) == [("auth", True, False), ("impairment", "N0", "N1"), ("impairment", "N0", "N3")]
    assert stats.default_comparisons([row(0, 1)]) == []


def test_metric_columns_are_the_numeric_non_factor_columns():
    rows = [row(0, 0.5, latency_p95_ms=None), row(1, 0.6, latency_p95_ms=80.0)]
    header = list(rows[0])
    assert stats.metric_columns(header, rows) == ["prr", "latency_p95_ms"]


def test_unknown_factor_is_refused():
    with pytest.raises(ValueError, match="unknown factor"):
        stats.compare([row(0, 1)], "colour", "a", "b", ["prr"])


# -- one statistics path for tables and plots [CMP-007] -------------------------

#: seeds 0..2, authentication on and off, one (impairment, density) point
PAIRED = [
    (0, 0.80, 0.70),
    (1, 0.60, 0.56),
    (2, 0.90, 0.84),
]


def _paired_rows():
    return [row(s, on, impairment="N1") for s, on, _ in PAIRED] + [row(s, off, impairment="N1", auth=False) for s, _, off in PAIRED]


@pytest.mark.rule("CMP-007")
def test_a_point_pooling_another_factor_pairs_the_runs_of_each_seed():
    # by hand: the seeds' blocks are (0.80 + 0.70) / 2 = 0.75, 0.58 and 0.87;
    # mean 0.733333, sample sd 0.145717, half-width t(.975, 2) * sd / sqrt(3)
    (cell,) = stats.summarize(_paired_rows(), ["prr"], by=("impairment", "density"))
    e = cell["metrics"]["prr"]
    assert cell["runs"] == 6 and e.n == 3 and cell["left_out"]["prr"] == 0
    assert e.mean == pytest.approx(0.733333, abs=1e-6)
    assert e.sd == pytest.approx(0.145717, abs=1e-6)
    assert e.half_width == pytest.approx(0.361980, abs=1e-5)
    # not the six runs as independent samples (what the plots used to do)
    wrong = stats.mean_ci([on for _, on, _ in PAIRED] + [off for _, _, off in PAIRED])
    assert wrong.n == 6 and wrong.half_width < e.half_width / 2


@pytest.mark.rule("CMP-007")
def test_the_plots_use_the_tables_path():
    from v2vproto.campaign.plots import density_series, fault_bars

    rows = _paired_rows()
    ((density, e),) = density_series(rows, "prr")["N1"]
    assert density == 50.0 and e == stats.summarize(rows, ["prr"], by=("impairment", "density"))[0]["metrics"]["prr"]
    assert e.half_width == pytest.approx(0.361980, abs=1e-5)
    # a bar per (fault, auth) pools nothing else here: exactly the table's cell
    table = {c["auth"]: c["metrics"]["prr"] for c in stats.summarize(rows, ["prr"])}
    bars = fault_bars(rows, "prr")
    assert bars[("none", True)] == table[True] and bars[("none", False)] == table[False]


@pytest.mark.rule("CMP-007")
def test_a_seed_missing_a_pooled_level_is_left_out_and_counted():
    rows = _paired_rows() + [row(3, 0.5, impairment="N1")]  # seed 3 only with auth on
    (cell,) = stats.summarize(rows, ["prr"], by=("impairment", "density"))
    assert cell["metrics"]["prr"].n == 3 and cell["left_out"]["prr"] == 1
    assert cell["metrics"]["prr"].mean == pytest.approx(0.733333, abs=1e-6)
