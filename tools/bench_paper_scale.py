#!/usr/bin/env python3
"""Paper-scale replay: how long the reference station takes over a
message-integrity trace of the paper's heaviest case (about 5.2 million
invalid messages at 150 vehicles/km²) on all cores.

Generate the trace first (one file, or shards with different seeds that
``--workers`` processes replay side by side), e.g. on a 2-core machine::

    for s in 1 2; do
      v2v trace generate --aircraft 60 --density 150 --receivers 60 \\
          --faults mixed --fault-rate 1.0 --duration 110 --seed $s -o paper$s.mcap &
    done; wait
    python tools/bench_paper_scale.py paper1.mcap paper2.mcap --json paper.json

Two 110 s traces hold about 10.0 million frames of which about 5.26 million
are invalid (two of 100 s held 4.78 million, short of the paper's 5.2).

It prints (and with ``--json`` writes) frames, invalid messages, how many
were rejected, bad accepts, wall seconds, frames per second, each job's CPU
seconds and the load average before and after (on a shared machine the wall
time depends on what else runs).  Jobs are (trace, receiver partition) pairs
(:func:`v2vproto.perf.replay_parallel`); the merged result equals a serial
replay's.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("traces", nargs="+", help="MCAP traces (shards of one scenario, or several)")
    ap.add_argument("--workers", type=int, default=0, help="processes (default: all cores)")
    ap.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    args = ap.parse_args(argv)

    from v2vproto.perf import default_workers, replay_parallel
    from v2vproto.traces import read_metadata

    workers = args.workers or default_workers()
    meta = [read_metadata(p)[0] for p in args.traces]
    cpu: list[float] = []
    load_before = os.getloadavg() if hasattr(os, "getloadavg") else None
    t0 = time.perf_counter()
    result = replay_parallel(args.traces, workers=workers, cpu_seconds=cpu)
    wall = time.perf_counter() - t0
    load_after = os.getloadavg() if hasattr(os, "getloadavg") else None
    doc = {
        "traces": [str(Path(p)) for p in args.traces],
        "densities": sorted({m.get("scenario", {}).get("density") for m in meta if isinstance(m.get("scenario"), dict)} - {None}),
        "workers": workers,
        "frames": result.frames,
        "invalid": result.invalid,
        "invalidRejected": result.invalid_rejected,
        "badAccepts": result.bad_accepts,
        "genuine": result.genuine,
        "genuineRejected": result.genuine_rejected,
        "wallSeconds": round(wall, 1),
        "framesPerSecond": round(result.frames / wall, 1),
        "jobCpuSeconds": [round(c, 1) for c in cpu],
        "cpuMicrosecondsPerFrame": round(sum(cpu) / result.frames * 1e6, 1) if result.frames else None,
        "loadAverageBefore": None if load_before is None else [round(x, 2) for x in load_before],
        "loadAverageAfter": None if load_after is None else [round(x, 2) for x in load_after],
        "badAcceptsByLabel": dict(sorted(result.bad_accepts_by_label.items())),
        "byLabel": result.table(),
    }
    print(
        f"{result.frames:,} frames ({result.invalid:,} invalid, {result.invalid_rejected:,} rejected, "
        f"{result.bad_accepts} bad accepts; {result.genuine:,} genuine) in {wall:.1f} s on {workers} workers "
        f"= {result.frames / wall:,.0f} frames/s"
    )
    if result.frames:
        print(
            f"job CPU {', '.join(f'{c:.0f}' for c in cpu)} s ({sum(cpu) / result.frames * 1e6:.1f} µs/frame); "
            f"load average {load_before and round(load_before[0], 2)} before, {load_after and round(load_after[0], 2)} after"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
