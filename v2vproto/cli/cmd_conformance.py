"""``v2v conformance``: list the conformance cases and run them against an
implementation under test (spec/iut-protocol.md)."""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import threading
from typing import Any

from rich.markup import escape

from ._common import CliError, ExitCode, check_output, emit_json, err, out, progress_bar, write_output

HELP = "list, run and fuzz the conformance cases against an implementation under test, replay findings, mutation analysis"

DESCRIPTION = """\
The conformance suite: cases tied to the spec's rule IDs, each a
deterministic trace of IUT-protocol requests with the reference oracle's
answers (spec/iut-protocol.md).

  list   the cases (a dry run: nothing is started)
  run    run them against an IUT adapter, started as a command (--iut) or
         already listening on TCP (--iut-tcp)
  fuzz   send it mutated and adversarial frames; report accepted invalid
         frames, missed expiries, crashes and hangs, with reproducers;
         --differential compares every answer whole with the oracle's
  replay send a fuzz reproducer to an IUT again: REPRODUCES or FIXED
  mutate mutation analysis: how many bugs planted in the reference the
         suite catches (needs pip install 'v2vproto[mutation]')

Case IDs are <RULE>-<letters>, the rule being the one the case is mainly
about and the letters numbering its cases: a to z, then aa, ab, ... (e.g.
RPL-001-a, PKI-001-aa); -k selects by ID (a whole ID selects that case
only), glob, family or rule ID.
"""

LIST_EPILOG = """\
examples:
  v2v conformance list                       every case
  v2v conformance list -k replay             one family
  v2v conformance list -k 'SEC-*' --json     as JSON, one object per case
  v2v conformance list -k RPL-001-a --steps --json   a case's whole trace
  v2v conformance list -k pinning --steps    each step and the answer it states
"""

