"""Run cases against an IUT and compare its answers with the oracle's.

For each case: ``reset``, ``configure`` with the suite's environment, then
the case's steps in order, each with the time left of the case's timeout.
The comparison of one step (:func:`compare`) is by operation [IUT-014]..
[IUT-017]; the case's verdict is the worst of its steps' [IUT-020].  An
adapter failure makes the case ERROR and the adapter is restarted before the
next case [IUT-006].
"""

from __future__ import annotations

import fnmatch
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from .adapter import Iut, IutFailure
from .caseids import is_case_id
from .model import Case, Exchange, Result, Step, Verdict

__all__ = ["RunResult", "compare", "run_cases", "select_cases"]

DEFAULT_CASE_TIMEOUT = 30.0


def select_cases(cases: Sequence[Case], patterns: Iterable[str]) -> list[Case]:
    """Cases selected by any pattern: a glob on the case ID or family
    (``RPL-*``), a family name, a rule ID (every case that checks it), a
    whole case ID (that case only: ``PKI-001-a`` is not ``PKI-001-aa``,
    IUT-021), or a substring of the ID; all cases when there are none.  A
    pattern starting with ``not `` excludes."""
    pats = [p.strip() for p in patterns if p.strip()]
    include = [p for p in pats if not p.startswith("not ")]
    exclude = [p[4:].strip() for p in pats if p.startswith("not ")]

    def matches(case: Case, pattern: str) -> bool:
        if any(ch in pattern for ch in "*?["):
            return fnmatch.fnmatchcase(case.id, pattern) or fnmatch.fnmatchcase(case.family, pattern)
        if is_case_id(pattern):
            return pattern == case.id
        return pattern == case.family or pattern in case.rules or pattern in case.id

    chosen = [c for c in cases if not include or any(matches(c, p) for p in include)]
    return [c for c in chosen if not any(matches(c, p) for p in exclude)]


# -- comparison -----------------------------------------------------------------


def _expired_key(entry: Any) -> tuple[Any, ...]:
    if not isinstance(entry, dict):
        return ("?", repr(entry))
    if entry.get("kind") == "neighbor":
        return ("neighbor", entry.get("stationId"))
    return (entry.get("kind"), entry.get("initiator"), entry.get("transactionId"))


def _query_keys(what: str, answer: dict[str, Any]) -> set[tuple[Any, ...]]:
    items = answer.get(what) or []
    if what == "neighbors":
        return {(n.get("stationId"), n.get("sequence"), n.get("authority")) if isinstance(n, dict) else ("?", repr(n)) for n in items}
    return {
        (t.get("initiator"), t.get("transactionId"), t.get("state")) if isinstance(t, dict) else ("?", repr(t))
        for t in items
    }


@dataclass
class Comparison:
    outcome: str  # match, mismatch, non-strict
    detail: str = ""
    rule: str | None = None


TxChecker = Callable[[Step, dict[str, Any], dict[str, Any]], list[tuple[str, str]]]


def compare(step: Step, observed: dict[str, Any], tx_state: dict[str, Any], tx_checker: TxChecker | None) -> Comparison:
    """Compare one successful response with the oracle's [IUT-014]..[IUT-017]."""
    exp = step.expected or {}
    if step.op == "rx":
        if observed["verdict"] != exp.get("verdict"):
            return Comparison("mismatch", f"verdict {observed['verdict']} ({observed.get('reason')}), expected {exp.get('verdict')} ({exp.get('reason')})", exp.get("rule"))
        if exp.get("verdict") == "DEGRADE" and observed.get("authority") != exp.get("authority"):
            return Comparison("mismatch", f"DEGRADE with authority {observed.get('authority')!r}, expected {exp.get('authority')!r}", exp.get("rule"))
        if observed["reason"] != exp.get("reason"):
            return Comparison("non-strict", f"verdict {observed['verdict']} as expected, but reason {observed['reason']}, expected {exp.get('reason')}", exp.get("rule"))
        return Comparison("match")
    if step.op == "tick":
        got = {_expired_key(e) for e in observed["expired"]}
        want = {_expired_key(e) for e in exp.get("expired", [])}
        if got != want:
            return Comparison("mismatch", f"expired {sorted(map(str, got))}, expected {sorted(map(str, want))}")
        return Comparison("match")
    if step.op == "query":
        what = step.fields["what"]
        got, want = _query_keys(what, observed), _query_keys(what, exp)
        if got != want:
            missing, extra = sorted(map(str, want - got)), sorted(map(str, got - want))
            return Comparison("mismatch", f"{what}: missing {missing}, unexpected {extra}")
        return Comparison("match")
    if step.op == "trigger":
        if tx_checker is None:
            return Comparison("match")
        problems = tx_checker(step, observed, tx_state)
        if problems:
            rule, text = problems[0]
            more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
            return Comparison("mismatch", text + more, rule)
        return Comparison("match")
    return Comparison("match")


