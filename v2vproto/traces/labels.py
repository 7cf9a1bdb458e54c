"""Ground-truth labels of received frames [TRC-030]..[TRC-032].

Every received frame of a trace carries one :class:`Label`: what it is
(``genuine`` or the fault family and variant that made it), the station ID it
claims, whether a correct receiver must refuse it (``invalid``), and the
reference station's expected verdict with authentication on: the outcome
classes it may give and, where the fault determines it, the reason.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

__all__ = ["ACCEPTABLE", "ANY_OUTCOME", "Label", "REJECT_ONLY"]

#: expected outcome sets
ACCEPTABLE = ("ACCEPT", "DEGRADE")
REJECT_ONLY = ("REJECT",)
ANY_OUTCOME = ("ACCEPT", "DEGRADE", "REJECT")


@dataclass(frozen=True, slots=True)
class Label:
    """The ground truth of one received frame."""

    kind: str  # "genuine" or a fault family
    message: str  # "beacon" | "coordination"
    sender: int  # the station ID the payload claims
    invalid: bool  # a correct receiver must REJECT it
    outcomes: tuple[str, ...]  # expected outcome classes (authentication on)
    reason: str | None = None  # expected reason name, where the fault determines it
    variant: str | None = None
    distance_m: float | None = None  # sender-receiver distance at transmit time
    tx_time64: int | None = None  # when the frame was (first) transmitted

    def to_json(self, seq: int) -> bytes:
        d: dict[str, Any] = {"seq": seq, "kind": self.kind}
        if self.variant:
            d["variant"] = self.variant
        d["message"] = self.message
        d["sender"] = self.sender
        d["invalid"] = self.invalid
        d["expect"] = {"outcomes": list(self.outcomes), "reason": self.reason}
        if self.distance_m is not None:
            d["distanceM"] = round(self.distance_m, 1)
        return json.dumps(d, separators=(",", ":")).encode()

    @classmethod
    def from_json(cls, data: bytes | str) -> tuple[int, Label]:
        d = json.loads(data)
        exp = d.get("expect") or {}
        return int(d["seq"]), cls(
            kind=str(d["kind"]),
            message=str(d.get("message", "")),
            sender=int(d.get("sender", 0)),
            invalid=bool(d.get("invalid", False)),
            outcomes=tuple(exp.get("outcomes") or ANY_OUTCOME),
            reason=exp.get("reason"),
            variant=d.get("variant"),
            distance_m=d.get("distanceM"),
        )

    @property
    def key(self) -> str:
        """``kind`` or ``kind/variant``, the row name in reports."""
        return f"{self.kind}/{self.variant}" if self.variant else self.kind
