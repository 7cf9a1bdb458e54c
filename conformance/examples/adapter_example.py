#!/usr/bin/env python3
"""A worked example of a vendor adapter for the v2vproto conformance suite.

It speaks the IUT adapter protocol (spec/iut-protocol.md, version 1.0) on
standard input and output, one JSON object per line, and translates each
request into calls on "the vendor's implementation".  Here that
implementation is v2vproto's own reference station and send scheduler,
standing in for a vendor's stack: replace the five marked calls (configure,
receive, timers, queries, transmit) with calls into your own code.  Without
a congestion-aware send queue, drop ``tx.congestion`` from the capabilities
(its cases are then UNSUPPORTED) and the scheduler calls.

Run the suite against it, from any directory (the module ships with the
package; from a checkout's root the file path works too):

    v2v conformance run --iut "python -m conformance.examples.adapter_example"

To start your own, copy it: ``python -m conformance.examples.adapter_example
--print-source > my_adapter.py``.

Rules an adapter must keep (the spec has the details):

* one response line per request, in order, with the request's ``id``;
  nothing else on standard output (log to standard error) [IUT-001];
* the clock is the request's ``time`` (Time64 µs); never read your own [IUT-005];
* binary values are base64 [IUT-004];
* answer a feature you do not have with error code ``UNSUPPORTED`` and leave
  it out of ``capabilities``: those cases are reported UNSUPPORTED, not
  FAIL [IUT-011];
* exit on end of input or after answering ``shutdown`` [IUT-002], [IUT-019].
"""

from __future__ import annotations

import base64
import dataclasses
import json
import sys
from typing import Any

PROTOCOL_VERSION = "1.0"
CAPABILITIES = [
    "rx.beacon",
    "rx.coordination",
    "degrade",
    "timers",
    "query.neighbors",
    "query.transactions",
    "tx.beacon",
    "tx.coordination",
    "rx.wsmp",
    "tx.congestion",
]
TX_STATES = {"PROPOSED": "proposed", "COMMITTED": "committed", "ABORTED": "aborted", "CLEARED": "cleared", "EXPIRED": "expired"}


class Refused(Exception):
    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


