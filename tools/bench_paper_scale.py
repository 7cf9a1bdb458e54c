#!/usr/bin/env python3
"""Paper-scale replay: how long the reference station takes over a
message-integrity trace of the paper's heaviest case (about 5.2 million
invalid messages at 150 vehicles/km²) on all cores.

Generate the trace first (one file, or shards with different seeds that
``--workers`` processes replay side by side), e.g. on a 2-core machine::

    for s in 1 2; do
      v2v trace generate --aircraft 60 --density 150 --receivers 60 \\
          --faults mixed --fault-rate 1.0 --duration 100 --seed $s -o paper$s.mcap &
    done; wait
    python tools/bench_paper_scale.py paper1.mcap paper2.mcap --json paper.json

It prints (and with ``--json`` writes) frames, invalid messages, how many
were rejected, bad accepts, wall seconds and frames per second.  Jobs are
(trace, receiver partition) pairs (:func:`v2vproto.perf.replay_parallel`);
the merged result equals a serial replay's.
"""

from __future__ import annotations

import argparse
import json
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
    t0 = time.perf_counter()
    result = replay_parallel(args.traces, workers=workers)
    wall = time.perf_counter() - t0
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
        "byLabel": result.table(),
    }
    print(
        f"{result.frames:,} frames ({result.invalid:,} invalid, {result.invalid_rejected:,} rejected, "
        f"{result.bad_accepts} bad accepts; {result.genuine:,} genuine) in {wall:.1f} s on {workers} workers "
        f"= {result.frames / wall:,.0f} frames/s"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
