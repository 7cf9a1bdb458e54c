"""The conformance catalog.

:func:`catalog` builds every family's cases (:mod:`.families`) on the suite's
environment (:mod:`.env`) and fills in each step's expected answer by running
the case's trace through a fresh reference oracle, in process
(:class:`conformance.iut.ReferenceIut`).  Each step also *states* its
expected answer (:mod:`.expect`: on the step, or for the older cases in
:data:`.expected.EXPECTED`), and the oracle must agree: a disagreement, or a
step that states nothing, is a build-time error.  The oracle's full answer is
what the runner compares with; the statement is what keeps the oracle honest.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache
from typing import Any

from ..caseids import check_case_ids
from ..model import Case, Step
from .env import IUT_ID, PEER2, _pem, environment
from .congestion import CONGESTION_CHECKS, congestion_family
from .families import FAMILIES
from . import canonical  # noqa: F401,E402  (registers the "canonical" family)
from . import mut_security  # noqa: F401,E402  (registers the "mut-security" family)
from . import truncation  # noqa: F401,E402  (registers the "truncation" family)
from . import mut_scope  # noqa: F401,E402  (registers the "mut-scope" family)
from .txchecks import TX_CHECKS, check_trigger

FAMILIES["congestion"] = congestion_family  # spec/congestion.md
TX_CHECKS.update(CONGESTION_CHECKS)
from .hazard import hazard_family  # noqa: E402
from .rule_coverage import hazard_table_family  # noqa: E402
from .scenario_families import family_cases  # noqa: E402
from .pinning import coverage_family, pinning_family  # noqa: E402
from .wsmp import wsmp_family  # noqa: E402
from . import mut_trust  # noqa: F401,E402  (registers the "mut-trust" family)
from . import spec_gaps  # noqa: F401,E402  (registers the "spec-gaps" family: CNG-020's floor, PKI-006)

FAMILIES["pinning"] = pinning_family
FAMILIES["coverage"] = coverage_family
FAMILIES["wsmp"] = wsmp_family
from .audit import audit_family  # noqa: E402

FAMILIES["audit"] = audit_family  # orders the expectation audit pinned (2026-12-16)
from .mut_station import MUT_STATION_CHECKS, mut_station_family  # noqa: E402

FAMILIES["mut-station"] = mut_station_family  # issue 15: the station's mutation survivors
TX_CHECKS.update(MUT_STATION_CHECKS)
from . import waiting  # noqa: F401,E402  (registers the "waiting" family: issue 15's survivors that waited on a case)
from . import reader_lists  # noqa: F401,E402  (registers the "reader-lists" family: issue 14, the strict reader's inline reads)

__all__ = ["FAMILIES", "catalog", "configure_for", "configure_for_receiver", "coverage", "oracle_answers", "tx_checker"]

tx_checker = check_trigger
FAMILIES.setdefault("hazard", hazard_family)  # relayed hazards, spec/hazards.md
FAMILIES["hazard"] = hazard_table_family(FAMILIES["hazard"])  # and the table's bound [HAZ-014]
FAMILIES.setdefault("scenario-families", family_cases)  # spec/traces.md, scenario families


def configure_for(case: Case) -> dict[str, Any]:
    """The ``configure`` request fields of ``case`` [IUT-012]."""
    from ..iut import config_parameters

    params = {**config_parameters(), **case.parameters}
    fields = environment().configure(params)
    if case.environment is not None:
        fields.update(case.environment)
    return fields


def configure_for_receiver() -> dict[str, Any]:
    """A reference receiver's configuration (station 1004, knowing the IUT's
    ticket) for the transmit-side check "accepted"."""
    from ..iut import config_parameters
    from ..protocol import b64encode

    env = environment()
    fields = env.configure(config_parameters())
    me = env.credentials[PEER2]
    fields["identity"] = {"stationId": PEER2, "certificate": b64encode(me.certificate.coer), "privateKey": _pem(me)}
    fields["certificates"].append(b64encode(env.credentials[IUT_ID].certificate.coer))
    return fields


def oracle_answers(case: Case, check_expectations: bool = True) -> tuple[Step, ...]:
    """``case``'s steps with the reference oracle's answers filled in; each
    must be what the step states (:func:`.expect.check`)."""
    from ..iut import ReferenceIut
    from . import expect as _expect
    from .expected import EXPECTED

    table = EXPECTED.get(case.id)
    if check_expectations and table is not None and len(table) != len(case.steps):
        raise _expect.ExpectationError(f"{case.id}: the expectation table has {len(table)} entries for {len(case.steps)} steps")

    oracle = ReferenceIut()
    n = 0

    def ask(op: str, fields: dict[str, Any]) -> dict[str, Any]:
        nonlocal n
        n += 1
        answer = oracle.handle({"id": n, "op": op, **fields})
        answer.pop("id", None)
        return answer

    for op, fields in (("reset", {}), ("configure", configure_for(case))):
        answer = ask(op, fields)
        if not answer["ok"]:
            raise RuntimeError(f"{case.id}: the oracle refused {op}: {answer['error']}")
    steps = []
    tx_state: dict[str, Any] = {}
    for i, step in enumerate(case.steps):
        answer = ask(step.op, step.fields)
        stated = step.expect if step.expect is not None else (table[i] if table is not None else None)
        if check_expectations:
            _expect.check(case, i, step, stated, answer)
        done = replace(step, expected=answer, expect=stated)
        if step.op == "trigger" and answer["ok"]:
            problems = check_trigger(done, answer, tx_state)
            if problems:  # the oracle must pass its own transmit checks
                raise RuntimeError(f"{case.id}: the reference fails its own transmit check: {problems}")
        steps.append(done)
    return tuple(steps)


@cache
def _catalog() -> tuple[Case, ...]:
    env = environment()
    cases: list[Case] = []
    seen: set[str] = set()
    for builder in FAMILIES.values():
        for case in builder(env):
            if case.id in seen:
                raise RuntimeError(f"duplicate case ID {case.id}")
            seen.add(case.id)
            cases.append(case.with_steps(oracle_answers(case)))
    problems = check_case_ids(c.id for c in cases)  # well formed, in the scheme's order [IUT-021]
    if problems:
        raise RuntimeError("case IDs: " + "; ".join(problems))
    return tuple(cases)


def catalog() -> list[Case]:
    """Every case, in catalog order, with the oracle's answers."""
    return list(_catalog())


