#!/usr/bin/env python3
"""Calibrate the link model to the communication envelope the paper reports.

    python tools/calibrate_link.py                 search, then verify with real campaign runs
    python tools/calibrate_link.py --write         ... and write the result into
                                                   v2vproto/campaign/calibration.py (CALIBRATED)
    python tools/calibrate_link.py --verify-only   only the verification of the current profile

The search tunes the density-dependent parameters of
``v2vproto.traces.LinkModel`` (congestion half-density and exponent, queueing
maximum and density scale; see PARAMS for why the range is left alone); the
impairment classes N0..N3 (mean latency, jitter, loss)
are fixed by the paper and left alone.  It runs on a fast surrogate: the
generator's own scenarios (``Scenario``: the same aircraft, phases and
positions, the same ego receiver) with the link model applied to every
transmission by vectorised draws, without encoding, signing or the station.
The draws are common random numbers (fixed seeds), so the objective is a
deterministic function of the parameters and Nelder-Mead (scipy) converges
to the same point on every machine.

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

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from v2vproto.traces import IMPAIRMENT_CLASSES, LinkModel, Scenario, ScenarioConfig  # noqa: E402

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

#: The parameters searched, with their bounds.  The range and its edge are
#: left at the model's defaults: the receiver flies near the centre of the
#: area, so at these densities (areas of 0.16..0.8 km² for 40 aircraft)
#: nearly every sender is well inside the range and the envelope does not
#: constrain them (a search that frees them drifts to arbitrary values at
#: the same loss).
PARAMS: dict[str, tuple[float, float]] = {
    "congestion_half_density": (60.0, 600.0),
    "congestion_exponent": (0.5, 5.0),
    "queue_max_ms": (0.0, 120.0),
    "queue_scale_density": (10.0, 600.0),
}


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
    def __init__(self, seeds: int, aircraft: int, duration: float) -> None:
        self.dist = {d: [geometry(d, s, aircraft, duration) for s in range(seeds)] for d in DENSITIES}
        # common random numbers: one uniform for reception, gamma and exponential
        # standard draws per transmission, fixed for the whole search
        rng = np.random.default_rng(20260601)
        self.u = {d: [rng.random(len(x)) for x in xs] for d, xs in self.dist.items()}
        self.e = {d: [rng.standard_exponential(len(x)) for x in xs] for d, xs in self.dist.items()}
        self.gamma = {
            c: {d: [rng.standard_gamma(_shape(c), len(x)) for x in xs] for d, xs in self.dist.items()} for c in CLASSES
        }

    def measure(self, model: LinkModel) -> dict[tuple[str, str | None, float], float]:
        out: dict[tuple[str, str | None, float], float] = {}
        for d in DENSITIES:
            pcong = model.congestion_probability(d)
            q = model.queue_ms(d)
            prr_num = prr_den = 0.0
            for c in CLASSES:
                cls = IMPAIRMENT_CLASSES[c]
                lats = []
                for i, dist in enumerate(self.dist[d]):
                    x = np.clip((dist - model.range_m) / model.edge_width_m, -50, 50)
                    prange = np.where(dist > model.max_range_m, 0.0, 1.0 / (1.0 + np.exp(x)))
                    p = (1.0 - cls.loss) * prange * pcong
                    rx = self.u[d][i] < p
                    inr = dist <= model.range_m
                    prr_num += np.count_nonzero(rx & inr)
                    prr_den += np.count_nonzero(inr)
                    shape = _shape(c)
                    base = self.gamma[c][d][i] * (cls.mean_latency_ms / shape)
                    lat = np.maximum(base + q * self.e[d][i], model.min_latency_ms)
                    lats.append(lat[rx])
                lat_all = np.concatenate(lats) if lats else np.zeros(0)
                if len(lat_all):
                    # the replay's p95: upper edge of a 1 ms histogram bin
                    out[("latency_p95_ms", c, d)] = float(np.floor(np.quantile(lat_all, 0.95)) + 1)
                    out[("deadline_miss_rate", c, d)] = float(np.mean(lat_all > DEADLINE_MS))
            out[("prr", None, d)] = prr_num / prr_den if prr_den else float("nan")
        return out


def _shape(c: str) -> float:
    cls = IMPAIRMENT_CLASSES[c]
    return (cls.mean_latency_ms / cls.jitter_ms) ** 2


def loss(measured: dict[tuple[str, str | None, float], float]) -> float:
    total = 0.0
    for key, (target, scale, _) in TARGETS.items():
        m = measured.get(key, float("nan"))
        total += 1e3 if m != m else ((m - target) / scale) ** 2
    return total


def model_of(x: np.ndarray) -> LinkModel:
    values = {}
    for v, (name, (lo, hi)) in zip(x, PARAMS.items()):
        values[name] = float(lo + (hi - lo) / (1.0 + math.exp(-v)))  # a logistic map keeps it in bounds
    return LinkModel(**values)


def x_of(model: LinkModel) -> np.ndarray:
    xs = []
    for name, (lo, hi) in PARAMS.items():
        f = min(max((getattr(model, name) - lo) / (hi - lo), 1e-6), 1 - 1e-6)
        xs.append(math.log(f / (1 - f)))
    return np.asarray(xs)


def search(sur: Surrogate, starts: int) -> tuple[LinkModel, float]:
    from scipy.optimize import minimize

    rng = np.random.default_rng(7)
    candidates = [x_of(LinkModel())] + [rng.normal(0.0, 1.5, len(PARAMS)) for _ in range(starts - 1)]
    best: tuple[float, np.ndarray] | None = None
    for x0 in candidates:
        res = minimize(lambda x: loss(sur.measure(model_of(x))), x0, method="Nelder-Mead",
                       options={"maxiter": 900, "xatol": 1e-3, "fatol": 1e-4})
        if best is None or res.fun < best[0]:
            best = (float(res.fun), res.x)
    assert best is not None
    return model_of(best[1]), best[0]


def rounded(model: LinkModel) -> dict[str, float]:
    return {name: round(float(getattr(model, name)), 2) for name in PARAMS}


# -- verification with the real pipeline ------------------------------------------


def verify(params: dict[str, float], seeds: int, duration: float, aircraft: int, workers: int | None) -> dict:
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
                vtext += f" ± {v.half_width:.3f}" if metric != "latency_p95_ms" else f" ± {v.half_width:.0f}"
        ftext = "-" if fast is None else (f"{fast:.3f}" if metric != "latency_p95_ms" else f"{fast:.0f}")
        lines.append(f"| {metric} | {cls or 'N0-N3'} | {d:g} | {text} | {ftext} | {vtext} |")
    return "\n".join(lines)


def write_profile(params: dict[str, float]) -> Path:
    target = ROOT / "v2vproto" / "campaign" / "calibration.py"
    text = target.read_text(encoding="utf-8")
    body = "CALIBRATED: dict[str, float] = {\n" + "".join(f"    {k!r}: {v!r},\n" for k, v in params.items()) + "}\n"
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
    ap.add_argument("--starts", type=int, default=6, help="Nelder-Mead starting points (default 6)")
    ap.add_argument("--verify-seeds", type=int, default=3, help="seeds per cell of the verification campaign (0: skip)")
    ap.add_argument("--verify-duration", type=float, default=20.0, help="seconds per verification run")
    ap.add_argument("--workers", type=int, default=None, help="verification worker processes (default: cores)")
    ap.add_argument("--verify-only", action="store_true", help="verify the current CALIBRATED profile, no search")
    ap.add_argument("--write", action="store_true", help="write the fitted parameters into calibration.py")
    ap.add_argument("--json", action="store_true", help="print parameters and figures as JSON")
    args = ap.parse_args()

    from v2vproto.campaign import calibration

    t0 = time.monotonic()
    sur = Surrogate(args.seeds, args.aircraft, args.duration)
    if args.verify_only:
        model = LinkModel(**calibration.CALIBRATED)
        score = loss(sur.measure(model))
    else:
        model, score = search(sur, args.starts)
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
