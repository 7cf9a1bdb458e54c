"""``v2v trace``: generate scenario traces, inspect them, replay the reference
station over them, export/import pcap, and the integrity comparison."""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Callable

from rich.markup import escape
from rich.table import Table

from ._common import CliError, ExitCode, emit_json, err, input_path, open_output, out, progress_bar

HELP = "generate, inspect, replay and convert scenario traces (MCAP)"

DESCRIPTION = """\
Scenario traces (spec/traces.md): N aircraft at a target density beaconing at
10 Hz with coordination episodes (pad hotspot, crossing yield-pass,
contingency with a hazard zone), seen by one receiving aircraft through the
link model (impairment class N0..N3, effective range), with injected faults;
every received frame carries a ground-truth label and the expected verdict.
--scenario also names the scenario families (context-update with the context
classes C0..C3, nav-integrity, degraded-observability, intruder-burst,
mixed-equipage, pad-jitter); their replays report what the spec requires of
each stressed frame and, for context updates, the awareness figures.
"""

EPILOG = """\
examples:
  v2v trace generate -o t.mcap --density 150 --impairment N2 --faults spoof,replay --seed 7
  v2v trace generate -o c.mcap --link calibrated --density 150 --impairment N3
                                          the calibrated link profile campaigns use
  v2v trace generate -o cu.mcap --scenario context-update --context C2 --density 150 --duration 50 --receivers 4
                                          a hazard appears, changes and is cleared (C0..C3)
  v2v trace info t.mcap
  v2v trace replay t.mcap                 the reference station over the trace
  v2v trace replay t.mcap --no-auth       the ablation: authentication disabled
  v2v trace export t.mcap -o t.pcapng     WSMP over Ethernet, labels as comments
  v2v trace export t.mcap --format foxglove -o t-foxglove.mcap
                                          for Foxglove: Map, 3D and Log panels
  v2v trace import t.pcapng -o t2.mcap
  v2v trace integrity                     the paper's integrity comparison
"""

