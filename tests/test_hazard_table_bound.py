"""The hazard table's bound through the public runner [HAZ-014]
(conformance/cases/rule_coverage.py): the reference passes the HAZ-014
cases, and stations whose table is bounded one too low, one too high, or
drops the first hazard learnt instead of the least recently updated each
fail at least one of them."""

from __future__ import annotations

from typing import Any

import pytest

from conformance.adapter import LocalIut
from conformance.cases import catalog, configure_for
from conformance.faulty import _station_iut
from conformance.iut import ReferenceIut
from conformance.runner import run_cases
from v2vproto.station import ReferenceStation
from v2vproto.station.hazard import MAX_HAZARDS, HazardTable


class _FirstLearntOut(HazardTable):
    """Drops the hazard learnt first: an update does not move it to the back."""

    def _store(self, entry: Any) -> None:
        self._entries[(entry.originator, entry.zone)] = entry
        while len(self._entries) > self.max_hazards:
            self._entries.popitem(last=False)


def _with_table(make: Any, name: str) -> type[ReferenceIut]:
    class Station(ReferenceStation):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self._hazards = make()

    return _station_iut(Station, name)


def _cases() -> list[Any]:
    return [c for c in catalog() if c.id.startswith("HAZ-014-")]


def _bad(iut: type[ReferenceIut]) -> set[str]:
    result = run_cases(_cases(), LocalIut(iut), configure=configure_for)
    return {r.case_id for r in result.results if r.verdict.bad}


@pytest.mark.rule("HAZ-014")
def test_the_reference_passes_the_hazard_table_cases() -> None:
    # a..d (rule_coverage.py) and any later HAZ-014 case (the mut-station family's)
    assert {f"HAZ-014-{x}" for x in "abcd"} <= {c.id for c in _cases()}
    assert _bad(ReferenceIut) == set()


@pytest.mark.rule("HAZ-014")
@pytest.mark.parametrize(
    "name, make, failing",
    [
        ("bound-255", lambda: HazardTable(MAX_HAZARDS - 1), {"HAZ-014-a"}),
        ("bound-257", lambda: HazardTable(MAX_HAZARDS + 1), {"HAZ-014-b", "HAZ-014-c", "HAZ-014-d"}),
        ("first-learnt-out", _FirstLearntOut, {"HAZ-014-c"}),
    ],
)
def test_a_wrong_hazard_table_fails_the_cases(name: str, make: Any, failing: set[str]) -> None:
    assert failing <= _bad(_with_table(make, name))
