"""Context updates: a hazard zone appears, changes and is cleared, and how the
aircraft around it learn each revision [CTX-001]..[CTX-012].

Two paths carry a revision to an aircraft:

* the **strategic** path, the operator's network, modelled by the context
  class (C0..C3, spec/traces.md "Context updates"): of the aircraft inside the
  class radius at the update, a fraction ``completeness`` learns it in full
  after the propagation delay, half of the rest only partially (a notice
  without the zone, after the partial delay), the other half never;
* the **V2V** path: the originator's signed PROPOSE and the relays of the
  aircraft that hold it (spec/hazards.md), each relay sent once per revision
  after the class's local relay delay, over the trace's link model.

The generator calls :meth:`ContextUpdates.advance` as its clock moves (the
scenario's ``coordination_until`` does) and :meth:`ContextUpdates.transmitted`
for every hazard frame it sends, with the deliveries its link model drew for
the trace's receivers; for every other aircraft the engine draws receptions
from the same link model with its own random stream.  So a receiver's V2V
learning time in the ground truth is the receive time of the first hazard
frame it was delivered, which the replay checks against the reference
station's verdicts.  The ground truth goes into the ``v2v.trace.summary``
record (``context``).
"""

from __future__ import annotations

import heapq
import math
import random
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from .link import LinkModel
    from .scenario import Scenario

__all__ = [
    "CONTEXT_CLASSES",
    "UPDATE_KINDS",
    "ContextClass",
    "ContextObserver",
    "ContextStats",
    "ContextUpdates",
    "context_class",
    "context_stats_from_truth",
    "simulate_context",
]


@dataclass(frozen=True)
class ContextClass:
    """One row of the paper's Table II [CTX-002]."""

    name: str
    level: str
    radius_m: float
    propagation_delay_s: float
    partial_delay_s: float
    completeness: float
    relay_delay_s: float


CONTEXT_CLASSES: dict[str, ContextClass] = {
    c.name: c
    for c in (
        ContextClass("C0", "nominal", 140.0, 2.0, 1.0, 1.0, 0.5),
        ContextClass("C1", "mild", 160.0, 6.0, 2.0, 0.9, 0.75),
        ContextClass("C2", "moderate", 180.0, 14.0, 5.0, 0.7, 1.0),
        ContextClass("C3", "severe", 200.0, 24.0, 8.0, 0.5, 1.25),
    )
}

#: the revisions of the hazard, in order [CTX-001]
UPDATE_KINDS = ("appear", "change", "clear")
#: the strategic delays vary per aircraft uniformly within +-20 % [CTX-003]
DELAY_SPREAD = 0.2
#: relays are sent only by aircraft within this many class radii of the zone [CTX-005]
RELAY_RADIUS_FACTOR = 2.0
#: a station does not relay an origin older than this (the relay maximum age, 30 s, minus a margin) [HAZ-013]
RELAY_LIMIT_S = 29.0


def context_class(name: str) -> ContextClass:
    try:
        return CONTEXT_CLASSES[name.upper()]
    except KeyError:
        raise ValueError(f"unknown context class {name!r}; expected one of {', '.join(CONTEXT_CLASSES)}") from None


@dataclass
class _Revision:
    index: int
    kind: str
    t: float
    zone_no: int
    radius_m: float
    center: tuple[float, float]
    origin_script: dict[str, Any] | None = None
    frame: bytes | None = None
    #: affected aircraft -> [strategic kind, full time, partial time]
    affected: dict[int, list[Any]] = field(default_factory=dict)


