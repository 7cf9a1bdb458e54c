"""Degrade rules [DEG-001]..[DEG-006]: authentic and valid, but used with
reduced authority.

:func:`degrade_causes` lists every cause a frame has, in priority order (the
first is the verdict's reason); :func:`reduced_authority` turns causes into
the authority cap (the highest AuthorityLevel the content may be used with)
and a factor in 0..1 (the product of the causes' factors).
"""

from __future__ import annotations

from typing import Any

from ..reasons import Reason
from .config import StationConfig
from .neighbors import DISTANCE_UNAVAILABLE, SPEED_ACCURACY_UNAVAILABLE
from .verdict import AUTHORITY_LEVELS

__all__ = ["AUTHORITY_CAP", "CAUSE_RULE", "PRIORITY", "degrade_causes", "reduced_authority"]

#: Causes, most severe first: the verdict's reason is the first present [DEG-006].
PRIORITY: tuple[Reason, ...] = (
    Reason.DEGRADED_SPOOFING_SUSPECTED,
    Reason.DEGRADED_LOW_INTEGRITY,
    Reason.DEGRADED_PAST_DEADLINE,
    Reason.DEGRADED_LOW_ACCURACY,
    Reason.DEGRADED_LOW_CONFIDENCE,
)

#: The highest authority a cause leaves [DEG-006].
AUTHORITY_CAP: dict[Reason, str] = {
    Reason.DEGRADED_SPOOFING_SUSPECTED: "none",
    Reason.DEGRADED_LOW_INTEGRITY: "advisory",
    Reason.DEGRADED_PAST_DEADLINE: "advisory",
    Reason.DEGRADED_LOW_ACCURACY: "limited",
    Reason.DEGRADED_LOW_CONFIDENCE: "limited",
}

#: The rule each cause comes from.
CAUSE_RULE: dict[Reason, str] = {
    Reason.DEGRADED_PAST_DEADLINE: "DEG-001",
    Reason.DEGRADED_LOW_INTEGRITY: "DEG-002",
    Reason.DEGRADED_SPOOFING_SUSPECTED: "DEG-003",
    Reason.DEGRADED_LOW_CONFIDENCE: "DEG-004",
    Reason.DEGRADED_LOW_ACCURACY: "DEG-005",
}

_LOW_FIX = frozenset({"noFix", "fix2d"})
_INTEGRITY_ALERT = 0x40  # IntegrityFlags bit 1


def _factor(config: StationConfig, cause: Reason) -> float:
    return {
        Reason.DEGRADED_PAST_DEADLINE: config.factor_past_deadline,
        Reason.DEGRADED_LOW_INTEGRITY: config.factor_low_integrity,
        Reason.DEGRADED_SPOOFING_SUSPECTED: config.factor_spoofing_suspected,
        Reason.DEGRADED_LOW_CONFIDENCE: config.factor_low_confidence,
        Reason.DEGRADED_LOW_ACCURACY: config.factor_low_accuracy,
    }[cause]


def degrade_causes(config: StationConfig, kind: str, body: dict[str, Any], age_us: int) -> tuple[Reason, ...]:
    """Every degrade cause of a frame that passed all reject checks, priority order."""
    found: set[Reason] = set()
    if age_us > config.us.tactical_deadline:  # DEG-001
        found.add(Reason.DEGRADED_PAST_DEADLINE)
    if kind == "beacon":
        nav = body["navIntegrity"]
        if nav["spoofingSuspected"]:  # DEG-003
            found.add(Reason.DEGRADED_SPOOFING_SUSPECTED)
        flags = nav["integrityFlags"][0]
        if (  # DEG-002 (a protection level at the sentinel is "unknown", never small [MSG-002])
            nav["gnssStatus"] in _LOW_FIX
            or nav["jammingDetected"]
            or (flags and flags[0] & _INTEGRITY_ALERT)
            or nav["horizontalProtectionLevel"] > config.max_horizontal_protection_level_dm
            or nav["verticalProtectionLevel"] > config.max_vertical_protection_level_dm
        ):
            found.add(Reason.DEGRADED_LOW_INTEGRITY)
        kin = body["kinematics"]
        if (  # DEG-005, MSG-002: an unavailable accuracy is low accuracy, never a value
            kin["horizontalAccuracy"] >= DISTANCE_UNAVAILABLE
            or kin["verticalAccuracy"] >= DISTANCE_UNAVAILABLE
            or kin["speedAccuracy"] >= SPEED_ACCURACY_UNAVAILABLE
            or kin["horizontalAccuracy"] > config.max_horizontal_accuracy_dm
            or kin["verticalAccuracy"] > config.max_vertical_accuracy_dm
            or kin["speedAccuracy"] > config.max_speed_accuracy_cms
        ):
            found.add(Reason.DEGRADED_LOW_ACCURACY)
        if (  # DEG-004
            body["awareness"]["ownTrackQuality"] < config.min_track_quality_pct
            or body["intent"]["confidence"] < config.min_intent_confidence_pct
        ):
            found.add(Reason.DEGRADED_LOW_CONFIDENCE)
    if not found:
        return ()
    return tuple(c for c in PRIORITY if c in found)


def reduced_authority(config: StationConfig, causes: tuple[Reason, ...]) -> tuple[str, float]:
    """(authority cap, factor) for a set of causes; ("full", 1.0) for none [DEG-006]."""
    level = len(AUTHORITY_LEVELS) - 1
    factor = 1.0
    for cause in causes:
        level = min(level, AUTHORITY_LEVELS.index(AUTHORITY_CAP[cause]))
        factor *= _factor(config, cause)
    return AUTHORITY_LEVELS[level], factor
