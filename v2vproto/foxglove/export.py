"""Write what the receivers of a trace heard as an MCAP that Foxglove shows
(spec/traces.md [TRC-080]..[TRC-084]).

Channels (protobuf messages, each with the Foxglove schema it names as
foxglove-sdk publishes it, :mod:`.schemas`)::

    /v2v/aircraft/<id>/fix   foxglove.LocationFix     one per authentic beacon (Map panel)
    /v2v/scene               foxglove.SceneUpdate     aircraft, intent waypoints, hazard zones (3D panel)
    /tf                      foxglove.FrameTransform  map -> aircraft/<id> (3D panel: follow an aircraft)
    /v2v/verdicts            foxglove.Log             one per received frame and receiver (Log panel)

What is shown comes from the reference station's verdicts, not from what
frames claim: an aircraft's position, intent and a hazard zone come only
from a frame some receiver ACCEPTed or DEGRADEd (a spoofed position is in
the log, rejected, never on the map), once per transmission however many
receivers heard it.  Every frame's verdict at every receiver is a log line
(with its ground-truth label when the trace has one).

Messages are written in log-time order (log time = the first receive time;
the message's own timestamp is the generation time it reports), and the
file is written whole or not at all: into a temporary file beside the
output, renamed over it at the end [TRC-084].
"""

from __future__ import annotations

import contextlib
import heapq
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from ..codec import DecodeError, decode_pdu
from ..frameio.mcap import time64_to_unix_ns, unix_ns_to_time64
from ..frameio.metadata import station_config_for
from ..perf.verify_memo import VerifyMemo
from ..security.envelope import EnvelopeError, parse_envelope
from ..station import ReferenceStation
from ..traces import iter_trace, read_metadata
from ..traces.replay import trust_store_for
from .messages import (
    Origin,
    aircraft_entity,
    frame_transform,
    hazard_entity,
    location_fix,
    log_message,
    scene_update,
)
from .schemas import MESSAGE_ENCODING, SCHEMA_ENCODING, encode, schema_data

__all__ = ["FoxgloveError", "FoxgloveExporter", "FoxgloveWriter", "TOPICS", "export_trace"]

SCENE_TOPIC = "/v2v/scene"
TF_TOPIC = "/tf"
LOG_TOPIC = "/v2v/verdicts"
FIX_TOPIC = "/v2v/aircraft/{}/fix"

#: topic (pattern) -> schema name
TOPICS = {
    FIX_TOPIC.format("<id>"): "foxglove.LocationFix",
    SCENE_TOPIC: "foxglove.SceneUpdate",
    TF_TOPIC: "foxglove.FrameTransform",
    LOG_TOPIC: "foxglove.Log",
}

#: messages held to put log times in order (each a few hundred octets to a
#: few kilobytes): a trace's frames come in receive-time order already, so
#: this only absorbs small disorder; past it, a late message's log time is
#: raised to the last one written (its own timestamp keeps the true time)
_REORDER_LIMIT = 20_000
#: transmissions remembered to show each once (sender, kind, generation time, sequence)
_SEEN_LIMIT = 1 << 16


class FoxgloveError(Exception):
    """The export cannot be written (the output exists, a bad input...)."""

    def __init__(self, message: str, *, rule: str = "TRC-084") -> None:
        super().__init__(message)
        self.rule = rule

    def __str__(self) -> str:
        return f"{self.args[0]} [{self.rule}]"


