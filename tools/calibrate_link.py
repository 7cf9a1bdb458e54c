#!/usr/bin/env python3
"""Calibrate the link model to the communication envelope the paper reports.

    python tools/calibrate_link.py                 search, then verify with real campaign runs
    python tools/calibrate_link.py --write         ... and write the result into
                                                   v2vproto/campaign/calibration.py (CALIBRATED)
    python tools/calibrate_link.py --verify-only   only the verification of the current profile
    python tools/calibrate_link.py --jitter-reading sd --fix queue_shape=1 --verify-seeds 0
                                                   what another structure reaches (spec/link-model.md's table)

The search tunes the parameters of ``v2vproto.traces.LinkModel`` that the
envelope constrains (see PRR_PARAMS and LATENCY_PARAMS; the range is left
alone, see there); the impairment classes N0..N3 (mean latency, jitter,
loss) are fixed by the paper and left alone.  The structure is fixed by
STRUCTURE (``--jitter-reading`` overrides how the class jitter is read, to
compare): spec/link-model.md says why.

It runs on a fast surrogate of the generator.  Reception and latency are
independent draws in the model, so the objective separates: the PRR terms
depend only on the reception parameters (congestion half-density and
exponent, loss floor) and are computed as the expected PRR over the
generator's own scenarios (``Scenario``: the same aircraft, phases and
positions, the same ego receiver, every in-range transmission); the
latency terms depend only on the queueing parameters and are computed from
fixed draws of each class's latency (common random numbers: uniforms mapped
through the inverse CDFs, so the objective is a smooth deterministic
function of the parameters).  Each part is minimised by Nelder-Mead (scipy)
from several starting points, and the sum is the loss reported; it
converges to the same point on every machine.

The verification then runs the real thing: a campaign of replay cells (trace
generation through the reference station) with the profile found, and
prints the measured envelope against the paper's, as in the README.

Targets (the paper's envelope; "nominal" impairment is N1 and "severe" N3,
the classes whose base latencies match the reported figures):

- PRR (over N0..N3): 0.82-0.85 at 50, 0.71-0.75 at 100, 0.55-0.60 at 150,
  0.31 at 250 vehicles/km^2 (the centres are the targets);
- latency p95, N1: about 88 ms at 50, about 130 ms at 150 and 250;
- latency p95, N3: about 333 ms at 50, about 390 ms at 250;
- deadline-miss rate (250 ms): about 0 for N0..N2; 0.76 at 50 rising to 0.91
  at 250 under N3.

The surrogate's p95 is the continuous quantile + 0.5 ms (the replay reports
the upper edge of the quantile's 1 ms bin, floor(q) + 1, whose expectation
that is).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from v2vproto.traces import IMPAIRMENT_CLASSES, LinkModel, Scenario, ScenarioConfig  # noqa: E402
from v2vproto.traces.link import JITTER_READINGS  # noqa: E402

DENSITIES = (50.0, 100.0, 150.0, 250.0)
CLASSES = ("N0", "N1", "N2", "N3")
DEADLINE_MS = 250.0

#: (metric, class or None for pooled over N0..N3, density) -> (target, scale of a unit error, paper text)
TARGETS: dict[tuple[str, str | None, float], tuple[float, float, str]] = {
    ("prr", None, 50.0): (0.835, 0.015, "0.82-0.85"),
    ("prr", None, 100.0): (0.73, 0.015, "0.71-0.75"),
    ("prr", None, 150.0): (0.575, 0.015, "0.55-0.60"),
    ("prr", None, 250.0): (0.31, 0.015, "0.31"),
    ("latency_p95_ms", "N1", 50.0): (88.0, 6.0, "~88"),
    ("latency_p95_ms", "N1", 150.0): (130.0, 8.0, "~130"),
    ("latency_p95_ms", "N1", 250.0): (130.0, 8.0, "~130"),
    ("latency_p95_ms", "N3", 50.0): (333.0, 10.0, "~333"),
    ("latency_p95_ms", "N3", 250.0): (390.0, 10.0, "~390"),
    ("deadline_miss_rate", "N0", 250.0): (0.0, 0.02, "~0"),
    ("deadline_miss_rate", "N1", 250.0): (0.0, 0.02, "~0"),
    ("deadline_miss_rate", "N2", 250.0): (0.0, 0.02, "~0"),
    ("deadline_miss_rate", "N3", 50.0): (0.76, 0.04, "0.76"),
    ("deadline_miss_rate", "N3", 250.0): (0.91, 0.04, "0.91"),
}

#: The model's structure the calibrated profile uses (spec/link-model.md says
#: why): the class jitter read as the half-width of a uniform variate.  The
#: queue's shape and class dependence and the loss floor are searched.
STRUCTURE: dict[str, Any] = {"jitter_reading": "half-width"}

#: The reception parameters searched (the PRR terms), with their bounds.  The
#: range and its edge are left at the model's defaults: the receiver flies
#: near the centre of the area, so at these densities (areas of 0.16..0.8 km²
#: for 40 aircraft) nearly every sender is well inside the range and the
#: envelope does not constrain them (a search that frees them drifts to
#: arbitrary values at the same loss, or shrinks the range to a few hundred
#: metres to buy loss at 50 veh/km², which nothing else supports).
PRR_PARAMS: dict[str, tuple[float, float]] = {
    "congestion_half_density": (60.0, 600.0),
    "congestion_exponent": (0.5, 5.0),
    "floor_loss": (0.0, 0.4),
}

#: The queueing parameters searched (the latency terms), with their bounds.
LATENCY_PARAMS: dict[str, tuple[float, float]] = {
    "queue_max_ms": (0.0, 150.0),
    "queue_scale_density": (10.0, 600.0),
    "queue_shape": (0.5, 20.0),
    "queue_class_exponent": (-1.0, 2.0),
}

PARAMS: dict[str, tuple[float, float]] = {**PRR_PARAMS, **LATENCY_PARAMS}
PRR_METRICS = ("prr",)
LATENCY_METRICS = ("latency_p95_ms", "deadline_miss_rate")

#: The (class, density) cells whose latency the targets name.
LATENCY_CELLS = sorted({(c, d) for (m, c, d) in TARGETS if m != "prr"}, key=lambda cd: (cd[0], cd[1]))


# -- the surrogate ---------------------------------------------------------------


def geometry(density: float, seed: int, aircraft: int, duration: float) -> np.ndarray:
    """Distances (m) from each beacon's sender to the ego receiver, over the
    scenario, exactly as the generator places them."""
    cfg = ScenarioConfig(n_aircraft=aircraft, density=density, duration_s=duration, seed=seed)
    scn = Scenario(cfg)
    (ego,) = scn.ego
    period = 1.0 / cfg.beacon_hz
    steps = int(math.floor(cfg.duration_s / period + 1e-9))
    out = []
    items = sorted(scn.aircraft.items())
    for step in range(steps):
        for sid, ac in items:
            if sid == ego:
                continue
            t = step * period + ac.phase_s
            if t >= cfg.duration_s:
                continue
            sp, rp = ac.position(t), scn.aircraft[ego].position(t)
            out.append(math.dist(sp, rp))
    return np.asarray(out)


class Surrogate:
    """The generator's geometry and fixed uniforms for the latency draws (see
    the module docstring)."""

    def __init__(self, seeds: int, aircraft: int, duration: float, latency_draws: int = 50_000) -> None:
        self.dist = {d: [geometry(d, s, aircraft, duration) for s in range(seeds)] for d in DENSITIES}
        # common random numbers: per latency cell, one uniform for the class
        # base latency and one for the queueing delay of each draw
        rng = np.random.default_rng(20260601)
        self.u_base = {cell: rng.random(latency_draws) for cell in LATENCY_CELLS}
        self.u_queue = {cell: rng.random(latency_draws) for cell in LATENCY_CELLS}
        self._base_cache: dict[tuple[str, str, float], np.ndarray] = {}

    def _base(self, model: LinkModel, cell: tuple[str, float]) -> np.ndarray:
        """The class's base latencies of ``cell`` under the model's jitter reading."""
        key = (model.jitter_reading, *cell)
        if key not in self._base_cache:
            from scipy.special import gammaincinv

            cls = IMPAIRMENT_CLASSES[cell[0]]
            mean, jitter, u = cls.mean_latency_ms, cls.jitter_ms, self.u_base[cell]
            if model.jitter_reading == "sd":
                shape = (mean / jitter) ** 2
                self._base_cache[key] = gammaincinv(shape, u) * (mean / shape)
            else:
                self._base_cache[key] = mean + jitter * (2.0 * u - 1.0)
        return self._base_cache[key]

    def measure_prr(self, model: LinkModel) -> dict[tuple[str, str | None, float], float]:
        """Expected PRR within the range, pooled over N0..N3, per density."""
        out: dict[tuple[str, str | None, float], float] = {}
        for d in DENSITIES:
            pcong = model.congestion_probability(d)
            num = den = 0.0
            for dist in self.dist[d]:
                x = np.clip((dist - model.range_m) / model.edge_width_m, -50, 50)
                prange = np.where(dist > model.max_range_m, 0.0, 1.0 / (1.0 + np.exp(x)))
                inr = dist <= model.range_m
                expected = float(np.sum(prange[inr])) * pcong * (1.0 - model.floor_loss)
                for c in CLASSES:
                    num += (1.0 - IMPAIRMENT_CLASSES[c].loss) * expected
                    den += np.count_nonzero(inr)
            out[("prr", None, d)] = num / den if den else float("nan")
        return out

    def measure_latency(self, model: LinkModel) -> dict[tuple[str, str | None, float], float]:
        """Latency p95 and deadline-miss rate of every latency cell."""
        from scipy.special import gammaincinv

        out: dict[tuple[str, str | None, float], float] = {}
        k = model.queue_shape
        for cell in LATENCY_CELLS:
            c, d = cell
            q = replace(model, impairment=IMPAIRMENT_CLASSES[c]).queue_ms(d)
            lat = self._base(model, cell)
            if q > 0:
                lat = lat + gammaincinv(k, self.u_queue[cell]) * (q / k)
            lat = np.maximum(lat, model.min_latency_ms)
            out[("latency_p95_ms", c, d)] = float(np.quantile(lat, 0.95)) + 0.5
            out[("deadline_miss_rate", c, d)] = float(np.mean(lat > DEADLINE_MS))
        return out

    def measure(self, model: LinkModel) -> dict[tuple[str, str | None, float], float]:
        return {**self.measure_prr(model), **self.measure_latency(model)}


def loss(measured: dict[tuple[str, str | None, float], float], metrics: tuple[str, ...] | None = None) -> float:
    """The squared, scaled distance to the targets (of ``metrics`` only, if given)."""
    total = 0.0
    for key, (target, scale, _) in TARGETS.items():
        if metrics is not None and key[0] not in metrics:
            continue
        m = measured.get(key, float("nan"))
        total += 1e3 if m != m else ((m - target) / scale) ** 2
    return total


def model_of(base: LinkModel, params: dict[str, tuple[float, float]], x: np.ndarray) -> LinkModel:
    values = {}
    for v, (name, (lo, hi)) in zip(x, params.items()):
        values[name] = float(lo + (hi - lo) / (1.0 + math.exp(-v)))  # a logistic map keeps it in bounds
    return replace(base, **values)


def x_of(model: LinkModel, params: dict[str, tuple[float, float]]) -> np.ndarray:
    xs = []
    for name, (lo, hi) in params.items():
        f = min(max((getattr(model, name) - lo) / (hi - lo), 0.05), 0.95)  # start inside the bounds
        xs.append(math.log(f / (1 - f)))
    return np.asarray(xs)


def _minimise(objective, params: dict[str, tuple[float, float]], base: LinkModel, starts: int) -> LinkModel:
    from scipy.optimize import minimize

    rng = np.random.default_rng(7)
    candidates = [x_of(base, params)] + [rng.normal(0.0, 1.5, len(params)) for _ in range(starts - 1)]
    best: tuple[float, np.ndarray] | None = None
    for x0 in candidates:
        res = minimize(lambda x: objective(model_of(base, params, x)), x0, method="Nelder-Mead",
                       options={"maxiter": 1500, "xatol": 1e-4, "fatol": 1e-5})
        if best is None or res.fun < best[0]:
            best = (float(res.fun), res.x)
    assert best is not None
    return model_of(base, params, best[1])


def search(sur: Surrogate, starts: int, structure: dict[str, Any], fixed: dict[str, float] | None = None) -> tuple[LinkModel, float]:
    """The two separable searches (reception, then queueing) from the model's
    defaults with ``structure``, holding the parameters in ``fixed`` at their
    values; returns the model and the surrogate loss."""
    fixed = fixed or {}
    base = LinkModel(**structure, **fixed)
    prr_params = {k: v for k, v in PRR_PARAMS.items() if k not in fixed}
    latency_params = {k: v for k, v in LATENCY_PARAMS.items() if k not in fixed}
    model = base
    if prr_params:
        model = _minimise(lambda m: loss(sur.measure_prr(m), PRR_METRICS), prr_params, model, starts)
    if latency_params:
        model = _minimise(lambda m: loss(sur.measure_latency(m), LATENCY_METRICS), latency_params, model, starts)
    return model, loss(sur.measure(model))


def parse_fixed(items: list[str]) -> dict[str, float]:
    """``NAME=VALUE`` items of ``--fix``: searched parameters held at a value."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in PARAMS:
            raise SystemExit(f"--fix {item!r}: expected NAME=VALUE with NAME one of {', '.join(PARAMS)}")
        try:
            out[name] = float(value)
        except ValueError:
            raise SystemExit(f"--fix {item!r}: {value!r} is not a number") from None
    return out


