"""Foxglove messages of decoded v2vproto values (plain dicts in the field
names of Foxglove's schemas, encoded by :func:`.schemas.encode`;
spec/traces.md [TRC-082]).

Units: the protocol's positions are 1e-7 degree and 0.01 m (spec/messages.md),
velocities 0.01 m/s, headings 0.1 degree clockwise from north, accuracies
0.1 m; Foxglove's are degrees, metres, m/s and radians.  The 3D scene is in
the ``map`` frame: East-North-Up metres around an origin (the scenario's,
or the first position seen), by a local tangent-plane approximation that is
well under a metre off over the few kilometres of a scenario.
"""

from __future__ import annotations

import colorsys
import math
from typing import Any

__all__ = [
    "MAP_FRAME",
    "Origin",
    "aircraft_color",
    "aircraft_entity",
    "frame_transform",
    "hazard_entity",
    "location_fix",
    "log_message",
    "scene_update",
    "timestamp",
]

MAP_FRAME = "map"

# "unavailable" values of the protocol's fields (asn1/V2V-Tactical.asn)
LAT_UNAVAILABLE = 900000001
LON_UNAVAILABLE = 1800000001
ALT_UNAVAILABLE = 800001
VEL_UNAVAILABLE = 10001
HEADING_UNAVAILABLE = 3600
DISTANCE_UNAVAILABLE = 10001

_EARTH_RADIUS_M = 6_371_008.8  # mean radius (IUGG)

#: Foxglove enumerations, as the schemas define their values
LOG_INFO, LOG_WARNING, LOG_ERROR = 2, 3, 4
COVARIANCE_UNKNOWN, COVARIANCE_APPROXIMATED = 0, 1
LINE_STRIP, LINE_LOOP, LINE_LIST = 0, 1, 2
DELETE_MATCHING_ID = 0