class Adapter:
    """Request -> response, for one implementation instance."""

    def __init__(self) -> None:
        self.station: Any = None
        self.scheduler: Any = None

    # ---- the vendor's implementation: configure ---------------------------
    def configure(self, req: dict[str, Any]) -> None:
        from cryptography.hazmat.primitives import serialization

        from v2vproto.security import Certificate, Credential, TrustStore
        from v2vproto.station import ReferenceStation, StationConfig

        trust = TrustStore()
        for a in req["trustAnchors"]:
            trust.add_anchor(Certificate.from_bytes(base64.b64decode(a)))
        for c in req["certificates"]:
            trust.add_certificate(Certificate.from_bytes(base64.b64decode(c)))
        ident = req["identity"]
        cert = Certificate.from_bytes(base64.b64decode(ident["certificate"]))
        key = serialization.load_pem_private_key(ident["privateKey"].encode("ascii"), password=None)
        known = {f.name for f in dataclasses.fields(StationConfig) if f.init}
        params = {k: v for k, v in req["parameters"].items() if k in known}
        try:
            config = StationConfig(**params)
        except (TypeError, ValueError) as exc:  # parameters the station refuses (e.g. RPL-003)
            raise Refused("BAD_REQUEST", f"configure.parameters: {exc}") from None
        self.station = ReferenceStation(config, trust, Credential(cert, key))  # type: ignore[arg-type]
        from v2vproto.station import SendScheduler
        from v2vproto.station.scheduler import congestion_config_for

        # the send queue of tx.congestion (spec/congestion.md); its beacon floor is TX-001's [CNG-020]
        self.scheduler = SendScheduler(congestion_config_for(config))

    def need(self) -> Any:
        if self.station is None:
            raise Refused("NOT_CONFIGURED", "configure first")
        return self.station

    # ---- the protocol --------------------------------------------------------
    def handle(self, req: dict[str, Any]) -> dict[str, Any]:
        op = req.get("op")
        if op == "hello":
            return {"version": PROTOCOL_VERSION, "implementation": {"name": "example vendor adapter", "version": "1.0"}, "capabilities": CAPABILITIES}
        if op == "configure":
            self.configure(req)
            return {}
        if op == "reset":
            self.station = self.scheduler = None
            return {}
        if op == "shutdown":
            return {}
        if op == "rx":
            # ---- the vendor's implementation: receive one frame (a WSMP packet
            # with layer "wsmp": its framing is checked first, spec/transport.md)
            frame = base64.b64decode(req["frame"])
            if req.get("layer") == "wsmp":
                from v2vproto.wsmp import FramingError, unwrap_wsm

                try:
                    psid, frame, _ = unwrap_wsm(frame)
                except FramingError as exc:
                    return {"verdict": "REJECT", "reason": exc.reason.name, "rule": exc.rule, "authority": None, "events": []}
                if psid != self.need().config.psid:
                    return {"verdict": "REJECT", "reason": "UNAUTHORIZED_PSID", "rule": "WSM-008", "authority": None, "events": []}
            v = self.need().receive(frame, req["time"])
            return {
                "verdict": v.outcome.value,
                "reason": v.reason.name,
                "rule": v.rule,
                "authority": v.authority if v.outcome.value == "DEGRADE" else None,
                "events": [{"type": type(e).__name__} for e in v.events],
            }
        if op == "tick":
            # ---- the vendor's implementation: run the timers
            expired = []
            for e in self.need().handle_timer(req["time"]):
                name = type(e).__name__
                if name == "InteractionExpired":
                    expired.append({"kind": "transaction", "initiator": e.key[0], "transactionId": e.key[1]})
                elif name == "NeighborExpired":
                    expired.append({"kind": "neighbor", "stationId": e.station_id})
            return {"expired": expired}
        if op == "query":
            # ---- the vendor's implementation: read the belief
            station, now = self.need(), req["time"]
            if req["what"] == "neighbors":
                return {"neighbors": [{"stationId": sid, "sequence": n.sequence, "authority": n.authority_at(now)} for sid, n in station.neighbors().items()]}
            return {
                "transactions": [
                    {"initiator": k[0], "transactionId": k[1], "state": TX_STATES[t.state.name]} for k, t in station.transactions().items()
                ]
            }
        if op == "trigger":
            return self.trigger(req)
        raise Refused("BAD_REQUEST", f"unknown operation {op!r}")

    # ---- the vendor's implementation: transmit -------------------------------
    def trigger(self, req: dict[str, Any]) -> dict[str, Any]:
        from v2vproto import codec
        from v2vproto.station import LocalProtocolError

        from v2vproto.station import message_priority

        station, now, action = self.need(), req["time"], req["action"]
        sched = self.scheduler
        extra: dict[str, Any] = {}
        if "cbr" in req:  # the channel busy ratio the radio measured [CNG-010]
            try:
                sched.observe_load(req["cbr"], now)
            except ValueError as exc:
                raise Refused("BAD_REQUEST", f"trigger.cbr: {exc}") from None
        if action == "transmit":  # a transmission opportunity of the send queue [IUT-050]
            before = len(sched.dropped)
            sent = sched.transmit(now)
            return {"frames": [base64.b64encode(f).decode("ascii") for f in sent], "dropped": len(sched.dropped) - before}
        try:
            if action == "beacon":
                state = codec.from_json("TacticalBeacon", json.dumps(req["state"]))
                sched.admit_beacon(now, message_priority("beacon", state))  # CNG-020
                frame = station.build_beacon(state, now)
                sched.beacon_sent(now)
            elif action == "propose":
                params = codec.from_json("FunctionParameters", json.dumps(req["parameters"]))
                res = req.get("resource")
                key, frame = station.propose(
                    req["function"], req["participants"], params, req["durationMs"], now, resource=None if res is None else (res["kind"], res["id"])
                )
                extra["transaction"] = {"initiator": key[0], "transactionId": key[1]}
            else:
                key = (req["initiator"], req["transactionId"])
                if action == "commit":
                    frame = station.commit(key, now)
                elif action == "abort":
                    frame = station.abort(key, req.get("reason", "conflictDetected"), now)
                else:
                    frame = station.clear(key, req.get("outcome", "completed"), now)
        except LocalProtocolError as exc:
            raise Refused("BAD_REQUEST", f"{exc.reason.name}: {exc.detail}") from None
        except codec.CodecError as exc:  # a state or parameters not of their type (JER, ENC-006)
            raise Refused("BAD_REQUEST", f"trigger {action}: {exc}") from None
        if req.get("queue"):  # to the send queue; a later 'transmit' sends it
            sched.enqueue(frame, now)
            return {"frames": [], "queued": 1, **extra}
        sched.record_sent(frame, now)
        return {"frames": [base64.b64encode(frame).decode("ascii")], **extra}


def main() -> int:
    adapter = Adapter()
    for line in sys.stdin:
        try:
            req = json.loads(line)
            rid = req.get("id")
        except ValueError as exc:
            req, rid = {}, None
            resp: dict[str, Any] = {"id": None, "ok": False, "error": {"code": "BAD_REQUEST", "message": f"not JSON: {exc}"}}
        else:
            try:
                resp = {"id": rid, "ok": True, **adapter.handle(req)}
            except Refused as exc:
                resp = {"id": rid, "ok": False, "error": {"code": exc.code, "message": str(exc)}}
            except Exception as exc:  # report, do not die
                print(f"adapter: {type(exc).__name__}: {exc}", file=sys.stderr)
                resp = {"id": rid, "ok": False, "error": {"code": "INTERNAL", "message": f"{type(exc).__name__}: {exc}"}}
        sys.stdout.write(json.dumps(resp) + "\n")
        sys.stdout.flush()
        if req.get("op") == "shutdown":
            break
    return 0


if __name__ == "__main__":
    if sys.argv[1:] == ["--print-source"]:  # a copy to start your own adapter from
        with open(__file__, encoding="utf-8") as fh:
            sys.stdout.write(fh.read())
        sys.exit(0)
    sys.exit(main())
