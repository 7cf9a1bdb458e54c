"""The calibrated link profile and tools/calibrate_link.py (spec/link-model.md):
the profile's own draws land in the paper's envelope, the script's surrogate
measures what the link model draws, and the profile is what the script writes."""

from __future__ import annotations

import importlib.util
import math
import random
import statistics
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from v2vproto.campaign.calibration import CALIBRATED, link_model
from v2vproto.traces import IMPAIRMENT_CLASSES, LinkModel

TOOL = Path(__file__).resolve().parent.parent / "tools" / "calibrate_link.py"


def _draws(model: LinkModel, density: float, n: int, seed: int = 1) -> list[float]:
    rng = random.Random(seed)
    return [model.sample_latency_ms(rng, density) for _ in range(n)]


# -- the calibrated profile ------------------------------------------------------


@pytest.mark.rule("TRC-022", "TRC-024")
def test_calibrated_profile_lands_in_the_papers_latency_envelope() -> None:
    """The calibrated profile's own draws (no replay) give the envelope's
    latency figures within a few ms / a few points: the N3 deadline misses
    the original structure could not reach, and none for N0..N2."""
    model = link_model("calibrated")
    assert model.jitter_reading == CALIBRATED["jitter_reading"] == "half-width"

    def figures(name: str, density: float) -> tuple[float, float]:
        lat = sorted(_draws(replace(model, impairment=IMPAIRMENT_CLASSES[name]), density, 20_000, seed=11))
        return lat[int(0.95 * len(lat))], sum(v > 250.0 for v in lat) / len(lat)

    p95, miss = figures("N3", 50)
    assert abs(p95 - 333) <= 12 and abs(miss - 0.76) <= 0.04
    p95, miss = figures("N3", 250)
    assert abs(p95 - 390) <= 12 and abs(miss - 0.91) <= 0.04
    p95, _ = figures("N1", 50)
    assert abs(p95 - 88) <= 8
    p95, _ = figures("N1", 250)
    assert abs(p95 - 130) <= 10
    for name in ("N0", "N1", "N2"):
        assert figures(name, 250)[1] <= 0.03


@pytest.mark.rule("TRC-020", "TRC-024")
def test_calibrated_profile_has_loss_at_low_density_without_shrinking_the_range() -> None:
    model = link_model("calibrated")
    assert model.range_m == LinkModel().range_m
    pooled = statistics.fmean(
        replace(model, impairment=imp).reception_probability(300.0, 50) for imp in IMPAIRMENT_CLASSES.values()
    )
    assert 0.82 <= pooled <= 0.85


# -- the script ------------------------------------------------------------------


@pytest.fixture(scope="module")
def tool():
    pytest.importorskip("scipy")  # the script's search and surrogate need it
    spec = importlib.util.spec_from_file_location("calibrate_link", TOOL)
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def surrogate(tool):
    return tool.Surrogate(seeds=1, aircraft=12, duration=3.0, latency_draws=20_000)


@pytest.mark.rule("TRC-022", "TRC-024")
@pytest.mark.parametrize("reading", ["sd", "half-width"])
def test_surrogate_latency_figures_match_the_models_own_draws(tool, surrogate, reading: str) -> None:
    model = replace(link_model("calibrated"), jitter_reading=reading)
    fast = surrogate.measure_latency(model)
    n = 20_000
    for c, d in tool.LATENCY_CELLS:
        m = replace(model, impairment=IMPAIRMENT_CLASSES[c])
        rng = random.Random(3)
        lat = np.asarray([m.sample_latency_ms(rng, d) for _ in range(n)])
        miss = float(np.mean(lat > tool.DEADLINE_MS))
        se = math.sqrt(max(miss * (1 - miss), 1e-4) / n)
        assert abs(fast[("deadline_miss_rate", c, d)] - miss) <= 6 * se, (c, d)
        # p95 of two samples of 20 000: a few ms apart at most for these spreads
        assert abs(fast[("latency_p95_ms", c, d)] - (np.quantile(lat, 0.95) + 0.5)) <= 0.05 * m.latency_sd_ms(d) + 2, (c, d)


@pytest.mark.rule("TRC-020", "TRC-024")
def test_surrogate_prr_is_the_expected_reception_over_the_generators_geometry(tool, surrogate) -> None:
    model = link_model("calibrated")
    fast = surrogate.measure_prr(model)
    for d in tool.DENSITIES:
        (dist,) = surrogate.dist[d]
        inr = dist[dist <= model.range_m]
        expected = np.mean([
            replace(model, impairment=imp).reception_probability(float(x), d)
            for imp in IMPAIRMENT_CLASSES.values() for x in inr
        ])  # fmt: skip
        assert fast[("prr", None, d)] == pytest.approx(expected, rel=1e-9)


def test_calibrated_profile_is_the_scripts_output_format(tool) -> None:
    assert set(CALIBRATED) == set(tool.STRUCTURE) | set(tool.PARAMS)
    for name, (lo, hi) in tool.PARAMS.items():
        assert lo <= CALIBRATED[name] <= hi, name
    model = LinkModel(**CALIBRATED)
    assert tool.rounded(model) == CALIBRATED  # already rounded: the script's --write is idempotent
    assert link_model("calibrated") == model


def test_fix_holds_a_parameter_out_of_the_search(tool) -> None:
    assert tool.parse_fixed(["queue_shape=1", "floor_loss=0.05"]) == {"queue_shape": 1.0, "floor_loss": 0.05}
    for bad in (["range_m=900"], ["queue_shape"], ["queue_shape=x"]):
        with pytest.raises(SystemExit):
            tool.parse_fixed(bad)
