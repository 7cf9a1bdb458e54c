"""Builders for valid example messages, for docs, tests and the CLI.

Values are in asn1tools' Python form (the form :mod:`v2vproto.codec` takes):
SEQUENCE = dict, CHOICE = ``(alternative, value)``, ENUMERATED = str,
BIT STRING = ``(bytes, number_of_bits)``.  Units are those of spec/messages.md:
positions in 1e-7 degree, altitudes in 0.01 m, velocities in 0.01 m/s,
heading in 0.1 degree, distances in 0.1 m, times in ms on the TAI 2004 epoch.

Every builder takes keyword overrides so that a test states only what differs.
"""

from __future__ import annotations

import copy
from typing import Any

from .security.ssp import FUNCTIONS  # TacticalFunction, enumeration order

__all__ = [
    "EXAMPLE_TIME_MS",
    "FUNCTIONS",
    "LIFECYCLES",
    "example_beacon",
    "example_coordination",
    "example_parameters",
    "examples",
    "retime",
    "TIMESTAMP_FIELDS",
]

#: 2026-06-01T12:00:00Z as TimestampMs (TAI ms since 2004-01-01; 5 leap
#: seconds lie between the epoch and this date).
EXAMPLE_TIME_MS = 707_400_005_000

LIFECYCLES = ("propose", "commit", "abort", "clear")

_HERE = {"latitude": 473_977_000, "longitude": 85_456_000, "altitude": 52_000}


def _merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    out.update(overrides)
    return out


def example_beacon(**overrides: Any) -> tuple[str, dict[str, Any]]:
    """A complete, plausible TacticalBeacon as a ``V2vMessage`` choice."""
    t = overrides.get("generationTime", EXAMPLE_TIME_MS)
    beacon: dict[str, Any] = {
        "stationId": 1001,
        "generationTime": t,
        "sequenceNumber": 42,
        "validityMs": 1000,
        "kinematics": {
            "position": dict(_HERE),
            "velocity": {"east": 1200, "north": -350, "up": 50},
            "heading": 1065,
            "horizontalAccuracy": 15,
            "verticalAccuracy": 30,
            "speedAccuracy": 20,
        },
        "intent": {
            "horizonMs": 10_000,
            "confidence": 90,
            "waypoints": [
                {"timeOffsetMs": 5_000, "position": {"latitude": 473_976_843, "longitude": 85_464_100, "altitude": 52_250}},
                {"timeOffsetMs": 10_000, "position": {"latitude": 473_976_686, "longitude": 85_472_200, "altitude": 52_500}},
            ],
        },
        "awareness": {
            "ownTrackQuality": 95,
            "neighborCount": 7,
            "sensorHealth": (b"\xe2", 8),  # gnss, imu, barometer, sidelink
            "tracks": [
                {
                    "trackId": 3,
                    "position": {"latitude": 473_981_000, "longitude": 85_450_000, "altitude": 60_000},
                    "velocity": {"east": -800, "north": 0, "up": 0},
                    "confidence": 80,
                    "cooperative": True,
                    "stationId": 1002,
                },
                {
                    "trackId": 4,
                    "position": {"latitude": 473_970_000, "longitude": 85_440_000, "altitude": 45_000},
                    "velocity": {"east": 0, "north": 300, "up": -20},
                    "confidence": 55,
                    "cooperative": False,
                },
            ],
        },
        "navIntegrity": {
            "gnssStatus": "fix3d",
            "spoofingSuspected": False,
            "jammingDetected": False,
            "horizontalProtectionLevel": 80,
            "verticalProtectionLevel": 120,
            "integrityFlags": (b"\x80", 8),  # integrityMonitoring
        },
        "operatingState": "nominal",
        "authority": {
            "level": "limited",
            "lateralBoundM": 50,
            "verticalBoundM": 15,
            "validUntil": t + 2_000,
        },
    }
    return ("beacon", _merge(beacon, overrides))


