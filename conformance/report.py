"""Reports of a run: terminal summary (rich), JSON, JUnit XML, HTML.

The JSON report is the complete record (every result, evidence for every
result that is not PASS or UNSUPPORTED); the others are views of it.
JUnit mapping: FAIL is a ``<failure>``, ERROR and INCONCLUSIVE are an
``<error>`` (both fail the run), UNSUPPORTED is ``<skipped>``, NON-STRICT
passes with a note in ``<system-out>``.
"""

from __future__ import annotations

import html
import json
import socket
import time
import xml.etree.ElementTree as ET
from collections import defaultdict
from typing import Any

from rich.console import Console
from rich.table import Table

from .caseids import sort_key
from .model import WORST_FIRST, Result, Verdict
from .protocol import PROTOCOL_VERSION
from .runner import RunResult

__all__ = ["REPORT_FORMAT", "render_html", "render_json", "render_junit", "print_summary"]

REPORT_FORMAT = "v2vproto-conformance-report/1"

_STYLE = {
    Verdict.PASS: "green",
    Verdict.FAIL: "bold red",
    Verdict.ERROR: "bold magenta",
    Verdict.INCONCLUSIVE: "yellow",
    Verdict.UNSUPPORTED: "dim",
    Verdict.NON_STRICT: "cyan",
}


def report_data(run: RunResult) -> dict[str, Any]:
    return {
        "format": REPORT_FORMAT,
        "protocolVersion": PROTOCOL_VERSION,
        "iut": run.iut,
        "implementation": run.implementation,
        "capabilities": run.capabilities,
        "strict": run.strict,
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(run.started)),
        "durationSeconds": round(run.duration, 3),
        "restarts": run.restarts,
        "summary": {**run.counts(), "total": len(run.results), "ok": run.ok},
        "results": [r.to_json() for r in run.results],
    }


def render_json(run: RunResult) -> str:
    return json.dumps(report_data(run), indent=2, ensure_ascii=False) + "\n"


def _evidence_text(r: Result) -> str:
    lines = [f"{r.verdict.value}: {r.message}", f"rules checked: {', '.join(r.rules)}"]
    if r.violated:
        lines.append(f"rule violated: {', '.join(r.violated)}")
    for i, ex in enumerate(r.exchanges):
        lines.append(f"--- step {i} [{ex.role}] {ex.note} ({ex.outcome})")
        lines.append(f"sent:     {_short_request(ex.request)}")
        if ex.expected is not None:
            lines.append(f"expected: {json.dumps(ex.expected)}")
        lines.append(f"received: {json.dumps(ex.observed)}")
        if ex.detail:
            lines.append(f"detail:   {ex.detail}")
    if r.stderr:
        lines += ["--- IUT stderr (tail)", r.stderr]
    return "\n".join(lines)


def _short_request(request: dict[str, Any]) -> str:
    """A request for people: ``configure`` summarised (the JSON report has it whole)."""
    if request.get("op") != "configure":
        return json.dumps(request)
    ident = request.get("identity", {})
    return (
        f'{{"op": "configure", "time": {request.get("time")}, trustAnchors: {len(request.get("trustAnchors", []))}, '
        f'certificates: {len(request.get("certificates", []))}, identity: station {ident.get("stationId")}, '
        f'parameters: {json.dumps(request.get("parameters", {}))}}}'
    )


def render_junit(run: RunResult) -> bytes:
    """JUnit XML: one ``<testsuite>`` per family inside ``<testsuites>``."""
    by_family: dict[str, list[Result]] = defaultdict(list)
    for r in run.results:
        by_family[r.family].append(r)
    root = ET.Element("testsuites", name="v2vproto conformance", time=f"{run.duration:.3f}")
    totals: dict[str, int] = defaultdict(int)
    host = socket.gethostname() or "localhost"
    for index, (family, results) in enumerate(by_family.items()):
        counts = {
            "tests": len(results),
            "failures": sum(r.verdict is Verdict.FAIL for r in results),
            "errors": sum(r.verdict in (Verdict.ERROR, Verdict.INCONCLUSIVE) for r in results),
            "skipped": sum(r.verdict is Verdict.UNSUPPORTED for r in results),
        }
        for k, v in counts.items():
            totals[k] += v
        suite = ET.SubElement(
            root,
            "testsuite",
            name=family,
            time=f"{sum(r.duration for r in results):.3f}",
            timestamp=time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(run.started)),
            hostname=host,
            id=str(index),
            package="conformance",
            **{k: str(v) for k, v in counts.items()},
        )
        props = ET.SubElement(suite, "properties")
        ET.SubElement(props, "property", name="iut", value=run.iut)
        ET.SubElement(props, "property", name="strict", value=str(run.strict).lower())
        for r in results:
            case = ET.SubElement(suite, "testcase", name=r.case_id, classname=f"conformance.{family}", time=f"{r.duration:.3f}")
            if r.verdict is Verdict.FAIL:
                ET.SubElement(case, "failure", message=r.message, type="FAIL").text = _evidence_text(r)
            elif r.verdict in (Verdict.ERROR, Verdict.INCONCLUSIVE):
                ET.SubElement(case, "error", message=r.message, type=r.verdict.value).text = _evidence_text(r)
            elif r.verdict is Verdict.UNSUPPORTED:
                ET.SubElement(case, "skipped", message=r.message)
            # the verdict and the rules checked, for every case (JUnit has no
            # place for more than pass / failure / error / skipped)
            note = f"verdict: {r.verdict.value}\nrules: {', '.join(r.rules)}\n{r.description}"
            if r.verdict is Verdict.NON_STRICT:
                note += "\n" + _evidence_text(r)
            ET.SubElement(case, "system-out").text = note
        ET.SubElement(suite, "system-out")
        ET.SubElement(suite, "system-err")
    for k in ("tests", "failures", "errors", "skipped"):
        root.set(k, str(totals[k]))
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