# -- running --------------------------------------------------------------------


@dataclass
class RunResult:
    iut: str
    implementation: dict[str, Any]
    capabilities: list[str]
    strict: bool
    results: list[Result] = field(default_factory=list)
    started: float = field(default_factory=time.time)
    duration: float = 0.0
    restarts: int = 0
    #: stopped before every case ran (``run_cases(stop=...)``)
    interrupted: bool = False

    def counts(self) -> dict[str, int]:
        out = {v.value: 0 for v in Verdict}
        for r in self.results:
            out[r.verdict.value] += 1
        return out

    @property
    def ok(self) -> bool:
        return not any(r.verdict.bad for r in self.results)

    def merge(self, other: RunResult) -> RunResult:
        """Results of two runs of disjoint case sets, as one run."""
        self.results.extend(other.results)
        self.duration = max(self.duration, other.duration)
        self.restarts += other.restarts
        self.interrupted = self.interrupted or other.interrupted
        return self


def run_cases(
    cases: Sequence[Case],
    iut: Iut,
    *,
    configure: Callable[[Case], dict[str, Any]],
    tx_checker: TxChecker | None = None,
    case_timeout: float = DEFAULT_CASE_TIMEOUT,
    strict: bool = False,
    on_result: Callable[[Result], None] | None = None,
    require_start: bool = False,
    stop: threading.Event | None = None,
) -> RunResult:
    """Run ``cases`` in order on ``iut``; ``configure(case)`` gives the fields of
    the case's ``configure`` request.

    With ``require_start`` an IUT that cannot start at all raises its
    :class:`IutFailure` (carrying its standard error) instead of giving every
    case ERROR [IUT-042].  When ``stop`` is set the run ends after the case
    in progress (``interrupted`` is then true)."""
    t0 = time.monotonic()
    started = False
    start_error = ""
    try:
        iut.start()
        started = True
    except IutFailure as exc:
        if require_start:
            iut.close()
            if stop is not None:
                stop.set()  # the other shards of a parallel run stop too
            raise
        start_error = str(exc)
    hello = iut.hello or {}
    run = RunResult(
        iut=iut.description,
        implementation=dict(hello.get("implementation") or {}),
        capabilities=list(hello.get("capabilities") or []),
        strict=strict,
    )
    failed_starts = 0 if started else 1
    try:
        for case in cases:
            if stop is not None and stop.is_set():
                run.interrupted = True
                break
            # an IUT that cannot be started twice running is not retried for every case
            if not started and failed_starts < 2:
                try:
                    iut.restart()
                    started = True
                    failed_starts = 0
                except IutFailure as exc:
                    start_error = str(exc)
                    failed_starts += 1
            if not started:
                result = Result(case.id, case.family, case.rules, case.description, Verdict.ERROR, f"IUT did not start: {start_error}", stderr=iut.stderr_tail())
            else:
                result = _run_one(case, iut, configure, tx_checker, case_timeout, strict)
                if result.verdict is Verdict.ERROR:
                    iut.close()
                    started = False
            run.results.append(result)
            if on_result is not None:
                on_result(result)
    finally:
        if started:
            iut.shutdown()
        else:
            iut.close()
    run.duration = time.monotonic() - t0
    run.restarts = iut.restarts
    return run