def example_parameters(function: str) -> tuple[str, dict[str, Any]]:
    """Valid function-specific parameters for ``function``."""
    t = EXAMPLE_TIME_MS
    zone = ("circle", {"center": {"latitude": 473_990_000, "longitude": 85_480_000}, "radiusM": 150, "floor": 0, "ceiling": 12_000})
    params: dict[str, dict[str, Any]] = {
        "yieldPass": {"yielder": 1001, "passer": 1002, "crossingPoint": dict(_HERE)},
        "admission": {"slotStart": t + 4_000, "slotDurationMs": 30_000},
        "sequencing": {"order": [1002, 1001, 1003], "spacingMs": 20_000},
        "rejoin": {"rejoinPoint": dict(_HERE), "rejoinTime": t + 60_000, "afterStation": 1003},
        "release": {"releaseTime": t + 1_000},
        "priority": {"priorityLevel": 6, "rationale": "medical"},
        "contingency": {"kind": "propulsionFailure", "hazardZone": zone},
        "hazardClear": {"hazardZone": zone},
    }
    if function not in params:
        raise ValueError(f"unknown tactical function {function!r}; expected one of {', '.join(FUNCTIONS)}")
    return (function, params[function])


def example_coordination(lifecycle: str = "propose", function: str = "yieldPass", **overrides: Any) -> tuple[str, dict[str, Any]]:
    """A CoordinationMessage as a ``V2vMessage`` choice.

    PROPOSE carries the function's parameters; ABORT carries an abort reason,
    CLEAR an outcome, as spec/messages.md requires [MSG-035].
    """
    if lifecycle not in LIFECYCLES:
        raise ValueError(f"unknown lifecycle {lifecycle!r}; expected one of {', '.join(LIFECYCLES)}")
    t = overrides.get("generationTime", EXAMPLE_TIME_MS)
    message: dict[str, Any] = {
        "sender": 1001,
        "generationTime": t,
        "sequenceNumber": 43,
        "initiator": 1001,
        "transactionId": 7,
        "lifecycle": lifecycle,
        "function": function,
        "participants": [1001, 1002],
        "resource": ("crossing", 12),
        "validity": {"notBefore": t, "notAfter": t + 5_000},
    }
    if lifecycle in ("propose", "commit"):
        message["parameters"] = example_parameters(function)
    if lifecycle == "abort":
        message["abortReason"] = "conflictDetected"
    if lifecycle == "clear":
        message["clearOutcome"] = "completed"
    return ("coordination", _merge(message, overrides))


def examples() -> dict[str, tuple[str, dict[str, Any]]]:
    """The named examples ``v2v encode --example NAME`` knows."""
    named: dict[str, tuple[str, dict[str, Any]]] = {"beacon": example_beacon()}
    for lifecycle in LIFECYCLES:
        named[lifecycle] = example_coordination(lifecycle)
    for function in FUNCTIONS:
        named[f"propose-{function}"] = example_coordination("propose", function)
    return named


#: The fields of the application messages whose type is TimestampMs
#: (asn1/V2V-Tactical.asn; tests/test_security_cli.py checks the list against it).
TIMESTAMP_FIELDS = frozenset({"generationTime", "validUntil", "notBefore", "notAfter", "slotStart", "rejoinTime", "releaseTime"})


def retime(message: tuple[str, dict[str, Any]], generation_ms: int) -> tuple[str, dict[str, Any]]:
    """``message`` generated at ``generation_ms`` instead: every TimestampMs
    field moves by the same amount, so its generationTime is ``generation_ms``
    and its windows (validity, authority, slots) keep their lengths and their
    place relative to it (``v2v sign`` uses it to follow the header [MSG-013])."""
    kind, body = message
    delta = generation_ms - body["generationTime"]

    def move(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: v + delta if k in TIMESTAMP_FIELDS and isinstance(v, int) else move(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return type(value)(move(v) for v in value)
        return value

    return kind, move(body)