RUN_EPILOG = """\
examples:
  v2v conformance run --iut "v2v iut"                       the reference IUT
  v2v conformance run --iut "v2v iut --fault no-replay-check"   a faulty one
  v2v conformance run --iut "python my_adapter.py" -k security --junit out.xml
  v2v conformance run --iut-tcp 127.0.0.1:7700 --json report.json --html report.html

verdicts: PASS, FAIL, NON-STRICT (right verdict, other reason; FAIL with
--strict), INCONCLUSIVE (a preamble went wrong), ERROR (the adapter crashed,
hung or broke the protocol: it is restarted and the run goes on),
UNSUPPORTED (needs a capability the IUT does not declare).

Report files are written when the run has finished, each whole (temp file
and rename); Ctrl-C or SIGTERM ends the case in progress, stops the adapters
and writes no report (an existing file stays as it was).  An adapter answer
that breaks the protocol (not JSON, not UTF-8, longer than 4 MiB, nested
deeper than 64, a list where a value belongs) is an ERROR for that case.

exit status: 0 when no case is FAIL, ERROR or INCONCLUSIVE; 1 otherwise;
2 on bad usage or when the IUT cannot start at all (one line, with the
adapter's standard error); 130 on Ctrl-C, 143 on SIGTERM.
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("conformance", help=HELP, description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    csub = p.add_subparsers(title="subcommands", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda a: (p.print_help(), ExitCode.USAGE)[1])

    lp = csub.add_parser("list", help="list the cases (dry run)", epilog=LIST_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    _selection(lp)
    lp.add_argument("--json", action="store_true", help="one JSON object per case on standard output")
    lp.add_argument("--steps", action="store_true", help="each case's steps, each with the answer it states (with --json: the whole trace and the oracle's answers)")
    lp.set_defaults(func=run_list)

    rp = csub.add_parser("run", help="run the cases against an IUT", epilog=RUN_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    target = rp.add_mutually_exclusive_group(required=True)
    target.add_argument("--iut", metavar="CMD", help="the adapter command, e.g. \"v2v iut\" (split like a shell would)")
    target.add_argument("--iut-tcp", metavar="HOST:PORT", help="connect to an adapter already listening on TCP")
    _selection(rp)
    rp.add_argument("--timeout", type=float, default=30.0, metavar="S", help="per-case timeout in seconds (default 30)")
    rp.add_argument("--request-timeout", type=float, default=5.0, metavar="S", help="per-request timeout in seconds (default 5)")
    rp.add_argument("--strict", action="store_true", help="a different reason code is a FAIL, not NON-STRICT")
    rp.add_argument("--junit", metavar="FILE", help="write a JUnit XML report")
    rp.add_argument("--json", metavar="FILE", dest="json_file", help="write the JSON report (- for standard output)")
    rp.add_argument("--html", metavar="FILE", help="write an HTML report")
    rp.add_argument("--force", action="store_true", help="overwrite existing report files")
    rp.add_argument("--no-progress", action="store_true", help="no progress bar")
    rp.add_argument("--workers", type=int, default=0, metavar="N", help="IUT processes running cases side by side; 0 = all cores (default) with --iut, always 1 with --iut-tcp")
    rp.add_argument("--show-passed", action="store_true", help="list passed cases in the summary too")
    rp.set_defaults(func=run_run)

    fp = csub.add_parser("fuzz", help="fuzz an IUT with mutated and adversarial frames", epilog=FUZZ_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    ftarget = fp.add_mutually_exclusive_group(required=True)
    ftarget.add_argument("--iut", metavar="CMD", help="the adapter command, e.g. \"v2v iut\"")
    ftarget.add_argument("--iut-tcp", metavar="HOST:PORT", help="connect to an adapter already listening on TCP")
    fp.add_argument("--out", metavar="DIR", default="conformance-fuzz", help="where reproducers go (default ./conformance-fuzz; written only for findings)")
    fp.add_argument("--seed", type=int, default=0, help="scenario seed (default 0): the same seed, the same frames")
    fp.add_argument("--count", type=int, default=500, metavar="N", help="scenarios to run (default 500)")
    fp.add_argument("--time-budget", type=float, default=None, metavar="S", help="stop after S seconds even if --count is not reached")
    fp.add_argument("--request-timeout", type=float, default=5.0, metavar="S", help="per-request timeout in seconds; no answer is a hang (default 5)")
    fp.add_argument("--json", action="store_true", help="the report as JSON on standard output (the summary goes to standard error)")
    fp.add_argument("--differential", action="store_true", help="compare every answer whole with the oracle (verdict, reason, authority, tables, transmitted frames) and grade each difference: security, safety, strictness, reason (the CI profile)")
    fp.set_defaults(func=run_fuzz)

    yp = csub.add_parser("replay", help="send a fuzz reproducer to an IUT again and grade its answers", epilog=REPLAY_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    yp.add_argument("file", metavar="FILE", help="a reproducer written by v2v conformance fuzz (its .json or .ndjson)")
    ytarget = yp.add_mutually_exclusive_group(required=True)
    ytarget.add_argument("--iut", metavar="CMD", help="the adapter command, e.g. \"v2v iut\"")
    ytarget.add_argument("--iut-tcp", metavar="HOST:PORT", help="connect to an adapter already listening on TCP")
    yp.add_argument("--request-timeout", type=float, default=5.0, metavar="S", help="per-request timeout in seconds (default 5)")
    yp.add_argument("--json", action="store_true", help="one JSON document: every request, both answers, the grade")
    yp.set_defaults(func=run_replay)

    mp = csub.add_parser("mutate", help="mutation analysis of the reference: the suite's power", description=MUTATE_DESCRIPTION, epilog=MUTATE_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    mp.add_argument("--sample", type=int, default=None, metavar="N", help="run N mutants drawn with --seed (default: every mutant)")
    mp.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    mp.add_argument("--file", action="append", default=[], metavar="GLOB", help="only mutants of files matching GLOB (e.g. '*/replay.py'); repeatable")
    mp.add_argument("--mutant", action="append", default=[], metavar="ID", help="only the mutant(s) with this ID (or ID prefix), as the report shows it; repeatable")
    _selection(mp)
    mp.add_argument("--min-score", type=float, default=0.95, metavar="F", help="exit 1 below this score, killed / non-equivalent (default 0.95)")
    mp.add_argument("--list", action="store_true", help="list the mutants without running them")
    mp.add_argument("--json", metavar="FILE", dest="json_file", help="write the JSON report (- for standard output)")
    mp.add_argument("--force", action="store_true", help="overwrite an existing report file")
    mp.add_argument("--show", type=int, default=40, metavar="N", help="survivors listed in the summary (default 40)")
    mp.add_argument("--no-progress", action="store_true", help="no progress bar")
    mp.add_argument("--verbose", action="store_true", help="one line per mutant on standard error as it is judged")
    mp.set_defaults(func=run_mutate)


MUTATE_DESCRIPTION = """\
Mutation analysis of the reference implementation: plant one realistic bug at
a time (cosmic-ray's operators: a boundary, an off-by-one, a sign, a
negation, a wrong connective, a skipped loop) in the station, the
receive-side security checks and the reference adapter's transmit side, and
run the suite against each mutant in this process.  The expected answers are
fixed before any code is mutated and only the IUT runs the mutant, never the
oracle.  A mutant is killed when a case fails against it (strictly: another
reason code counts), equivalent when conformance/mutation_equivalents.toml
says why no case can tell it apart, survived otherwise.
"""

MUTATE_EPILOG = """\
examples:
  v2v conformance mutate                              every mutant (minutes)
  v2v conformance mutate --sample 40 --seed 1         a bounded sample (CI)
  v2v conformance mutate --file '*/replay.py' --json mutants.json
  v2v conformance mutate --list --file '*/degrade.py' the mutants, not run

