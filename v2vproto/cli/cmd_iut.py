"""``v2v iut``: the reference implementation under test, speaking the IUT
adapter protocol (spec/iut-protocol.md) on standard input and output, or on
TCP; ``--fault NAME`` runs a deliberately faulty variant."""

from __future__ import annotations

import argparse

from ._common import CliError, ExitCode, emit_json, out

HELP = "run the reference IUT (or a faulty one) for the conformance runner"

DESCRIPTION = """\
The reference station behind the IUT adapter protocol (version 1.0): one
JSON request per line on standard input, one JSON response per line on
standard output (logs on standard error).  The runner owns the clock: every
request carries its time.  It exits at end of input or on "shutdown".

--fault NAME runs a deliberately faulty variant that the suite must catch
(--list-faults shows them and the cases expected to catch each).
It declares every capability, including tx.congestion: triggers carry the
channel busy ratio and queue frames in the reference send scheduler
(spec/congestion.md, spec/iut-protocol.md IUT-050).
--listen HOST:PORT serves the same protocol on TCP, one connection at a
time, and prints "listening on HOST:PORT" on standard error.
"""

EPILOG = """\
examples:
  v2v conformance run --iut "v2v iut"                     run the suite against it
  v2v iut --list-faults                                   the faulty variants
  v2v conformance run --iut "v2v iut --fault no-replay-check"
  v2v iut --listen 127.0.0.1:7700 &  v2v conformance run --iut-tcp 127.0.0.1:7700
  echo '{"id":1,"op":"hello","version":"1.0"}' | v2v iut
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("iut", help=HELP, description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--fault", metavar="NAME", help="run the faulty variant NAME (see --list-faults)")
    p.add_argument("--list-faults", action="store_true", help="list the faulty variants and exit")
    p.add_argument("--json", action="store_true", help="with --list-faults: one JSON object per fault")
    p.add_argument("--listen", metavar="HOST:PORT", help="serve on TCP instead of standard input/output (port 0: any free port)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from conformance import faulty, iut

    if args.list_faults:
        if args.json:
            for f in faulty.FAULTS.values():
                emit_json({"name": f.name, "description": f.description, "rules": list(f.rules), "expectedFailures": list(f.expected_failures)})
            return ExitCode.OK
        from rich.table import Table

        table = Table(title=f"{len(faulty.FAULTS)} faulty IUTs")
        table.add_column("fault", no_wrap=True)
        table.add_column("deviation", overflow="fold")
        table.add_column("caught by", overflow="fold")
        for f in faulty.FAULTS.values():
            table.add_row(f.name, f.description, ", ".join(f.expected_failures))
        out.print(table)
        return ExitCode.OK
    if args.fault is not None and args.fault not in faulty.FAULTS:
        raise CliError(f"--fault: unknown fault {args.fault!r}; known: {', '.join(faulty.FAULTS)}")
    factory = faulty.FAULTS[args.fault].factory if args.fault else iut.ReferenceIut
    if args.listen:
        from conformance.adapter import parse_hostport

        try:
            host, port = parse_hostport(args.listen, allow_zero=True)
        except ValueError as exc:
            raise CliError(f"--listen: {exc}") from None
        try:
            iut.serve_tcp(factory, host, port)
        except OSError as exc:
            raise CliError(f"--listen {args.listen}: {exc.strerror or exc}") from None
        return ExitCode.OK
    return iut.serve_stdio(factory)