class ContextUpdates:
    """The context-update engine of one scenario (see the module docstring)."""

    def __init__(self, scn: Scenario, cls: ContextClass, *, relay: bool = True, first_s: float = 1.0, spacing_s: float = 10.0) -> None:
        self.scn = scn
        self.cls = cls
        self.relay = relay
        self.first_s = first_s
        self.spacing_s = spacing_s
        seed = scn.cfg.seed
        self._strategic_rng = random.Random(f"v2v-context-strategic/{seed}")
        self._relay_rng = random.Random(f"v2v-context-relay/{seed}")
        self._link_rng = random.Random(f"v2v-context-link/{seed}")
        self.originator = scn.operators[0]
        self.zone_no = 1 + seed % 1000
        self.revisions: list[_Revision] = []
        self._due = [first_s + i * spacing_s for i in range(len(UPDATE_KINDS))]
        #: (time, order, aircraft, revision index, path)
        self._learn: list[tuple[float, int, int, int, str]] = []
        #: (time, order, aircraft, revision index): relays decided on when due [HAZ-013]
        self._relays: list[tuple[float, int, int, int]] = []
        self._relay_order = 0
        self._order = 0
        #: aircraft -> newest revision index it holds in full (it may relay it)
        self.holds: dict[int, int] = {}
        #: aircraft -> revision index -> first time learnt, per path
        self.learnt: dict[int, dict[int, dict[str, float]]] = {}
        self.relays_sent = 0

    # -- scripting -----------------------------------------------------------------

    def _script_revision(self, index: int, t: float) -> None:
        scn, cls = self.scn, self.cls
        kind = UPDATE_KINDS[index]
        center = (0.0, 0.0)  # the zone is at the centre of the area [CTX-001]
        radius = cls.radius_m * (1.5 if kind == "change" else 1.0)
        rev = _Revision(index, kind, t, self.zone_no, radius, center)
        zone = ("circle", {"center": {k: v for k, v in scn.to_wgs84((center[0], center[1], 0.0)).items() if k != "altitude"},
                           "radiusM": max(1, round(radius)), "floor": 0, "ceiling": 15_000})
        function = "hazardClear" if kind == "clear" else "contingency"
        params = ("hazardClear", {"hazardZone": zone}) if kind == "clear" else ("contingency", {"kind": "propulsionFailure", "hazardZone": zone})
        base = {
            "sender": self.originator,
            "initiator": self.originator,
            "transactionId": scn._next_txid(self.originator),
            "function": function,
            "participants": [self.originator],
            "resource": ("zone", self.zone_no),
            "validityS": (t, t + 30.0),
            "lifecycle": "propose",
            "parameters": params,
        }
        rev.origin_script = base
        self.revisions.append(rev)
        # signed by the originator, sent through the strategic path, not the sidelink [CTX-004]
        scn._emit(t, self.originator, {**base, "_hazard": index})
        self.holds[self.originator] = index  # it never relays its own hazard [HAZ-003]
        # the strategic path [CTX-003]: who inside the radius learns, when, how much
        rng = self._strategic_rng
        for sid, ac in sorted(scn.aircraft.items()):
            if sid == self.originator:  # the hazard's own (it issued it through the strategic path)
                continue
            p = ac.predict(t)
            if math.hypot(p[0] - center[0], p[1] - center[1]) > cls.radius_m:
                continue
            u = rng.random()
            full_at = t + cls.propagation_delay_s * rng.uniform(1 - DELAY_SPREAD, 1 + DELAY_SPREAD)
            partial_at = t + cls.partial_delay_s * rng.uniform(1 - DELAY_SPREAD, 1 + DELAY_SPREAD)
            if u < cls.completeness:
                rev.affected[sid] = ["full", full_at, partial_at]
                self._push(full_at, sid, index, "strategic")
            elif u < cls.completeness + (1 - cls.completeness) / 2:
                rev.affected[sid] = ["partial", None, partial_at]
            else:
                rev.affected[sid] = ["never", None, None]

    def _push(self, t: float, sid: int, index: int, path: str) -> None:
        self._order += 1
        heapq.heappush(self._learn, (t, self._order, sid, index, path))

    def _learnt(self, sid: int, index: int, path: str, t: float) -> None:
        by_path = self.learnt.setdefault(sid, {}).setdefault(index, {})
        if path not in by_path or t < by_path[path]:
            by_path[path] = t

    def advance(self, t: float) -> None:
        """Script the revisions due by ``t`` and process what aircraft learnt by
        then (scheduling their relays) [CTX-001], [CTX-005]."""
        while True:
            nxt_rev = self._due[0] if self._due and self._due[0] <= t else None
            nxt_learn = self._learn[0][0] if self._learn and self._learn[0][0] <= t else None
            nxt_relay = self._relays[0][0] if self._relays and self._relays[0][0] <= t else None
            if nxt_rev is None and nxt_learn is None and nxt_relay is None:
                return
            # a relay due goes after whatever else happens by then (a newer revision learnt
            # at the same instant stops it) [HAZ-013]
            if nxt_relay is not None and all(x is None or nxt_relay < x for x in (nxt_rev, nxt_learn)):
                at, _, sid, index = heapq.heappop(self._relays)
                self._send_relay(sid, index, at)
                continue
            if nxt_rev is not None and (nxt_learn is None or nxt_rev <= nxt_learn):
                if nxt_rev + 0.5 <= self.scn.cfg.duration_s:
                    self._script_revision(len(self.revisions), nxt_rev)
                self._due.pop(0)
                continue
            when, _, sid, index, path = heapq.heappop(self._learn)
            self._learnt(sid, index, path, when)
            if self.holds.get(sid, -1) >= index:
                continue
            self.holds[sid] = index
            if self.relay:
                delay = self.cls.relay_delay_s * self._relay_rng.uniform(1 - DELAY_SPREAD, 1 + DELAY_SPREAD)
                self._schedule_relay(sid, index, when + delay)

    def _schedule_relay(self, sid: int, index: int, at: float) -> None:
        """A relay of revision ``index`` by ``sid`` at ``at`` (its relay delay
        after it learnt the revision), decided on when it is due."""
        rev = self.revisions[index]
        if at - rev.t > RELAY_LIMIT_S or at >= self.scn.cfg.duration_s:  # HAZ-013: only fresh origins
            return
        p = self.scn.aircraft[sid].predict(at)  # the plan, read ahead without consuming it
        if math.hypot(p[0] - rev.center[0], p[1] - rev.center[1]) > RELAY_RADIUS_FACTOR * self.cls.radius_m:
            return
        self._relay_order += 1
        heapq.heappush(self._relays, (at, self._relay_order, sid, index))

    def _send_relay(self, sid: int, index: int, at: float) -> None:
        """Send a relay that is due, unless ``sid`` learnt a newer revision
        during its relay delay: it MUST NOT relay one older than the newest it
        holds [HAZ-013]."""
        if self.holds.get(sid, -1) != index:
            return
        rev = self.revisions[index]
        assert rev.origin_script is not None
        script = {
            **{k: v for k, v in rev.origin_script.items() if k not in ("sender", "initiator", "transactionId", "participants")},
            "sender": sid,
            "initiator": sid,
            "transactionId": self.scn._next_txid(sid),
            "participants": [sid],
            "validityS": (at, at + 5.0),
            "_hazard": index,
            "_relayOf": index,
            "_tag": "hazard-relay",
        }
        self.relays_sent += 1
        self.scn._emit(at, sid, script)

    # -- the generator's side -------------------------------------------------------

    def keeps(self, script: dict[str, Any]) -> bool:
        """Whether a coordination frame must be signed even if no receiver hears
        it: a hazard origin, which relays embed."""
        return "_hazard" in script and "_relayOf" not in script

    def origin_frame(self, script: dict[str, Any]) -> dict[str, Any]:
        """The ``hazardRelay`` value of a relay script."""
        rev = self.revisions[script["_relayOf"]]
        assert rev.frame is not None, "a relay is scheduled only after its origin was sent"
        return {"originator": self.originator, "originFrame": rev.frame}

    def signed(self, script: dict[str, Any], frame: bytes) -> None:
        if "_hazard" in script and "_relayOf" not in script:
            self.revisions[script["_hazard"]].frame = frame

    def transmitted(
        self,
        t: float,
        sender: int,
        script: dict[str, Any],
        hits: list[tuple[int, float, float]],
        link: LinkModel,
        receivers: list[int],
        *,
        learn_hits: bool = True,
    ) -> list[tuple[int, float, float]]:
        """A coordination frame sent at ``t``: who hears it on the V2V path
        [CTX-004]; returns the deliveries the generator makes.  ``hits`` are
        the (receiver, distance, latency ms) the generator drew for the trace's
        receivers; the other aircraft are drawn here.  An origin travels the
        strategic path only: nobody hears it on the sidelink.  With
        ``learn_hits`` False the trace's receivers learn nothing here: the
        generator says what each of them got intact (:meth:`received`), after
        its fault injection."""
        if "_hazard" not in script:
            return hits
        if "_relayOf" not in script:
            return []
        index = script["_hazard"]
        for rid, _dist, lat_ms in hits if learn_hits else ():
            self._push(t + lat_ms / 1000.0, rid, index, "v2v")
        sp = self.scn.aircraft[sender].predict(t)
        rset = set(receivers)
        rng = self._link_rng
        density = self.scn.cfg.density
        for sid, ac in sorted(self.scn.aircraft.items()):
            if sid == sender or sid in rset:
                continue
            q = ac.predict(t)
            dist = math.sqrt((sp[0] - q[0]) ** 2 + (sp[1] - q[1]) ** 2 + (sp[2] - q[2]) ** 2)
            if dist > link.max_range_m:
                continue
            if rng.random() < link.reception_probability(dist, density):
                self._push(t + link.sample_latency_ms(rng, density) / 1000.0, sid, index, "v2v")
        return hits

    def received(self, at: float, receiver: int, script: dict[str, Any]) -> None:
        """A trace receiver got a relay's frame at ``at`` as sent (not tampered,
        not stale, not forged): it holds the origin from then, which it has
        verified itself, and may relay it.  A copy the receiver must refuse
        teaches it nothing, so it never relays what it could not verify
        [HAZ-013], [CTX-004]."""
        if "_relayOf" in script:
            self._push(at, receiver, script["_hazard"], "v2v")

    # -- ground truth -------------------------------------------------------------------

    def truth(self) -> dict[str, Any]:
        """The ``context`` record of the trace summary [CTX-008]."""
        cls = self.cls
        ends = self.scn.cfg.duration_s
        updates = []
        for rev in self.revisions:
            rows = []
            for sid, (kind, full_at, partial_at) in sorted(rev.affected.items()):
                v2v = self._first(sid, rev.index, "v2v")
                rows.append(
                    {
                        "id": sid,
                        "strategic": kind,
                        "strategicS": None if full_at is None or full_at > ends else round(full_at - rev.t, 6),
                        "partialS": None if partial_at is None or partial_at > ends else round(partial_at - rev.t, 6),
                        "v2vS": None if v2v is None else round(v2v - rev.t, 6),
                    }
                )
            updates.append(
                {
                    "revision": rev.index,
                    "kind": rev.kind,
                    "t": round(rev.t, 6),
                    "originTime64": self.scn.time64(rev.t),
                    "originator": self.originator,
                    "zone": rev.zone_no,
                    "radiusM": round(rev.radius_m, 1),
                    "affected": rows,
                }
            )
        return {
            "class": cls.name,
            "relay": self.relay,
            "params": {
                "radiusM": cls.radius_m,
                "propagationDelayS": cls.propagation_delay_s,
                "partialDelayS": cls.partial_delay_s,
                "completeness": cls.completeness,
                "relayDelayS": cls.relay_delay_s,
            },
            "endS": ends,
            "relaysSent": self.relays_sent,
            "updates": updates,
        }

    def _first(self, sid: int, index: int, path: str) -> float | None:
        """When ``sid`` first held revision ``index`` or a newer one through ``path``."""
        best = None
        for idx, by_path in self.learnt.get(sid, {}).items():
            if idx >= index and path in by_path and (best is None or by_path[path] < best):
                best = by_path[path]
        return best


