"""The transmit check of queue order (conformance/cases/congestion.py) with
steps of several transactions in one opportunity [CNG-030], [CNG-031]: a
step queued while an earlier one of its transaction waits raises that one to
its own class, so the reference's order passes and a reorder does not."""

from __future__ import annotations

from typing import Any

import pytest

from conformance.cases import configure_for_receiver  # noqa: F401  (registers the congestion checks)
from conformance.cases.congestion import CONGESTION_CHECKS
from conformance.cases.env import IUT_ID, MS, PEER, T0, environment
from conformance.iut import ReferenceIut
from conformance.model import Step
from conformance.protocol import b64decode
from v2vproto import codec

PARAMS = codec.to_json("FunctionParameters", ("yieldPass", {"yielder": PEER, "passer": IUT_ID, "crossingPoint": {"latitude": 473_977_000, "longitude": 85_456_000, "altitude": 52_000}}))


def _frames() -> list[bytes]:
    iut = ReferenceIut()
    n = iter(range(1, 100))

    def ask(op: str, **fields: Any) -> dict[str, Any]:
        answer = iut.handle({"id": next(n), "op": op, **fields})
        assert answer["ok"], answer
        return answer

    ask("reset")
    ask("configure", **environment().configure({}))
    propose = dict(action="propose", function="yieldPass", participants=[IUT_ID, PEER], resource={"kind": "crossing", "id": 12}, durationMs=5000, parameters=PARAMS, queue=True)
    ask("trigger", time=T0, cbr=0.2, **propose)  # transaction (1001, 0), class 4
    ask("trigger", time=T0 + 2 * MS, **propose)  # (1001, 1)
    ask("trigger", time=T0 + 3 * MS, action="abort", initiator=IUT_ID, transactionId=0, reason="conflictDetected", queue=True)  # class 2
    ask("trigger", time=T0 + 5 * MS, action="abort", initiator=IUT_ID, transactionId=1, reason="conflictDetected", queue=True)
    sent = ask("trigger", time=T0 + 6 * MS, action="transmit")
    return [b64decode(f, "frame") for f in sent["frames"]]


def _order(frames: list[bytes]) -> list[tuple[str, str]]:
    step = Step("trigger", {"time": T0 + 6 * MS, "action": "transmit"}, tx_checks=("cng-order",))
    return CONGESTION_CHECKS["cng-order"](step, frames, {})


@pytest.mark.rule("CNG-030", "CNG-031")
def test_raised_steps_of_two_transactions_pass_and_reorders_fail() -> None:
    frames = _frames()
    assert len(frames) == 4
    p0, p1, a0, a1 = frames  # both PROPOSEs raised to the ABORTs' class, oldest first
    assert _order(frames) == []
    assert [r for r, _ in _order([p0, a0, p1, a1])] == ["CNG-030"]  # P1 (raised, older) after A0
    assert "CNG-031" in [r for r, _ in _order([a0, p0, p1, a1])]  # an ABORT before its PROPOSE
