"""The reference IUT: the reference station behind the IUT adapter protocol.

:class:`ReferenceIut` answers one request at a time (:meth:`handle`, no I/O,
no clock: every time comes in the request [IUT-005]).  The same object is the
suite's *oracle*: the catalog runs each case's trace through a fresh one, in
process, to compute the expected answers.  :func:`serve_stdio` and
:func:`serve_tcp` are the thin loops ``v2v iut`` runs.

Faulty variants (:mod:`conformance.faulty`) subclass it and override one
small hook each: :meth:`make_station`, :meth:`station_config`, or one of the
per-operation hooks.
"""

from __future__ import annotations

import dataclasses
import socket
import sys
import traceback
from collections.abc import Callable
from typing import Any, BinaryIO

from v2vproto import __version__, codec
from v2vproto.security import Certificate, Credential, TrustStore

from .protocol import (
    CAPABILITIES,
    PROTOCOL_VERSION,
    ProtocolError,
    b64decode,
    b64encode,
    decode_line,
    encode_line,
    error_response,
    ok_response,
    validate_request,
)

__all__ = ["IutError", "ReferenceIut", "config_parameters", "serve_stdio", "serve_tcp"]


class IutError(Exception):
    """A request the IUT answers with an error code [IUT-003]."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


def config_parameters(config: Any = None) -> dict[str, Any]:
    """The station parameters as the ``configure`` request carries them: every
    init field of :class:`~v2vproto.station.StationConfig` by name."""
    from v2vproto.station import DEFAULT_CONFIG

    cfg = DEFAULT_CONFIG if config is None else config
    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg) if f.init}


_TX_STATE = {"PROPOSED": "proposed", "COMMITTED": "committed", "ABORTED": "aborted", "CLEARED": "cleared", "EXPIRED": "expired"}


def _event_json(event: Any) -> dict[str, Any]:
    body: dict[str, Any] = {"type": type(event).__name__}
    for f in dataclasses.fields(event):
        value = getattr(event, f.name)
        if f.name == "key":
            body["initiator"], body["transactionId"] = value
        elif isinstance(value, tuple):
            body[f.name] = [getattr(v, "name", v) for v in value]
        else:
            body[f.name] = getattr(value, "name", value)
    return body


class ReferenceIut:
    """The reference implementation under test."""

    implementation = {"name": "v2vproto reference station", "version": __version__}
    capabilities: tuple[str, ...] = CAPABILITIES

    def __init__(self) -> None:
        self.station: Any = None
        self.identity: Credential | None = None
        self.scheduler: Any = None

    # -- hooks for faulty variants -------------------------------------------
    def station_config(self, parameters: dict[str, Any]) -> Any:
        from v2vproto.station import StationConfig

        names = {f.name for f in dataclasses.fields(StationConfig) if f.init}
        unknown = sorted(set(parameters) - names)
        if unknown:
            raise IutError("BAD_REQUEST", f"unknown station parameters: {', '.join(unknown)}")
        try:
            return StationConfig(**parameters)
        except (TypeError, ValueError) as exc:
            raise IutError("BAD_REQUEST", f"bad station parameters: {exc}") from None

    def make_trust_store(self) -> TrustStore:
        return TrustStore()

    def make_station(self, config: Any, trust: TrustStore, credential: Credential) -> Any:
        from v2vproto.station import ReferenceStation

        return ReferenceStation(config, trust, credential)

    def make_scheduler(self) -> Any:
        """The send scheduler of ``tx.congestion`` (spec/congestion.md), made
        after the station: its beacon floor is the station's TX-001 interval [CNG-020]."""
        from v2vproto.station import SendScheduler

        return SendScheduler(self.congestion_config())

    def congestion_config(self) -> Any:
        """The scheduler's configuration: the defaults, with the configured
        station's ``beacon_min_interval_ms`` as the beacon floor [CNG-020]."""
        from v2vproto.station.scheduler import congestion_config_for

        return congestion_config_for(self._need_station().config)

    # -- the protocol ----------------------------------------------------------
    def handle(self, request: dict[str, Any]) -> dict[str, Any]:
        """One response for one request (never raises)."""
        rid = request.get("id") if isinstance(request, dict) else None
        try:
            op = validate_request(request).name
        except ProtocolError as exc:
            return error_response(rid, "BAD_REQUEST", str(exc))
        try:
            result = getattr(self, f"op_{op}")(request)
        except IutError as exc:
            return error_response(rid, exc.code, str(exc))
        except ProtocolError as exc:
            return error_response(rid, "BAD_REQUEST", str(exc))
        except Exception as exc:  # the adapter reports, it does not die
            traceback.print_exc(file=sys.stderr)
            return error_response(rid, "INTERNAL", f"{type(exc).__name__}: {exc}")
        return ok_response(rid, **result)

    def _need_station(self) -> Any:
        if self.station is None:
            raise IutError("NOT_CONFIGURED", "configure first")
        return self.station

    def op_hello(self, req: dict[str, Any]) -> dict[str, Any]:
        return {"version": PROTOCOL_VERSION, "implementation": dict(self.implementation), "capabilities": list(self.capabilities)}

    def op_configure(self, req: dict[str, Any]) -> dict[str, Any]:
        from cryptography.hazmat.primitives import serialization
        from cryptography.hazmat.primitives.asymmetric import ec

        from v2vproto.security import SecurityError

        config = self.station_config(req["parameters"])
        trust = self.make_trust_store()
        try:
            for i, a in enumerate(req["trustAnchors"]):
                trust.add_anchor(Certificate.from_bytes(b64decode(a, f"trustAnchors[{i}]")))
            for i, c in enumerate(req["certificates"]):
                trust.add_certificate(Certificate.from_bytes(b64decode(c, f"certificates[{i}]")))
            ident = req["identity"]
            cert = Certificate.from_bytes(b64decode(ident["certificate"], "identity.certificate"))
            key = serialization.load_pem_private_key(str(ident["privateKey"]).encode("ascii"), password=None)
        except SecurityError as exc:
            raise IutError("BAD_REQUEST", f"configure: {exc}") from None
        except (KeyError, ValueError, TypeError) as exc:
            raise IutError("BAD_REQUEST", f"configure.identity: {exc}") from None
        if not isinstance(key, ec.EllipticCurvePrivateKey):
            raise IutError("BAD_REQUEST", "configure.identity.privateKey is not an EC key")
        self.identity = Credential(cert, key)
        self.station = self.make_station(config, trust, self.identity)
        self.scheduler = self.make_scheduler()
        return {}

    def op_rx(self, req: dict[str, Any]) -> dict[str, Any]:
        station = self._need_station()
        frame = b64decode(req["frame"], "rx.frame")
        if req.get("layer", "spdu") == "wsmp":
            frame_or_reject = self.unwrap(station, frame)
            if isinstance(frame_or_reject, dict):
                return frame_or_reject
            frame = frame_or_reject
        verdict = self.receive(station, frame, req["time"])
        outcome = verdict.outcome.value
        return {
            "verdict": outcome,
            "reason": verdict.reason.name,
            "rule": verdict.rule,
            "authority": verdict.authority if outcome == "DEGRADE" else None,
            "events": [_event_json(e) for e in verdict.events],
        }

    def receive(self, station: Any, frame: bytes, now: int) -> Any:
        return station.receive(frame, now)

    def unwrap(self, station: Any, packet: bytes) -> bytes | dict[str, Any]:
        """The envelope of a WSMP packet [WSM-001]..[WSM-008], or the rx answer
        that rejects the packet before the security layer sees it."""
        from v2vproto.wsmp import FramingError, unwrap_wsm

        try:
            psid, data, _header = unwrap_wsm(packet)
        except FramingError as exc:
            return {"verdict": "REJECT", "reason": exc.reason.name, "rule": exc.rule, "authority": None, "events": []}
        if psid != station.config.psid:  # other applications' traffic [WSM-008]
            return {"verdict": "REJECT", "reason": "UNAUTHORIZED_PSID", "rule": "WSM-008", "authority": None, "events": []}
        return data

    def op_tick(self, req: dict[str, Any]) -> dict[str, Any]:
        from v2vproto.station.verdict import InteractionExpired, NeighborExpired

        station = self._need_station()
        expired = []
        for event in self.timers(station, req["time"]):
            if isinstance(event, InteractionExpired):
                expired.append({"kind": "transaction", "initiator": event.key[0], "transactionId": event.key[1], "previousState": getattr(event.previous_state, "value", event.previous_state)})
            elif isinstance(event, NeighborExpired):
                expired.append({"kind": "neighbor", "stationId": event.station_id})
        return {"expired": expired}

    def timers(self, station: Any, now: int) -> list[Any]:
        return list(station.handle_timer(now))

    def op_query(self, req: dict[str, Any]) -> dict[str, Any]:
        station = self._need_station()
        now = req["time"]
        if req["what"] == "neighbors":
            return {
                "neighbors": [
                    {
                        "stationId": sid,
                        "sequence": n.sequence,
                        "generationTime": n.generation_time,
                        "authority": n.authority_at(now),
                        "degradeCauses": [c.name for c in n.degrade_causes],
                    }
                    for sid, n in sorted(self.neighbors(station, now).items())
                ]
            }
        return {
            "transactions": [
                {
                    "initiator": key[0],
                    "transactionId": key[1],
                    "state": _TX_STATE.get(t.state.name, t.state.name.lower()),
                    "function": t.function,
                    "participants": list(t.participants),
                    "notAfter": t.not_after,
                }
                for key, t in sorted(self.transactions(station, now).items())
            ]
        }

    def neighbors(self, station: Any, now: int) -> dict[int, Any]:
        return dict(station.neighbors())

    def transactions(self, station: Any, now: int) -> dict[Any, Any]:
        return dict(station.transactions())

    def op_trigger(self, req: dict[str, Any]) -> dict[str, Any]:
        station = self._need_station()
        if "cbr" in req:  # the channel load the radio measured [CNG-010]
            try:
                self.scheduler.observe_load(req["cbr"], req["time"])
            except ValueError as exc:
                raise IutError("BAD_REQUEST", f"trigger.cbr: {exc}") from None
        if not isinstance(req.get("queue", False), bool):
            raise IutError("BAD_REQUEST", "trigger.queue: expected a boolean [IUT-050]")
        if req["action"] == "transmit":  # what the scheduler sends now [CNG-030]..[CNG-032]
            before = len(self.scheduler.dropped)
            frames = self.scheduler.transmit(req["time"])
            return {"frames": [b64encode(f) for f in frames], "dropped": len(self.scheduler.dropped) - before}
        frames, extra = self.transmit(station, req)
        if req.get("queue"):  # handed to the scheduler, sent by a later 'transmit'
            for f in frames:
                self.scheduler.enqueue(f, req["time"])
            return {"frames": [], "queued": len(frames), **extra}
        for f in frames:
            self.scheduler.record_sent(f, req["time"])
        return {"frames": [b64encode(f) for f in frames], **extra}

    def transmit(self, station: Any, req: dict[str, Any]) -> tuple[list[bytes], dict[str, Any]]:
        """The frames the station emits for one trigger, and extra result fields."""
        from v2vproto.station import LocalProtocolError

        now, action = req["time"], req["action"]
        try:
            if action == "beacon":
                state = req.get("state")
                if not isinstance(state, dict):
                    raise IutError("BAD_REQUEST", "trigger beacon: missing object 'state'")
                body = _from_jer("TacticalBeacon", state)
                self.admit_beacon(body, now)  # CNG-020: the load-adapted interval
                frame = self.build_beacon(station, body, now)
                self.scheduler.beacon_sent(now)
                return [frame], {}
            if action == "propose":
                if not isinstance(req.get("parameters"), dict):
                    # a PROPOSE carries the function's parameters [MSG-035]
                    raise IutError("BAD_REQUEST", "trigger propose: missing object 'parameters' [MSG-035]")
                params = _from_jer("FunctionParameters", req["parameters"])
                resource = req.get("resource")
                key, frame = station.propose(
                    req["function"],
                    tuple(req["participants"]),
                    params,
                    int(req.get("durationMs", 5_000)),
                    now,
                    resource=None if resource is None else (resource["kind"], resource["id"]),
                )
                return [frame], {"transaction": {"initiator": key[0], "transactionId": key[1]}}
            key = (int(req["initiator"]), int(req["transactionId"]))
            if action == "commit":
                return [station.commit(key, now)], {}
            if action == "abort":
                return [station.abort(key, req.get("reason", "conflictDetected"), now)], {}
            return [station.clear(key, req.get("outcome", "completed"), now)], {}
        except LocalProtocolError as exc:
            raise IutError("BAD_REQUEST", f"trigger {action}: {exc.reason.name}: {exc.detail} [{exc.rule}]") from None
        except KeyError as exc:
            raise IutError("BAD_REQUEST", f"trigger {action}: missing field {exc}") from None

    def build_beacon(self, station: Any, state: dict[str, Any], now: int) -> bytes:
        return station.build_beacon(state, now)

    def admit_beacon(self, state: dict[str, Any], now: int) -> None:
        from v2vproto.station import message_priority

        self.scheduler.admit_beacon(now, message_priority("beacon", state))

    def op_reset(self, req: dict[str, Any]) -> dict[str, Any]:
        self.station = None
        self.identity = None
        self.scheduler = None
        return {}

    def op_shutdown(self, req: dict[str, Any]) -> dict[str, Any]:
        return {}