# -- metrics ----------------------------------------------------------------------------


@dataclass
class ContextStats:
    """Mergeable context-awareness figures [CTX-009]..[CTX-011]: sums and counts
    over (affected aircraft x revision)."""

    runs: int = 0
    affected: int = 0
    strategic_full: int = 0
    strategic_partial: int = 0
    strategic_never: int = 0
    v2v_informed: int = 0
    informed_with_v2v: int = 0
    never_with_v2v: int = 0
    sum_strategic_s: float = 0.0
    sum_v2v_s: float = 0.0
    sum_combined_s: float = 0.0
    #: over aircraft informed strategically: strategic minus combined (the V2V gain)
    paired: int = 0
    sum_gain_s: float = 0.0
    sum_gain_sq: float = 0.0
    #: stale-validity window of change and clear revisions (censored at the trace end)
    stale_n: int = 0
    sum_stale_strategic_s: float = 0.0
    sum_stale_combined_s: float = 0.0
    #: receivers: V2V awareness measured through the reference station
    station_checked: int = 0
    station_agree: int = 0
    station_informed: int = 0
    sum_station_s: float = 0.0

    def merge(self, other: ContextStats) -> ContextStats:
        for name in self.__dataclass_fields__:
            setattr(self, name, getattr(self, name) + getattr(other, name))
        return self

    @property
    def empty(self) -> bool:
        return self.runs == 0 and self.station_checked == 0

    def figures(self) -> dict[str, Any]:
        def mean(s: float, n: int) -> float | None:
            return None if n == 0 else round(s / n, 4)

        def frac(k: int, n: int) -> float | None:
            return None if n == 0 else round(k / n, 4)

        return {
            "affected": self.affected,
            "strategicFull": self.strategic_full,
            "strategicPartial": self.strategic_partial,
            "strategicNever": self.strategic_never,
            "neverInformedStrategicOnly": frac(self.affected - self.strategic_full, self.affected),
            "neverInformedWithV2v": frac(self.never_with_v2v, self.affected),
            "awarenessStrategicMeanS": mean(self.sum_strategic_s, self.strategic_full),
            "awarenessV2vMeanS": mean(self.sum_v2v_s, self.v2v_informed),
            "awarenessCombinedMeanS": mean(self.sum_combined_s, self.informed_with_v2v),
            "v2vGainMeanS": mean(self.sum_gain_s, self.paired),
            "v2vGainPaired": self.paired,
            "staleWindowStrategicMeanS": mean(self.sum_stale_strategic_s, self.stale_n),
            "staleWindowWithV2vMeanS": mean(self.sum_stale_combined_s, self.stale_n),
            "staleWindowN": self.stale_n,
            "stationChecked": self.station_checked,
            "stationAgree": self.station_agree,
            "stationV2vMeanS": mean(self.sum_station_s, self.station_informed),
        }