class FoxgloveWriter:
    """An MCAP writer for Foxglove's schemas, written atomically.

    ``write(topic, schema_name, log_ns, message)`` registers the schema and
    the channel on first use; ``close()`` writes the summary and renames the
    temporary file over ``output`` (refused when ``output`` exists and not
    ``force``); ``abort()`` (or an exception in a ``with`` block) removes it."""

    def __init__(self, output: str | os.PathLike[str], *, force: bool = False) -> None:
        self.output = Path(output)
        self.force = force
        if self.output.is_dir():
            raise FoxgloveError(f"{self.output}: is a directory")
        if self.output.exists() and not force:
            raise FoxgloveError(f"{self.output}: already exists (use --force to overwrite)")
        directory = self.output.parent if str(self.output.parent) else Path(".")
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{self.output.name}.", suffix=".tmp", dir=directory)
        except OSError as exc:
            raise FoxgloveError(f"{self.output}: cannot write ({exc.strerror})") from None
        self._tmp = Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        with contextlib.suppress(OSError):  # the mode open() would give, not mkstemp's 0600
            os.fchmod(fd, 0o666 & ~umask)
        self._fh: IO[bytes] = os.fdopen(fd, "wb")
        self._w = Writer(self._fh, compression=CompressionType.ZSTD)
        self._w.start(profile="", library="v2vproto")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._heap: list[tuple[int, int, int, bytes, int]] = []
        self._n = 0
        self._last = -1
        self.count = 0
        self.raised = 0  # log times raised to keep them in order
        self._done = False

    def _channel(self, topic: str, schema_name: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema_name)
            if sid is None:
                sid = self._schemas[schema_name] = self._w.register_schema(schema_name, SCHEMA_ENCODING, schema_data(schema_name))
            cid = self._channels[topic] = self._w.register_channel(topic, MESSAGE_ENCODING, sid)
        return cid

    def write(self, topic: str, schema_name: str, log_ns: int, message: dict[str, Any], publish_ns: int | None = None) -> None:
        cid = self._channel(topic, schema_name)
        data = encode(schema_name, message)  # SchemaError names a field the schema lacks
        self._n += 1
        heapq.heappush(self._heap, (int(log_ns), self._n, cid, data, int(log_ns if publish_ns is None else publish_ns)))
        if len(self._heap) > _REORDER_LIMIT:
            self._flush_one()

    def _flush_one(self) -> None:
        log_ns, _, cid, data, publish_ns = heapq.heappop(self._heap)
        if log_ns < self._last:
            log_ns = self._last
            self.raised += 1
        self._last = log_ns
        self._w.add_message(cid, log_ns, data, publish_ns, self.count & 0xFFFFFFFF)
        self.count += 1

    def close(self) -> None:
        if self._done:
            return
        try:
            while self._heap:
                self._flush_one()
            self._w.finish()
            self._fh.close()
            if self.output.exists() and not self.force:
                raise FoxgloveError(f"{self.output}: appeared while writing (use --force to overwrite)")
            os.replace(self._tmp, self.output)
        except BaseException:
            self.abort()
            raise
        self._done = True

    def abort(self) -> None:
        self._done = True
        with contextlib.suppress(OSError):
            self._fh.close()
        with contextlib.suppress(OSError):
            self._tmp.unlink()

    def __enter__(self) -> FoxgloveWriter:
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _expected(label: Any, outcome: str, reason: str) -> bool:
    return outcome in label.outcomes and (label.reason is None or label.reason == reason)


class FoxgloveExporter:
    """Turns (receiver, receive time, frame, verdict, label) into Foxglove messages.

    ``add`` takes frames in receive-time order; ``verdict`` is the reference
    station's (None for a frame nothing verified: it is logged, and shown on
    the map only when ``show_unverified``).  ``origin`` is the ``map``
    frame's origin (default: the first position shown)."""

    def __init__(self, writer: FoxgloveWriter, *, origin: Origin | None = None, show_unverified: bool = False) -> None:
        self.w = writer
        self.origin = origin
        self.show_unverified = show_unverified
        self._seen: dict[tuple[Any, ...], None] = {}
        self._hazards: dict[str, tuple[str, Any]] = {}  # entity id -> its zone (for HAZARD_CLEAR)
        self.frames = 0
        self.shown = 0

    def _first(self, key: tuple[Any, ...]) -> bool:
        seen = self._seen
        if key in seen:
            return False
        if len(seen) >= _SEEN_LIMIT:
            del seen[next(iter(seen))]
        seen[key] = None
        return True

    def add(
        self,
        receiver: int | None,
        rx_ns: int,
        frame: bytes,
        verdict: Any,
        label: Any = None,
        *,
        gen_ns: Callable[[int], int],
    ) -> None:
        """One received frame; ``gen_ns(time64)`` converts a Time64 to Unix ns."""
        self.frames += 1
        outcome = "UNVERIFIED" if verdict is None else verdict.outcome.value
        self.w.write(LOG_TOPIC, "foxglove.Log", rx_ns, log_message(rx_ns, receiver, outcome, self._log_text(frame, verdict, label)))
        if verdict is None and not self.show_unverified:
            return
        if verdict is not None:
            if not verdict.accepted:
                return
            # once per transmission: the first receiver to accept it shows it
            if not self._first((verdict.sender, verdict.kind, verdict.generation_time, verdict.sequence)):
                return
        try:
            sf = parse_envelope(frame)
            kind, body = decode_pdu(sf.payload)
        except (EnvelopeError, DecodeError):
            return
        if verdict is None:
            sender = body["stationId"] if kind == "beacon" else body["sender"]
            if not self._first((sender, kind, sf.generation_time, body["sequenceNumber"])):
                return
        self.shown += 1
        gen = gen_ns(sf.generation_time) if sf.generation_time is not None else rx_ns
        if kind == "beacon":
            self._beacon(body, rx_ns, gen, outcome)
        else:
            self._coordination(body, rx_ns, gen)

    def _origin_for(self, body: dict[str, Any]) -> Origin:
        if self.origin is None:
            p = body["kinematics"]["position"]
            self.origin = Origin(p["latitude"], p["longitude"], 0)
        return self.origin

    def _beacon(self, body: dict[str, Any], rx_ns: int, gen: int, outcome: str) -> None:
        sid = int(body["stationId"])
        fix = location_fix(body, gen, verdict=outcome)
        if fix is None:
            return
        origin = self._origin_for(body)
        self.w.write(FIX_TOPIC.format(sid), "foxglove.LocationFix", rx_ns, fix, gen)
        tf = frame_transform(body, gen, origin)
        if tf is not None:
            self.w.write(TF_TOPIC, "foxglove.FrameTransform", rx_ns, tf, gen)
        ent = aircraft_entity(body, gen, origin, verdict=outcome)
        if ent is not None:
            self.w.write(SCENE_TOPIC, "foxglove.SceneUpdate", rx_ns, scene_update([ent]), gen)

    def _coordination(self, body: dict[str, Any], rx_ns: int, gen: int) -> None:
        params = body.get("parameters")
        function, lifecycle = body["function"], body["lifecycle"]
        eid = f"hazard/{body['initiator']}-{body['transactionId']}"
        if function == "contingency":
            if lifecycle in ("abort", "clear"):
                if self._hazards.pop(eid, None) is not None:
                    self.w.write(SCENE_TOPIC, "foxglove.SceneUpdate", rx_ns, scene_update(deletions=[(eid, gen)]), gen)
                return
            if not (isinstance(params, tuple) and params[0] == "contingency"):
                return
            zone = params[1]["hazardZone"]
            origin = self.origin or Origin(*_zone_anchor(zone))
            self.origin = origin
            # the zone holds for the commitment's window (inclusive, ms)
            lifetime = body["validity"]["notAfter"] + 1 - body["generationTime"]
            ent = hazard_entity(eid, zone, gen, lifetime, origin, kind=params[1].get("kind", ""), initiator=body["initiator"],
                                transaction=body["transactionId"], lifecycle=lifecycle)
            self._hazards[eid] = zone
            self.w.write(SCENE_TOPIC, "foxglove.SceneUpdate", rx_ns, scene_update([ent]), gen)
        elif function == "hazardClear" and lifecycle in ("commit", "clear") and isinstance(params, tuple) and params[0] == "hazardClear":
            zone = params[1]["hazardZone"]
            gone = [hid for hid, z in self._hazards.items() if z == zone]
            for hid in gone:
                del self._hazards[hid]
            if gone:
                self.w.write(SCENE_TOPIC, "foxglove.SceneUpdate", rx_ns, scene_update(deletions=[(h, gen) for h in gone]), gen)

    @staticmethod
    def _log_text(frame: bytes, verdict: Any, label: Any) -> str:
        if verdict is None:
            text = f"frame of {len(frame)} octets: UNVERIFIED"
        else:
            what = verdict.kind or "frame"
            who = "" if verdict.sender is None else f" from {verdict.sender}"
            seq = "" if verdict.sequence is None else f" seq {verdict.sequence}"
            text = f"{what}{who}{seq}: {verdict.outcome.value} {verdict.reason.name} [{verdict.rule}]"
            if verdict.detail:
                text += f" ({verdict.detail})"
        if label is not None:
            text += f"; label {label.key}"
            if verdict is not None:
                text += ", as expected" if _expected(label, verdict.outcome.value, verdict.reason.name) else ", NOT as expected"
        return text


