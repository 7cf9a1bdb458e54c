"""The link model's structure parameters (spec/traces.md TRC-020, TRC-022..TRC-024;
spec/link-model.md): how the class jitter is read, the queueing term's shape
and class dependence, the density-independent loss floor, their defaults
(the original model, drawn number for number) and how traces record them.
The calibrated profile's figures are tested in test_link_calibration_tool.py."""

from __future__ import annotations

import math
import random
import statistics
from dataclasses import replace

import pytest

from v2vproto.traces import IMPAIRMENT_CLASSES, ImpairmentClass, LinkModel, ScenarioConfig, TraceConfig, iter_received
from v2vproto.traces.link import JITTER_READINGS, QUEUE_REFERENCE_LATENCY_MS, STRUCTURE_DEFAULTS

#: the link metadata keys a default model has always written
ORIGINAL_KEYS = {
    "impairment", "range_m", "edge_width_m", "max_range_factor", "congestion_half_density",
    "congestion_exponent", "queue_max_ms", "queue_scale_density", "min_latency_ms",
}  # fmt: skip


def _draws(model: LinkModel, density: float, n: int, seed: int = 1) -> list[float]:
    rng = random.Random(seed)
    return [model.sample_latency_ms(rng, density) for _ in range(n)]


def _within_mean(values: list[float], mean: float, sd: float) -> None:
    """The sample mean is within 5 standard errors of ``mean``."""
    assert abs(statistics.fmean(values) - mean) <= 5 * sd / math.sqrt(len(values))


def _fraction_at_most(values: list[float], x: float) -> float:
    return sum(v <= x for v in values) / len(values)


def _erlang_cdf(x: float, k: int, mean: float) -> float:
    """P(X <= x) for X ~ Gamma(integer shape k, mean)."""
    rate = k / mean
    return 1.0 - math.exp(-rate * x) * sum((rate * x) ** i / math.factorial(i) for i in range(k))


def _bisect(f, lo: float, hi: float) -> float:
    for _ in range(100):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return (lo + hi) / 2


# -- defaults: the original model ------------------------------------------------


@pytest.mark.rule("TRC-024", "TRC-022")
@pytest.mark.parametrize("name", list(IMPAIRMENT_CLASSES))
def test_default_structure_draws_the_original_numbers(name: str) -> None:
    imp = IMPAIRMENT_CLASSES[name]
    model = LinkModel(impairment=imp)
    assert (model.jitter_reading, model.queue_shape, model.queue_class_exponent, model.floor_loss) == ("sd", 1.0, 0.0, 0.0)
    for density in (0.0, 50.0, 150.0, 250.0):
        ours, theirs = random.Random(7), random.Random(7)
        shape = (imp.mean_latency_ms / imp.jitter_ms) ** 2
        q = 30.0 * (1.0 - math.exp(-density / 100.0))
        for _ in range(500):
            expected = theirs.gammavariate(shape, imp.mean_latency_ms / shape)
            if q > 0:
                expected += theirs.expovariate(1.0 / q)
            assert model.sample_latency_ms(ours, density) == max(expected, 0.5)
        for d in (10.0, 900.0, 1100.0):
            p = (1.0 - imp.loss) * (1.0 / (1.0 + math.exp((d - 1000.0) / 80.0))) * (1.0 / (1.0 + (density / 230.0) ** 2.5))
            assert model.reception_probability(d, density) == p


@pytest.mark.rule("TRC-024", "TRC-023")
def test_default_model_metadata_is_unchanged_and_structure_is_recorded_when_set() -> None:
    assert set(LinkModel().to_dict()) == ORIGINAL_KEYS
    assert set(STRUCTURE_DEFAULTS) == {"jitter_reading", "queue_shape", "queue_class_exponent", "floor_loss"}
    scn = ScenarioConfig(n_aircraft=6, density=50, duration_s=1, seed=3, episodes=())
    meta: dict = {}
    for _ in iter_received(TraceConfig(scenario=scn), on_start=meta.update):
        pass
    assert set(meta["link"]) == ORIGINAL_KEYS
    # a structure parameter away from its default is recorded, and reads back
    model = LinkModel(jitter_reading="half-width", queue_shape=3.0, queue_class_exponent=0.5, floor_loss=0.1)
    meta = {}
    for _ in iter_received(TraceConfig(scenario=scn, link=model), on_start=meta.update):
        pass
    assert meta["link"]["jitter_reading"] == "half-width" and meta["link"]["floor_loss"] == 0.1
    assert LinkModel.from_dict(meta["link"]) == model
    # only the ones that differ; an absent one reads as its default
    partial = LinkModel(queue_shape=2.0).to_dict()
    assert set(partial) == ORIGINAL_KEYS | {"queue_shape"}
    assert LinkModel.from_dict(LinkModel().to_dict()) == LinkModel()


@pytest.mark.rule("TRC-024")
def test_structure_parameters_are_validated() -> None:
    assert JITTER_READINGS == ("sd", "half-width")
    for bad in ({"jitter_reading": "range"}, {"queue_shape": 0.0}, {"queue_class_exponent": 5.0}, {"floor_loss": 1.0}, {"floor_loss": -0.1}):
        with pytest.raises(ValueError):
            LinkModel(**bad)