def _from_jer(type_name: str, value: Any) -> Any:
    """A JER value (spec/encoding.md) in the codec's Python form."""
    import json

    from v2vproto.codec import CodecError

    try:
        return codec.from_json(type_name, json.dumps(value))
    except CodecError as exc:
        raise IutError("BAD_REQUEST", f"{type_name}: {exc}") from None


# -- loops ------------------------------------------------------------------------


def _serve(factory: Callable[[], ReferenceIut], rfile: BinaryIO, wfile: BinaryIO) -> bool:
    """Answer requests until end of input or ``shutdown``; True on shutdown."""
    iut = factory()
    for line in iter(rfile.readline, b""):
        try:
            request = decode_line(line)
        except ProtocolError as exc:
            response = error_response(None, "BAD_REQUEST", str(exc))
            request = None
        else:
            response = iut.handle(request)
        wfile.write(encode_line(response))
        wfile.flush()
        if isinstance(request, dict) and request.get("op") == "shutdown" and response.get("ok"):
            return True
    return False


def serve_stdio(factory: Callable[[], ReferenceIut]) -> int:
    """``v2v iut``: NDJSON on standard input and output [IUT-002]."""
    try:
        _serve(factory, sys.stdin.buffer, sys.stdout.buffer)
    except (BrokenPipeError, KeyboardInterrupt):
        pass
    return 0


def serve_tcp(factory: Callable[[], ReferenceIut], host: str, port: int) -> None:
    """``v2v iut --listen``: one connection at a time, a fresh IUT for each."""
    with socket.create_server((host, port)) as server:
        bound = server.getsockname()
        print(f"listening on {bound[0]}:{bound[1]}", file=sys.stderr, flush=True)
        try:
            while True:
                conn, _ = server.accept()
                with conn, conn.makefile("rb") as rfile, conn.makefile("wb") as wfile:
                    try:
                        _serve(factory, rfile, wfile)
                    except (ConnectionError, OSError):
                        pass
        except KeyboardInterrupt:
            pass