def rounded(model: LinkModel) -> dict[str, Any]:
    """The profile: the structure and the searched parameters to 4 significant digits."""
    out: dict[str, Any] = {name: getattr(model, name) for name in STRUCTURE}
    out.update({name: float(f"{float(getattr(model, name)):.4g}") for name in PARAMS})
    return out


# -- verification with the real pipeline ------------------------------------------


def verify(params: dict[str, Any], seeds: int, duration: float, aircraft: int, workers: int | None) -> dict:
    """Run replay cells (generator -> link -> station) with ``params`` and
    return the envelope measured, keyed like TARGETS."""
    import tempfile

    from v2vproto.campaign import calibration
    from v2vproto.campaign.backends import LocalBackend
    from v2vproto.campaign.results import read_results
    from v2vproto.campaign.runner import run_campaign
    from v2vproto.campaign.spec import parse_spec
    from v2vproto.campaign.stats import mean_ci

    saved = dict(calibration.CALIBRATED)
    calibration.CALIBRATED.clear()
    calibration.CALIBRATED.update(params)  # worker processes fork with it
    try:
        spec = parse_spec(
            f"""
            [campaign]
            name = "calibration-verify"
            duration = {duration}
            aircraft = {aircraft}
            link = "calibrated"
            [grid]
            scenario = ["mixed"]
            density = {list(DENSITIES)}
            impairment = {list(CLASSES)}
            seeds = {seeds}
            """
        )
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "verify.csv"
            summary = run_campaign(spec, path, LocalBackend(workers))
            if summary.errors:
                raise SystemExit(f"{summary.errors} verification runs failed; see {path}")
            _, rows = read_results(path)
    finally:
        calibration.CALIBRATED.clear()
        calibration.CALIBRATED.update(saved)
    out: dict = {}
    for key in TARGETS:
        metric, cls, d = key
        sel = [r[metric] for r in rows if r["density"] == d and (cls is None or r["impairment"] == cls)]
        out[key] = mean_ci(sel)
    return out