_CSS = """
body{font-family:system-ui,sans-serif;margin:2em;color:#222}
table{border-collapse:collapse;width:100%}td,th{border-bottom:1px solid #ddd;padding:4px 8px;text-align:left;vertical-align:top}
.PASS{color:#137333}.FAIL{color:#c5221f;font-weight:bold}.ERROR{color:#a142f4;font-weight:bold}
.INCONCLUSIVE{color:#b06000}.UNSUPPORTED{color:#777}.NON-STRICT{color:#007b83}
pre{background:#f6f8fa;padding:8px;font-size:12px;white-space:pre-wrap;overflow-wrap:anywhere;max-width:100%}
td:nth-child(5){max-width:60em;overflow-wrap:anywhere}
details[open]>summary{font-weight:bold}
.badge{display:inline-block;padding:2px 8px;margin-right:6px;border-radius:4px;background:#eee}
"""


def render_html(run: RunResult) -> str:
    """One self-contained HTML page: summary, then every case, the ones
    that need attention first (ERROR, FAIL, INCONCLUSIVE, NON-STRICT, then
    UNSUPPORTED and PASS; catalogue order within a verdict), with their
    evidence wrapped to the page (the first failure's evidence open)."""
    e = html.escape
    counts = run.counts()
    rows = []
    ordered = sorted(run.results, key=lambda r: WORST_FIRST.index(r.verdict))  # stable: catalogue order within
    first_bad = True
    for r in ordered:
        evidence = ""
        if r.verdict not in (Verdict.PASS, Verdict.UNSUPPORTED):
            opened = " open" if first_bad and r.verdict.bad else ""
            first_bad = first_bad and not opened
            evidence = f"<details{opened}><summary>evidence</summary><pre>{e(_evidence_text(r))}</pre></details>"
        rows.append(
            f"<tr id='{e(r.case_id)}'><td><code>{e(r.case_id)}</code></td><td>{e(r.family)}</td><td class='{r.verdict.value}'>{r.verdict.value}</td>"
            f"<td>{e(', '.join(r.rules))}</td><td>{e(r.description)}<br><small>{e(r.message)}</small>{evidence}</td>"
            f"<td>{r.duration * 1000:.1f} ms</td></tr>"
        )
    badges = "".join(f"<span class='badge {v.value}'>{v.value}: {counts[v.value]}</span>" for v in WORST_FIRST)
    impl = run.implementation
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>v2vproto conformance report</title>"
        f"<style>{_CSS}</style></head><body>"
        f"<h1>v2vproto conformance report</h1><p>IUT <code>{e(run.iut)}</code> &mdash; {e(str(impl.get('name', '?')))} "
        f"{e(str(impl.get('version', '')))}; protocol {PROTOCOL_VERSION}; {len(run.results)} cases in {run.duration:.2f} s; "
        f"{'strict' if run.strict else 'non-strict'} mode; restarts: {run.restarts}</p>"
        f"<p>capabilities: {e(', '.join(run.capabilities))}</p><p>{badges}</p>"
        f"<p><b>{'PASSED' if run.ok else 'FAILED'}</b></p>"
        "<table><tr><th>case</th><th>family</th><th>verdict</th><th>rules</th><th>description</th><th>time</th></tr>"
        + "".join(rows)
        + "</table></body></html>\n"
    )


def print_summary(run: RunResult, console: Console, *, show_passed: bool = False) -> None:
    """A table of the cases that need attention, per-family counts, totals."""
    attention = [r for r in run.results if show_passed or r.verdict is not Verdict.PASS]
    if attention:
        table = Table(title="cases", show_lines=False)
        for col in ("case", "verdict", "rules", "what happened"):
            table.add_column(col, overflow="fold")
        for r in sorted(attention, key=lambda r: (WORST_FIRST.index(r.verdict), sort_key(r.case_id))):
            table.add_row(r.case_id, f"[{_STYLE[r.verdict]}]{r.verdict.value}[/]", ", ".join(r.violated or r.rules), r.message or r.description)
        console.print(table)
    by_family: dict[str, dict[Verdict, int]] = defaultdict(lambda: defaultdict(int))
    for r in run.results:
        by_family[r.family][r.verdict] += 1
    # only the verdicts this run has (the JSON report carries every count):
    # seven columns do not fit 80 columns beside the family names
    shown = [v for v in WORST_FIRST if any(c[v] for c in by_family.values())]
    fam = Table(title="by family")
    fam.add_column("family", no_wrap=True)
    for v in shown:
        fam.add_column(v.value, justify="right", no_wrap=True)
    for family, c in by_family.items():
        fam.add_row(family, *[str(c[v]) if c[v] else "" for v in shown])
    console.print(fam)
    counts = run.counts()
    parts = [f"[{_STYLE[v]}]{counts[v.value]} {v.value}[/]" for v in WORST_FIRST if counts[v.value]]
    status = "[bold green]PASSED[/]" if run.ok else "[bold red]FAILED[/]"
    console.print(f"{status}: {len(run.results)} cases, " + ", ".join(parts) + f" in {run.duration:.2f} s against {run.iut}" + (f" ({run.restarts} restarts)" if run.restarts else ""))