_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def timestamp(unix_ns: int) -> dict[str, int]:
    """A Foxglove time of Unix nanoseconds."""
    sec, nsec = divmod(int(unix_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _duration_ms(ms: int) -> dict[str, int]:
    sec, rem = divmod(max(0, int(ms)), 1000)
    return {"sec": sec, "nsec": rem * 1_000_000}


class Origin:
    """The ``map`` frame's origin: latitude, longitude (1e-7 degree), altitude (0.01 m)."""

    __slots__ = ("lat", "lon", "alt", "_cos")

    def __init__(self, lat_e7: int, lon_e7: int, alt_cm: int = 0) -> None:
        self.lat, self.lon, self.alt = int(lat_e7), int(lon_e7), int(alt_cm)
        self._cos = math.cos(math.radians(self.lat * 1e-7))

    def enu(self, lat_e7: int, lon_e7: int, alt_cm: int | None) -> dict[str, float]:
        """East, north, up metres of a position from the origin."""
        k = math.radians(1e-7) * _EARTH_RADIUS_M
        up = 0.0 if alt_cm is None or alt_cm == ALT_UNAVAILABLE else (alt_cm - self.alt) / 100.0
        return {"x": (lon_e7 - self.lon) * k * self._cos, "y": (lat_e7 - self.lat) * k, "z": up}


def aircraft_color(station_id: int, alpha: float = 1.0) -> dict[str, float]:
    """A stable colour per station (golden-ratio hues)."""
    hue = (station_id * 0.618033988749895) % 1.0
    r, g, b = colorsys.hsv_to_rgb(hue, 0.75, 0.95)
    return {"r": round(r, 4), "g": round(g, 4), "b": round(b, 4), "a": alpha}


def _heading_quaternion(heading_01deg: int | None) -> dict[str, float]:
    """Orientation in ENU of a heading clockwise from north (yaw from east, counter-clockwise)."""
    if heading_01deg is None or heading_01deg == HEADING_UNAVAILABLE:
        return dict(_IDENTITY)
    yaw = math.pi / 2 - math.radians(heading_01deg / 10.0)
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def _position(p: dict[str, Any]) -> tuple[int, int, int | None] | None:
    lat, lon, alt = p.get("latitude"), p.get("longitude"), p.get("altitude")
    if lat is None or lon is None or lat == LAT_UNAVAILABLE or lon == LON_UNAVAILABLE:
        return None
    return int(lat), int(lon), None if alt is None else int(alt)


def _kv(**pairs: Any) -> list[dict[str, str]]:
    return [{"key": k, "value": str(v)} for k, v in pairs.items()]


def beacon_position(body: dict[str, Any]) -> tuple[int, int, int | None] | None:
    """(latitude, longitude, altitude) of a beacon, or None when unavailable."""
    return _position(body["kinematics"]["position"])


def location_fix(body: dict[str, Any], gen_ns: int, *, verdict: str, receivers: int = 1) -> dict[str, Any] | None:
    """A ``foxglove.LocationFix`` of a TacticalBeacon (None without a position)."""
    kin = body["kinematics"]
    pos = _position(kin["position"])
    if pos is None:
        return None
    lat, lon, alt = pos
    sid = int(body["stationId"])
    h = kin.get("horizontalAccuracy", DISTANCE_UNAVAILABLE)
    v = kin.get("verticalAccuracy", DISTANCE_UNAVAILABLE)
    cov = [0.0] * 9
    cov_type = COVARIANCE_UNKNOWN
    if h != DISTANCE_UNAVAILABLE and v != DISTANCE_UNAVAILABLE:
        # the accuracies (0.1 m) as standard deviations, on the diagonal (E, N, U)
        cov[0] = cov[4] = (h / 10.0) ** 2
        cov[8] = (v / 10.0) ** 2
        cov_type = COVARIANCE_APPROXIMATED
    fix: dict[str, Any] = {
        "timestamp": timestamp(gen_ns),
        "frame_id": f"aircraft/{sid}",
        "latitude": lat * 1e-7,
        "longitude": lon * 1e-7,
        "altitude": 0.0 if alt is None or alt == ALT_UNAVAILABLE else alt / 100.0,
        "position_covariance": cov,
        "position_covariance_type": cov_type,
        "color": aircraft_color(sid, 1.0 if verdict == "ACCEPT" else 0.5),
        "metadata": _kv(stationId=sid, sequence=body["sequenceNumber"], verdict=verdict, receivers=receivers),
    }
    heading = kin.get("heading")
    if heading is not None and heading != HEADING_UNAVAILABLE:
        fix["heading"] = math.radians(heading / 10.0)
    vel = kin.get("velocity") or {}
    if vel and VEL_UNAVAILABLE not in (vel.get("east"), vel.get("north"), vel.get("up")):
        fix["velocity"] = {"x": vel["east"] / 100.0, "y": vel["north"] / 100.0, "z": vel["up"] / 100.0}
    return fix


def _entity(entity_id: str, stamp: dict[str, int], lifetime_ms: int, metadata: list[dict[str, str]]) -> dict[str, Any]:
    # every member is required by the schema: the primitive lists start empty
    return {
        "timestamp": stamp,
        "frame_id": MAP_FRAME,
        "id": entity_id,
        "lifetime": _duration_ms(lifetime_ms),
        "frame_locked": False,
        "metadata": metadata,
        "arrows": [],
        "cubes": [],
        "spheres": [],
        "cylinders": [],
        "lines": [],
        "triangles": [],
        "texts": [],
        "models": [],
    }


def _pose(position: dict[str, float], orientation: dict[str, float] | None = None) -> dict[str, Any]:
    return {"position": position, "orientation": orientation or dict(_IDENTITY)}


def aircraft_entity(body: dict[str, Any], gen_ns: int, origin: Origin, *, verdict: str) -> dict[str, Any] | None:
    """A ``foxglove.SceneEntity``: the aircraft (a sphere with its ID) and its
    intent (a line from its position through the waypoints, a small sphere at
    each).  It lives for the beacon's validity, so a silent aircraft fades."""
    pos = beacon_position(body)
    if pos is None:
        return None
    sid = int(body["stationId"])
    here = origin.enu(*pos)
    alpha = 1.0 if verdict == "ACCEPT" else 0.5
    color = aircraft_color(sid, alpha)
    stamp = timestamp(gen_ns)
    intent = body.get("intent") or {}
    ent = _entity(
        f"aircraft/{sid}",
        stamp,
        int(body.get("validityMs", 1000)),
        _kv(stationId=sid, sequence=body["sequenceNumber"], verdict=verdict, operatingState=body.get("operatingState", ""),
            authority=(body.get("authority") or {}).get("level", ""), intentConfidence=intent.get("confidence", "")),
    )
    ent["spheres"].append({"pose": _pose(here, _heading_quaternion(body["kinematics"].get("heading"))), "size": {"x": 12.0, "y": 12.0, "z": 12.0}, "color": color})
    ent["texts"].append(
        {"pose": _pose({"x": here["x"], "y": here["y"], "z": here["z"] + 15.0}), "billboard": True, "font_size": 14.0,
         "scale_invariant": True, "color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0}, "text": str(sid)}
    )
    points = [here]
    for wp in intent.get("waypoints") or []:
        p = _position(wp["position"])
        if p is None:
            continue
        q = origin.enu(*p)
        points.append(q)
        ent["spheres"].append({"pose": _pose(q), "size": {"x": 4.0, "y": 4.0, "z": 4.0}, "color": aircraft_color(sid, 0.6 * alpha)})
    if len(points) > 1:
        ent["lines"].append(
            {"type": LINE_STRIP, "pose": _pose({"x": 0.0, "y": 0.0, "z": 0.0}), "thickness": 2.0, "scale_invariant": True,
             "points": points, "color": aircraft_color(sid, 0.8 * alpha), "colors": [], "indices": []}
        )
    return ent


def hazard_entity(entity_id: str, zone: tuple[str, dict[str, Any]], gen_ns: int, lifetime_ms: int, origin: Origin, **meta: Any) -> dict[str, Any]:
    """A ``foxglove.SceneEntity`` of a HazardZone: a translucent cylinder for a
    circle, the outline at floor and ceiling and the vertical edges for a polygon."""
    kind, z = zone
    floor = 0 if z["floor"] == ALT_UNAVAILABLE else z["floor"]
    ceiling = floor if z["ceiling"] == ALT_UNAVAILABLE else z["ceiling"]
    lo = (floor - origin.alt) / 100.0
    hi = (ceiling - origin.alt) / 100.0
    red = {"r": 1.0, "g": 0.15, "b": 0.1, "a": 0.3}
    ent = _entity(entity_id, timestamp(gen_ns), lifetime_ms, _kv(zone=kind, floorM=lo, ceilingM=hi, **meta))
    if kind == "circle":
        c = origin.enu(z["center"]["latitude"], z["center"]["longitude"], None)
        d = 2.0 * z["radiusM"]
        c["z"] = (lo + hi) / 2
        ent["cylinders"].append({"pose": _pose(c), "size": {"x": d, "y": d, "z": max(hi - lo, 0.1)}, "bottom_scale": 1.0, "top_scale": 1.0, "color": red})
    else:
        base = [origin.enu(v["latitude"], v["longitude"], None) for v in z["vertices"]]
        edge = {"r": 1.0, "g": 0.15, "b": 0.1, "a": 0.9}
        for level in (lo, hi):
            ent["lines"].append(
                {"type": LINE_LOOP, "pose": _pose({"x": 0.0, "y": 0.0, "z": 0.0}), "thickness": 2.0, "scale_invariant": True,
                 "points": [{"x": p["x"], "y": p["y"], "z": level} for p in base], "color": edge, "colors": [], "indices": []}
            )
        verticals = [pt for p in base for pt in ({"x": p["x"], "y": p["y"], "z": lo}, {"x": p["x"], "y": p["y"], "z": hi})]
        ent["lines"].append(
            {"type": LINE_LIST, "pose": _pose({"x": 0.0, "y": 0.0, "z": 0.0}), "thickness": 1.0, "scale_invariant": True,
             "points": verticals, "color": edge, "colors": [], "indices": []}
        )
    return ent


def scene_update(entities: list[dict[str, Any]] | None = None, deletions: list[tuple[str, int]] | None = None) -> dict[str, Any]:
    """A ``foxglove.SceneUpdate``: ``deletions`` are (entity id, Unix ns)."""
    return {
        "deletions": [{"timestamp": timestamp(ns), "type": DELETE_MATCHING_ID, "id": eid} for eid, ns in deletions or ()],
        "entities": list(entities or ()),
    }


def frame_transform(body: dict[str, Any], gen_ns: int, origin: Origin) -> dict[str, Any] | None:
    """A ``foxglove.FrameTransform`` ``map`` -> ``aircraft/<id>`` (position and heading)."""
    pos = beacon_position(body)
    if pos is None:
        return None
    return {
        "timestamp": timestamp(gen_ns),
        "parent_frame_id": MAP_FRAME,
        "child_frame_id": f"aircraft/{int(body['stationId'])}",
        "translation": origin.enu(*pos),
        "rotation": _heading_quaternion(body["kinematics"].get("heading")),
    }


def log_message(rx_ns: int, receiver: int | None, outcome: str, text: str) -> dict[str, Any]:
    """A ``foxglove.Log`` of one verdict: INFO for ACCEPT, WARNING for DEGRADE,
    ERROR for REJECT (and WARNING for a frame nothing verified)."""
    level = {"ACCEPT": LOG_INFO, "DEGRADE": LOG_WARNING, "REJECT": LOG_ERROR}.get(outcome, LOG_WARNING)
    return {
        "timestamp": timestamp(rx_ns),
        "level": level,
        "message": text,
        "name": "rx" if receiver is None else f"rx/{receiver}",
        "file": "",
        "line": 0,
    }
