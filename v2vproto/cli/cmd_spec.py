"""``v2v spec``: the rules of the specification and the conformance suite's
coverage of them (rules x cases)."""

from __future__ import annotations

import argparse
import fnmatch

from rich.markup import escape

from ._common import ExitCode, emit_json, out

HELP = "list the spec's rules and which conformance cases check them"

DESCRIPTION = """\
  rules      the normative rules of spec/ (ID, level, section, text)
  coverage   the rules x conformance-cases matrix, and the rules binding an
             implementation that no case checks (adapter rules are checked
             by the runner on every exchange, toolkit rules by the
             toolkit's tests: tools/spec_coverage.py is that matrix, rules x
             pytest tests)
"""

COVERAGE_EPILOG = """\
examples:
  v2v spec coverage                 implementation rules without a case, then a summary per party
  v2v spec coverage --all           every rule without a case (adapter and toolkit ones too)
  v2v spec coverage --matrix        every rule with whom it binds and the cases checking it
  v2v spec coverage --json          {"rules": {...}, "uncoveredImplementation": [...], ...}
  v2v spec coverage --check         exit 1 when an implementation rule has no case
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("spec", help=HELP, description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    ssub = p.add_subparsers(title="subcommands", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda a: (p.print_help(), ExitCode.USAGE)[1])
    rp = ssub.add_parser("rules", help="list the spec's rules")
    rp.add_argument("pattern", nargs="?", default="*", help="glob on the rule ID (default: every rule)")
    rp.add_argument("--binds", choices=("implementation", "adapter", "toolkit"), help="only the rules binding this party")
    rp.add_argument("--json", action="store_true", help="one JSON object per rule")
    rp.set_defaults(func=run_rules)
    cp = ssub.add_parser("coverage", help="rules x conformance cases", epilog=COVERAGE_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    cp.add_argument("--matrix", action="store_true", help="show every rule with its cases")
    cp.add_argument("--all", action="store_true", help="list adapter and toolkit rules without a case too")
    cp.add_argument("--json", action="store_true", help="the matrix as one JSON document")
    cp.add_argument("--check", action="store_true", help="exit 1 when a rule binding an implementation has no case")
    cp.set_defaults(func=run_coverage)


def run_rules(args: argparse.Namespace) -> int:
    from v2vproto.spec_rules import load_rules

    rules = [
        r
        for r in sorted(load_rules().values(), key=lambda r: r.id)
        if fnmatch.fnmatchcase(r.id, args.pattern) and args.binds in (None, r.binds)
    ]
    if args.json:
        for r in rules:
            emit_json({"id": r.id, "level": r.level, "binds": r.binds, "file": r.file, "section": r.section, "text": r.text})
        return ExitCode.OK
    for r in rules:
        out.print(f"[bold]{r.id}[/] {r.level:6} {r.binds:14} {escape(r.file)} / {escape(r.section)}: {escape(r.text)}")
    return ExitCode.OK


def run_coverage(args: argparse.Namespace) -> int:
    from conformance.cases import coverage

    cov = coverage()
    failing = bool(cov["uncoveredImplementation"])
    if args.json:
        emit_json(cov)
        return ExitCode.FAILURE if args.check and failing else ExitCode.OK
    if args.matrix:
        from rich.table import Table

        table = Table(title="rules x conformance cases")
        table.add_column("rule", no_wrap=True)
        table.add_column("level")
        table.add_column("binds")
        table.add_column("cases", overflow="fold")
        for rid, entry in cov["rules"].items():
            none = "[red]none[/]" if entry["binds"] == "implementation" else "none"
            table.add_row(rid, entry["level"], entry["binds"], ", ".join(entry["cases"]) or none)
        out.print(table)
    else:
        for rid in cov["uncovered"] if args.all else cov["uncoveredImplementation"]:
            entry = cov["rules"][rid]
            out.print(f"[red]{rid}[/] {entry['level']:6} {entry['binds']:14} {escape(entry['file'])} / {escape(entry['section'])}: no case")
    s = cov["summary"]
    for party, p in s["byParty"].items():
        how = {"implementation": "checked by cases", "adapter": "checked by the runner on every exchange", "toolkit": "checked by the toolkit's tests"}[party]
        out.print(f"{party}: {p['covered']} of {p['rules']} rules have a conformance case ({how})")
    out.print(f"{s['cases']} cases; {len(cov['uncoveredImplementation'])} implementation rules have no case")
    if cov["unknown"]:
        out.print(f"[red]cases name rules missing from spec/: {', '.join(cov['unknown'])}[/]")
    return ExitCode.FAILURE if args.check and failing else ExitCode.OK