def context_stats_from_truth(truth: dict[str, Any]) -> ContextStats:
    """The ground-truth part of :class:`ContextStats` from a trace summary's
    ``context`` record [CTX-009]."""
    st = ContextStats(runs=1)
    end = float(truth.get("endS", 0.0))
    for upd in truth.get("updates", []):
        t_u = float(upd["t"])
        horizon = max(end - t_u, 0.0)
        for row in upd["affected"]:
            st.affected += 1
            kind = row["strategic"]
            s, v = row.get("strategicS"), row.get("v2vS")
            if kind == "full" and s is not None:
                st.strategic_full += 1
                st.sum_strategic_s += s
            elif kind == "partial":
                st.strategic_partial += 1
            else:
                st.strategic_never += 1
            if v is not None:
                st.v2v_informed += 1
                st.sum_v2v_s += v
            combined = min(x for x in (s if kind == "full" else None, v, math.inf) if x is not None)
            if math.isfinite(combined):
                st.informed_with_v2v += 1
                st.sum_combined_s += combined
            else:
                st.never_with_v2v += 1
            if kind == "full" and s is not None:
                gain = s - min(s, combined)
                st.paired += 1
                st.sum_gain_s += gain
                st.sum_gain_sq += gain * gain
            if upd["kind"] != "appear":
                st.stale_n += 1
                st.sum_stale_strategic_s += min(s if kind == "full" and s is not None else horizon, horizon)
                st.sum_stale_combined_s += min(combined, horizon)
    return st