def _run_one(
    case: Case,
    iut: Iut,
    configure: Callable[[Case], dict[str, Any]],
    tx_checker: TxChecker | None,
    case_timeout: float,
    strict: bool,
) -> Result:
    t0 = time.monotonic()
    deadline = t0 + case_timeout
    missing = sorted(set(case.requires) - iut.capabilities)
    result = Result(case.id, case.family, case.rules, case.description, Verdict.PASS)
    if missing:
        result.verdict = Verdict.UNSUPPORTED
        result.message = f"needs capabilities the IUT does not declare: {', '.join(missing)}"
        return result
    setup = [Step("reset", {}, "preamble", "reset"), Step("configure", configure(case), "preamble", "configure the environment")]
    tx_state: dict[str, Any] = {}
    non_strict: list[str] = []
    try:
        for step in [*setup, *case.steps]:
            left = deadline - time.monotonic()
            if left <= 0:
                raise IutFailure(f"case timeout ({case_timeout:g} s) reached")
            request = step.request()
            try:
                answer = iut.request(step.op, timeout=min(left, iut.request_timeout), **step.fields)
            except IutFailure as exc:
                # the request in flight is evidence too: what the IUT was doing when it died [IUT-006]
                result.exchanges.append(Exchange(step.role, step.note, request, step.expected, None, "error", f"{exc.kind}: {exc}"))
                raise
            shown = {k: v for k, v in answer.items() if k != "id"}
            ex = Exchange(step.role, step.note, request, step.expected, shown)
            result.exchanges.append(ex)
            expected_ok = step.expected is None or step.expected.get("ok", True)
            if not answer["ok"]:
                code = answer["error"]["code"]
                ex.detail = f"{code}: {answer['error'].get('message', '')}"
                if not expected_ok and code == step.expected["error"]["code"]:  # type: ignore[index]
                    continue  # refused, as the oracle refuses [IUT-017]
                if code == "UNSUPPORTED":
                    ex.outcome = "error"
                    result.verdict = Verdict.UNSUPPORTED
                    result.message = f"IUT answered {step.op} with UNSUPPORTED: {answer['error'].get('message', '')}"
                    return _done(result, t0)
                if expected_ok and not (step.op == "trigger" and code == "BAD_REQUEST"):
                    ex.outcome = "error"
                    result.verdict = Verdict.ERROR
                    result.message = f"IUT answered {step.op} with error {ex.detail}"
                    result.stderr = iut.stderr_tail()
                    return _done(result, t0)
                want = "a response" if expected_ok else f"error {step.expected['error']['code']}"  # type: ignore[index]
                cmp = Comparison("mismatch", f"refused with {ex.detail}, expected {want}", case.rules[0] if case.rules else None)
            elif not expected_ok:
                cmp = Comparison("mismatch", f"answered, expected a refusal ({step.expected['error']['message']})", case.rules[0] if case.rules else None)  # type: ignore[index]
            elif step.op in ("reset", "configure"):
                continue
            else:
                try:
                    cmp = compare(step, answer, tx_state, tx_checker)
                except Exception as exc:  # an answer valid in form that the comparison cannot read
                    raise IutFailure(f"answer to {step.op} cannot be compared: {type(exc).__name__}: {str(exc)[:200]}", "IUT-041") from None
            if cmp.outcome == "match":
                continue
            ex.detail = cmp.detail
            rule = cmp.rule or (case.rules[0] if case.rules else "")
            if cmp.outcome == "non-strict" and not strict:
                ex.outcome = "non-strict"
                non_strict.append(f"{step.note or step.op}: {cmp.detail}")
                if rule and rule not in result.violated:
                    result.violated += (rule,)
                continue
            ex.outcome = "mismatch"
            where = step.note or step.op
            if step.role == "preamble":
                result.verdict = Verdict.INCONCLUSIVE
                result.message = f"preamble '{where}' did not give the oracle's answer: {cmp.detail}"
            else:
                result.verdict = Verdict.FAIL
                result.message = f"{where}: {cmp.detail}" + (" [strict]" if cmp.outcome == "non-strict" else "")
                result.violated = tuple(dict.fromkeys((*result.violated, rule, *case.rules)))
            return _done(result, t0)
    except IutFailure as exc:
        result.verdict = Verdict.ERROR
        result.message = f"{exc.kind}: {exc}"
        result.violated = (exc.rule,)
        result.stderr = iut.stderr_tail()
        return _done(result, t0)
    if non_strict:
        result.verdict = Verdict.NON_STRICT
        result.message = "; ".join(non_strict)
    return _done(result, t0)


def _done(result: Result, t0: float) -> Result:
    result.duration = time.monotonic() - t0
    return result
