"""Where a received frame's time goes, per check of the receive table (issue 17).

    python tools/profile_receive.py                     # digest-signed beacons
    python tools/profile_receive.py --kind coordination --signer certificate --json out.json

In one process pinned to one core, over ``--frames`` valid frames of
``v2v bench``'s fixture (10 senders), best of ``--passes`` passes, process CPU
time:

* **stage-major**: each check of ``RECEIVE_CHECKS`` run over every frame
  before the next check runs (each check's own cost, warm caches);
* **receive**: ``ReferenceStation.receive`` frame by frame, as a station runs;
* **receive, verify stubbed**: the same with the signature check answered by a
  stub (the pipeline's own Python work, frame by frame);
* **bare verify**: the ``cryptography`` P-256 verify ``v2v bench`` takes as the
  limit.

``receive - bare verify`` is the pipeline's own cost per frame; the sum of the
stages is less than ``receive`` because running one check over all frames
keeps its code and data in the caches (the rest is the cost of running all of
them, and the verify, one frame after the other).  Compare two versions by
running the tool from each (``PYTHONPATH=/path/to/checkout``): the ratios, not
the microseconds, travel between machines and loads.
"""

from __future__ import annotations

import argparse
import gc
import importlib.util
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

if importlib.util.find_spec("v2vproto") is None:  # run from a checkout without an install
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


class _StubMemo:
    """Answers every signature check "verifies" (the frames are genuine)."""

    def verify(self, frame: Any, cert: Any) -> bool:
        return True


def profile(kind: str = "beacon", signer: str = "digest", frames: int = 1000, passes: int = 5) -> dict[str, Any]:
    from cryptography.hazmat.primitives import hashes
    from cryptography.hazmat.primitives.asymmetric import ec

    try:
        from v2vproto._pure import compiled_modules
    except ImportError:  # a version from before the compiled path
        def compiled_modules() -> list[str]:
            return []
    from v2vproto.bench import _Fixture
    from v2vproto.perf.machine import load_average, machine_info
    from v2vproto.reasons import Outcome
    from v2vproto.station.checks import Frame

    info = machine_info()
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        except OSError:
            pass
    load0 = load_average()
    fx = _Fixture(10)
    stream = [fx.frame(i, kind=kind, signer=signer) for i in range(frames)]
    clock = time.process_time
    lag = 5_000
    stages: dict[str, float] = {}
    best = {"receive": float("inf"), "receiveVerifyStubbed": float("inf"), "bareVerify": float("inf")}
    key = ec.generate_private_key(ec.SECP256R1())
    pub, alg = key.public_key(), ec.ECDSA(hashes.SHA256())
    msgs = [os.urandom(64) for _ in range(64)]
    sigs = [key.sign(m, alg) for m in msgs]
    gc.disable()
    try:
        for _ in range(passes):
            st = fx.station()
            fs = [Frame(f, st._no_events) for f, _ in stream]
            nows = [g + lag for _, g in stream]
            t0 = clock()
            for f, now in zip(fs, nows):
                st._tick(now)
                f.events = st._fire(now)
            stages["(timers)"] = min(stages.get("(timers)", 1e9), (clock() - t0) / frames)
            for check, run in zip(st.checks, st._runs):
                t0 = clock()
                for f, now in zip(fs, nows):
                    run(f, now)
                stages[check.name] = min(stages.get(check.name, 1e9), (clock() - t0) / frames)
            for label, memo in (("receive", None), ("receiveVerifyStubbed", _StubMemo())):
                st = fx.station()
                st.verify_memo = memo
                receive = st.receive
                t0 = clock()
                for f, g in stream:
                    v = receive(f, g + lag)
                best[label] = min(best[label], (clock() - t0) / frames)
                if v.outcome is not Outcome.ACCEPT:
                    raise RuntimeError(f"the fixture's frame was not accepted: {v}")
            t0 = clock()
            for _ in range(4):
                for m, s in zip(msgs, sigs):
                    pub.verify(s, m, alg)
            best["bareVerify"] = min(best["bareVerify"], (clock() - t0) / (4 * len(msgs)))
    finally:
        gc.enable()
    us = {k: round(v * 1e6, 2) for k, v in best.items()}
    return {
        "kind": kind,
        "signer": signer,
        "frames": frames,
        "passes": passes,
        "cpuModel": info.get("cpuModel"),
        "loadAverage": [load0, load_average()],
        "compiledModules": compiled_modules(),
        "stagesUs": {k: round(v * 1e6, 2) for k, v in stages.items()},
        "sumOfStagesUs": round(sum(stages.values()) * 1e6, 2),
        **{f"{k}Us": v for k, v in us.items()},
        "pipelineOwnUs": round(us["receive"] - us["bareVerify"], 2),
        "ratioToVerify": round(best["bareVerify"] / best["receive"], 3),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kind", choices=("beacon", "coordination"), default="beacon")
    parser.add_argument("--signer", choices=("digest", "certificate"), default="digest")
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--passes", type=int, default=5)
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    doc = profile(args.kind, args.signer, args.frames, args.passes)
    for name, us in doc["stagesUs"].items():
        print(f"  {name:24s} {us:8.2f} µs")
    print(f"  {'sum of the stages':24s} {doc['sumOfStagesUs']:8.2f} µs")
    print(f"receive                    {doc['receiveUs']:8.2f} µs  ({doc['ratioToVerify']:.3f} x the verify limit)")
    print(f"receive, verify stubbed    {doc['receiveVerifyStubbedUs']:8.2f} µs")
    print(f"bare verify                {doc['bareVerifyUs']:8.2f} µs")
    print(f"pipeline's own cost        {doc['pipelineOwnUs']:8.2f} µs")
    print(f"{doc['cpuModel']}, load average {doc['loadAverage'][0]} -> {doc['loadAverage'][1]}, "
          + (f"{len(doc['compiledModules'])} modules compiled" if doc["compiledModules"] else "pure Python"))
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