# -- the new structure, through the public interface -----------------------------


@pytest.mark.rule("TRC-022", "TRC-024")
@pytest.mark.parametrize("name", list(IMPAIRMENT_CLASSES))
def test_half_width_reading_is_uniform_on_mean_plus_minus_jitter(name: str) -> None:
    imp = IMPAIRMENT_CLASSES[name]
    model = LinkModel(impairment=imp, jitter_reading="half-width", queue_max_ms=0.0)
    lat = _draws(model, 150, 20_000)
    lo, hi = imp.mean_latency_ms - imp.jitter_ms, imp.mean_latency_ms + imp.jitter_ms
    assert lo <= min(lat) and max(lat) <= hi
    sd = imp.jitter_ms / math.sqrt(3)
    assert model.latency_sd_ms(150) == pytest.approx(sd)
    _within_mean(lat, imp.mean_latency_ms, sd)
    assert statistics.pstdev(lat) == pytest.approx(sd, rel=0.03)
    # flat: each quarter of the interval holds a quarter of the draws
    n = len(lat)
    for i in range(4):
        a, b = lo + i * (hi - lo) / 4, lo + (i + 1) * (hi - lo) / 4
        share = sum(a <= v < b for v in lat) / n
        assert abs(share - 0.25) <= 5 * math.sqrt(0.25 * 0.75 / n)


@pytest.mark.rule("TRC-022", "TRC-024")
@pytest.mark.parametrize("shape", [1, 3, 8])
def test_queue_shape_sets_the_spread_of_the_queueing_delay(shape: int) -> None:
    fixed = ImpairmentClass("fixed", 50.0, 0.0, 0.0)  # no jitter: the latency is 50 ms + the queue
    model = LinkModel(impairment=fixed, queue_max_ms=40.0, queue_scale_density=100.0, queue_shape=float(shape))
    density = 150.0
    q = 40.0 * (1.0 - math.exp(-1.5))
    assert model.queue_ms(density) == pytest.approx(q)
    assert model.mean_latency_ms(density) == pytest.approx(50.0 + q)
    assert model.latency_sd_ms(density) == pytest.approx(q / math.sqrt(shape))
    lat = _draws(model, density, 20_000)
    assert min(lat) >= 50.0
    _within_mean(lat, 50.0 + q, q / math.sqrt(shape))
    assert statistics.pstdev(lat) == pytest.approx(q / math.sqrt(shape), rel=0.05)
    # the 95th percentile of Gamma(shape, mean q), offset by 50 ms
    p95 = 50.0 + _bisect(lambda x: _erlang_cdf(x, shape, q) - 0.95, 0.0, 20 * q)
    n = len(lat)
    assert abs(_fraction_at_most(lat, p95) - 0.95) <= 5 * math.sqrt(0.95 * 0.05 / n)


@pytest.mark.rule("TRC-022", "TRC-024")
@pytest.mark.parametrize("alpha", [0.0, 0.3, 1.0])
def test_queue_class_exponent_scales_the_queue_with_the_class_mean(alpha: float) -> None:
    base = LinkModel(queue_max_ms=30.0, queue_scale_density=100.0, queue_class_exponent=alpha, queue_shape=4.0)
    unscaled = 30.0 * (1.0 - math.exp(-2.5))
    for name, imp in IMPAIRMENT_CLASSES.items():
        model = replace(base, impairment=imp)
        factor = (imp.mean_latency_ms / QUEUE_REFERENCE_LATENCY_MS) ** alpha
        assert model.class_queue_factor == pytest.approx(factor)
        assert model.queue_ms(250) == pytest.approx(unscaled * factor)
        lat = _draws(model, 250, 10_000)
        _within_mean(lat, imp.mean_latency_ms + unscaled * factor, model.latency_sd_ms(250))
    # the nominal class N1 is the reference: its queue never scales
    assert replace(base, impairment=IMPAIRMENT_CLASSES["N1"]).queue_ms(250) == pytest.approx(unscaled)


@pytest.mark.rule("TRC-020", "TRC-024")
def test_floor_loss_is_density_independent_loss_on_top_of_the_class_loss() -> None:
    imp = IMPAIRMENT_CLASSES["N1"]
    model = LinkModel(impairment=imp, floor_loss=0.2)
    plain = LinkModel(impairment=imp)
    for density in (0.0, 50.0, 250.0):
        for d in (10.0, 700.0, 1000.0):
            assert model.reception_probability(d, density) == pytest.approx(0.8 * plain.reception_probability(d, density))
    # in a generated trace: close range, no congestion
    link = LinkModel(impairment=imp, range_m=5000, congestion_half_density=1e9, floor_loss=0.2)
    scn = ScenarioConfig(n_aircraft=20, density=50, duration_s=10, seed=4, episodes=())
    stats: dict = {}
    for _ in iter_received(TraceConfig(scenario=scn, link=link), stats=stats):
        pass
    (rid,) = stats["inRange"]
    n = stats["inRange"][rid]
    p = (1 - imp.loss) * 0.8
    assert abs(stats["deliveredInRange"][rid] / n - p) <= 5 * math.sqrt(p * (1 - p) / n)
