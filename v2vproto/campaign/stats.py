"""Aggregation of a results table: per-cell means with Student-t confidence
intervals and seed-matched paired comparisons [CMP-005].

- A *cell* of the report is one point of the grid without its seed; its runs
  (one per seed) are the replicates.  For each metric the report gives the
  number of runs with a value, the mean, the sample standard deviation and
  the two-sided confidence interval ``mean +- t(1 - alpha/2, n - 1) * sd / sqrt(n)``
  (``scipy.stats.t``; no interval for fewer than two runs).
- A *paired comparison* of two levels A and B of one factor (authentication
  on versus off, impairment class N0 versus N2, ...) matches each run at A
  with the run at B that has the same seed and the same value of every
  other factor, and takes the differences ``B - A``; the report gives their
  mean and its t interval, per stratum (the other factors fixed) and pooled
  over all strata.  Runs without a partner are left out and counted.

Missing values (an empty CSV cell, NaN) are skipped metric by metric.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

__all__ = [
    "FACTORS",
    "Comparison",
    "Estimate",
    "compare",
    "default_comparisons",
    "mean_ci",
    "metric_columns",
    "seed_values",
    "summarize",
]

#: The grid coordinates that define a report cell (the seed is the replicate).
FACTORS = ("task", "scenario", "density", "impairment", "fault", "auth", "duration", "aircraft", "link")
#: Columns that are neither factors nor metrics.
_NOT_METRICS = {"cell", "spec", "status", "seed", "error", "elapsed_s", *FACTORS}


@dataclass(frozen=True)
class Estimate:
    """The mean of ``n`` values and its confidence interval."""

    n: int
    mean: float | None
    sd: float | None
    ci_low: float | None
    ci_high: float | None

    @property
    def half_width(self) -> float | None:
        if self.ci_low is None or self.ci_high is None:
            return None
        return (self.ci_high - self.ci_low) / 2

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _clean(values: Iterable[Any]) -> list[float]:
    out = []
    for v in values:
        if v is None or isinstance(v, bool):
            continue
        f = float(v)
        if not math.isnan(f):
            out.append(f)
    return out


def mean_ci(values: Iterable[Any], confidence: float = 0.95) -> Estimate:
    """Mean and two-sided Student-t confidence interval of ``values``."""
    from scipy.stats import t

    xs = _clean(values)
    n = len(xs)
    if n == 0:
        return Estimate(0, None, None, None, None)
    mean = math.fsum(xs) / n
    if n == 1:
        return Estimate(1, mean, None, None, None)
    sd = math.sqrt(math.fsum((x - mean) ** 2 for x in xs) / (n - 1))
    half = float(t.ppf(0.5 + confidence / 2, n - 1)) * sd / math.sqrt(n)
    return Estimate(n, mean, sd, mean - half, mean + half)


def metric_columns(header: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The numeric metric columns of a table, in header order."""
    metrics = []
    for c in header:
        if c in _NOT_METRICS:
            continue
        if any(isinstance(r.get(c), (int, float)) and not isinstance(r.get(c), bool) for r in rows):
            metrics.append(c)
    return metrics


def _factor_order(value: Any) -> tuple[int, Any]:
    # Sort numbers numerically, everything else as text, True before False
    # ("auth on" first).
    if isinstance(value, bool):
        return (0, not value)
    if isinstance(value, (int, float)):
        return (1, value)
    return (2, str(value))


def summarize(
    rows: Sequence[Mapping[str, Any]],
    metrics: Sequence[str],
    *,
    by: Sequence[str] = FACTORS,
    confidence: float = 0.95,
) -> list[dict[str, Any]]:
    """Per-cell estimates: one entry per distinct ``by`` tuple, in grid order.

    Each entry is ``{factor: value, ..., "runs": n, "metrics": {m: Estimate},
    "left_out": {m: seeds}}``.  Only rows with status ``ok`` count.  The
    replicates are the seeds (:func:`seed_values`): when ``by`` leaves
    factors out, the runs of one seed across them are averaged into one
    value, never counted as independent samples [CMP-007]; this one path
    serves the report's tables and its plots.
    """
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        if r.get("status", "ok") != "ok":
            continue
        groups[tuple(r.get(f) for f in by)].append(r)
    pooled = [f for f in FACTORS if f not in by]
    out = []
    for key in sorted(groups, key=lambda k: tuple(_factor_order(v) for v in k)):
        members = groups[key]
        entry: dict[str, Any] = dict(zip(by, key))
        entry["runs"] = len(members)
        entry["metrics"] = {}
        entry["left_out"] = {}
        for m in metrics:
            values, left_out = seed_values(members, m, pooled)
            entry["metrics"][m] = mean_ci(values, confidence)
            entry["left_out"][m] = left_out
        out.append(entry)
    return out


