"""Trace metadata -> what a receiver needs: one place [TRC-060], [DEC-012].

:func:`station_config_for` is the reference station's configuration for a
trace's frames (the receiver timing the labels assume, from the ``faults``
metadata; the defaults where a trace does not record them, or for an input
without metadata); :func:`ground_truth` the ground-truth link counts of the
``v2v.trace.summary`` record (TRC-002) and the PRR they give.  ``v2v trace
replay`` and ``v2v decode`` both use them, so both judge a trace's frames
alike (DEC-023).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..linkstats import DEFAULT_DEADLINE_MS

__all__ = ["DEFAULT_TIMING", "GroundTruth", "ground_truth", "leap_seconds", "station_config_for"]

#: The receiver timing a trace's ``faults`` metadata may record, and its
#: defaults (the station's own, spec/station.md).
DEFAULT_TIMING = {
    "max_age_beacon_ms": 1000,
    "max_age_coordination_ms": 2000,
    "future_tolerance_ms": 100,
}


def station_config_for(
    meta: dict[str, Any] | None,
    deadline_ms: int = DEFAULT_DEADLINE_MS,
    *,
    authenticate: bool = True,
    overrides: dict[str, Any] | None = None,
) -> Any:
    """The :class:`~v2vproto.station.StationConfig` for the frames of an
    input: the trace's receiver timing when it records it, else the
    defaults; ``overrides`` sets further fields.  Raises ValueError /
    TypeError for timing values that are not integers."""
    from ..station import StationConfig

    faults = (meta or {}).get("faults") or {}
    if not isinstance(faults, dict):
        raise TypeError("the faults metadata is not an object")
    timing = {k: int(faults.get(k, v)) for k, v in DEFAULT_TIMING.items()}
    return StationConfig(authenticate=authenticate, tactical_deadline_ms=deadline_ms, **timing, **(overrides or {}))


def leap_seconds(meta: dict[str, Any] | None) -> int | None:
    """The trace's leap-second offset (TRC-003), or None when it has none."""
    try:
        return int(meta["timeBase"]["leapSeconds"])  # type: ignore[index]
    except (KeyError, TypeError, ValueError):
        return None


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """Transmissions from senders within range, and those of them received."""

    in_range: int
    delivered_in_range: int

    @property
    def prr(self) -> float | None:
        return self.delivered_in_range / self.in_range if self.in_range else None


def ground_truth(summary: dict[str, Any] | None) -> GroundTruth | None:
    """The ground-truth counts of a ``v2v.trace.summary`` record, summed over
    receivers (None without one)."""
    if not summary:
        return None
    try:
        in_range = sum(int(v) for v in (summary.get("inRange") or {}).values())
        delivered = sum(int(v) for v in (summary.get("deliveredInRange") or {}).values())
    except (TypeError, ValueError, AttributeError):
        return None
    return GroundTruth(in_range, delivered)
