"""The station's mutation-survivor cases (conformance/cases/mut_station.py)
have teeth: each bug below, planted in the reference the way
``v2v conformance mutate`` plants it, FAILs the case written for it through
the public runner, while the unmutated reference PASSes the same case."""

from __future__ import annotations

import pytest

pytest.importorskip("cosmic_ray")

from conformance import mutation
from conformance.adapter import LocalIut
from conformance.cases import catalog, configure_for, tx_checker
from conformance.iut import ReferenceIut
from conformance.model import Verdict
from conformance.runner import run_cases, select_cases

#: (module, operator, original line, nth, the case that must catch it)
BUGS = [
    # a CR_limit off by a whole window (class 2 at CBR 0.30..0.50) [CNG-012]
    ("v2vproto.station.scheduler", "core/NumberReplacer", "2: (1.0, 0.040, 0.030, 0.020, 0.010),", 4, "CNG-012-m"),
    # the class-5 limit at CBR 0.80 and above lost [CNG-012]
    ("v2vproto.station.scheduler", "core/NumberReplacer", "5: (1.0, 0.020, 0.010, 0.004, 0.002),", 10, "CNG-012-n"),
    # the float tolerance turned against the frame: an exact fit refused [CNG-012]
    ("v2vproto.station.scheduler", "core/ReplaceBinaryOperator_Add_Sub", "return self.occupancy_us(priority, now) + airtime <= limit + 1e-6", 1, "CNG-011-m"),
    # 1 µs of preamble too little [CNG-011]
    ("v2vproto.station.scheduler", "core/NumberReplacer", "return 100 + (8 * frame_len + 5) // 6", 1, "CNG-011-n"),
    # the CR window one millisecond long [CNG-011]
    ("v2vproto.station.scheduler", "core/NumberReplacer", "cr_window_ms: int = 1000", 0, "CNG-011-o"),
    # a CBR report used for 1000 ms less 1 µs [CNG-010]
    ("v2vproto.station.scheduler", "core/ReplaceComparisonOperator_Gt_GtE", "if self._cbr is None or now - self._cbr[1] > self.config.cbr_max_age_ms * _MS:", 0, "CNG-010-m"),
    # CBR 0.30 taken as below the range [CNG-020]
    ("v2vproto.station.scheduler", "core/ReplaceComparisonOperator_Lt_LtE", "if cbr < CBR_RANGES[0]:", 0, "CNG-020-m"),
    # CLEAR ranked with COMMIT [CNG-001]
    ("v2vproto.station.scheduler", "core/NumberReplacer", '_LIFECYCLE_CLASS = {"abort": 2, "clear": 2, "commit": 3, "propose": 4}', 2, "CNG-030-m"),
    # the oldest, not the newest, beacon dropped from a full queue [CNG-033]
    ("v2vproto.station.scheduler", "core/NumberReplacer", "self._order += 1", 1, "CNG-033-m"),
    # the hazard relay maximum age off by 30 ms [HAZ-008]
    ("v2vproto.station.hazard", "core/NumberReplacer", "max_age_us = HAZARD_RELAY_MAX_AGE_MS * 1000", 1, "HAZ-008-m"),
    # the hazard table one entry too large [HAZ-014]
    ("v2vproto.station.hazard", "core/NumberReplacer", "MAX_HAZARDS = 256", 0, "HAZ-014-m"),
    # the timer's fast path looking at the heap's last entry, not its top [LIF-005]
    ("v2vproto.station.station", "core/NumberReplacer", "if heap and heap[0][0] <= now:", 1, "LIF-005-m"),
    # a beacon payload whose header is complete taken as cut short [RCV-005]
    ("v2vproto.station.peek", "core/ReplaceComparisonOperator_Lt_LtE", "if len(payload) < need:", 0, "RCV-005-m"),
]


def _mutant(module: str, operator: str, original: str, nth: int) -> mutation.Mutant:
    found = [m for m in mutation.enumerate_mutants([module]) if m.operator == operator and m.original == original and m.nth == nth]
    assert len(found) == 1, (module, operator, original, nth, found)
    return found[0]


@pytest.mark.rule("CNG-012", "CNG-011", "CNG-010", "CNG-020", "CNG-001", "CNG-033", "HAZ-008", "HAZ-014", "LIF-005", "RCV-005")
@pytest.mark.parametrize(("module", "operator", "original", "nth", "case_id"), BUGS, ids=[b[-1] for b in BUGS])
def test_the_case_fails_the_planted_bug_and_passes_the_reference(module: str, operator: str, original: str, nth: int, case_id: str) -> None:
    m = _mutant(module, operator, original, nth)
    source = mutation._mutated_source(mutation._source(m.module), m.operator, m.occurrence)
    assert source is not None
    cases = select_cases(catalog(), [case_id])
    assert [c.id for c in cases] == [case_id]
    mutant_run = run_cases(cases, mutation.MutantIut(mutation.Shadow(m.module, source)), configure=configure_for, tx_checker=tx_checker, strict=True)
    reference_run = run_cases(cases, LocalIut(ReferenceIut), configure=configure_for, tx_checker=tx_checker, strict=True)
    assert reference_run.results[0].verdict is Verdict.PASS, reference_run.results[0].message
    assert mutant_run.results[0].verdict in (Verdict.FAIL, Verdict.INCONCLUSIVE), (mutant_run.results[0].verdict, mutant_run.results[0].message)
