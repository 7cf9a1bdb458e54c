#!/usr/bin/env python3
"""The communication envelope with the offered-load link model on, at 10 Hz
without adaptation (spec/congestion.md, CNG-060): the README's envelope grid
(50, 100, 150, 250 veh/km² by N0..N3, 40 aircraft, 20 s, seeds 0..2, the
calibrated profile, one receiver) through the real pipeline (generator,
link, reference station replay), printed like ``tools/calibrate_link.py``'s
table, so the two can be read side by side:

    python tools/calibrate_link.py --verify-only --workers 1   # offered load off
    python tools/congestion_envelope.py                        # offered load on, 10 Hz
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from v2vproto.campaign.spec import Cell
from v2vproto.campaign.stats import mean_ci
from v2vproto.campaign.tasks import replay_metrics, trace_config
from v2vproto.traces import generate_trace
from v2vproto.traces.congestion import OfferedLoad
from v2vproto.traces.replay import replay_trace

DENSITIES = (50, 100, 150, 250)
CLASSES = ("N0", "N1", "N2", "N3")
ROWS = (
    ("prr", None, 50), ("prr", None, 100), ("prr", None, 150), ("prr", None, 250),
    ("latency_p95_ms", "N1", 50), ("latency_p95_ms", "N1", 150), ("latency_p95_ms", "N1", 250),
    ("latency_p95_ms", "N3", 50), ("latency_p95_ms", "N3", 250),
    ("deadline_miss_rate", "N0", 250), ("deadline_miss_rate", "N1", 250), ("deadline_miss_rate", "N2", 250),
    ("deadline_miss_rate", "N3", 50), ("deadline_miss_rate", "N3", 250),
)


def run(density: float, imp: str, seed: int, duration: float, aircraft: int) -> dict:
    cell = Cell(task="replay", scenario="mixed", density=float(density), impairment=imp, fault="none", auth=True, seed=seed, duration=duration, aircraft=aircraft)
    config = replace(trace_config(cell), congestion=OfferedLoad())
    with tempfile.TemporaryDirectory(prefix="v2v-cng-") as tmp:
        path = Path(tmp) / "t.mcap"
        generated = generate_trace(config, path)
        result = replay_trace(path)
    return {"density": density, "impairment": imp, **replay_metrics(result, transmitted=generated.transmitted)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--aircraft", type=int, default=40)
    args = ap.parse_args()
    rows = [run(d, i, s, args.duration, args.aircraft) for d in DENSITIES for i in CLASSES for s in range(args.seeds)]
    print("| metric | class | density (veh/km²) | measured, offered load on at 10 Hz (95 % CI) |")
    print("| --- | --- | --- | --- |")
    for metric, cls, d in ROWS:
        e = mean_ci(r[metric] for r in rows if r["density"] == d and (cls is None or r["impairment"] == cls))
        nd = 0 if metric == "latency_p95_ms" else 3
        hw = "" if e.half_width is None else f" ± {e.half_width:.{1 if nd == 0 else 3}f}"
        print(f"| {metric} | {cls or 'N0-N3'} | {d} | {e.mean:.{nd}f}{hw} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
