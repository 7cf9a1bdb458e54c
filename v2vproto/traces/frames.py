"""The send side of a scenario: message values and signed frames [TRC-011], [TRC-013].

:class:`Sender` keeps what a real station keeps for its transmissions: one
sequence counter per message class [MSG-012], its signer inclusion policy
[SEC-022] and its credential.  A frame is built (encoded and signed) at most
once, when some receiver or some fault needs it, and the bytes are reused for
every copy.
"""

from __future__ import annotations

import math
from typing import Any

from ..codec import encode_pdu
from ..security import Credential, SignerInclusionPolicy, sign_data
from .scenario import Aircraft, Scenario

__all__ = ["Sender", "beacon_message", "coordination_message", "sign_frame"]

_STATE_AUTHORITY = {
    "nominal": "limited",
    "holding": "advisory",
    "landing": "limited",
    "takeoff": "limited",
    "contingency": "full",
    "emergency": "full",
    "degraded": "advisory",
}


class Sender:
    """Transmit-side state of one station."""

    __slots__ = ("station_id", "credential", "seq", "policy")

    def __init__(self, station_id: int, credential: Credential, certificate_period_ms: int = 1000) -> None:
        self.station_id = station_id
        self.credential = credential
        self.seq = {"beacon": 0, "coordination": 0}
        self.policy = SignerInclusionPolicy(certificate_period_ms)

    def next_seq(self, kind: str) -> int:
        """The sequence number of the next message of ``kind`` [MSG-012]."""
        value = self.seq[kind]
        self.seq[kind] = (value + 1) % 65536
        return value


def _clamp(v: float, lo: int, hi: int) -> int:
    return max(lo, min(hi, round(v)))


def beacon_message(
    scn: Scenario, ac: Aircraft, t: float, seq: int, gen_ms: int, neighbor_count: int
) -> tuple[str, dict[str, Any]]:
    """The TacticalBeacon of ``ac`` at scenario time ``t`` (s)."""
    pos, vel, state = ac.state(t)
    heading = ac.heading(vel)
    waypoints = []
    for off_ms in (5_000, 10_000):
        waypoints.append({"timeOffsetMs": off_ms, "position": scn.to_wgs84(ac.predict(t + off_ms / 1000))})
    return (
        "beacon",
        {
            "stationId": ac.id,
            "generationTime": gen_ms,
            "sequenceNumber": seq,
            "validityMs": 1000,
            "kinematics": {
                "position": scn.to_wgs84(pos),
                "velocity": {
                    "east": _clamp(vel[0] * 100, -10000, 10000),
                    "north": _clamp(vel[1] * 100, -10000, 10000),
                    "up": _clamp(vel[2] * 100, -10000, 10000),
                },
                "heading": _clamp(heading * 10, 0, 3599) if not math.isnan(heading) else 3600,
                "horizontalAccuracy": 15,
                "verticalAccuracy": 30,
                "speedAccuracy": 20,
            },
            "intent": {"horizonMs": 10_000, "confidence": 90, "waypoints": waypoints},
            "awareness": {
                "ownTrackQuality": 95,
                "neighborCount": min(neighbor_count, 255),
                "sensorHealth": (b"\xe2", 8),
                "tracks": [],
            },
            "navIntegrity": {
                "gnssStatus": "fix3d",
                "spoofingSuspected": False,
                "jammingDetected": False,
                "horizontalProtectionLevel": 80,
                "verticalProtectionLevel": 120,
                "integrityFlags": (b"\x80", 8),
            },
            "operatingState": state,
            "authority": {
                "level": _STATE_AUTHORITY.get(state, "limited"),
                "lateralBoundM": 50,
                "verticalBoundM": 15,
                "validUntil": gen_ms + 2_000,
            },
        },
    )


def coordination_message(scn: Scenario, script: dict[str, Any], seq: int, gen_ms: int) -> tuple[str, dict[str, Any]]:
    """A CoordinationMessage from a scripted event (validity in scenario seconds)."""
    msg = {k: v for k, v in script.items() if k != "validityS" and not k.startswith("_")}
    if "_relayOf" in script and scn.context is not None:  # a relayed hazard [HAZ-003]
        msg["hazardRelay"] = scn.context.origin_frame(script)
    nb, na = script["validityS"]
    msg["generationTime"] = gen_ms
    msg["sequenceNumber"] = seq
    msg["validity"] = {"notBefore": min(gen_ms, scn.time64(nb) // 1000), "notAfter": max(gen_ms, scn.time64(na) // 1000)}
    return ("coordination", msg)


def sign_frame(message: tuple[str, dict[str, Any]], credential: Credential, gen_time64: int, signer: str) -> bytes:
    """Encode and sign ``message`` (generation time in µs, MSG-013)."""
    return sign_data(encode_pdu(message), credential=credential, generation_time=gen_time64, signer=signer)
