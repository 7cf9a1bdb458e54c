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

HELP = "list the conformance cases or run them against an implementation under test"

DESCRIPTION = """\
The conformance suite: cases tied to the spec's rule IDs, each a
deterministic trace of IUT-protocol requests with the reference oracle's
answers (spec/iut-protocol.md).

  list   the cases (a dry run: nothing is started)
  run    run them against an IUT adapter, started as a command (--iut) or
         already listening on TCP (--iut-tcp)
  fuzz   send it mutated and adversarial frames; report accepted invalid
         frames, missed expiries, crashes and hangs, with reproducers

Case IDs are <RULE>-<letter>, the rule being the one the case is mainly
about (e.g. RPL-001-a); -k selects by ID, glob, family or rule ID.
"""

LIST_EPILOG = """\
examples:
  v2v conformance list                       every case
  v2v conformance list -k replay             one family
  v2v conformance list -k 'SEC-*' --json     as JSON, one object per case
  v2v conformance list -k RPL-001-a --steps --json   a case's whole trace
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
    lp.add_argument("--steps", action="store_true", help="with --json: include each case's trace and the oracle's answers")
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
    fp.set_defaults(func=run_fuzz)


FUZZ_EPILOG = """\
examples:
  v2v conformance fuzz --iut "v2v iut"                         expect no findings
  v2v conformance fuzz --iut "v2v iut --fault no-signature-check" --out findings/
  v2v conformance fuzz --iut "python my_adapter.py" --seed 7 --count 5000 --time-budget 600 --json

Every scenario (reset, configure, a few rx / tick steps) also runs through the
in-process reference oracle; a finding is an rx the oracle REJECTs and the IUT
accepts, a tick where the IUT misses an expiry the oracle reports, a crash, a
hang or a protocol violation.  Each is saved as a JSON reproducer in --out.

A progress bar (scenarios, findings) is drawn on standard error when it is
a terminal.

exit status: 0 with no findings, 1 with findings, 2 on bad usage or when the
IUT cannot start at all (one line, with the adapter's standard error).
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


def run_run(args: argparse.Namespace) -> int:
    from conformance import report
    from conformance.adapter import IutFailure, ProcessIut, TcpIut, parse_hostport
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
    if args.iut is not None:
        try:
            iut: Any = ProcessIut(args.iut, request_timeout=args.request_timeout)
        except ValueError as exc:
            raise CliError(f"--iut: {exc}") from None
    else:
        try:
            host, port = parse_hostport(args.iut_tcp)
        except ValueError as exc:
            raise CliError(f"--iut-tcp: {exc}") from None
        iut = TcpIut(host, port, request_timeout=args.request_timeout)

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

    from conformance.adapter import IutFailure, ProcessIut, TcpIut, parse_hostport
    from conformance.fuzz import fuzz_iut, summary_lines

    if args.count < 1 or args.request_timeout <= 0 or (args.time_budget is not None and args.time_budget <= 0):
        raise CliError("--count, --request-timeout and --time-budget must be positive")
    try:
        if args.iut is not None:
            iut: Any = ProcessIut(args.iut, request_timeout=args.request_timeout)
        else:
            host, port = parse_hostport(args.iut_tcp)
            iut = TcpIut(host, port, request_timeout=args.request_timeout)
    except ValueError as exc:
        raise CliError(f"{'--iut' if args.iut is not None else '--iut-tcp'}: {exc}") from None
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
            report = fuzz_iut(iut, seed=args.seed, count=args.count, time_budget=args.time_budget, out_dir=Path(args.out), on_scenario=on_scenario)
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