def table(measured_fast: dict, verified: dict | None) -> str:
    lines = ["| metric | class | density (veh/km²) | paper | surrogate | measured (replay, 95 % CI) |", "| --- | --- | --- | --- | --- | --- |"]
    for key, (target, _, text) in TARGETS.items():
        metric, cls, d = key
        fast = measured_fast.get(key)
        v = verified.get(key) if verified else None
        vtext = "-"
        if v is not None and v.mean is not None:
            vtext = f"{v.mean:.3f}" if metric != "latency_p95_ms" else f"{v.mean:.0f}"
            if v.half_width is not None:
                vtext += f" ± {v.half_width:.3f}" if metric != "latency_p95_ms" else f" ± {v.half_width:.1f}"
        ftext = "-" if fast is None else (f"{fast:.3f}" if metric != "latency_p95_ms" else f"{fast:.0f}")
        lines.append(f"| {metric} | {cls or 'N0-N3'} | {d:g} | {text} | {ftext} | {vtext} |")
    return "\n".join(lines)


def write_profile(params: dict[str, Any]) -> Path:
    target = ROOT / "v2vproto" / "campaign" / "calibration.py"
    text = target.read_text(encoding="utf-8")
    body = "CALIBRATED: dict[str, Any] = {\n" + "".join(f"    {k!r}: {v!r},\n" for k, v in params.items()) + "}\n"
    new, n = re.subn(
        r"(# BEGIN CALIBRATED[^\n]*\n).*?(# END CALIBRATED)", lambda m: m.group(1) + body + m.group(2), text, flags=re.S
    )
    if n != 1:
        raise SystemExit(f"{target}: no BEGIN/END CALIBRATED block to replace")
    target.write_text(new, encoding="utf-8")
    return target


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=4, help="scenarios per density in the surrogate (default 4)")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds per surrogate scenario (default 20)")
    ap.add_argument("--aircraft", type=int, default=40, help="aircraft per scenario (default 40)")
    ap.add_argument("--starts", type=int, default=6, help="Nelder-Mead starting points per search (default 6)")
    ap.add_argument("--latency-draws", type=int, default=50_000,
                    help="latency draws per (class, density) cell in the surrogate (default 50000)")
    ap.add_argument("--jitter-reading", choices=JITTER_READINGS, default=STRUCTURE["jitter_reading"],
                    help=f"how the class jitter is read (default {STRUCTURE['jitter_reading']!r}; "
                         "'sd' shows what the original reading reaches)")
    ap.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                    help="hold a searched parameter at a value (repeatable), e.g. queue_shape=1 to see what the "
                         "exponential queue reaches; a profile written with --fix keeps the value")
    ap.add_argument("--verify-seeds", type=int, default=3, help="seeds per cell of the verification campaign (0: skip)")
    ap.add_argument("--verify-duration", type=float, default=20.0, help="seconds per verification run")
    ap.add_argument("--workers", type=int, default=None, help="verification worker processes (default: cores)")
    ap.add_argument("--verify-only", action="store_true", help="verify the current CALIBRATED profile, no search")
    ap.add_argument("--write", action="store_true", help="write the fitted parameters into calibration.py")
    ap.add_argument("--json", action="store_true", help="print parameters and figures as JSON")
    args = ap.parse_args()
    fixed = parse_fixed(args.fix)

    from v2vproto.campaign import calibration

    t0 = time.monotonic()
    sur = Surrogate(args.seeds, args.aircraft, args.duration, args.latency_draws)
    if args.verify_only:
        model = LinkModel(**calibration.CALIBRATED)
    else:
        model, _ = search(sur, args.starts, {**STRUCTURE, "jitter_reading": args.jitter_reading}, fixed)
    params = rounded(model)
    model = replace(model, **params)
    fast = sur.measure(model)
    score = loss(fast)
    print(f"parameters ({'current profile' if args.verify_only else 'fitted'}; surrogate loss {score:.2f}, "
          f"{time.monotonic() - t0:.0f} s):", file=sys.stderr)
    for k, v in params.items():
        print(f"  {k} = {v}", file=sys.stderr)
    verified = None
    if args.verify_seeds > 0:
        t1 = time.monotonic()
        verified = verify(params, args.verify_seeds, args.verify_duration, args.aircraft, args.workers)
        print(f"verified with {len(DENSITIES) * len(CLASSES) * args.verify_seeds} replay runs "
              f"in {time.monotonic() - t1:.0f} s", file=sys.stderr)
    if args.json:
        print(json.dumps({
            "parameters": params,
            "loss": score,
            "rows": [
                {"metric": m, "class": c, "density": d, "paper": TARGETS[(m, c, d)][2], "target": TARGETS[(m, c, d)][0],
                 "surrogate": fast.get((m, c, d)),
                 "measured": None if verified is None else verified[(m, c, d)].mean,
                 "ci_half_width": None if verified is None else verified[(m, c, d)].half_width}
                for (m, c, d) in TARGETS
            ],
        }, indent=2))
    else:
        print(table(fast, verified))
    if args.write:
        print(f"wrote {write_profile(params).relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
