"""Per-frame cost of reading a trace: the reader of a git revision (the
baseline, default ``c049a4a``: main before the frameio package, whose
``v2vproto/traces/mcap_io.py`` still held the version 1 reader and writer) against this checkout's, in the same run.

    python tools/bench_trace_read.py [--baseline-ref c049a4a] [--aircraft 40] [--duration 20] [--passes 5]

It generates a trace with this checkout (format 2), rewrites it as a
version 1 trace with the baseline's own TraceWriter, then times, best of
``--passes``, process CPU time per frame of:

* the baseline's ``scan_trace`` over the v1 trace (what ``v2v trace replay`` read before),
* this checkout's ``scan_trace`` over the same v1 trace,
* this checkout's ``scan_trace`` over the v2 trace,

and prints the ratios against the baseline, the CPU model and the load.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _baseline_module(ref: str, tmp: Path):
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{ref}:v2vproto/traces/mcap_io.py"], check=True, capture_output=True, text=True).stdout
    path = tmp / "mcap_io_baseline.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("v2vproto.traces._mcap_io_baseline", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _time(fn, passes: int) -> tuple[float, int]:
    best, n = float("inf"), 0
    for _ in range(passes):
        t0 = time.process_time()
        n = sum(1 for _ in fn())
        best = min(best, time.process_time() - t0)
    return best, n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline-ref", default="c049a4a")
    ap.add_argument("--aircraft", type=int, default=40)
    ap.add_argument("--duration", type=float, default=20)
    ap.add_argument("--passes", type=int, default=5)
    args = ap.parse_args()

    from v2vproto.frameio import mcap as current
    from v2vproto.traces import FaultConfig, ScenarioConfig, TraceConfig, generate_trace

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        old = _baseline_module(args.baseline_ref, tmp)
        if getattr(old, "TRACE_FORMAT", None) != "v2v-trace/1" or not hasattr(old, "_LabelDecoder"):
            raise SystemExit(f"{args.baseline_ref}: its v2vproto/traces/mcap_io.py is not the version 1 reader; name a commit before the frameio package")
        v2 = tmp / "t2.mcap"
        cfg = TraceConfig(scenario=ScenarioConfig(n_aircraft=args.aircraft, duration_s=args.duration, seed=1), faults=FaultConfig(rates={"mixed": 0.05}), receivers=2)
        generate_trace(cfg, v2)
        meta, summary, _ = current.read_metadata(v2)
        v1 = tmp / "t1.mcap"
        leaps = int(meta["timeBase"]["leapSeconds"])
        with old.TraceWriter(v1, {**meta, "format": old.TRACE_FORMAT}, list(meta["receivers"])) as w:
            for f in current.iter_trace(v2):
                w.write(f.receiver, current.unix_ns_to_time64(f.rx_ns, leaps), current.unix_ns_to_time64(f.tx_ns, leaps), f.frame, f.label)
        runs = {
            f"baseline ({args.baseline_ref}) reader, v1 trace": lambda: old.scan_trace(v1),
            "this reader, v1 trace": lambda: current.scan_trace(v1),
            "this reader, v2 trace": lambda: current.scan_trace(v2),
        }
        figures = {}
        for name, fn in runs.items():
            t, n = _time(fn, args.passes)
            figures[name] = (t / n * 1e6, n)
        sizes = {"v1": v1.stat().st_size, "v2": v2.stat().st_size}
    base = next(iter(figures.values()))[0]
    cpu = subprocess.run("lscpu | grep 'Model name'", shell=True, capture_output=True, text=True).stdout.strip()
    print(f"{cpu}; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; python {sys.version.split()[0]}")
    print(f"trace: {args.aircraft} aircraft, {args.duration:g} s, 2 receivers; v1 {sizes['v1']} octets, v2 {sizes['v2']} octets")
    for name, (us, n) in figures.items():
        print(f"{name:40s} {us:7.3f} us/frame  ({n} frames)  x{us / base:.2f} of the baseline")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
