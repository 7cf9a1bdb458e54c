"""``v2v bench``: the receive pipeline against the signature-verify limit."""

from __future__ import annotations

import argparse
import json

from rich.table import Table

from ._common import CliError, ExitCode, emit_json, err, out, write_output

HELP = "measure the receive pipeline against the ECDSA P-256 verify limit"

DESCRIPTION = """\
Measure, in one run on one core, the bare ECDSA P-256 verify rate (the limit
of any receiver: every valid frame costs one verify) and, as frames per
second and as a ratio to that limit: the reference station's full receive
pipeline for valid digest-signed beacons, certificate-signed beacons and
coordination messages; its early-reject paths (replayed, stale, future-dated,
unknown-signer, malformed), which must cost no verify [RCV-006]; the envelope
parse, the payload peek and the UPER codec (generated fast path and asn1tools).

Targets (issue 17): valid frames >= 0.8 x the limit, every early reject >= 8 x
(and the valid paths never below the earlier floor of 0.6 x). A receive
path's ratio is the median over its passes of (a pass of bare verifies as long
as the pass, right after it) / (the pass): drift of the machine during the run
moves both sides alike.
The JSON's "environment" records what the ratios were measured on: the CPU
model, cores, Python, cryptography and OpenSSL versions, the OpenSSL verify
rate, the load average at the start and the end, and the v2vproto modules
that ran compiled (``pip install .`` compiles the receive path where a C
compiler and the Python headers are found; V2V_COMPILE=0 at install, or
V2V_PURE=1 at run time, gives the pure-Python sources).
--scaling adds 10/100/1000 neighbours and 10^4..10^6-frame streams, each in a
fresh process (time per frame, peak RSS); it takes minutes.
"""

EPILOG = """\
examples:
  v2v bench --quick                     a short run (a few seconds)
  v2v bench --json bench.json           full run, JSON for tracking
  v2v bench --scaling --json s.json     with the scaling points (minutes)
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help=HELP, description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="short measurements (noisier)")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON ('-' for stdout)")
    p.add_argument("--force", action="store_true", help="overwrite the JSON file")
    p.add_argument("--scaling", action="store_true", help="add the neighbour and trace-length scaling points")
    p.add_argument("--scaling-frames", default="10000,100000,1000000", help="trace lengths for --scaling (comma list)")
    p.add_argument("--scaling-neighbors", default="10,100,1000", help="neighbour counts for --scaling (comma list)")
    p.add_argument("--no-multicore", action="store_true", help="skip the multi-core speed-up measurement")
    p.set_defaults(func=run)


def _ints(text: str, what: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise CliError(f"{what}: expected a comma list of integers, got {text!r}") from None
    if not vals or any(v <= 0 for v in vals):
        raise CliError(f"{what}: expected positive integers")
    return vals


def render(doc: dict) -> None:
    """The rich table of a bench result (the dict of BenchResult.to_dict)."""
    limit = doc["verifyLimitPerSecond"]
    t = Table(title=f"v2v bench -- verify limit {limit:,.0f}/s on one core")
    t.add_column("path", no_wrap=True)
    for col in ("frames/s", "µs/frame", "× limit", "target", "verify/frame"):
        t.add_column(col, justify="right", no_wrap=True, min_width=len(col))
    t.add_column("main verdict", overflow="ellipsis", no_wrap=True, max_width=34)
    for r in doc["rows"]:
        ok = r["meetsTarget"]
        ratio = f"{r['ratioToVerify']:.2f}"
        if ok is not None:
            ratio = f"[{'green' if ok else 'red'}]{ratio}[/]"
        main = max(r["verdicts"].items(), key=lambda kv: kv[1], default=("", 0))
        verdicts = f"{main[0].split(':')[-1]} {main[1]}" if main[1] else ""
        t.add_row(
            r["name"],
            f"{r['perSecond']:,.0f}",
            f"{r['usPerOp']:.2f}",
            ratio,
            "" if r["target"] is None else f"≥ {r['target']}",
            "" if r["verifiesPerFrame"] is None else f"{r['verifiesPerFrame']:.2f}",
            verdicts,
        )
    out.print(t)
    mc = doc.get("multicore")
    if mc:
        n = mc["cores"]
        out.print(f"multi-core ({mc['what']}): {mc['frames']} frames, 1 worker {mc['wallSeconds1']} s, "
                  f"{n} workers {mc.get(f'wallSeconds{n}')} s: speed-up {mc['speedup']}×"
                  + f" (wall, load average {(mc.get('loadAverage') or [0.0])[0]:.1f}); CPU-bound speed-up {mc['speedupCpuBound']}× "
                  "(serial CPU time / busiest worker's)"
                  + ("" if mc["identical"] else " [red](results differ!)[/]"))
    if doc.get("scaling"):
        s = Table(title="scaling (each point a fresh process)")
        for col in ("neighbors", "frames", "µs/frame", "first 10%", "last 10%", "peak RSS MiB", "RSS growth MiB", "station entries"):
            s.add_column(col, justify="right")
        for p in doc["scaling"]:
            mem = p["stationMemory"]
            s.add_row(str(p["neighbors"]), f"{p['frames']:,}", f"{p['usPerFrame']:.1f}", f"{p['usPerFrameFirstTenth']:.1f}",
                      f"{p['usPerFrameLastTenth']:.1f}", f"{p['peakRssMiB']:.1f}", f"{p['rssGrowthMiB']:.1f}",
                      f"replay {mem['replay_entries']}, nbr {mem['neighbors']}")
        out.print(s)
    env = doc["environment"]
    out.print(
        f"[dim]{doc['seconds']:.1f} s on {env.get('cpuModel')} ({env.get('cpuCount')} cores), Python {env.get('python')}, "
        f"cryptography {env.get('cryptography')}, {env.get('openssl')}; load average {env.get('loadAverage')} at the start, "
        f"{env.get('loadAverageEnd')} at the end; "
        + (f"{len(env['compiledModules'])} modules compiled" if env.get("compiledModules")
           else "pure Python (an install with a C compiler and the Python headers runs the receive path compiled)")
        + "[/]"
    )


def run(args: argparse.Namespace) -> int:
    from ..bench import run_bench

    frames = _ints(args.scaling_frames, "--scaling-frames")
    neighbors = _ints(args.scaling_neighbors, "--scaling-neighbors")
    if args.json and args.json != "-":
        from pathlib import Path

        if Path(args.json).exists() and not args.force:
            raise CliError(f"{args.json}: already exists (use --force to overwrite)")
    with err.status("benchmarking") as status:
        result = run_bench(
            quick=args.quick,
            scaling=args.scaling,
            scaling_frames=frames,
            scaling_neighbors=neighbors,
            multicore=not args.no_multicore,
            progress=lambda s: status.update(f"benchmarking: {s}"),
        )
    doc = result.to_dict()
    if args.json == "-":
        emit_json(doc)
        return int(ExitCode.OK)
    render(doc)
    if args.json:
        write_output(args.json, (json.dumps(doc, indent=2) + "\n").encode(), force=args.force)
        err.print(f"wrote {args.json}")
    return int(ExitCode.OK)