exit status: 0 when the score (killed / non-equivalent mutants) is at least
--min-score, 1 below it, 2 on bad usage or without cosmic-ray.
"""


FUZZ_EPILOG = """\
examples:
  v2v conformance fuzz --iut "v2v iut"                         expect no findings
  v2v conformance fuzz --iut "v2v iut --fault no-signature-check" --out findings/
  v2v conformance fuzz --iut "python my_adapter.py" --seed 7 --count 5000 --time-budget 600 --json

Every scenario (reset, configure, a few rx / tick steps) also runs through the
in-process reference oracle; a finding is an rx the oracle REJECTs and the IUT
accepts, a tick where the IUT misses an expiry the oracle reports, a crash, a
hang or a protocol violation.  Each is saved as a JSON reproducer in --out.

With --differential (the CI profile) every answer is compared whole with the
oracle's and a difference is a finding graded security (accepted what must
be rejected), safety (full authority where degraded was due, a missed
expiry, a wrong transmitted frame), strictness (rejected what must be
accepted) or reason (the right verdict, another reason); it adds degraded
beacons and transmit triggers to the scenarios and reads both tables after
each.  Replay a finding with: v2v conformance replay FILE --iut CMD.

A progress bar (scenarios, findings) is drawn on standard error when it is
a terminal.

