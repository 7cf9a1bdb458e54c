"""``v2v campaign``: parameter sweeps (run, report, built-in examples)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from ._common import CliError, ExitCode, emit_json, err, input_path, out, progress_bar

HELP = "run parameter sweeps (campaigns) and report them with confidence intervals"

DESCRIPTION = """\
A campaign is a TOML file naming a grid (scenario families x densities x
impairment classes x fault mixes x authentication on/off x seeds) and the task
run on each of its cells: 'replay' (generate a trace for the cell and replay
it through the reference station), 'conformance' (run the conformance suite
against an IUT command) or 'congestion' (generate the cell's scenario with
congestion-aware prioritisation off and on, spec/congestion.md, and give both
arms' figures and their paired differences d_*).  See spec/campaigns.md, and
`v2v campaign example` for ready-made files.

  run     run the cells not yet in the results table, appending one CSV row
          per run as it finishes [CMP-003]; run it again to resume after an
          interruption
  report  per-cell means with 95 % Student-t intervals, seed-matched paired
          comparisons, and PNG plots [CMP-005]
  example print a built-in campaign file
"""

RUN_EPILOG = """\
examples:
  v2v campaign run --example smoke -o smoke.csv        a few seconds, built in
  v2v campaign run my.toml -o my.csv --workers 8       a local process pool
  v2v campaign run my.toml -o my.csv --scheduler tcp://10.0.0.5:8786
                                                       on a Dask cluster
  v2v campaign run my.toml -o my.csv                   again: resumes, runs only missing cells
  v2v campaign run my.toml -o my.csv --dry-run         the cells, and how many are done

The results table is its own checkpoint: Ctrl-C (or a lost machine) leaves
every finished row, and the same command runs only the rest.  A table written
under a different spec is refused: --force keeps its rows whose cell keys are
in this grid (a key names every parameter of its run) and goes on, --new
starts it over.  A replay key ends with a fingerprint of the link model's
values (link...): rows that ran with other values of their profile (it was
recalibrated since, or another toolkit version wrote them) are stale; their
cells run again, the run says how many, and the old rows stay in the table
(the report counts the new ones).  Exit status: 0 all runs ok, 1 some runs failed (their rows
say why; --retry-errors runs them again), 2 bad usage, 130 interrupted.
"""

REPORT_EPILOG = """\
examples:
  v2v campaign report my.csv                     tables of means and paired differences
  v2v campaign report my.csv --json > my.json    the same, for machines
  v2v campaign report my.csv -o figures/         and PNG plots in figures/
  v2v campaign report my.csv --compare fault:none:spoof --compare auth:true:false

Paired comparisons match runs on the seed and every other factor and report
the mean of the differences B - A with its t interval.  Tables and plots
share one aggregation whose replicates are the seeds: a plot's point that
pools other factors (authentication on and off, say) averages each seed's
runs over them first, never counting them as independent runs [CMP-007].
The results table can come from standard input (-).  Unasked, the report
compares authentication on versus off and the lowest impairment class with
each other one, when the table has them.
"""

EXAMPLE_EPILOG = """\
examples:
  v2v campaign example --list                    the built-in campaigns
  v2v campaign example paper-envelope > env.toml a file to edit
"""


#: The metrics the printed report shows unless --metrics says otherwise.
HEADLINE_METRICS = (
    "prr", "latency_p95_ms", "deadline_miss_rate", "rejected", "bad_accepts",
    "passed", "failed", "errors",
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "campaign",
        help=HELP,
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    csub = p.add_subparsers(title="subcommands", metavar="SUBCOMMAND")

    r = csub.add_parser(
        "run",
        help="run (or resume) a campaign into a results table",
        description="Run the cells of a campaign that the results table lacks [CMP-003].",
        epilog=RUN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("spec", nargs="?", help="campaign file (TOML), or - for standard input")
    r.add_argument("--example", metavar="NAME", help="run a built-in campaign instead of SPEC")
    r.add_argument("-o", "--output", metavar="RESULTS.csv", help="results table (default: NAME.csv, NAME from [campaign])")
    r.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the number of cores)")
    r.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask scheduler at ADDRESS (tcp://host:port)")
    r.add_argument("--force", action="store_true", help="keep the rows of a table written under another spec and go on")
    r.add_argument("--new", action="store_true", help="discard the table's rows and start over")
    r.add_argument("--retry-errors", action="store_true", help="run again the cells whose rows are errors")
    r.add_argument("--dry-run", action="store_true", help="list the cells and which are done; run nothing")
    r.add_argument("--json", action="store_true", help="print the summary as JSON")
    r.set_defaults(func=run_run)

    rep = csub.add_parser(
        "report",
        help="means with confidence intervals, paired comparisons, plots",
        description="Aggregate a results table [CMP-005].",
        epilog=REPORT_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    rep.add_argument("results", help="results table (CSV) written by v2v campaign run, or - for standard input")
    rep.add_argument("--json", action="store_true", help="machine-readable output")
    rep.add_argument("-o", "--output", metavar="DIR", help="write PNG plots into DIR")
    rep.add_argument("--force", action="store_true", help="overwrite existing plots in DIR")
    rep.add_argument(
        "--compare", action="append", default=[], metavar="FACTOR:A:B",
        help="a paired comparison of level B against level A of FACTOR (repeatable)",
    )
    rep.add_argument("--no-default-comparisons", action="store_true", help="only the --compare comparisons")
    rep.add_argument(
        "--metrics", metavar="M1,M2",
        help="only these metric columns (default: the headline metrics in tables, all numeric ones in JSON)",
    )
    rep.add_argument("--strata", action="store_true", help="also print each comparison per stratum (JSON always has them)")
    rep.add_argument("--confidence", type=float, default=0.95, metavar="C", help="confidence level (default 0.95)")
    rep.set_defaults(func=run_report)

    ex = csub.add_parser(
        "example",
        help="print a built-in campaign file",
        epilog=EXAMPLE_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ex.add_argument("name", nargs="?", help="example name")
    ex.add_argument("--list", action="store_true", help="list the built-in campaigns")
    ex.set_defaults(func=run_example)

    p.set_defaults(func=lambda args: _help(p))


def _help(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return int(ExitCode.USAGE)


# -- run ---------------------------------------------------------------------


def _load(args: argparse.Namespace) -> Any:
    from ..campaign import examples
    from ..campaign.spec import CampaignSpecError, load_spec, parse_spec

    try:
        if args.example is not None:
            if args.spec is not None:
                raise CliError("give either SPEC or --example NAME, not both")
            return parse_spec(examples.text(args.example), source=f"example {args.example}")
        if args.spec is None:
            raise CliError("give a campaign file (or - for standard input), or --example NAME")
        if args.spec == "-":
            return parse_spec(sys.stdin.read(), source="<stdin>")
        return load_spec(args.spec)
    except CampaignSpecError as exc:
        raise CliError(str(exc)) from None
    except KeyError as exc:
        raise CliError(str(exc.args[0])) from None


def _backend(args: argparse.Namespace) -> Any:
    from ..campaign.backends import BackendError, DaskBackend, LocalBackend

    try:
        if args.scheduler:
            if args.workers is not None:
                raise CliError("--workers is for the local pool; a Dask cluster has its own workers")
            return DaskBackend(args.scheduler)
        return LocalBackend(args.workers)
    except BackendError as exc:
        raise CliError(str(exc)) from None


def run_run(args: argparse.Namespace) -> int:
    from ..campaign.results import ResultsError
    from ..campaign.runner import run_campaign

    if args.force and args.new:
        raise CliError("--force keeps the table's rows and --new discards them: give one")
    spec = _load(args)
    output = args.output or f"{spec.name}.csv"
    if args.dry_run:
        return _dry_run(spec, output, args)
    backend = _backend(args)
    progress: Any = None
    task_id: Any = None

    def on_start(summary: Any) -> None:
        nonlocal progress, task_id
        notes = []
        if summary.dropped_partial:
            notes.append("dropped a half-written last row")
        if summary.other_specs:
            notes.append(f"keeps rows of other specs {', '.join(summary.other_specs)} (--force)")
        if summary.stale:
            err.print(_stale_note(summary.stale_rows, summary.stale, summary.stale_unfingerprinted, output))
        err.print(
            f"campaign {spec.name}: {summary.cells} cells, {summary.skipped} already done, "
            f"{summary.cells - summary.skipped} to run on {summary.backend} -> {output}"
            + (f" ({'; '.join(notes)})" if notes else "")
        )
        if err.is_terminal and summary.cells > summary.skipped:
            from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

            progress = progress_bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
            progress.start()
            task_id = progress.add_task("running", total=summary.cells - summary.skipped)

    def on_row(cell: Any, row: dict[str, Any]) -> None:
        if row.get("status") != "ok":
            msg = f"[yellow]run failed:[/] {cell.key}: {row.get('error', '')}"
            (progress.console if progress else err).print(msg, markup=True, highlight=False)
        if progress is not None:
            progress.advance(task_id)

    try:
        summary = run_campaign(
            spec, output, backend, force=args.force, new=args.new, retry_errors=args.retry_errors,
            on_start=on_start, on_row=on_row,
        )
    except ResultsError as exc:
        raise CliError(str(exc)) from None
    finally:
        if progress is not None:
            progress.stop()
        backend.close()

    if args.json:
        emit_json(summary.as_dict())
    if summary.interrupted:
        err.print(
            f"interrupted: {summary.skipped + summary.ran} of {summary.cells} runs are in {output}; "
            "run the same command again to resume"
        )
        return int(ExitCode.INTERRUPTED)
    if not args.json:
        err.print(
            f"done: ran {summary.ran} runs in {summary.elapsed_s:.1f} s ({summary.errors} failed), "
            f"{summary.skipped} were already done; report with: v2v campaign report {output}"
        )
    return int(ExitCode.FAILURE if summary.errors else ExitCode.OK)


def _stale_note(rows: int, cells: int, unfingerprinted: int, output: str, *, dry: bool = False) -> str:
    """What a run (or --dry-run) says about stale rows [CMP-006]."""
    why = []
    if rows - unfingerprinted:
        why.append(
            f"{rows - unfingerprinted} ran with other values of their link profile than this toolkit's "
            "(the profile was recalibrated since, or another toolkit version wrote them)"
        )
    if unfingerprinted:
        why.append(
            f"{unfingerprinted} {'carry' if unfingerprinted != 1 else 'carries'} no link fingerprint "
            f"(a toolkit from before rows had one wrote {'them' if unfingerprinted != 1 else 'it'}), "
            "so the link-model values they ran with are unknown"
        )
    verb = "would run" if dry else ("run" if cells != 1 else "runs")
    return (
        f"{output} has {rows} stale row{'s' if rows != 1 else ''}: {'; '.join(why)}. "
        f"Their {cells} cell{'s' if cells != 1 else ''} {verb} again under this toolkit's values; "
        "the stale rows stay in the file (the report counts the new ones)."
    )


def _dry_run(spec: Any, output: str, args: argparse.Namespace) -> int:
    from ..campaign.results import ResultsError, Resume, read_results

    done: set[str] = set()
    resume = Resume()
    if Path(output).exists():
        try:
            _, rows = read_results(output, dedupe=False)
        except ResultsError as exc:
            raise CliError(str(exc)) from None
        # what a run would skip (Resume.done: --retry-errors runs error rows again)
        mine = [r for r in rows if r["spec"] == spec.fingerprint() or args.force]
        resume = Resume(rows=mine)
        done = resume.done(retry_errors=args.retry_errors)
    cells = spec.cells()
    stale = resume.stale([c for c in cells if c.key not in done])
    if args.json:
        emit_json({
            "spec": spec.fingerprint(),
            "results": output,
            "cells": [{"key": c.key, "done": c.key in done, "stale": c.key in stale.keys} for c in cells],
        })
        return int(ExitCode.OK)
    for c in cells:
        out.print(("done  " if c.key in done else "stale " if c.key in stale.keys else "todo  ") + c.key)
    n_done = sum(c.key in done for c in cells)
    if stale:
        err.print(_stale_note(stale.rows, stale.cells, stale.unfingerprinted, output, dry=True))
    err.print(
        f"{len(cells)} cells, {n_done} done, {len(cells) - n_done} to run"
        + (f" ({stale.cells} of them stale)" if stale else "")
        + f" (spec {spec.fingerprint()})"
    )
    return int(ExitCode.OK)


# -- report ------------------------------------------------------------------


def _parse_level(text: str, levels: list[Any]) -> Any:
    for v in levels:
        if isinstance(v, bool):
            if text.lower() in (("true", "on", "yes", "1") if v else ("false", "off", "no", "0")):
                return v
        elif isinstance(v, (int, float)):
            try:
                if float(text) == float(v):
                    return v
            except ValueError:
                pass
        elif str(v) == text:
            return v
    raise CliError(f"--compare: level {text!r} is not in the table (levels: {', '.join(map(str, levels))})")


def run_report(args: argparse.Namespace) -> int:
    from ..campaign import stats
    from ..campaign.plots import PlotError, make_plots
    from ..campaign.results import ResultsError, read_results, stale_link

    if not 0 < args.confidence < 1:
        raise CliError(f"--confidence must be between 0 and 1, got {args.confidence}")
    try:
        with input_path(args.results, "results table") as path:
            header, rows = read_results(path)
    except ResultsError as exc:
        raise CliError(str(exc).replace(path, args.results) if args.results == "-" else str(exc)) from None
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    cache: dict[Any, Any] = {}
    stale = sum(stale_link(r, cache) for r in ok)  # ran with other link-profile values [CMP-006]
    metrics = stats.metric_columns(header, ok)
    # Tables for people show the headline metrics; JSON has every one.
    shown = [m for m in HEADLINE_METRICS if m in metrics] or metrics
    if args.metrics:
        wanted = [m.strip() for m in args.metrics.split(",") if m.strip()]
        unknown = [m for m in wanted if m not in metrics]
        if unknown:
            raise CliError(f"--metrics: no numeric column {', '.join(unknown)} (columns: {', '.join(metrics)})")
        metrics = shown = wanted
    if not ok:
        raise CliError(f"{args.results}: no successful runs to report ({len(failed)} failed)", ExitCode.FAILURE)

    comparisons: list[tuple[str, Any, Any]] = [] if args.no_default_comparisons else stats.default_comparisons(ok)
    for text in args.compare:
        parts = text.split(":")
        if len(parts) != 3:
            raise CliError(f"--compare {text!r}: expected FACTOR:A:B, e.g. auth:true:false")
        factor = parts[0]
        if factor not in stats.FACTORS:
            raise CliError(f"--compare {text!r}: unknown factor {factor!r} (factors: {', '.join(stats.FACTORS)})")
        levels = stats.levels(ok, factor)
        comparisons.append((factor, _parse_level(parts[1], levels), _parse_level(parts[2], levels)))

    # Report cells are grid points without the seed; factors constant over
    # the whole table are left out of the printed tables (not of the JSON).
    varying = [f for f in stats.FACTORS if len(stats.levels(ok, f)) > 1]
    cells = stats.summarize(ok, metrics, confidence=args.confidence)
    compared = [c for (f, a, b) in comparisons for c in stats.compare(ok, f, a, b, metrics, confidence=args.confidence)]

    plots: list[Path] = []
    if args.output:
        try:
            plots = make_plots(ok, args.output, force=args.force, confidence=args.confidence)
        except PlotError as exc:
            raise CliError(str(exc)) from None

    if args.json:
        emit_json({
            "results": args.results,
            "runs": len(rows),
            "ok": len(ok),
            "failed": len(failed),
            "stale_link": stale,
            "confidence": args.confidence,
            "metrics": metrics,
            "factors": list(stats.FACTORS),
            "cells": [
                {**{f: c[f] for f in stats.FACTORS}, "runs": c["runs"],
                 "metrics": {m: _jsonable(e.as_dict()) for m, e in c["metrics"].items()}}
                for c in cells
            ],
            "comparisons": [_jsonable(c.as_dict()) for c in compared],
            "plots": [str(p) for p in plots],
        })
        return int(ExitCode.OK)

    _print_cells(cells, varying, shown, args.confidence)
    _print_comparisons([c for c in compared if c.metric in shown], args.confidence, strata=args.strata)
    if failed:
        err.print(f"{len(failed)} failed runs left out (status error; see their 'error' column)")
    if stale:
        err.print(_stale_report_note(stale, len(ok)))
    for p in plots:
        err.print(f"wrote {p}")
    if args.output and not plots:
        err.print(f"no figure written to {args.output}: the table has none of the plotted metrics "
                  "(PRR, latency, deadline misses, the congestion differences, the context gain and awareness, "
                  "rejections, bad accepts)")
    return int(ExitCode.OK)


def _stale_report_note(stale: int, ok: int) -> str:
    return (
        f"{stale} of the {ok} runs reported are stale: they ran with other values of their link profile "
        "than this toolkit's (recalibrated since, or written by another toolkit version), or do not say "
        "which; v2v campaign run with the same campaign file and table runs them again [CMP-006]"
    )


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_jsonable(v) for v in obj]
    return obj


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    a = abs(x)
    if a != 0 and (a < 0.001 or a >= 1e6):
        return f"{x:.3g}"
    if a >= 100:
        return f"{x:.1f}"
    return f"{x:.3f}"


def _fmt_est(e: Any) -> str:
    if e.mean is None:
        return "-"
    if e.ci_low is None:
        return f"{_fmt(e.mean)} (n=1)"
    return f"{_fmt(e.mean)} ±{_fmt(e.half_width)}"


def _print_cells(cells: list[dict[str, Any]], varying: list[str], metrics: list[str], confidence: float) -> None:
    from rich import box
    from rich.table import Table

    # Readable at 80 columns: no vertical rules, a header word per line (the
    # column names of the table and the JSON, split at "_", never cut), the
    # interval under its mean, rows told apart by shading.
    t = Table(
        title=f"per-cell means ± {confidence:.0%} t-interval half-width", title_justify="left",
        box=box.SIMPLE_HEAD, row_styles=["", "dim"], pad_edge=False, show_edge=False, padding=(0, 1), collapse_padding=True,
    )
    for f in varying:
        t.add_column(_header(f), no_wrap=True)
    t.add_column("runs", justify="right", no_wrap=True)
    for m in metrics:
        t.add_column(_header(m), justify="right", no_wrap=True)
    for c in cells:
        t.add_row(*[_level(c[f]) for f in varying], str(c["runs"]), *[_fmt_est(c["metrics"][m]).replace(" ", "\n", 1) for m in metrics])
    out.print(t)


def _header(name: str) -> str:
    """A column name on as many lines as it has words (``deadline_miss_rate``
    is three short lines): narrow columns, and the name whole."""
    return name.replace("_", "\n")


def _level(v: Any) -> str:
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, float) and v == int(v):
        return str(int(v))
    return str(v)


def _print_comparisons(compared: list[Any], confidence: float, *, strata: bool) -> None:
    from rich import box
    from rich.table import Table

    if not compared:
        return
    t = Table(
        title=f"paired comparisons (B - A, runs matched on seed and every other factor; {confidence:.0%} t-interval)",
        title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False, show_edge=False, padding=(0, 1), collapse_padding=True,
    )
    for col in ("factor", "A", "B", "metric"):
        t.add_column(col, overflow="fold")
    if strata:
        t.add_column("stratum", overflow="fold")
    for col in ("pairs", "mean\ndiff", "interval"):
        t.add_column(col, justify="right", no_wrap=col != "interval")
    for c in compared:
        if c.stratum is not None and not strata:
            continue
        e = c.estimate
        interval = "-" if e.ci_low is None else f"[{_fmt(e.ci_low)},\N{NO-BREAK SPACE}{_fmt(e.ci_high)}]"
        row = [c.factor, _level(c.a), _level(c.b), c.metric]
        if strata:
            row.append("all" if c.stratum is None else " ".join(f"{k}={_level(v)}" for k, v in c.stratum.items()))
        row += [str(e.n), _fmt(e.mean), interval]
        t.add_row(*row)
    out.print(t)


# -- example -----------------------------------------------------------------


def run_example(args: argparse.Namespace) -> int:
    from ..campaign import examples

    if args.list or args.name is None:
        for name, summary in examples.available().items():
            out.print(f"{name:<16} {summary}")
        return int(ExitCode.OK)
    try:
        sys.stdout.write(examples.text(args.name))
    except KeyError as exc:
        raise CliError(str(exc.args[0])) from None
    return int(ExitCode.OK)

