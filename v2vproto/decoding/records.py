"""Decode one frame into the record ``v2v decode`` shows [DEC-010]..[DEC-014].

:class:`FrameDecoder` takes :class:`~.sources.SourceFrame` items in input
order and returns :class:`Decoded`: the JSON record (the keys documented in
spec/decoding.md and in ``v2v decode --help``) plus the typed fields the
summary needs.

With a trust store the decoder runs the reference station
(:class:`~v2vproto.station.ReferenceStation`), one per receiver, over every
frame at its receive time, so the verdict is the protocol's own [DEC-012];
the station's configuration comes from the trace metadata when the input
carries it (as ``v2v trace replay`` builds it), otherwise the defaults.
Without one the frame is decoded and marked unverified.  A frame that fails
to decode is a record with ``ok: false`` and its error; the decoder never
raises for a frame [DEC-013].
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any

from ..linkstats import DEFAULT_DEADLINE_MS
from ..frameio.metadata import leap_seconds, station_config_for
from ..security.envelope import DEFAULT_PSID
from .foreign import FOREIGN_RULE, foreign_envelope, peek_1609
from ..frameio.source import FrameRecord as SourceFrame

__all__ = ["Decoded", "FrameDecoder", "ns_to_iso", "station_config_for"]

#: The verdict column for frames nothing verified / that did not decode /
#: that are someone else's 1609.2 traffic [DEC-016].
UNVERIFIED = "UNVERIFIED"
ERROR = "ERROR"
FOREIGN = "FOREIGN"
#: One reference station per receiver, for at most this many receivers [DEC-040].
MAX_RECEIVERS = 4096


def ns_to_iso(ns: int) -> str:
    """ISO 8601 UTC (µs) of Unix nanoseconds."""
    sec, rem = divmod(int(ns), 1_000_000_000)
    moment = datetime.fromtimestamp(sec, tz=timezone.utc).replace(microsecond=rem // 1000)
    return moment.isoformat().replace("+00:00", "Z")


@dataclass(slots=True)
class Decoded:
    """One decoded frame: ``record`` is the JSON object; the rest is typed."""

    record: dict[str, Any]
    source: SourceFrame
    status: str  # ACCEPT | DEGRADE | REJECT | UNVERIFIED | ERROR | FOREIGN
    kind: str | None = None  # beacon | coordination
    station: int | None = None
    function: str | None = None
    sequence: int | None = None
    generation_time: int | None = None  # Time64 µs
    now: int | None = None  # receive time, Time64 µs
    value: Any = None  # the decoded tree (when asked for)

    @property
    def failed(self) -> bool:
        """Did not decode, or the station rejected it [DEC-015] (someone
        else's traffic is neither [DEC-016])."""
        return self.status in (ERROR, "REJECT")

    @property
    def foreign(self) -> bool:
        return self.status == FOREIGN


class FrameDecoder:
    """Decode frames in input order (see the module docstring).

    ``trust`` is a :class:`~v2vproto.security.TrustStore`, or a callable
    returning one from the input's metadata (called once, at the first frame:
    for ``--trust embedded``), or None.  ``now`` is the Time64 used for frames
    without a receive time (hex, raw).
    """

    def __init__(
        self,
        *,
        trust: Any = None,
        type_name: str = "V2vPdu",
        deadline_ms: int = DEFAULT_DEADLINE_MS,
        now: int | None = None,
        want_value: bool = True,
    ) -> None:
        self.type_name = type_name
        self.deadline_ms = deadline_ms
        self.default_now = now
        self.want_value = want_value
        self._trust = trust
        self._store: Any = None
        self._config: Any = None
        self._leaps: int | None = None
        self._stations: dict[int | None, Any] = {}
        self._ready = False

    @property
    def verifying(self) -> bool:
        return self._trust is not None

    def _setup(self, metadata: dict[str, Any] | None) -> None:
        self._ready = True
        if metadata is not None:
            self._leaps = leap_seconds(metadata)
        if self._trust is None:
            return
        self._store = self._trust(metadata) if callable(self._trust) else self._trust
        self._config = station_config_for(metadata, self.deadline_ms)

    def _station(self, receiver: int | None) -> Any:
        st = self._stations.get(receiver)
        if st is None:
            from ..station import ReferenceStation

            st = self._stations[receiver] = ReferenceStation(self._config, self._store)
        return st

    def to_time64(self, ns: int) -> int:
        from ..security.time import leap_seconds_before
        from ..frameio.mcap import unix_ns_to_time64

        leaps = self._leaps if self._leaps is not None else leap_seconds_before(ns // 1_000_000_000)
        return unix_ns_to_time64(ns, leaps)

    # -- one frame -----------------------------------------------------------------

    def decode(self, sf: SourceFrame, metadata: dict[str, Any] | None = None) -> Decoded:
        if not self._ready:
            self._setup(metadata)
        now = self.to_time64(sf.rx_ns) if sf.rx_ns is not None else self.default_now
        record: dict[str, Any] = {"frame": sf.index, "length": 0 if sf.data is None else len(sf.data)}
        record["rxTime"] = None if sf.rx_ns is None else ns_to_iso(sf.rx_ns)
        record["rxTimeNs"] = sf.rx_ns
        record["txTimeNs"] = sf.tx_ns
        record["receiver"] = sf.receiver
        record["link"] = sf.link
        d = Decoded(record, sf, ERROR, now=now)
        if sf.data is None:
            record.update(ok=False, error=sf.error or {"stage": "input", "path": "", "reason": "no frame", "rule": "DEC-013"})
            self._finish(d, None)
            return d
        if self.type_name != "V2vPdu":
            self._decode_type(d, sf.data)
            self._finish(d, None)
            return d
        _unwrap_if_wsmp(sf)
        record["length"], record["link"] = len(sf.data), sf.link
        verdict = None
        if self._store is not None:
            if sf.receiver not in self._stations and len(self._stations) >= MAX_RECEIVERS:
                reason = f"more than {MAX_RECEIVERS} receivers in one input: receiver {sf.receiver} is not judged"
                record.update(ok=False, error={"stage": "input", "path": "receiver", "reason": reason, "rule": "DEC-040"})
                self._finish(d, None)
                return d
            verdict = self._station(sf.receiver).receive(sf.data, now if now is not None else 0)
        self._decode_frame(d, sf.data)
        self._finish(d, verdict)
        return d

    def _decode_type(self, d: Decoded, data: bytes) -> None:
        from .. import codec

        try:
            value = codec.application().decode(self.type_name, data)
        except codec.DecodeError as exc:
            d.record.update(ok=False, error={"stage": "payload", "path": exc.path, "reason": exc.detail, "rule": exc.rule})
            return
        d.record.update(ok=True, type=self.type_name)
        d.value = codec.to_json(self.type_name, value)

    def _decode_frame(self, d: Decoded, data: bytes) -> None:
        from .. import codec
        from ..security import parse_envelope
        from ..security.crypto import hashed_id8
        from ..security.errors import EnvelopeError

        rec = d.record
        env = None
        payload = data
        if data[:1] == b"\x03":  # an Ieee1609Dot2Data, not a V2vPdu [SEC-002]
            try:
                env = parse_envelope(data)
            except EnvelopeError as exc:
                peek = peek_1609(data)  # another application's frame our profile does not read?
                if peek is not None and peek["psid"] is not None and peek["psid"] != DEFAULT_PSID:
                    self._foreign(d, peek)
                    return
                rec.update(ok=False, error={"stage": "envelope", "path": "Ieee1609Dot2Data", "reason": f"{exc.reason.name}: {exc.detail}", "rule": exc.rule})
                return
            if env.psid != DEFAULT_PSID:  # someone else's application [DEC-016]
                self._foreign(d, foreign_envelope(data, env))  # type: ignore[arg-type]
                return
            payload = env.payload
            digest = env.signer_digest
            if digest is None and env.signer_certificate is not None:
                digest = hashed_id8(env.signer_certificate)
            rec["signer"] = {"kind": env.signer_kind, "digest": None if digest is None else digest.hex()}
            rec["psid"] = env.psid
            if env.generation_time is not None:
                d.generation_time = env.generation_time
        try:
            message = codec.decode_pdu(payload)
        except codec.DecodeError as exc:
            path = f"Ieee1609Dot2Data.payload.{exc.path}" if env is not None else exc.path
            rec.update(ok=False, error={"stage": "payload", "path": path, "reason": exc.detail, "rule": exc.rule})
            return
        kind, body = message
        d.kind = kind
        d.station = body.get("stationId", body.get("sender"))
        d.sequence = body.get("sequenceNumber")
        if kind == "coordination":
            d.function = body.get("function")
            rec["lifecycle"] = body.get("lifecycle")
            rec["function"] = d.function
            rec["transaction"] = [body.get("initiator"), body.get("transactionId")]
        if d.generation_time is None and isinstance(body.get("generationTime"), int):
            d.generation_time = body["generationTime"] * 1000  # TimestampMs -> Time64 [TIM-003]
        rec["ok"] = True
        rec["type"] = "V2vPdu" if env is None else "Ieee1609Dot2Data"
        rec["message"] = kind
        if env is not None:
            rec["envelope"] = env.describe()
        if self.want_value:
            pdu = codec.to_json("V2vPdu", {"protocolVersion": codec.PROTOCOL_VERSION, "message": message})
            d.value = pdu if env is None else {"envelope": rec["envelope"], "payload": pdu}

    def _foreign(self, d: Decoded, envelope: dict[str, Any]) -> None:
        """Someone else's 1609.2 frame: its envelope and why it is not ours [DEC-016]."""
        from ..security.time import time64_to_iso

        psid = envelope["psid"]
        gen = envelope.get("generationTime64")
        if gen is not None:
            d.generation_time = gen
            try:
                envelope["generationTime"] = time64_to_iso(gen)
            except (ValueError, OverflowError, OSError):
                envelope["generationTime"] = None
        signer = envelope.get("signer")
        if signer is not None:
            d.record["signer"] = {"kind": signer["kind"], "digest": signer["digest"]}
        d.record.update(
            ok=False,
            type="Ieee1609Dot2Data",
            psid=psid,
            foreign={
                "reason": f"PSID 0x{psid:X} ({psid}): another application's, not this protocol's 0x{DEFAULT_PSID:X}",
                "rule": FOREIGN_RULE,
                "envelope": envelope,
            },
        )
        d.value = {"foreign": d.record["foreign"]}

    def _finish(self, d: Decoded, verdict: Any) -> None:
        rec = d.record
        rec.setdefault("type", None)
        rec.setdefault("message", None)
        rec.setdefault("signer", None)
        rec.setdefault("lifecycle", None)
        rec.setdefault("function", None)
        rec.setdefault("transaction", None)
        if verdict is not None:
            # The station's reading of the header wins where it got that far.
            d.kind = verdict.kind or d.kind
            if verdict.sender is not None:
                d.station = verdict.sender
            if verdict.sequence is not None:
                d.sequence = verdict.sequence
            if verdict.generation_time is not None:
                d.generation_time = verdict.generation_time
            if rec["signer"] is None and verdict.signer_digest is not None:
                rec["signer"] = {"kind": None, "digest": verdict.signer_digest.hex()}
            d.status = verdict.outcome.value
            rec["verdict"] = {
                "outcome": verdict.outcome.value,
                "reason": verdict.reason.name,
                "rule": verdict.rule,
                "detail": verdict.detail,
                "authority": verdict.authority,
                "degradeCauses": [r.name for r in verdict.degrade_causes],
            }
        else:
            d.status = UNVERIFIED if rec.get("ok") else ERROR
            rec["verdict"] = None
        rec.setdefault("foreign", None)
        if rec["foreign"] is not None:  # whatever the station said, it is not our traffic
            d.status = FOREIGN
        rec["verified"] = verdict is not None
        rec["station"] = d.station
        rec["sequence"] = d.sequence
        gen = d.generation_time
        rec["generationTime64"] = gen
        if gen is not None:
            from ..security.time import time64_to_iso

            try:
                rec["generationTime"] = time64_to_iso(gen)
            except (ValueError, OverflowError, OSError):
                rec["generationTime"] = None
        else:
            rec["generationTime"] = None
        rec["ageMs"] = None if gen is None or d.now is None else round((d.now - gen) / 1000, 3)
        sf = d.source
        rec["latencyMs"] = None if sf.tx_ns is None or sf.rx_ns is None else round((sf.rx_ns - sf.tx_ns) / 1e6, 3)
        rec["label"] = sf.label
        rec.setdefault("error", None)
        if self.want_value and d.value is not None:
            rec["value"] = d.value


def _unwrap_if_wsmp(sf: SourceFrame) -> None:
    """A whole WSMP packet given where an envelope was expected (hex lines or
    raw bytes copied from a sniffer): replace it with its WSM data.  Both
    start with the octet 0x03 (WSMP version 3, 1609.2 protocolVersion 3), so
    the envelope is tried first."""
    from ..security import parse_envelope
    from ..security.errors import EnvelopeError
    from ..wsmp import FramingError, unwrap_wsm

    data = sf.data
    if sf.link is not None or data is None or data[:1] != b"\x03":
        return
    try:
        parse_envelope(data)
        return
    except EnvelopeError:
        pass
    try:
        psid, inner, _header = unwrap_wsm(data)
    except FramingError:
        return
    if inner[:1] == b"\x03":
        sf.data, sf.link = bytes(inner), {"encapsulation": "wsmp", "psid": psid}