def seed_values(rows: Sequence[Mapping[str, Any]], metric: str, pooled: Sequence[str]) -> tuple[list[float], int]:
    """The replicates of one report cell: one value per seed [CMP-007].

    Runs of one seed that differ only in the ``pooled`` factors (a plot's
    point pools authentication on and off, say) are not independent samples:
    they share the seed's scenario and draws.  They form one block, and the
    block's value is the mean of its runs; the interval is then over seeds,
    the paired (randomised-block) treatment.  A block is used only when it
    has a value at every combination of the pooled factors present among
    ``rows``; the others are left out and counted (their seeds' runs).
    Without pooled factors every seed has one run and this is the runs'
    values themselves.
    """
    blocks: dict[Any, dict[tuple[Any, ...], float]] = defaultdict(dict)
    combos: set[tuple[Any, ...]] = set()
    for r in rows:
        combo = tuple(r.get(f) for f in pooled)
        combos.add(combo)
        v = _clean([r.get(metric)])
        if v:
            # several rows of one run (should not happen after dedupe): last one
            blocks[r.get("seed")][combo] = v[0]
    values, left_out = [], 0
    for seed in sorted(blocks, key=_factor_order):
        block = blocks[seed]
        if len(block) == len(combos):
            values.append(math.fsum(block.values()) / len(block))
        else:
            left_out += 1
    seeds_without_value = {r.get("seed") for r in rows} - set(blocks)
    return values, left_out + len(seeds_without_value)


@dataclass(frozen=True)
class Comparison:
    """Seed-matched differences ``B - A`` of one metric between two levels of a factor."""

    factor: str
    a: Any
    b: Any
    metric: str
    #: the other factors' values, or None for the comparison pooled over strata
    stratum: dict[str, Any] | None
    estimate: Estimate
    #: runs at A or B with no partner (or no value of the metric)
    unmatched: int

    def as_dict(self) -> dict[str, Any]:
        d = {"factor": self.factor, "a": self.a, "b": self.b, "metric": self.metric, "stratum": self.stratum}
        d["n"] = self.estimate.n
        d["mean_diff"] = self.estimate.mean
        d["sd_diff"] = self.estimate.sd
        d["ci_low"] = self.estimate.ci_low
        d["ci_high"] = self.estimate.ci_high
        d["unmatched"] = self.unmatched
        return d


def compare(
    rows: Sequence[Mapping[str, Any]],
    factor: str,
    a: Any,
    b: Any,
    metrics: Sequence[str],
    *,
    factors: Sequence[str] = FACTORS,
    confidence: float = 0.95,
    per_stratum: bool = True,
) -> list[Comparison]:
    """Paired comparisons of level ``b`` against level ``a`` of ``factor``.

    Runs are matched on the seed and every other factor.  The first
    comparison of each metric is pooled over strata (``stratum`` None),
    followed by one per stratum when ``per_stratum``.
    """
    if factor not in factors:
        raise ValueError(f"unknown factor {factor!r} (factors: {', '.join(factors)})")
    others = [f for f in factors if f != factor]
    side: dict[Any, dict[tuple[Any, ...], Mapping[str, Any]]] = {a: {}, b: {}}
    for r in rows:
        if r.get("status", "ok") != "ok":
            continue
        level = r.get(factor)
        if level in side and not (isinstance(level, bool) != isinstance(a, bool)):
            side[level][(*(r.get(f) for f in others), r.get("seed"))] = r
    out: list[Comparison] = []
    for m in metrics:
        diffs: dict[tuple[Any, ...], list[float]] = defaultdict(list)
        unmatched: dict[tuple[Any, ...], int] = defaultdict(int)
        for key in set(side[a]) | set(side[b]):
            stratum = key[:-1]
            ra, rb = side[a].get(key), side[b].get(key)
            va = _clean([ra.get(m)]) if ra is not None else []
            vb = _clean([rb.get(m)]) if rb is not None else []
            if va and vb:
                diffs[stratum].append(vb[0] - va[0])
            else:
                unmatched[stratum] += 1
        pooled = [d for ds in diffs.values() for d in ds]
        out.append(Comparison(factor, a, b, m, None, mean_ci(pooled, confidence), sum(unmatched.values())))
        if per_stratum:
            for stratum in sorted(set(diffs) | set(unmatched), key=lambda k: tuple(_factor_order(v) for v in k)):
                out.append(
                    Comparison(
                        factor, a, b, m, dict(zip(others, stratum)),
                        mean_ci(diffs.get(stratum, []), confidence), unmatched.get(stratum, 0),
                    )
                )
    return out


def levels(rows: Sequence[Mapping[str, Any]], factor: str) -> list[Any]:
    """The distinct values of ``factor`` among ok rows, in grid order."""
    seen = {r.get(factor) for r in rows if r.get("status", "ok") == "ok"}
    return sorted(seen, key=_factor_order)


def default_comparisons(rows: Sequence[Mapping[str, Any]]) -> list[tuple[str, Any, Any]]:
    """The comparisons a report makes unasked: authentication on versus off,
    and the lowest impairment class present versus each other one."""
    out: list[tuple[str, Any, Any]] = []
    auth = levels(rows, "auth")
    if True in auth and False in auth:
        out.append(("auth", True, False))
    imp = levels(rows, "impairment")
    for other in imp[1:]:
        out.append(("impairment", imp[0], other))
    return out
