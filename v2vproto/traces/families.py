"""Scenario families: the stressors of the paper's Table IV beyond link
impairment and faults, with ground-truth tags [FAM-001]..[FAM-008].

A family engine edits what the aircraft send -- beacon content, extra
coordination episodes -- and tags each affected transmission with what it
is (the label's ``variant`` of a genuine frame: ``genuine/nav-alert``).
What a tag obliges the receive side to do is :data:`TAG_RULES`, read from
spec/station.md: the replay checks every tagged frame's verdict against it
(:func:`tag_consistent`), so a trace of a family is also a test of the
station's degrade and lifecycle rules.

* **nav-integrity** -- some aircraft go through a navigation-integrity
  event: a protection level that ramps up past its bound (integrity alert,
  then a 2-D fix), GNSS jamming (no fix), suspected spoofing, or a position
  that drifts away from the truth while every integrity field stays nominal
  (corruption that carries no flag);
* **degraded-observability** -- beacons carry cooperative-perception tracks
  of the nearest neighbours; some aircraft lose camera and radar health, the
  confidence of their tracks drops, and so does their own track quality;
* **intruder-burst** -- hotspot episodes with a burst of aircraft that
  crowd the pad and each propose their own admission to it;
* **mixed-equipage** -- uncooperative intruders that send nothing fly
  through the area and appear only as non-cooperative tracks in the beacons
  of the aircraft that sense them;
* **pad-jitter** -- hotspot episodes whose pad position and slot times
  jitter, with a second wave-off: ABORT (waveOff) of the rejoin, then a
  second REJOIN.

(The context-update family is :mod:`.context`.)
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from .scenario import Aircraft, Scenario

__all__ = ["TAG_RULES", "FamilyEngine", "tag_consistent"]

# -- what a tag obliges the receiver to do (spec/station.md) -------------------------

_LOW_AUTHORITY = ("none", "advisory")


def _reordered(v: Any) -> bool:
    return v.reason.name == "OUT_OF_ORDER_BEACON"  # SEQ-003: no belief, no authority


def _has(cause: str) -> Callable[[Any], bool]:
    def check(v: Any) -> bool:
        return v.outcome.name == "DEGRADE" and cause in {c.name for c in v.degrade_causes}

    return check


def _lacks(cause: str) -> Callable[[Any], bool]:
    def check(v: Any) -> bool:
        return v.outcome.name != "REJECT" and cause not in {c.name for c in v.degrade_causes}

    return check


_LIFECYCLE_REJECTS = {"UNKNOWN_TRANSACTION", "TRANSACTION_EXPIRED", "INVALID_LIFECYCLE_TRANSITION", "NOT_A_PARTICIPANT"}

#: tag -> (rule, what the verdict must be, in words, predicate over the Verdict)
TAG_RULES: dict[str, tuple[str, str, Callable[[Any], bool]]] = {
    "nav-alert": ("DEG-002", "DEGRADE with DEGRADED_LOW_INTEGRITY, authority at most advisory",
                  lambda v: _reordered(v) or (_has("DEGRADED_LOW_INTEGRITY")(v) and v.authority in _LOW_AUTHORITY)),
    "nav-spoofing": ("DEG-003", "DEGRADE with DEGRADED_SPOOFING_SUSPECTED, no authority",
                     lambda v: _reordered(v) or (_has("DEGRADED_SPOOFING_SUSPECTED")(v) and v.authority == "none")),
    "nav-degrading": ("DEG-002", "protection level raised but within its bound: no low-integrity cause",
                      lambda v: _lacks("DEGRADED_LOW_INTEGRITY")(v)),
    "nav-corrupt-unflagged": ("DEG-002", "a corrupted position with nominal integrity cannot be told: no low-integrity cause (undetected)",
                              lambda v: _lacks("DEGRADED_LOW_INTEGRITY")(v)),
    "observability-low": ("DEG-004", "DEGRADE with DEGRADED_LOW_CONFIDENCE, authority at most limited",
                          lambda v: _reordered(v) or (_has("DEGRADED_LOW_CONFIDENCE")(v) and v.authority != "full")),
    "observability-dropping": ("DEG-004", "track confidence drops, own track quality within bound: no low-confidence cause",
                               lambda v: _lacks("DEGRADED_LOW_CONFIDENCE")(v)),
    "intruder-track": ("MSG-014", "a beacon with non-cooperative tracks is valid: not rejected",
                       lambda v: v.outcome.name != "REJECT"),
    "burst-admission": ("LIF-009", "a competing admission PROPOSE opens its own transaction: not rejected",
                        lambda v: v.outcome.name != "REJECT"),
    "hazard-relay": ("HAZ-011", "a relay of a genuine hazard: taken, or refused as a duplicate (HAZ-009) or a superseded revision (HAZ-010)",
                     lambda v: v.outcome.name != "REJECT" or v.rule in ("HAZ-009", "HAZ-010")),
    "waveoff": ("LIF-004", "ABORT (waveOff) by a participant: taken, unless its proposal was never heard",
                lambda v: v.outcome.name != "REJECT" or v.reason.name in _LIFECYCLE_REJECTS),
    "rejoin": ("LIF-004", "the rejoin PROPOSE / COMMIT: taken, unless its proposal was never heard",
               lambda v: v.outcome.name != "REJECT" or v.reason.name in _LIFECYCLE_REJECTS),
}


def tag_consistent(tag: str, verdict: Any) -> bool:
    """Whether ``verdict`` is what the spec requires of a frame tagged ``tag``."""
    return TAG_RULES[tag][2](verdict)


# -- the engine -----------------------------------------------------------------------

#: navigation-integrity event kinds, dealt to affected aircraft in turn
NAV_EVENTS = ("degrading", "jamming", "spoofing", "corrupt-unflagged")


class FamilyEngine:
    """The stressors of one family for one scenario (see the module docstring)."""

    def __init__(self, scn: Scenario, family: str) -> None:
        self.scn = scn
        self.family = family
        cfg = scn.cfg
        rng = random.Random(f"v2v-family/{family}/{cfg.seed}")
        self.rng = rng
        ids = list(cfg.station_ids)
        dur = cfg.duration_s
        #: aircraft -> (event kind, start s, length s)
        self.events: dict[int, tuple[str, float, float]] = {}
        if family in ("nav-integrity", "degraded-observability"):
            k = max(1, round(len(ids) * 0.25))
            chosen = rng.sample(ids, k)
            for i, sid in enumerate(sorted(chosen)):
                start = rng.uniform(0.0, max(dur * 0.4, 0.1))
                length = max(dur * 0.5, 2.0)
                self.events[sid] = (NAV_EVENTS[i % len(NAV_EVENTS)] if family == "nav-integrity" else "sensor-loss", start, length)
        #: uncooperative intruders: (start point, velocity, altitude) [FAM-005]
        self.intruders: list[tuple[tuple[float, float], tuple[float, float], float]] = []
        if family == "mixed-equipage":
            half = cfg.side_m / 2
            for _ in range(max(2, len(ids) // 10)):
                a = rng.uniform(0, 2 * math.pi)
                speed = rng.uniform(10.0, 20.0)
                start = (-math.cos(a) * half, -math.sin(a) * half)
                self.intruders.append((start, (math.cos(a) * speed, math.sin(a) * speed), rng.uniform(*cfg.altitude_m)))
        self.tagged: dict[str, int] = {}

    # -- beacons ----------------------------------------------------------------------

    def beacon(self, ac: Aircraft, t: float, body: dict[str, Any]) -> str | None:
        """Edit ``ac``'s beacon at ``t`` in place; its tag (None: untagged)."""
        fam = self.family
        tag = None
        if fam == "nav-integrity":
            tag = self._nav(ac, t, body)
        elif fam == "degraded-observability":
            tag = self._observability(ac, t, body)
        elif fam == "mixed-equipage":
            tag = self._intruder_tracks(ac, t, body)
        if tag is not None:
            self.tagged[tag] = self.tagged.get(tag, 0) + 1
        return tag

    def _phase(self, sid: int, t: float) -> tuple[str, float] | None:
        ev = self.events.get(sid)
        if ev is None:
            return None
        kind, start, length = ev
        if not start <= t <= start + length:
            return None
        return kind, (t - start) / length

    def _nav(self, ac: Aircraft, t: float, body: dict[str, Any]) -> str | None:
        ph = self._phase(ac.id, t)
        if ph is None:
            return None
        kind, f = ph
        nav = body["navIntegrity"]
        if kind == "degrading":  # HPL 8 m -> 120 m; alert past 50 m, 2-D fix past 80 m
            hpl = round(80 + f * 1120)
            nav["horizontalProtectionLevel"] = hpl
            nav["verticalProtectionLevel"] = min(round(120 + f * 900), 10001)
            if hpl > 500:
                nav["integrityFlags"] = (b"\xc0", 8)  # integrityMonitoring + integrityAlert
            if hpl > 800:
                nav["gnssStatus"] = "fix2d"
            return "nav-alert" if hpl > 500 or nav["verticalProtectionLevel"] > 750 else "nav-degrading"
        if kind == "jamming":
            nav["jammingDetected"] = True
            nav["gnssStatus"] = "noFix"
            nav["integrityFlags"] = (b"\x90", 8)  # integrityMonitoring + inertialCoasting
            return "nav-alert"
        if kind == "spoofing":
            nav["spoofingSuspected"] = True
            return "nav-spoofing"
        # corrupt-unflagged: the reported position drifts up to 150 m east; every integrity field stays nominal
        pos = dict(body["kinematics"]["position"])
        pos["longitude"] += round(150.0 * f / self.scn._m_per_lon)
        body["kinematics"]["position"] = pos
        return "nav-corrupt-unflagged"

    def _neighbours(self, ac: Aircraft, t: float, radius: float, k: int) -> list[tuple[float, int]]:
        p = ac.position(t)
        near = []
        for sid, other in self.scn.aircraft.items():
            if sid == ac.id:
                continue
            q = other.position(t)
            d = math.hypot(p[0] - q[0], p[1] - q[1])
            if d <= radius:
                near.append((d, sid))
        near.sort()
        return near[:k]

    def _track(self, tid: int, pos: tuple[float, float, float], vel: tuple[float, float, float], confidence: int, sid: int | None) -> dict[str, Any]:
        track: dict[str, Any] = {
            "trackId": tid,
            "position": self.scn.to_wgs84(pos),
            "velocity": {k: max(-10000, min(10000, round(v * 100))) for k, v in zip(("east", "north", "up"), vel)},
            "confidence": max(0, min(100, confidence)),
            "cooperative": sid is not None,
        }
        if sid is not None:
            track["stationId"] = sid
        return track

    def _observability(self, ac: Aircraft, t: float, body: dict[str, Any]) -> str | None:
        ph = self._phase(ac.id, t)
        drop = ph[1] if ph is not None else 0.0
        tracks = []
        for i, (d, sid) in enumerate(self._neighbours(ac, t, 400.0, 4)):
            other = self.scn.aircraft[sid]
            pos, vel, _ = other.state(t)
            base = 95 - d / 20.0
            tracks.append(self._track(i, pos, vel, round(base * (1.0 - 0.85 * drop)), sid))
        body["awareness"]["tracks"] = tracks
        body["awareness"]["sensorHealth"] = (b"\xfa", 8)  # gnss, imu, barometer, radar, camera, sidelink
        if ph is None:
            return None
        # camera lost first, then radar [FAM-004]
        body["awareness"]["sensorHealth"] = (b"\xfa" if drop < 0.3 else b"\xf2" if drop < 0.6 else b"\xe2", 8)
        quality = round(95 - 75 * drop)
        body["awareness"]["ownTrackQuality"] = quality
        return "observability-low" if quality < 50 else "observability-dropping"

    def intruder_position(self, i: int, t: float) -> tuple[float, float, float]:
        (x, y), (vx, vy), z = self.intruders[i]
        return (x + vx * t, y + vy * t, z)

    def _intruder_tracks(self, ac: Aircraft, t: float, body: dict[str, Any]) -> str | None:
        p = ac.position(t)
        tracks = []
        for i in range(len(self.intruders)):
            q = self.intruder_position(i, t)
            d = math.hypot(p[0] - q[0], p[1] - q[1])
            if d <= 250.0:  # the sensing range [FAM-005]
                (vx, vy) = self.intruders[i][1]
                tracks.append(self._track(100 + i, q, (vx, vy, 0.0), round(90 - d / 10.0), None))
        if not tracks:
            return None
        body["awareness"]["tracks"] = tracks
        return "intruder-track"

    # -- the generator's side -----------------------------------------------------------

    def tag_message(self, ac: Aircraft, t: float, script: dict[str, Any] | None, message: tuple[str, dict[str, Any]]) -> str | None:
        """Edit a beacon about to be signed (in place) and return the tag of the
        transmission: a beacon's from its content, a coordination message's
        from its script [FAM-002]."""
        if script is not None:
            tag = script.get("_tag")
            if tag is not None:
                self.tagged[tag] = self.tagged.get(tag, 0) + 1
            return tag
        return self.beacon(ac, t, message[1])

    # -- ground truth -------------------------------------------------------------------

    def truth(self) -> dict[str, Any]:
        """The ``family`` record of the trace summary [FAM-008]."""
        return {
            "family": self.family,
            "events": {str(sid): {"kind": k, "startS": round(s, 3), "lengthS": round(n, 3)} for sid, (k, s, n) in sorted(self.events.items())},
            "intruders": len(self.intruders),
            "tagged": dict(sorted(self.tagged.items())),
        }