exit status: 0 with no findings, 1 with findings, 2 on bad usage or when the
IUT cannot start at all (one line, with the adapter's standard error).
"""

REPLAY_EPILOG = """\
examples:
  v2v conformance replay findings/0001-security-replay-s3.json --iut "v2v iut --fault no-replay-check"
  v2v conformance replay findings/0001-security-replay-s3.json --iut "python my_adapter.py" --json
  cat findings/0001-security-replay-s3.ndjson | v2v iut     the raw requests, straight into an adapter

Every request of the reproducer goes to the IUT and to a fresh reference
oracle; each answer pair is graded as v2v conformance fuzz --differential
grades it.

exit status: 0 when the IUT now answers as the oracle does, 1 when the
finding reproduces, 2 on bad usage (an unreadable reproducer, no IUT).
"""


def _selection(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "-k",
        dest="select",
        action="append",
        default=[],
        metavar="PATTERN",
        help="select cases by ID, glob (e.g. 'RPL-*'), family or rule ID; repeatable; 'not PATTERN' excludes",
    )


def _cases(args: argparse.Namespace) -> list[Any]:
    from conformance.cases import catalog
    from conformance.runner import select_cases

    cases = catalog()
    chosen = select_cases(cases, args.select)
    if not chosen:
        raise CliError(f"no case matches {' '.join(args.select)!r} (see v2v conformance list)")
    return chosen


def run_list(args: argparse.Namespace) -> int:
    cases = _cases(args)
    if args.json:
        for c in cases:
            emit_json(c.describe() if args.steps else c.summary())
        return ExitCode.OK
    if args.steps:
        from conformance.cases.expect import describe_step

        for c in cases:
            out.print(f"[bold]{c.id}[/] ({c.family}; {', '.join(c.rules)}): {escape(c.description)}")
            for n, step in enumerate(c.steps, 1):
                out.print(f"  {n:2d}. {escape(describe_step(step))}", highlight=False)
        return ExitCode.OK
    from rich.table import Table

    table = Table(title=f"{len(cases)} conformance cases")
    table.add_column("case", no_wrap=True)
    table.add_column("family")
    table.add_column("rules")
    table.add_column("needs")
    table.add_column("description", overflow="fold")
    for c in cases:
        table.add_row(c.id, c.family, ", ".join(c.rules), ", ".join(c.requires), escape(c.description))
    out.print(table)
    return ExitCode.OK


def _iut_from_args(args: argparse.Namespace) -> Any:
    """The IUT ``--iut`` (a command) or ``--iut-tcp`` (HOST:PORT) names, not started."""
    from conformance.adapter import ProcessIut, TcpIut, parse_hostport

    try:
        if args.iut is not None:
            return ProcessIut(args.iut, request_timeout=args.request_timeout)
        host, port = parse_hostport(args.iut_tcp)
        return TcpIut(host, port, request_timeout=args.request_timeout)
    except ValueError as exc:
        raise CliError(f"{'--iut' if args.iut is not None else '--iut-tcp'}: {exc}") from None


def run_run(args: argparse.Namespace) -> int:
    from conformance import report
    from conformance.adapter import IutFailure, ProcessIut
    from conformance.cases import configure_for, tx_checker

    if args.timeout <= 0 or args.request_timeout <= 0:
        raise CliError("--timeout and --request-timeout must be positive")
    if args.workers < 0:
        raise CliError("--workers must be >= 0")
    # refuse to overwrite before spending time on the catalog and the run;
    # the reports are written (whole, temp file + rename) only after it
    for path in (args.junit, args.json_file, args.html):
        if path:
            check_output(path, force=args.force)
    cases = _cases(args)
    iut = _iut_from_args(args)

    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

    progress = progress_bar(
        TextColumn("[bold]conformance"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.fields[last]}"),
        disable=args.no_progress or not err.is_terminal,
    )
    stop = threading.Event()
    with progress, _stop_on_signals(stop) as stopped:
        task = progress.add_task("run", total=len(cases), last="")

        def on_result(r: Any) -> None:
            progress.update(task, advance=1, last=f"{r.case_id} {r.verdict.value}")

        from ..perf import default_workers, run_cases_parallel

        workers = 1 if args.iut is None else (args.workers or default_workers())
        try:
            run = run_cases_parallel(
                cases,
                (lambda: ProcessIut(args.iut, request_timeout=args.request_timeout)) if workers > 1 else (lambda: iut),
                workers=workers,
                configure=configure_for,
                tx_checker=tx_checker,
                case_timeout=args.timeout,
                strict=args.strict,
                on_result=on_result,
                require_start=True,
                stop=stop,
            )
        except IutFailure as exc:
            if stopped:
                raise KeyboardInterrupt from None
            raise CliError(_start_failure(iut.description, exc)) from None
    if stopped or run.interrupted:
        # no report of a run that did not finish: the files named are not
        # written (an existing one is left as it was)
        err.print(f"{stopped[0] if stopped else 'interrupted'}: {len(run.results)} of {len(cases)} cases ran; no report written")
        return int(ExitCode.TERMINATED if stopped and stopped[0] == "terminated" else ExitCode.INTERRUPTED)
    report.print_summary(run, err if args.json_file == "-" else out, show_passed=args.show_passed)
    writers = {"junit": report.render_junit, "json": lambda r: report.render_json(r).encode(), "html": lambda r: report.render_html(r).encode()}
    for name, path in (("junit", args.junit), ("json", args.json_file), ("html", args.html)):
        if path:
            write_output(path, writers[name](run), force=args.force)
    return ExitCode.OK if run.ok else ExitCode.FAILURE


def _start_failure(description: str, exc: Any) -> str:
    """One line: why the IUT could not start, and what it said on stderr [IUT-042]."""
    text = f"the IUT cannot start ({description}): {exc}"
    tail = [line.strip() for line in (getattr(exc, "stderr", "") or "").splitlines() if line.strip()]
    if tail:
        shown = " | ".join(tail[-5:])
        text += f"; its standard error{' ends' if len(tail) > 5 else ''}: {shown[-1500:]}"
    else:
        text += "; it wrote nothing on standard error"
    return text


@contextlib.contextmanager
def _stop_on_signals(stop: threading.Event) -> Any:
    """While the run goes on, SIGINT and SIGTERM set ``stop`` (the case in
    progress ends, the adapters are shut down) instead of killing the
    process with report files half written.  Yields a list that holds
    ``"interrupted"`` or ``"terminated"`` once a signal came."""
    got: list[str] = []
    previous: dict[int, Any] = {}

    def handler(signum: int, frame: Any) -> None:
        if got:  # a second signal: stop waiting for the case in progress
            raise KeyboardInterrupt
        got.append("terminated" if signum == signal.SIGTERM else "interrupted")
        stop.set()

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, handler)
    try:
        yield got
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def run_fuzz(args: argparse.Namespace) -> int:
    from pathlib import Path

    from conformance.adapter import IutFailure
    from conformance.fuzz import fuzz_iut, summary_lines

    if args.count < 1 or args.request_timeout <= 0 or (args.time_budget is not None and args.time_budget <= 0):
        raise CliError("--count, --request-timeout and --time-budget must be positive")
    iut = _iut_from_args(args)
    try:
        iut.start()
    except IutFailure as exc:
        iut.close()
        raise CliError(_start_failure(iut.description, exc)) from None
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

    # a progress bar on stderr when it is a terminal: scenarios run, findings
    progress = progress_bar(
        TextColumn("[bold]fuzz"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.fields[findings]} findings"),
        disable=not err.is_terminal,
    )
    found = 0

    def on_scenario(sc: Any, finding: Any) -> None:
        nonlocal found
        found += finding is not None
        progress.update(task, advance=1, findings=found)

    try:
        with progress:
            task = progress.add_task("fuzz", total=args.count, findings=0)
            report = fuzz_iut(iut, seed=args.seed, count=args.count, time_budget=args.time_budget, out_dir=Path(args.out), on_scenario=on_scenario, differential=args.differential)
    except IutFailure as exc:
        raise CliError(f"the IUT cannot be restarted: {exc}" + (f"; its standard error: {' | '.join(exc.stderr.splitlines()[-5:])}" if exc.stderr else "")) from None
    finally:
        iut.shutdown()
    console = err if args.json else out
    for line in summary_lines(report):
        console.print(escape(line), highlight=False)
    if args.json:
        emit_json(report.as_json())
    return ExitCode.OK if report.ok else ExitCode.FAILURE


def _rerun_pure_if_compiled() -> None:
    """Mutation analysis mutates the ``.py`` sources and traces which lines
    each case runs, so it needs them to be what runs: in a compiled
    installation the command starts itself again with ``V2V_PURE=1``."""
    import os
    import sys

    from v2vproto import _pure

    if _pure.extension_beside("v2vproto.station.checks") and os.environ.get("V2V_PURE") != "1":
        err.print("v2v conformance mutate: this installation runs the receive path compiled; mutating its .py sources with V2V_PURE=1", markup=False)
        os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], {**os.environ, "V2V_PURE": "1"})


def run_mutate(args: argparse.Namespace) -> int:
    import fnmatch
    from pathlib import Path

    from rich.table import Table

    _rerun_pure_if_compiled()
    from conformance import mutation

    if args.sample is not None and args.sample < 1:
        raise CliError("--sample must be positive")
    if not 0 <= args.min_score <= 1:
        raise CliError("--min-score must be within 0..1")
    if args.json_file and args.json_file != "-" and Path(args.json_file).exists() and not args.force:
        raise CliError(f"{args.json_file}: already exists (use --force to overwrite)")
    modules = list(mutation.SCOPE)
    if args.file:
        modules = [m for m in modules if any(fnmatch.fnmatchcase(mutation._display_path(mutation._module_path(m)), g) for g in args.file)]
        if not modules:
            raise CliError(f"no mutated file matches {' '.join(args.file)!r}: the files are {', '.join(mutation._display_path(mutation._module_path(m)) for m in mutation.SCOPE)}")
    try:
        if args.list:
            mutants = mutation.enumerate_mutants(modules)
            if args.mutant:
                mutants = [m for m in mutants if any(m.ident.startswith(p) for p in args.mutant)]
            for m in mutants:
                out.print(escape(f"{m.ident}  {m.function}: {m.original}"), highlight=False)
            err.print(f"{len(mutants)} mutants")
            return ExitCode.OK
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

        progress = progress_bar(
            TextColumn("[bold]mutants"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.fields[last]}"),
            disable=args.no_progress or not err.is_terminal,
        )
        with progress:
            task = progress.add_task("mutate", total=None, last="")

            def on_result(r: Any, i: int, n: int) -> None:
                progress.update(task, total=n, completed=i, last=f"{r.status} {r.mutant.path}:{r.mutant.line}")
                if args.verbose:
                    err.print(escape(f"{i}/{n} {r.status} {r.mutant.ident} {r.killed_by or ''} {r.seconds:.2f} s"), highlight=False)

            report = mutation.run_mutation(modules=modules, sample=args.sample, seed=args.seed, case_patterns=args.select, only=args.mutant, on_result=on_result)
    except (mutation.MutationToolMissing, mutation.ScopeError) as exc:
        raise CliError(str(exc)) from None
    console = err if args.json_file == "-" else out
    for title, rows in (("by file", report.by_file()), ("by rule", report.by_rule())):
        table = Table(title=f"mutants {title}")
        for col in (title.split()[-1], "mutants", "killed", "survived", "equivalent", "score"):
            table.add_column(col, justify="left" if col in ("file", "rule") else "right")
        for key, c in rows.items():
            table.add_row(key, str(c["mutants"]), str(c["killed"]), str(c["survived"]), str(c["equivalent"]), f"{c['score']:.3f}")
        console.print(table)
    survivors = [r for r in report.results if r.status == "survived"]
    for r in survivors[: args.show]:
        m = r.mutant
        console.print(escape(f"survived {m.ident} {m.function}: {m.original}  =>  {r.mutated}  ({r.detail})"), highlight=False)
    if len(survivors) > args.show:
        console.print(f"... and {len(survivors) - args.show} more survivors (--json for all)")
    for e in report.stale_equivalents:
        console.print(escape(f"stale equivalent (no such mutant now): {e['file']} {e['function']}: {e['original']}"), highlight=False)
    c = report.counts()
    sample = f" (a sample of {c['mutants']} of {report.total_mutants})" if report.sampled else ""
    console.print(
        f"mutation score {c['score']:.3f}: {c['killed']} killed, {c['survived']} survived, {c['equivalent']} equivalent of {c['mutants']} mutants{sample}, "
        f"{report.seconds:.1f} s ({report.baseline_seconds:.1f} s baseline)"
    )
    if args.json_file:
        from ._common import write_output

        write_output(args.json_file, (json.dumps(report.to_json(), indent=2) + "\n").encode(), force=args.force)
    return ExitCode.OK if report.score >= args.min_score and not report.stale_equivalents else ExitCode.FAILURE


def run_replay(args: argparse.Namespace) -> int:
    from pathlib import Path

    from conformance.adapter import IutFailure
    from conformance.fuzz import ReproducerError, load_reproducer, replay_differential

    if args.request_timeout <= 0:
        raise CliError("--request-timeout must be positive")
    try:
        load_reproducer(Path(args.file))
    except ReproducerError as exc:
        raise CliError(str(exc)) from None
    iut = _iut_from_args(args)
    try:
        records = replay_differential(Path(args.file), iut)
    except IutFailure as exc:
        raise CliError(f"the IUT cannot be started: {exc}") from None
    finally:
        iut.shutdown()
    graded = [r for r in records if r["grade"]]
    if args.json:
        emit_json({"file": args.file, "iut": iut.description, "reproduces": bool(graded), "steps": records})
    else:
        for n, r in enumerate(records, 1):
            req = r["request"]
            what = req["op"] + (f" {req.get('what') or req.get('action') or ''}".rstrip() if req["op"] in ("query", "trigger") else "")
            mark = f"[bold red]{r['grade'].upper()}[/]" if r["grade"] else "[green]same[/]"
            out.print(f"{n:3d} {escape(what):20s} {mark} {escape(r['detail'])}")
        if graded:
            out.print(f"[bold red]REPRODUCES[/]: {len(graded)} of {len(records)} answers differ from the oracle's ({', '.join(sorted({r['grade'] for r in graded}))})")
        else:
            out.print(f"[bold green]FIXED[/]: all {len(records)} answers are the oracle's")
    return ExitCode.FAILURE if graded else ExitCode.OK