EXPORT_DESCRIPTION = """\
Export a trace to pcap or pcapng (WSMP over Ethernet; in pcapng the labels and
the trace metadata ride as packet comments, so 'v2v trace import' reads it
back), or, with --format foxglove or an .mcap output, to an MCAP with
Foxglove's well-known schemas (spec/traces.md TRC-080):
  /v2v/aircraft/<id>/fix  foxglove.LocationFix     positions (Map panel)
  /v2v/scene              foxglove.SceneUpdate     aircraft, intent waypoints,
                                                   hazard zones (3D panel)
  /tf                     foxglove.FrameTransform  map -> aircraft/<id>
  /v2v/verdicts           foxglove.Log             the reference station's
                                                   verdict of every frame at
                                                   every receiver (Log panel)
Positions, intents and zones come only from frames the station accepted, once
per transmission. In Foxglove: Open local file, then add the Map, 3D and Log
panels (3D: display frame 'map').
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("trace", help=HELP, description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    tsub = p.add_subparsers(title="trace commands", metavar="TRACE_COMMAND")
    p.set_defaults(func=lambda args: _usage(p))

    g = tsub.add_parser("generate", help="generate a trace", description="Generate a seeded, deterministic scenario trace (MCAP).")
    _scenario_args(g)
    g.add_argument("-o", "--output", required=True, help="output MCAP file")
    g.add_argument("--force", action="store_true", help="overwrite the output file")
    g.add_argument("--json", action="store_true", help="print a JSON summary")
    g.set_defaults(func=run_generate)

    i = tsub.add_parser("info", help="show a trace's metadata and counts")
    i.add_argument("trace", help="MCAP trace, or - for standard input")
    i.add_argument("--json", action="store_true")
    i.set_defaults(func=run_info)

    r = tsub.add_parser("replay", help="run the reference station over a trace")
    r.add_argument("trace", help="MCAP trace, or - for standard input")
    r.add_argument("--no-auth", action="store_true", help="the ablation: disable authentication (ABL-001)")
    r.add_argument("--deadline-ms", type=int, default=250, help="deadline for the deadline-miss rate (default 250)")
    r.add_argument("--workers", type=int, default=0, help="processes over receiver partitions; 0 = all cores (default), 1 = serial")
    r.add_argument(
        "--no-verify-memo", action="store_true",
        help="every receiver verifies each signature itself (default: the receivers of one transmitted frame share "
        "one verify result, keyed by certificate, signed octets and signature: identical verdicts, TRC-067)",
    )
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=run_replay)

    e = tsub.add_parser(
        "export",
        help="export a trace to pcap / pcapng (WSMP over Ethernet) or to an MCAP for Foxglove",
        description=EXPORT_DESCRIPTION,
        epilog="examples:\n"
        "  v2v trace export t.mcap -o t.pcapng                       WSMP over Ethernet, labels as comments\n"
        "  v2v trace export t.mcap --format foxglove -o t-foxglove.mcap   for Foxglove (Map, 3D, Log panels)\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    e.add_argument("trace", help="MCAP trace, or - for standard input")
    e.add_argument("-o", "--output", required=True, help="output .pcapng (labels as comments), .pcap, or .mcap (Foxglove)")
    e.add_argument("--format", choices=("pcap", "pcapng", "foxglove"), help="default: from the suffix (.mcap: foxglove)")
    e.add_argument("--force", action="store_true")
    e.add_argument("--json", action="store_true")
    e.set_defaults(func=run_export)

    m = tsub.add_parser("import", help="import a pcapng written by 'v2v trace export' into a trace")
    m.add_argument("capture", help="pcapng file, or - for standard input")
    m.add_argument("-o", "--output", required=True, help="output MCAP trace")
    m.add_argument("--metadata-from", metavar="TRACE", help="take the trace metadata from this MCAP trace (for a plain pcap)")
    m.add_argument("--force", action="store_true")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=run_import)

    t = tsub.add_parser(
        "integrity",
        help="the integrity comparison: spoof, replay, mixed at 50 and 150 veh/km², with and without authentication",
        description="Replay each trace with authentication and without (the ablation) and tabulate invalid "
        "messages rejected and bad accepts. Without TRACE arguments, generates the traces itself.",
    )
    t.add_argument("traces", nargs="*", help="MCAP traces, - for one on standard input (default: generate spoof/replay/mixed x 50/150 veh/km²)")
    t.add_argument("--duration", type=float, default=10.0, help="seconds per generated trace (default 10)")
    t.add_argument("--aircraft", type=int, default=40, help="aircraft per generated trace (default 40)")
    t.add_argument("--rate", type=float, default=0.1, help="fault rate of generated traces (default 0.1)")
    t.add_argument("--impairment", default="N1", help="impairment class of generated traces (default N1)")
    t.add_argument("--seed", type=int, default=1)
    t.add_argument("--json", action="store_true")
    t.set_defaults(func=run_integrity)


def _usage(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return int(ExitCode.USAGE)


def _scenario_args(g: argparse.ArgumentParser) -> None:
    from ..campaign.calibration import PROFILES

    g.add_argument(
        "--scenario", default="all",
        help="episodes: all, none, or a comma list of hotspot,crossing,contingency (default all); or a scenario family: "
        "context-update, nav-integrity, degraded-observability, intruder-burst, mixed-equipage, pad-jitter (spec/traces.md)",
    )
    g.add_argument("--context", default="C2", metavar="CLASS", help="context class C0..C3 of --scenario context-update (default C2)")
    g.add_argument("--no-relay", action="store_true", help="context-update: no V2V relays, the strategic path alone")
    g.add_argument("--aircraft", type=int, default=40, help="number of aircraft (default 40)")
    g.add_argument("--density", type=float, default=50.0, help="vehicles per km², 50..250 (default 50)")
    g.add_argument("--impairment", default="N0", help="impairment class N0..N3 (default N0)")
    g.add_argument(
        "--link", default="default", choices=sorted(PROFILES), metavar="PROFILE",
        help="link-model profile, as a campaign's campaign.link names it: 'default' (the traces package's "
        "LinkModel, the default) or 'calibrated' (the parameters fitted to the paper's communication envelope; "
        "spec/link-model.md); the trace's link metadata records the values",
    )
    g.add_argument("--range", type=float, default=None, dest="range_m", help="effective neighbourhood range in m (default: the profile's, 1000)")
    g.add_argument("--faults", default="none", help="fault families, e.g. spoof,replay=0.02 or mixed (default none)")
    g.add_argument("--fault-rate", type=float, default=0.05, help="rate of families given without one (default 0.05)")
    g.add_argument("--receivers", type=int, default=1, help="receiving aircraft (default 1: the one nearest the centre)")
    g.add_argument("--seed", type=int, default=1)
    g.add_argument("--duration", type=float, default=20.0, help="scenario seconds (default 20)")


# -- helpers ----------------------------------------------------------------------


@contextlib.contextmanager
def _translate() -> Iterator[None]:
    """Turn typed library errors into one-line CLI errors."""
    from ..security import SecurityError
    from ..traces import TraceError

    try:
        yield
    except (TraceError, SecurityError, ValueError) as exc:
        raise CliError(str(exc), ExitCode.USAGE) from None
    except OSError as exc:
        raise CliError(f"{getattr(exc, 'filename', '') or ''}: {exc.strerror or exc}", ExitCode.USAGE) from None


@contextlib.contextmanager
def _progress(description: str, total: float | None) -> Iterator[Callable[[float, float | None], None]]:
    """A rich progress bar on stderr when it is a terminal, else nothing."""
    if not err.is_terminal:
        yield lambda done, tot=None: None
        return
    from rich.progress import BarColumn, TaskProgressColumn, TextColumn, TimeRemainingColumn

    with progress_bar(TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(), TimeRemainingColumn()) as prog:
        task = prog.add_task(description, total=total)

        def update(done: float, tot: float | None = None) -> None:
            if tot is not None:
                prog.update(task, total=tot)
            prog.update(task, completed=done)

        yield update


def _build_config(args: argparse.Namespace) -> Any:
    from dataclasses import replace

    from ..campaign.calibration import cell_link_model
    from ..traces import FaultConfig, ScenarioConfig, TraceConfig, parse_fault_spec
    from ..traces.scenario import EPISODE_KINDS, FAMILY_EPISODES, SCENARIO_FAMILIES

    if not 50 <= args.density <= 250:
        raise CliError(f"--density {args.density}: must be within 50..250 vehicles/km²")
    spec = args.scenario.strip().lower()
    family = spec if spec in SCENARIO_FAMILIES else ""
    if family:
        episodes = FAMILY_EPISODES[family]
    else:
        episodes = EPISODE_KINDS if spec == "all" else () if spec == "none" else tuple(s.strip() for s in spec.split(",") if s.strip())
    extra: dict[str, Any] = {"family": family} if family else {}
    if family == "context-update":
        extra.update(context_class=args.context.strip().upper(), context_relay=not args.no_relay)
    with _translate():
        scenario = ScenarioConfig(n_aircraft=args.aircraft, density=args.density, duration_s=args.duration, seed=args.seed, episodes=episodes, **extra)
        link = cell_link_model(args.link, args.impairment)  # the profile table campaigns use
        if args.range_m is not None:
            link = replace(link, range_m=args.range_m)
        faults = FaultConfig(rates=parse_fault_spec(args.faults, args.fault_rate))
        return TraceConfig(scenario=scenario, link=link, faults=faults, receivers=args.receivers)


def _check_output(path: str, force: bool) -> None:
    if path == "-":
        raise CliError("traces are written to a file, not standard output")
    fh = open_output(path, force=force)  # refuses an existing file without --force
    fh.close()


@contextlib.contextmanager
def _removed_on_failure(path: str) -> Iterator[None]:
    """Delete the (partly written) output ``path`` when the block fails."""
    try:
        yield
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(path)
        raise


# -- generate ---------------------------------------------------------------------


def run_generate(args: argparse.Namespace) -> int:
    import time

    from ..traces import generate_trace

    config = _build_config(args)
    _check_output(args.output, args.force)
    t0 = time.perf_counter()
    with _removed_on_failure(args.output), _translate(), _progress("generating", config.scenario.duration_s) as bar:
        result = generate_trace(config, args.output, progress=lambda t: bar(t))
    elapsed = time.perf_counter() - t0
    doc = {
        "output": args.output,
        "frames": result.frames,
        "transmitted": result.transmitted,
        "receivers": result.receivers,
        "byLabel": result.by_label,
        "seconds": round(elapsed, 3),
        "framesPerSecond": round(result.frames / elapsed, 1) if elapsed > 0 else None,
    }
    if args.json:
        emit_json(doc)
    else:
        out.print(f"wrote {escape(args.output)}: {result.frames} received frames ({result.transmitted} transmitted) in {elapsed:.1f} s")
        out.print("  " + ", ".join(f"{k} {v}" for k, v in result.by_label.items()))
    return int(ExitCode.OK)


# -- info -------------------------------------------------------------------------


def run_info(args: argparse.Namespace) -> int:
    from ..traces import read_metadata

    with input_path(args.trace, "trace") as path, _translate():
        meta, summary, stats = read_metadata(path)
    doc = {"trace": args.trace, "metadata": meta, "summary": summary, "statistics": stats}
    if args.json:
        emit_json(doc)
        return int(ExitCode.OK)
    scn, link = meta["scenario"], meta["link"]
    imp = link["impairment"]
    out.print(f"[bold]{escape(args.trace)}[/]  ({meta['format']})")
    out.print(f"  scenario   {scn['n_aircraft']} aircraft, {scn['density']} veh/km², {scn['duration_s']} s, seed {scn['seed']}, episodes {', '.join(scn['episodes']) or 'none'}")
    if scn.get("family"):
        extra = f", class {scn['context_class']}, relays {'on' if scn.get('context_relay', True) else 'off'}" if scn["family"] == "context-update" else ""
        out.print(f"  family     {scn['family']}{extra}")
    out.print(f"  link       {imp['name']} ({imp['mean_latency_ms']} ms / {imp['jitter_ms']} ms / {imp['loss'] * 100:g} %), range {link['range_m']} m")
    out.print(f"  model      {escape(_model_changes(link))}")
    rates = meta["faults"]["rates"]
    out.print(f"  faults     {', '.join(f'{k}={v}' for k, v in rates.items()) or 'none'}")
    out.print(f"  receivers  {', '.join(str(r) for r in meta['receivers'])}")
    if stats:
        out.print(f"  messages   {stats['messages']} in {stats['chunks']} chunks, {(stats['endNs'] - stats['startNs']) / 1e9:.1f} s")
    if summary:
        out.print(f"  frames     " + ", ".join(f"{k} {v}" for k, v in summary.get("frames", {}).items()))
    return int(ExitCode.OK)


def _model_changes(link: dict[str, Any]) -> str:
    """The link parameters that differ from the model's defaults (a calibrated
    trace shows its profile here), or "defaults" [TRC-023], [TRC-024]."""
    from ..traces import LinkModel
    from ..traces.link import STRUCTURE_DEFAULTS

    defaults = {**LinkModel().to_dict(), **STRUCTURE_DEFAULTS}
    changed = [
        f"{name}={value:g}" if isinstance(value, float) else f"{name}={value}"
        for name, value in link.items()
        if name not in ("impairment", "range_m") and name in defaults and value != defaults[name]
    ]
    return ", ".join(changed) if changed else "defaults"


# -- replay -----------------------------------------------------------------------


def _replay(path: str, authenticate: bool, deadline_ms: int = 250, verify_memo: bool = True) -> Any:
    from ..traces.replay import replay_trace

    with _translate(), _progress("replaying" + ("" if authenticate else " (no auth)"), None) as bar:
        return replay_trace(
            path, authenticate=authenticate, deadline_ms=deadline_ms, progress=lambda d, t: bar(d, t), verify_memo=verify_memo
        )


def run_replay(args: argparse.Namespace) -> int:
    if args.workers < 0:
        raise CliError("--workers must be >= 0")
    from ..perf import default_workers

    workers = args.workers or default_workers()
    with input_path(args.trace, "trace") as path:
        if workers == 1:
            result = _replay(path, not args.no_auth, args.deadline_ms, not args.no_verify_memo)
        else:
            from ..perf import replay_parallel

            with _translate(), err.status(f"replaying on {workers} processes" + ("" if not args.no_auth else " (no auth)")):
                result = replay_parallel(
                    [path], workers=workers, authenticate=not args.no_auth, deadline_ms=args.deadline_ms,
                    verify_memo=not args.no_verify_memo,
                )
    doc = result.to_dict()
    doc["trace"] = args.trace
    # chunks that failed their checks were skipped: the figures miss their frames [DEC-041]
    status = int(ExitCode.FAILURE if result.warnings else ExitCode.OK)
    for warning in result.warnings:
        err.print(f"[bold red]warning:[/] {escape(warning)}")
    if args.json:
        emit_json(doc)
        return status
    table = Table(title=f"{args.trace}: label x verdict" + ("" if result.authenticate else " (authentication disabled)"))
    # at 80 columns a long label or reason folds onto the next line, whole
    # (GENERATION_TIME_TOO_FAR_IN_PAST, not GENERATION_TIM...)
    for col in ("label", "ACCEPT", "DEGRADE", "REJECT", "as\nexpected", "main reason"):
        if col in ("label", "main reason"):
            table.add_column(col, overflow="fold", min_width=12 if col == "label" else 16)
        else:
            table.add_column(col, justify="right", no_wrap=True)
    for row in doc["byLabel"]:
        main = next(iter(row["reasons"].items()), ("", 0))
        table.add_row(row["label"], str(row["ACCEPT"]), str(row["DEGRADE"]), str(row["REJECT"]), f"{row['expected']}/{row['total']}", f"{main[0]} ({main[1]})")
    out.print(table)
    link = doc["link"]
    out.print(f"invalid messages rejected  {doc['invalidRejected']} / {doc['invalid']}")
    out.print(f"bad accepts                {doc['badAccepts']}" + (f"  ({', '.join(f'{k} {v}' for k, v in doc['badAcceptsByLabel'].items())})" if doc["badAccepts"] else ""))
    out.print(f"genuine rejected           {doc['genuineRejected']} / {doc['genuine']}")
    if result.authenticate:
        out.print(f"signature verifies         {doc['verifies']} counted by the stations, {result.verifies_computed} computed"
                  + ("" if args.no_verify_memo else " (one per transmission and receiver partition: TRC-067)"))

    def fmt(v: Any, unit: str = "") -> str:
        return "n/a" if v is None else f"{v}{unit}"

    out.print(f"PRR                        {fmt(link['prr'])} (ground truth within range), {fmt(link['prrSequence'])} (from sequence gaps)")
    out.print(f"latency                    mean {fmt(link['latencyMeanMs'], ' ms')}, p95 {fmt(link['latencyP95Ms'], ' ms')}")
    out.print(f"deadline-miss rate         {fmt(link['deadlineMissRate'])} (> {link['deadlineMs']} ms)")
    out.print(f"information age            {fmt(link['informationAgeMs'], ' ms')} (time average)")
    if "context" in doc:
        _print_context(doc["context"], fmt)
    for tag, row in doc.get("familyChecks", {}).items():  # scenario families [FAM-002]
        out.print(f"family tag {tag:<22} {row['consistent']} / {row['frames']} verdicts as {row['rule']} requires: {escape(row['requires'])}")
    return status


def _print_context(c: dict[str, Any], fmt: Callable[..., str]) -> None:
    """The context-update figures of a replay (spec/traces.md CTX-009, CTX-010)."""
    out.print(f"context updates            {c['affected']} (affected aircraft x revisions): strategic full {c['strategicFull']}, partial {c['strategicPartial']}, never {c['strategicNever']}")
    out.print(f"awareness time             strategic {fmt(c['awarenessStrategicMeanS'], ' s')}, V2V {fmt(c['awarenessV2vMeanS'], ' s')}, first of both {fmt(c['awarenessCombinedMeanS'], ' s')} (mean after the update)")
    out.print(f"V2V gain                   {fmt(c['v2vGainMeanS'], ' s')} earlier than strategic alone (mean over {c['v2vGainPaired']} strategically informed)")
    out.print(f"stale-validity window      {fmt(c['staleWindowStrategicMeanS'], ' s')} strategic alone, {fmt(c['staleWindowWithV2vMeanS'], ' s')} with V2V (changes and clears, to the trace end)")
    out.print(f"never informed             {fmt(c['neverInformedStrategicOnly'])} strategic alone, {fmt(c['neverInformedWithV2v'])} with V2V")
    out.print(f"station check              {c['stationAgree']} / {c['stationChecked']} receiver awareness times agree with the ground truth (station V2V mean {fmt(c['stationV2vMeanS'], ' s')})")


# -- export / import --------------------------------------------------------------


def run_export(args: argparse.Namespace) -> int:
    from ..traces import read_metadata
    from ..traces.pcap import export_capture

    foxglove = args.format == "foxglove" or (args.format is None and Path(args.output).suffix.lower() == ".mcap")
    if not foxglove:
        _check_output(args.output, args.force)
    with input_path(args.trace, "trace") as path:
        with _translate():
            read_metadata(path)
        if foxglove:
            return _export_foxglove(args, path)
        with _removed_on_failure(args.output), _translate():
            n = export_capture(path, args.output, format=args.format)
    if args.json:
        emit_json({"trace": args.trace, "output": args.output, "frames": n})
    else:
        out.print(f"wrote {escape(args.output)}: {n} frames")
    return int(ExitCode.OK)


def _export_foxglove(args: argparse.Namespace, trace: str) -> int:
    from ..foxglove import FoxgloveError, export_trace

    if args.output == "-":
        raise CliError("a Foxglove export is written to a file, not standard output")
    if Path(args.output).resolve() == Path(trace).resolve():
        raise CliError(f"{args.output}: is the input trace")
    with _translate(), _progress("exporting", None) as bar:
        try:
            got = export_trace(trace, args.output, force=args.force, progress=lambda n: bar(n, None))
        except FoxgloveError as exc:
            raise CliError(str(exc)) from None
    if args.json:
        emit_json({"trace": args.trace, "output": args.output, "format": "foxglove", **got})
    else:
        out.print(
            f"wrote {escape(args.output)}: {got['frames']} frames at {len(got['receivers'])} receivers, "
            f"{got['shown']} transmissions shown, {got['messages']} Foxglove messages"
        )
    return int(ExitCode.OK)


def run_import(args: argparse.Namespace) -> int:
    from ..traces import read_metadata
    from ..traces.pcap import import_capture

    meta = None
    if args.metadata_from:
        with _translate():
            meta = read_metadata(args.metadata_from)[0]
    if args.capture != "-" and not Path(args.capture).is_file():
        raise CliError(f"{args.capture}: no such file")
    _check_output(args.output, args.force)
    with input_path(args.capture, "capture") as path, _removed_on_failure(args.output), _translate():
        n = import_capture(path, args.output, metadata=meta)
    if args.json:
        emit_json({"capture": args.capture, "output": args.output, "frames": n})
    else:
        out.print(f"wrote {escape(args.output)}: {n} frames")
    return int(ExitCode.OK)


# -- integrity --------------------------------------------------------------------

INTEGRITY_FAULTS = ("spoof", "replay", "mixed")
INTEGRITY_DENSITIES = (50.0, 150.0)


def integrity_rows(paths: list[str]) -> list[dict[str, Any]]:
    """One row per trace: its fault families and density, invalid messages
    rejected and bad accepts with authentication, bad accepts without."""
    from ..traces import read_metadata

    rows = []
    for path in paths:
        with _translate():
            meta = read_metadata(path)[0]
        on = _replay(path, True)
        off = _replay(path, False)
        rows.append(
            {
                "trace": path,
                "faults": ",".join(meta["faults"]["rates"]) or "none",
                "density": meta["scenario"]["density"],
                "impairment": meta["link"]["impairment"]["name"],
                "frames": on.frames,
                "invalid": on.invalid,
                "authInvalidRejected": on.invalid_rejected,
                "authBadAccepts": on.bad_accepts,
                "noAuthInvalidRejected": off.invalid_rejected,
                "noAuthBadAccepts": off.bad_accepts,
            }
        )
    return rows


def run_integrity(args: argparse.Namespace) -> int:
    from ..traces import FaultConfig, LinkModel, ScenarioConfig, TraceConfig, generate_trace, impairment_class

    paths = list(args.traces)
    generated = not paths
    if paths.count("-") > 1:
        raise CliError("-: standard input can hold one trace, given twice")
    with contextlib.ExitStack() as stack:
        if "-" in paths:
            paths[paths.index("-")] = stack.enter_context(input_path("-", "trace"))
        if generated:  # the traces live only as long as this block
            tmp = stack.enter_context(tempfile.TemporaryDirectory(prefix="v2v-integrity-"))
            with _translate():
                link = LinkModel(impairment=impairment_class(args.impairment))
                for fam in INTEGRITY_FAULTS:
                    for density in INTEGRITY_DENSITIES:
                        cfg = TraceConfig(
                            scenario=ScenarioConfig(n_aircraft=args.aircraft, density=density, duration_s=args.duration, seed=args.seed),
                            link=link,
                            faults=FaultConfig(rates={fam: args.rate}),
                        )
                        path = os.path.join(tmp, f"{fam}-{int(density)}.mcap")
                        with _progress(f"generating {fam} @ {density:g}", args.duration) as bar:
                            generate_trace(cfg, path, progress=lambda t: bar(t))
                        paths.append(path)
        rows = integrity_rows(paths)
    if generated:
        for row in rows:
            row["trace"] = None
    else:  # the names given (- for standard input), not a spool file's
        for row, name in zip(rows, args.traces):
            row["trace"] = name
    failed = any(row["authBadAccepts"] for row in rows)
    if args.json:
        emit_json({"rows": rows, "ok": not failed})
    else:
        table = Table(title="Integrity under attack")
        for col in ("fault", "veh/km²", "invalid", "auth: rejected", "auth: bad accepts", "no auth: bad accepts"):
            table.add_column(col, justify="left" if col == "fault" else "right")
        for row in rows:
            table.add_row(
                row["faults"], f"{row['density']:g}", str(row["invalid"]),
                f"{row['authInvalidRejected']} ({100 * row['authInvalidRejected'] / max(row['invalid'], 1):.1f} %)",
                str(row["authBadAccepts"]),
                f"{row['noAuthBadAccepts']} ({100 * row['noAuthBadAccepts'] / max(row['invalid'], 1):.1f} %)",
            )  # fmt: skip
        out.print(table)
    return int(ExitCode.FAILURE if failed else ExitCode.OK)
