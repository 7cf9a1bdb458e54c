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
seconds, the machine (CPU model, cores, Python, cryptography and OpenSSL
versions, the OpenSSL verify rate measured before the run) and the load
average before and after (on a shared machine the wall time depends on what
else runs).  Jobs are (trace, receiver partition) pairs
(:func:`v2vproto.perf.replay_parallel`); the merged result equals a serial
replay's.

The receivers of a job share signature results (verify once per
transmission, spec/traces.md TRC-067; every station still counts the verify
as its own): ``verifies`` is what the stations counted, ``verifiesComputed``
the ECDSA verifies actually run.  ``--no-verify-memo`` replays without
sharing; ``--compare`` replays both ways, one after the other in the same
run, checks that every figure of the two replays is identical and
prints the ratio of the two times.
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
    ap.add_argument("--force", action="store_true", help="overwrite the JSON file")
    ap.add_argument("--no-verify-memo", action="store_true", help="every station verifies itself (no shared results)")
    ap.add_argument("--compare", action="store_true", help="replay with and without the verify memo and compare")
    args = ap.parse_args(argv)
    if args.json and Path(args.json).exists() and not args.force:
        ap.error(f"{args.json}: already exists (use --force to overwrite)")

    from v2vproto.perf.machine import machine_info, verify_rate

    machine = machine_info()
    machine["opensslVerifyPerSecond"] = round(verify_rate(1.0), 1)
    print(
        f"{machine['cpuModel']}, {machine['cpuCount']} cores, Python {machine['python']}, cryptography {machine['cryptography']}, "
        f"{machine['openssl']}: {machine['opensslVerifyPerSecond']:,.0f} verifies/s on one core"
    )
    if args.compare:
        plain = _one_run(args.traces, args.workers, memo=False)
        shared = _one_run(args.traces, args.workers, memo=True)
        a, b = plain["result"], shared["result"]
        doc = {
            "machine": machine,
            "withoutMemo": plain["doc"],
            "withMemo": shared["doc"],
            "identical": a == b,
            "wallRatio": round(shared["doc"]["wallSeconds"] / plain["doc"]["wallSeconds"], 3),
            "cpuRatio": round(sum(shared["doc"]["jobCpuSeconds"]) / sum(plain["doc"]["jobCpuSeconds"]), 3),
        }
        print(
            f"with the memo / without: wall {doc['wallRatio']}, CPU {doc['cpuRatio']}; "
            f"figures {'identical' if doc['identical'] else 'DIFFER'}"
        )
        status = 0 if doc["identical"] else 1
    else:
        run = _one_run(args.traces, args.workers, memo=not args.no_verify_memo)
        doc = {"machine": machine, **run["doc"]}
        status = 0
    if args.json:
        tmp = Path(args.json).with_name(Path(args.json).name + ".tmp")
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
        os.replace(tmp, args.json)
    return status


def _one_run(traces: list[str], workers_arg: int, *, memo: bool) -> dict:
    from v2vproto.perf import default_workers, replay_parallel
    from v2vproto.perf.machine import load_average
    from v2vproto.traces import read_metadata

    workers = workers_arg or default_workers()
    meta = [read_metadata(p)[0] for p in traces]
    cpu: list[float] = []
    load_before = load_average()
    t0 = time.perf_counter()
    result = replay_parallel(traces, workers=workers, cpu_seconds=cpu, verify_memo=memo)
    wall = time.perf_counter() - t0
    load_after = load_average()
    doc = {
        "verifyMemo": memo,
        "traces": [str(Path(p)) for p in traces],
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
        "cpuSeconds": round(sum(cpu), 1),
        "verifies": result.verifies,
        "verifiesComputed": result.verifies_computed,
        "loadAverageBefore": load_before,
        "loadAverageAfter": load_after,
        "badAcceptsByLabel": dict(sorted(result.bad_accepts_by_label.items())),
        "byLabel": result.table(),
    }
    print(
        f"{'with' if memo else 'without'} the verify memo: {result.frames:,} frames ({result.invalid:,} invalid, "
        f"{result.invalid_rejected:,} rejected, {result.bad_accepts} bad accepts; {result.genuine:,} genuine) "
        f"in {wall:.1f} s on {workers} workers = {result.frames / wall:,.0f} frames/s"
    )
    if result.frames:
        print(
            f"  job CPU {', '.join(f'{c:.0f}' for c in cpu)} s ({sum(cpu) / result.frames * 1e6:.1f} µs/frame); "
            f"verifies {result.verifies:,} counted, {result.verifies_computed:,} computed; "
            f"load average {load_before} before, {load_after} after"
        )
    return {"doc": doc, "result": result.to_dict()}


if __name__ == "__main__":
    sys.exit(main())
