"""Explicit expectations: what each step of a case states it must get.

A case's steps carry their expected answer as data, in a small grammar that
reads like the spec (one line per step):

=========== ===========================================================
operation   expectation
=========== ===========================================================
``rx``      ``ACCEPT OK``, ``REJECT REPLAYED_SPDU``,
            ``DEGRADE DEGRADED_PAST_DEADLINE advisory`` (authority last)
``tick``    ``expired: none``, ``expired: neighbor 1002; transaction 1002/7``
``query``   ``neighbors: 1002 seq 1 full``, ``transactions: 1002/7 proposed``,
            ``neighbors: none``
``trigger`` ``frames 1``
any         ``refused BAD_REQUEST`` (the request answered with that error)
=========== ===========================================================

The catalog (:func:`conformance.cases.oracle_answers`) renders the reference
oracle's answer in the same grammar and compares: a case whose oracle answer
differs from what it states is a build-time error (:class:`ExpectationError`),
so a bug in the reference can no longer silently become the suite's
expectation.  The cases written before steps carried ``expect`` state theirs
in :data:`conformance.cases.expected.EXPECTED` (per case ID, one line per
step); ``python -m conformance.cases.expect FAMILY...`` prints such lines
for a family that has none yet, to review and paste.

:func:`missing_expectations` lists the steps that state nothing; the catalog
refuses to build while any exist (:data:`REQUIRE_EXPLICIT`).
"""

from __future__ import annotations

import sys
from typing import Any

from ..model import Case, Step

__all__ = ["REQUIRE_EXPLICIT", "ExpectationError", "canonical", "describe_step", "missing_expectations", "render"]

#: Every step must state its expectation (a step that does not is a
#: build-time error).  The one switch for a family merged before it states
#: its expectations: convert it (the module's ``__main__`` prints the lines).
REQUIRE_EXPLICIT = True


class ExpectationError(RuntimeError):
    """A case states one answer and the oracle gives another (or none is stated)."""


def _items(text: str) -> str:
    items = sorted(i.strip() for i in text.split(";") if i.strip())
    return "; ".join(items) if items else "none"


def canonical(text: str) -> str:
    """``text`` normalised: single spaces, list items sorted."""
    text = " ".join(text.split())
    head, sep, rest = text.partition(":")
    if sep and head in ("expired", "neighbors", "transactions"):
        return f"{head}: {_items('' if rest.strip() == 'none' else rest)}"
    return text


def render(step: Step, answer: dict[str, Any]) -> str:
    """The oracle's ``answer`` to ``step`` in the expectation grammar."""
    if not answer.get("ok", True):
        return f"refused {answer['error']['code']}"
    if step.op == "rx":
        text = f"{answer['verdict']} {answer['reason']}"
        return f"{text} {answer['authority']}" if answer["verdict"] == "DEGRADE" else text
    if step.op == "tick":
        items = []
        for e in answer.get("expired", []):
            items.append(f"neighbor {e['stationId']}" if e.get("kind") == "neighbor" else f"transaction {e['initiator']}/{e['transactionId']}")
        return canonical("expired: " + "; ".join(items))
    if step.op == "query":
        what = step.fields["what"]
        if what == "neighbors":
            items = [f"{n['stationId']} seq {n['sequence']} {n['authority']}" for n in answer.get("neighbors", [])]
        else:
            items = [f"{t['initiator']}/{t['transactionId']} {t['state']}" for t in answer.get("transactions", [])]
        return canonical(f"{what}: " + "; ".join(items))
    if step.op == "trigger":
        return f"frames {len(answer.get('frames', []))}"
    return "ok"


def check(case: Case, index: int, step: Step, stated: str | None, answer: dict[str, Any]) -> None:
    """Raise :class:`ExpectationError` unless the oracle's answer is what the step states."""
    got = render(step, answer)
    if stated is None:
        if REQUIRE_EXPLICIT:
            raise ExpectationError(f"{case.id} step {index + 1} ({step.op}, {step.note!r}) states no expectation; the oracle answers {got!r}")
        return
    if canonical(stated) != got:
        raise ExpectationError(f"{case.id} step {index + 1} ({step.op}, {step.note!r}): the case states {stated!r}, the oracle answers {got!r}")


def _ms(us: int) -> str:
    return f"{us / 1000:.3f}".rstrip("0").rstrip(".") + " ms"


def describe_step(step: Step) -> str:
    """One line for a step, generated from its data: when, what, what is expected."""
    t = step.fields.get("time")
    from .env import T0

    when = "" if t is None else f" at T0{'+' if t >= T0 else '-'}{_ms(abs(t - T0))}"
    what = step.op if step.op != "query" else f"query {step.fields['what']}"
    if step.op == "trigger":
        what = f"trigger {step.fields.get('action')}"
    expect = step.expect or (render(step, step.expected) if step.expected else "?")
    note = f" ({step.note})" if step.note else ""
    return f"{step.role} {what}{when}{note}: expect {expect}"


def missing_expectations(cases: list[Case], table: dict[str, tuple[str, ...]]) -> list[str]:
    """``case-id step N`` for every step that states no expectation."""
    out = []
    for case in cases:
        stated = table.get(case.id, ())
        for i, step in enumerate(case.steps):
            if step.expect is None and i >= len(stated):
                out.append(f"{case.id} step {i + 1}")
    return out


def _emit(families: list[str]) -> int:
    """Print EXPECTED lines (the oracle's answers) for cases of ``families``:
    a draft only, each line to be checked against the spec before it is
    pasted (an unchecked line only echoes the oracle)."""
    from . import FAMILIES, oracle_answers
    from .env import environment

    global REQUIRE_EXPLICIT
    REQUIRE_EXPLICIT = False
    for name in families:
        for case in FAMILIES[name](environment()):
            steps = oracle_answers(case, check_expectations=False)
            lines = ", ".join(repr(render(s, s.expected or {})) for s in steps)
            print(f"    {case.id!r}: ({lines},),")
    return 0


if __name__ == "__main__":  # pragma: no cover - a developer's helper
    sys.exit(_emit(sys.argv[1:]))
