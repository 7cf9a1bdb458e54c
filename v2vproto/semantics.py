"""Checks on a decoded message that the ASN.1 types cannot express.

The codec guarantees ranges and sizes [ENC-004]; these rules tie fields to
each other (spec/messages.md).  :func:`check_message` returns the first
violation, or None; the reference station turns a violation into a REJECT
with reason INCONSISTENT_PAYLOAD.  Rules that need the envelope or the
certificate ([MSG-011], [MSG-013]) are checked by the station.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["Violation", "check_message"]


@dataclass(frozen=True)
class Violation:
    rule: str
    path: str
    detail: str

    def __str__(self) -> str:
        return f"{self.path}: {self.detail} [{self.rule}]"


def _check_beacon(b: dict[str, Any]) -> Violation | None:
    intent = b["intent"]
    last = -1
    for i, wp in enumerate(intent["waypoints"]):
        offset = wp["timeOffsetMs"]
        if offset <= last:
            return Violation("MSG-014", f"beacon.intent.waypoints[{i}].timeOffsetMs", f"{offset} ms is not after the previous waypoint ({last} ms)")
        if offset > intent["horizonMs"]:
            return Violation("MSG-014", f"beacon.intent.waypoints[{i}].timeOffsetMs", f"{offset} ms is beyond the intent horizon ({intent['horizonMs']} ms)")
        last = offset
    for i, track in enumerate(b["awareness"]["tracks"]):
        if track["cooperative"] != ("stationId" in track):
            detail = "a cooperative track must carry stationId" if track["cooperative"] else "a non-cooperative track must not carry stationId"
            return Violation("MSG-014", f"beacon.awareness.tracks[{i}]", detail)
    if b["authority"]["validUntil"] < b["generationTime"]:
        return Violation("MSG-015", "beacon.authority.validUntil", "authority lapses before the beacon was generated")
    return None


def _check_coordination(c: dict[str, Any]) -> Violation | None:
    participants = c["participants"]
    if c["initiator"] not in participants:
        return Violation("MSG-030", "coordination.initiator", f"initiator {c['initiator']} is not among the participants")
    if c["sender"] not in participants:
        return Violation("MSG-030", "coordination.sender", f"sender {c['sender']} is not among the participants")
    if c["lifecycle"] == "propose" and c["sender"] != c["initiator"]:
        return Violation("MSG-030", "coordination.sender", "a PROPOSE must be sent by its initiator")
    window = c["validity"]
    if window["notBefore"] > window["notAfter"]:
        return Violation("MSG-031", "coordination.validity", "notBefore is after notAfter")
    params = c.get("parameters")
    if params is not None and params[0] != c["function"]:
        return Violation("MSG-032", "coordination.parameters", f"parameters are for {params[0]}, the function is {c['function']}")
    required = {"propose": "parameters", "abort": "abortReason", "clear": "clearOutcome"}.get(c["lifecycle"])
    if required and required not in c:
        return Violation("MSG-035", f"coordination.{required}", f"a {c['lifecycle'].upper()} must carry {required}")
    return None


def check_message(message: tuple[str, dict[str, Any]]) -> Violation | None:
    """The first cross-field rule ``message`` (a V2vMessage choice) breaks."""
    kind, body = message
    if kind == "beacon":
        return _check_beacon(body)
    if kind == "coordination":
        return _check_coordination(body)
    return None