def coverage() -> dict[str, Any]:
    """The rules x cases matrix (``v2v spec coverage --json``).

    Cases check the rules that bind an implementation; the adapter's rules
    are checked by the runner on every exchange and the toolkit's by its own
    tests (spec/README.md, "Whom each rule binds"), so the summary counts
    each party apart and ``uncoveredImplementation`` is what a missing case
    means."""
    from v2vproto.spec_rules import BINDS, load_rules

    rules = load_rules()
    cases = catalog()
    by_rule: dict[str, list[str]] = {rid: [] for rid in sorted(rules)}
    unknown: set[str] = set()
    for c in cases:
        for rid in c.rules:
            if rid in by_rule:
                by_rule[rid].append(c.id)
            else:
                unknown.add(rid)
    uncovered = [rid for rid, ids in by_rule.items() if not ids]
    by_party = {}
    for party in BINDS:
        ids = [rid for rid in by_rule if rules[rid].binds == party]
        missing = [rid for rid in ids if not by_rule[rid]]
        by_party[party] = {"rules": len(ids), "covered": len(ids) - len(missing), "uncovered": len(missing)}
    return {
        "rules": {
            rid: {
                "level": rules[rid].level,
                "binds": rules[rid].binds,
                "file": rules[rid].file,
                "section": rules[rid].section,
                "cases": ids,
            }
            for rid, ids in by_rule.items()
        },
        "uncovered": uncovered,
        "uncoveredImplementation": [rid for rid in uncovered if rules[rid].binds == "implementation"],
        "unknown": sorted(unknown),
        "summary": {
            "rules": len(by_rule),
            "covered": len(by_rule) - len(uncovered),
            "uncovered": len(uncovered),
            "cases": len(cases),
            "byParty": by_party,
        },
    }
