"""A relayed origin signed with a certificate list [HAZ-005], [SEC-021]: it is
judged as the ticket's (the first certificate), and each carried certificate
is read once, by the envelope parse [SEC-008] -- what no adapter answer
shows, so it is counted here (the reads of ``Certificate.from_bytes``) with
the originator's ticket unknown to the receiver, the case where a second
read would happen."""

from __future__ import annotations

from typing import Any

import pytest

from conformance.cases import catalog, configure_for
from conformance.cases.env import OPERATOR, environment
from conformance.iut import ReferenceIut
from conformance.protocol import b64encode
from v2vproto.security import certificates

CASES = {c.id: c for c in catalog()}


def _run(case_id: str, monkeypatch: pytest.MonkeyPatch, *, know_ticket: bool) -> tuple[list[tuple[str, str]], list[int]]:
    case = CASES[case_id]
    fields = configure_for(case)
    ticket = b64encode(environment().credentials[OPERATOR].certificate.coer)
    assert ticket in fields["certificates"]
    if not know_ticket:
        fields["certificates"] = [c for c in fields["certificates"] if c != ticket]
    iut = ReferenceIut()
    assert iut.handle({"id": 1, "op": "reset"})["ok"]
    assert iut.handle({"id": 2, "op": "configure", **fields})["ok"]
    reads: list[int] = []
    original = certificates.Certificate.from_bytes.__func__  # type: ignore[attr-defined]

    def counted(cls: Any, coer: bytes) -> Any:
        reads.append(len(coer))
        return original(cls, coer)

    monkeypatch.setattr(certificates.Certificate, "from_bytes", classmethod(counted))
    answers = []
    for i, step in enumerate(case.steps):
        answer = iut.handle({"id": 3 + i, "op": step.op, **step.fields})
        answers.append((answer["verdict"], answer["reason"]))
    return answers, reads


@pytest.mark.rule("SEC-008", "HAZ-005", "SEC-021")
@pytest.mark.parametrize("case_id", ["HAZ-005-d", "PKI-001-aa", "HAZ-005-e"])
@pytest.mark.parametrize("know_ticket", [True, False])
def test_a_relayed_origins_certificates_are_read_once(case_id: str, know_ticket: bool, monkeypatch: pytest.MonkeyPatch):
    answers, reads = _run(case_id, monkeypatch, know_ticket=know_ticket)
    # the ticket comes with the origin, so knowing it beforehand changes no verdict
    assert answers == [("ACCEPT", "OK"), ("REJECT", "REPLAYED_SPDU")]
    assert [(s.expected["verdict"], s.expected["reason"]) for s in CASES[case_id].steps] == answers
    # the parse read every carried certificate; nothing reads one again
    assert reads == [], f"{case_id}: {len(reads)} certificate(s) read again after the parse"