class ContextObserver:
    """The replay's side [CTX-010]: for each receiver that the ground truth
    lists as affected by a revision, when the reference station first held
    that revision or a newer one (a HazardUpdated event of an ACCEPTed or
    DEGRADEd relay), compared with the ground truth's V2V time."""

    def __init__(self, truth: dict[str, Any], receivers: set[int]) -> None:
        self.truth = truth
        self.revisions = [(int(u["revision"]), int(u["originTime64"])) for u in truth.get("updates", [])]
        self.receivers = receivers
        #: receiver -> revision index -> station time (Time64) of first holding it
        self.first: dict[int, dict[int, int]] = {}

    def observe(self, rid: int, events: tuple[Any, ...], now: int) -> None:
        for ev in events:
            origin_time = getattr(ev, "origin_time", None)
            if origin_time is None or getattr(ev, "relayed_by", None) is None:
                continue
            seen = self.first.setdefault(rid, {})
            for index, t64 in self.revisions:
                if origin_time >= t64 and index not in seen:
                    seen[index] = now

    def stats(self, with_truth: bool) -> ContextStats:
        st = context_stats_from_truth(self.truth) if with_truth else ContextStats()
        for upd in self.truth.get("updates", []):
            index, t64 = int(upd["revision"]), int(upd["originTime64"])
            for row in upd["affected"]:
                rid = int(row["id"])
                if rid not in self.receivers:
                    continue
                st.station_checked += 1
                got = self.first.get(rid, {}).get(index)
                measured = None if got is None else (got - t64) / 1e6
                truth_v = row.get("v2vS")
                if measured is not None:
                    st.station_informed += 1
                    st.sum_station_s += measured
                if (measured is None and truth_v is None) or (
                    measured is not None and truth_v is not None and abs(measured - truth_v) <= 0.001
                ):
                    st.station_agree += 1
        return st


def simulate_context(scenario: Any, link: LinkModel) -> dict[str, Any]:
    """Run the context model of a context-update :class:`ScenarioConfig` alone
    [CTX-012]: the scenario's clock, the strategic path and the relays over
    ``link`` for every aircraft (no trace receiver, nothing signed); returns
    the ground truth (:meth:`ContextUpdates.truth`)."""
    from .scenario import Scenario

    scn = Scenario(scenario)
    ctx = scn.context
    if ctx is None:
        raise ValueError("simulate_context needs a scenario of the context-update family")
    period = 1.0 / scenario.beacon_hz
    steps = int(math.floor(scenario.duration_s / period + 1e-9))
    for step in range(steps + 1):
        for ev in scn.coordination_until(step * period + period):
            if ev.t >= scenario.duration_s:
                continue
            ctx.transmitted(ev.t, ev.sender, ev.message, [], link, [])
            ctx.signed(ev.message, b"")
    return ctx.truth()