def _zone_anchor(zone: tuple[str, dict[str, Any]]) -> tuple[int, int, int]:
    kind, z = zone
    p = z["center"] if kind == "circle" else z["vertices"][0]
    return p["latitude"], p["longitude"], 0


def export_trace(
    trace: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    force: bool = False,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Replay ``trace`` through the reference station (one per receiver, as
    ``v2v trace replay`` does, [TRC-060]) and write the Foxglove MCAP
    ``output``.  Returns counts: frames, transmissions shown, messages."""
    meta, _summary, _stats = read_metadata(trace)
    leaps = int(meta["timeBase"]["leapSeconds"])
    store = trust_store_for(meta)
    config = station_config_for(meta)
    scenario = meta.get("scenario") or {}
    origin = None
    if isinstance(scenario.get("origin"), list) and len(scenario["origin"]) >= 2:
        o = scenario["origin"]
        origin = Origin(o[0], o[1], o[2] if len(o) > 2 else 0)
    stations: dict[int, ReferenceStation] = {}
    us = config.us  # the receivers share each transmission's verify (TRC-067)
    memo = VerifyMemo(horizon_us=max(us.max_age_beacon, us.max_age_coordination) + us.future_tolerance)
    with FoxgloveWriter(output, force=force) as writer:
        ex = FoxgloveExporter(writer, origin=origin)

        def gen_ns(t64: int) -> int:
            return time64_to_unix_ns(t64, leaps)

        for item in iter_trace(trace):
            st = stations.get(item.receiver)
            if st is None:
                st = stations[item.receiver] = ReferenceStation(config, store, verify_memo=memo)
            verdict = st.receive(item.frame, unix_ns_to_time64(item.rx_ns, leaps))
            ex.add(item.receiver, item.rx_ns, item.frame, verdict, item.label, gen_ns=gen_ns)
            if progress is not None and ex.frames % 5000 == 0:
                progress(ex.frames)
    return {"frames": ex.frames, "shown": ex.shown, "messages": writer.count, "receivers": sorted(stations)}
