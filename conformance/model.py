"""The data of the suite: cases, steps, verdicts and results.

A :class:`Case` is a deterministic trace of IUT-protocol requests
(:class:`Step`) with the oracle's answer to each; a :class:`Result` is what
one IUT did with it.  Cases are independent (each starts with ``reset`` and
``configure``) and results are plain data, so runs can be split across
processes and merged.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, replace
from typing import Any

__all__ = ["Case", "Exchange", "Result", "Step", "Verdict", "WORST_FIRST"]


class Verdict(str, enum.Enum):
    """Case verdicts [IUT-020]."""

    PASS = "PASS"
    FAIL = "FAIL"
    INCONCLUSIVE = "INCONCLUSIVE"
    ERROR = "ERROR"
    UNSUPPORTED = "UNSUPPORTED"
    NON_STRICT = "NON-STRICT"

    @property
    def bad(self) -> bool:
        """Whether this verdict makes the run exit non-zero."""
        return self in (Verdict.FAIL, Verdict.ERROR, Verdict.INCONCLUSIVE)


WORST_FIRST = (Verdict.ERROR, Verdict.FAIL, Verdict.INCONCLUSIVE, Verdict.NON_STRICT, Verdict.UNSUPPORTED, Verdict.PASS)

#: Step roles: a preamble sets up the condition under test (a mismatch makes
#: the case INCONCLUSIVE); a test step is what the case checks; a check step
#: reads the belief afterwards (both make it FAIL).
ROLES = ("preamble", "test", "check")


@dataclass(frozen=True)
class Step:
    """One request of a case's trace (without ``id``) and the oracle's answer."""

    op: str
    fields: dict[str, Any]
    role: str = "test"
    note: str = ""
    #: transmit-side checks applied to the frames of a ``trigger`` step
    tx_checks: tuple[str, ...] = ()
    #: the oracle's response (``id`` removed), filled at catalog build time
    expected: dict[str, Any] | None = None
    #: the answer the case states, in the grammar of
    #: :mod:`conformance.cases.expect` ("REJECT INVALID_INPUT", "neighbors:
    #: 1002 seq 1 full", ...); the oracle must agree at build time
    expect: str | None = None

    def request(self) -> dict[str, Any]:
        return {"op": self.op, **self.fields}


#: The capability a ``trigger`` action needs [IUT-010].
_TRIGGER_CAPABILITY = {
    "beacon": "tx.beacon",
    "propose": "tx.coordination",
    "commit": "tx.coordination",
    "abort": "tx.coordination",
    "clear": "tx.coordination",
    "transmit": "tx.congestion",
}


def step_capabilities(step: Step) -> tuple[str, ...]:
    """The capabilities (PICS items) a step's request needs [IUT-010]: a
    ``query`` its table's, a ``tick`` ``timers``, a ``trigger`` its
    transmit side's, an ``rx`` at the WSMP layer ``rx.wsmp``."""
    f = step.fields
    if step.op == "query":
        return (f"query.{f.get('what')}",)
    if step.op == "tick":
        return ("timers",)
    if step.op == "trigger":
        cap = _TRIGGER_CAPABILITY.get(str(f.get("action")))
        return (cap,) if cap else ()
    if step.op == "rx" and f.get("layer") == "wsmp":
        return ("rx.wsmp",)
    return ()


@dataclass(frozen=True)
class Case:
    id: str
    family: str
    rules: tuple[str, ...]
    description: str
    steps: tuple[Step, ...]
    #: capabilities (PICS) the case needs [IUT-011]
    requires: tuple[str, ...] = ()
    #: station parameters that differ from the suite's defaults
    parameters: dict[str, Any] = field(default_factory=dict)
    #: a whole ``configure`` environment of its own (trust anchors,
    #: certificates, identity), for traces with their own PKI; None: the suite's
    environment: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        # what the steps themselves need is required whatever the builder
        # declared, so a case is skipped up front (UNSUPPORTED) instead of
        # being sent to an IUT that cannot answer one of its steps [IUT-011]
        needed = [c for s in self.steps for c in step_capabilities(s)]
        extra = [c for c in dict.fromkeys(needed) if c not in self.requires]
        if extra:
            object.__setattr__(self, "requires", (*self.requires, *extra))

    def with_steps(self, steps: tuple[Step, ...]) -> Case:
        return replace(self, steps=steps)

    def summary(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "family": self.family,
            "rules": list(self.rules),
            "requires": list(self.requires),
            "description": self.description,
            "steps": len(self.steps),
        }

    def describe(self) -> dict[str, Any]:
        """The whole case as JSON-ready data (``v2v conformance list --json --steps``)."""
        return {
            **self.summary(),
            "parameters": self.parameters,
            "trace": [
                {"role": s.role, "note": s.note, "expect": s.expect, "request": s.request(), "expected": s.expected, "txChecks": list(s.tx_checks)}
                for s in self.steps
            ],
        }


@dataclass
class Exchange:
    """One request sent and what came back, for evidence."""

    role: str
    note: str
    request: dict[str, Any]
    expected: dict[str, Any] | None
    observed: dict[str, Any] | None
    outcome: str = "match"  # match, mismatch, non-strict, error
    detail: str = ""

    def to_json(self) -> dict[str, Any]:
        return {
            "role": self.role,
            "note": self.note,
            "request": self.request,
            "expected": self.expected,
            "observed": self.observed,
            "outcome": self.outcome,
            "detail": self.detail,
        }


@dataclass
class Result:
    case_id: str
    family: str
    rules: tuple[str, ...]
    description: str
    verdict: Verdict
    message: str = ""
    duration: float = 0.0
    #: the rule(s) violated, for FAIL and NON-STRICT
    violated: tuple[str, ...] = ()
    exchanges: list[Exchange] = field(default_factory=list)
    stderr: str = ""

    def to_json(self) -> dict[str, Any]:
        body: dict[str, Any] = {
            "id": self.case_id,
            "family": self.family,
            "rules": list(self.rules),
            "description": self.description,
            "verdict": self.verdict.value,
            "message": self.message,
            "durationSeconds": round(self.duration, 6),
        }
        if self.verdict not in (Verdict.PASS, Verdict.UNSUPPORTED):
            body["evidence"] = {
                "violated": list(self.violated),
                "exchanges": [e.to_json() for e in self.exchanges],
                "stderr": self.stderr,
            }
        return body
