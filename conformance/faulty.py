"""Deliberately faulty IUTs: each one small, honest deviation from the
reference station, which the suite must catch.

Every fault changes one thing: a receive-side fault replaces one named
check of the station's receive pipeline
(:data:`v2vproto.station.checks.RECEIVE_CHECKS`, with
:func:`~v2vproto.station.checks.replace_check`); the others change the
configuration, the trust store, one of the station's bounded structures, or
a send-side step of :class:`~conformance.iut.ReferenceIut`.  Beside each fault, as data, are the
cases expected to FAIL against it (``expected_failures``); the self-test
(tests/test_conformance_faulty.py) runs each faulty IUT as a subprocess and
checks that exactly those cases fail.  ``v2v iut --fault NAME`` runs one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from v2vproto.codec import CodecError
from v2vproto.errors import RuleError
from v2vproto.reasons import Reason
from v2vproto.security import Certificate, Credential, TrustStore, sign_data
from v2vproto.security import _oer
from v2vproto.security.envelope import EnvelopeError, Location, SignatureValue, SignedFrame, verify_signature
from v2vproto.security.errors import SecurityError
from v2vproto.station import ReferenceStation, Role, SendScheduler
from v2vproto.station.hazard import HazardTable
from v2vproto.station.checks import RECEIVE_CHECKS, Check, Frame, plan_transition, replace_check, role_of
from v2vproto.station.sequence import SequenceTracker
from v2vproto.station.transactions import TransactionTable

from .iut import ReferenceIut

__all__ = ["FAULTS", "Fault"]


@dataclass(frozen=True)
class Fault:
    name: str
    description: str
    #: the spec rules the fault breaks
    rules: tuple[str, ...]
    factory: Callable[[], ReferenceIut]
    #: the cases that must FAIL against it (the self-test checks this exactly)
    expected_failures: tuple[str, ...]


def _station_iut(station_cls: type[ReferenceStation], name: str, checks: tuple[Check, ...] = RECEIVE_CHECKS) -> type[ReferenceIut]:
    """A ReferenceIut whose station is ``station_cls`` running ``checks``."""

    class _Iut(ReferenceIut):
        implementation = {"name": f"faulty IUT: {name}", "version": "0"}

        def make_station(self, config: Any, trust: TrustStore, credential: Credential) -> Any:
            return station_cls(config, trust, credential, checks=checks)

    _Iut.__name__ = f"FaultyIut_{name.replace('-', '_')}"
    return _Iut


# -- receive side -------------------------------------------------------------------


def _no_replay_check(st: ReferenceStation, f: Frame, now: int) -> None:
    return None  # FAULT: never a replay [RPL-001]


class _WideClockIut(ReferenceIut):
    implementation = {"name": "faulty IUT: clock-tolerance-5s", "version": "0"}

    def station_config(self, parameters: dict[str, Any]) -> Any:
        # FAULT: a +-5 s clock tolerance instead of the configured one [RLV-001]
        return dataclasses.replace(super().station_config(parameters), future_tolerance_ms=5_000)


class _StaleAsFreshIut(ReferenceIut):
    implementation = {"name": "faulty IUT: stale-as-fresh", "version": "0"}

    def station_config(self, parameters: dict[str, Any]) -> Any:
        # FAULT: the information age is never held against a frame [RLV-002], [DEG-001]
        day = 86_400_000
        return dataclasses.replace(
            super().station_config(parameters),
            max_age_beacon_ms=day,
            max_age_coordination_ms=day,
            replay_window_ms=day,
            tactical_deadline_ms=day,
        )


class _NeverExpireTable(TransactionTable):
    def schedule(self, tx: Any) -> None:
        if tx.state.name == "COMMITTED":
            tx.deadline = 1 << 62  # FAULT: a commitment never ends [LIF-006]
        super().schedule(tx)


class NeverExpireStation(ReferenceStation):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._tx = _NeverExpireTable(self.config.us.transaction_retention, self.config.max_transactions)


def _outsider_lifecycle(st: ReferenceStation, f: Frame, now: int) -> None:
    """FAULT: membership is judged from the participant list the message
    claims, not from the proposal's [LIF-003]."""
    if f.kind != "coordination":
        return
    body = f.body
    tx = st._tx.get((body["initiator"], body["transactionId"]))
    if tx is None:
        f.plan = plan_transition(st, body, f.sender)
    else:
        claimed = tuple(body["participants"])

        def role(t: Any, initiator: int, participants: tuple[int, ...], who: int) -> Role:
            if t is not None and who != initiator and who in claimed and who not in t.participants:
                return Role.FINAL_RESPONDER
            return role_of(t, initiator, participants, who)

        # the claimed list is not held against the proposal's terms either
        f.plan = plan_transition(st, {**body, "participants": list(tx.participants)}, f.sender, role)
    f.tx = f.plan[0]


def _rebuilt_tbs(sf: Any) -> bytes:
    """The tbsData re-encoded from the parsed header fields (what the fault
    signature-over-reencoding verifies over, instead of the received octets)."""
    header: dict[str, Any] = {"psid": sf.psid, "generationTime": sf.generation_time}
    if sf.expiry_time is not None:
        header["expiryTime"] = sf.expiry_time
    if sf.generation_location is not None:
        loc = sf.generation_location
        header["generationLocation"] = {"latitude": loc.latitude, "longitude": loc.longitude, "elevation": loc.elevation}
    return _oer.encode(
        "ToBeSignedData",
        {"payload": {"data": {"protocolVersion": 3, "content": ("unsecuredData", sf.payload)}}, "headerInfo": header},
    )


def _signature_over_reencoding(st: ReferenceStation, f: Frame, now: int) -> None:
    # FAULT: the signature is checked over a re-encoding of the parsed
    # header, not over the tbsData octets received [SEC-011], [TRU-005]
    cert = f.cert
    st.verify_count += 1
    if not verify_signature(dataclasses.replace(f.sf, tbs_octets=_rebuilt_tbs(f.sf)), cert.public_key, cert.coer):
        raise RuleError(Reason.CRYPTO_VERIFICATION_FAILURE, "TRU-005", "signature does not verify")
    f.authenticated = True
    st.trust_store.remember(f.chain)


class _NoSignatureKey:
    """Stands in for a public key: "verifies" anything."""

    def verify(self, *args: Any, **kwargs: Any) -> None:
        return None


class _UncheckedSignatureStore(TrustStore):
    """Hands out certificates whose key accepts any signature."""

    def lookup(self, hashed_id8: bytes, *args: Any, **kwargs: Any) -> Any:
        cert = super().lookup(hashed_id8, *args, **kwargs)
        return None if cert is None else _unchecked(cert)

    def certificate_from_bytes(self, coer: bytes, *args: Any, **kwargs: Any) -> Any:
        return _unchecked(super().certificate_from_bytes(coer, *args, **kwargs))

    def chain_for(self, cert: Any, *args: Any, **kwargs: Any) -> Any:
        return super().chain_for(getattr(cert, "_original", cert), *args, **kwargs)


def _unchecked(cert: Any) -> Any:
    fake = dataclasses.replace(cert, public_key=_NoSignatureKey())
    object.__setattr__(fake, "_original", cert)
    return fake


class _NoSignatureIut(ReferenceIut):
    implementation = {"name": "faulty IUT: no-signature-check", "version": "0"}

    def make_trust_store(self) -> TrustStore:
        # FAULT: chains are checked, signatures never are [TRU-005]
        return _UncheckedSignatureStore()


def _ssp_ignored(st: ReferenceStation, f: Frame, now: int) -> None:
    return None  # FAULT: the SSP is read as granting every function [TRU-007]


class _SspIgnoredHazards(HazardTable):
    def relayer_permitted(self, ssp: bytes | None) -> bool:
        return True  # the same fault where a relay's SSP is read [HAZ-004]


class SspIgnoredStation(ReferenceStation):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._hazards = _SspIgnoredHazards()


def _psid_ignored(st: ReferenceStation, f: Frame, now: int) -> None:
    # FAULT: a ticket whose chain validated is taken whether or not it grants
    # the PSID [TRU-004], [SEC-032]; the signature is still checked (a ticket
    # without the PSID has no SSP for it, so it may only beacon)
    return None


class _PlainSequenceTracker(SequenceTracker):
    """FAULT: sequence numbers compared as plain integers, no wrap-around [SEQ-001]."""

    def coordination_in_order(self, sender: int, seq: int) -> bool:
        entry = self.last(sender, "coordination")
        return entry is None or seq > entry[0]

    def beacon_is_newer(self, sender: int, seq: int, generation_time: int) -> bool:
        entry = self.last(sender, "beacon")
        return entry is None or (seq > entry[0] and generation_time > entry[1])


class SequenceWrapBugStation(ReferenceStation):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._seq = _PlainSequenceTracker(self.config.us.sequence_memory, self.config.max_senders)


def _certificate_validity_ignored(st: ReferenceStation, f: Frame, now: int) -> None:
    return None  # FAULT: the chain is checked, its validity at the generation time is not [TRU-003]


def _lenient_certificate(coer: bytes, value: dict[str, Any]) -> Any:
    """A certificate from asn1tools' (tolerant) decode of ``coer``."""
    start = 3 + (9 if value["issuer"][0] == "sha256AndDigest" else 2)
    _, tbs_len = _oer.decode_prefix("ToBeSignedCertificate", coer[start:])
    sig = dict(value["signature"][1])
    form, r = sig["rSig"]
    sig["rSig"] = ("x-only", r["x"] if form == "uncompressedP256" else r)  # r is the x value
    value = {**value, "signature": (value["signature"][0], sig)}
    return Certificate.build(coer, value, coer[start : start + tbs_len])


def _lenient_parse(frame: bytes) -> SignedFrame:
    """FAULT: asn1tools' tolerant OER decoder judges the frame and its
    certificates, so non-canonical encodings pass [SEC-001], [PKI-004] (what
    the reference did off its fast path before issue 14)."""
    try:
        value, used = _oer.decode_prefix("Ieee1609Dot2Data", frame)
        if used != len(frame) or value["protocolVersion"] != 3 or value["content"][0] != "signedData":
            raise EnvelopeError(Reason.INVALID_INPUT, "SEC-002", "not a signed frame of the profile")
        sd = value["content"][1]
        if sd["hashId"] != "sha256" or sd["signature"][0] != "ecdsaNistP256Signature":
            raise EnvelopeError(Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-004", "not sha256 / ecdsaNistP256Signature")
        _, tbs_len = _oer.decode_prefix("ToBeSignedData", frame[3:])
        data = sd["tbsData"]["payload"].get("data")
        if data is None or data["content"][0] != "unsecuredData":
            raise EnvelopeError(Reason.UNSUPPORTED_CONTENT_TYPE, "SEC-002", "payload carries no data")
        header = sd["tbsData"]["headerInfo"]
        kind, signer = sd["signer"]
        certs: list[Any] = []
        if kind == "certificate":
            quantity_at = 3 + tbs_len + 1  # after the signer tag: <length octet> <count>
            pos = quantity_at + 1 + frame[quantity_at]
            for cert_value in signer:
                _, n = _oer.decode_prefix("Certificate", frame[pos:])
                certs.append(_lenient_certificate(frame[pos : pos + n], cert_value))
                pos += n
    except SecurityError:
        raise
    except (CodecError, KeyError, IndexError) as exc:
        raise EnvelopeError(Reason.INVALID_INPUT, "SEC-002", f"does not decode: {exc}") from None
    rsig, s = sd["signature"][1]["rSig"], sd["signature"][1]["sSig"]
    r = rsig[1]["x"] if rsig[0] == "uncompressedP256" else rsig[1]
    loc = header.get("generationLocation")
    return SignedFrame(
        frame,
        frame[3 : 3 + tbs_len],
        bytes(data["content"][1]),
        header["psid"],
        header.get("generationTime"),
        header.get("expiryTime"),
        None if loc is None else Location(loc["latitude"], loc["longitude"], loc["elevation"]),
        kind,
        certs[0].hashed_id8 if certs else (bytes(signer) if kind == "digest" else None),
        certs[0].coer if certs else None,
        SignatureValue(bytes(r), bytes(s), rsig[0]),
        tuple(c.coer for c in certs[1:]),
        tuple(certs),
    )


def _lenient_envelope(st: ReferenceStation, f: Frame, now: int) -> None:
    f.sf = sf = _lenient_parse(f.data)
    f.signer = sf.signer_digest


class _StaleRelayHazards(HazardTable):
    def superseded(self, held: Any, origin_time: int) -> str | None:
        return None  # FAULT: duplicates and older revisions are taken [HAZ-009], [HAZ-010]

    def origin_too_old(self, origin_time: int, now: int) -> bool:
        return False  # FAULT: an origin of any age is taken [HAZ-008]


class StaleRelayStation(ReferenceStation):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._hazards = _StaleRelayHazards()


class _UncheckedOriginHazards(HazardTable):
    def origin_permitted(self, ssp: bytes | None, function: str) -> bool:
        return True  # FAULT: the originator's SSP is not read [HAZ-006]


class UncheckedOriginStation(ReferenceStation):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._hazards = _UncheckedOriginHazards()


# -- transmit side ------------------------------------------------------------------


class StuckBeaconSequenceStation(ReferenceStation):
    def build_beacon(self, state: dict[str, Any], now: int) -> bytes:
        seq = self._beacon_seq
        frame = super().build_beacon(state, now)
        self._beacon_seq = seq  # FAULT: the beacon counter never advances [TX-002]
        return frame


class AlwaysDigestStation(ReferenceStation):
    def _sign(self, payload: bytes, now: int, cred: Credential) -> bytes:
        # FAULT: never includes the full certificate [TX-005], [SEC-022]
        return sign_data(payload, credential=cred, generation_time=now, psid=self.config.psid, signer="digest")


#: the canonical-form cases a lenient decoder ACCEPTs (SEC-001-f, neither data
#: nor extDataHash, it still rejects, for another reason: NON-STRICT)
LENIENT_FAILURES = (
    *(f"SEC-001-{x}" for x in "abcde"),
    "SEC-002-f",
    "SEC-006-a",
    "SEC-012-a",
    "SEC-012-b",
    *(f"PKI-004-{x}" for x in "abcdef"),
    # the mut-security family's non-canonical forms the tolerant decoder passes
    "PKI-001-c", "PKI-001-e", "PKI-001-f", "PKI-001-o", "PKI-001-w", "PKI-001-y",
    *(f"PKI-004-{x}" for x in "gjnopqrsuv"),
    "PKI-005-e", "PKI-005-g", "PKI-005-i", "PKI-005-p",
    "SEC-001-g", "SEC-001-k", "SEC-001-n", "SEC-001-o", "SEC-001-z",
    "SEC-006-c", "SEC-006-m", "SEC-012-f", "SEC-021-d",
    # the reader-lists family: an opaque SSP's length in two octets (82 00 c8)
    "PKI-004-y",
)


# -- congestion (spec/congestion.md) --------------------------------------------------


class _OneQueueScheduler(SendScheduler):
    """FAULT: one queue, no classes: every frame is a routine beacon's [CNG-001], [CNG-030]."""

    def enqueue(self, frame: bytes, now: int, **kw: Any) -> int:
        return super().enqueue(frame, now, priority=5)

    def admit_beacon(self, now: int, priority: int = 5) -> None:
        super().admit_beacon(now, 5)


class _FixedRateScheduler(SendScheduler):
    def admit_beacon(self, now: int, priority: int = 5) -> None:
        return None  # FAULT: the beacon interval never adapts to the load [CNG-020]


class _LateScheduler(SendScheduler):
    def transmit(self, now: int) -> list[bytes]:
        for q in self._queue:
            q.latest = 1 << 62  # FAULT: a queued frame never lapses: sent however late [CNG-032]
        return super().transmit(now)


def _scheduler_iut(cls: type[SendScheduler], name: str) -> type[ReferenceIut]:
    class _Iut(ReferenceIut):
        implementation = {"name": f"faulty IUT: {name}", "version": "0"}

        def make_scheduler(self) -> Any:
            return cls(self.congestion_config())

    _Iut.__name__ = f"FaultyIut_{name.replace('-', '_')}"
    return _Iut


class _TenHzExpiryIut(ReferenceIut):
    implementation = {"name": "faulty IUT: neighbor-expiry-10hz", "version": "0"}

    def station_config(self, parameters: dict[str, Any]) -> Any:
        # FAULT: neighbours expire after 500 ms, as if every sender beaconed at 10 Hz [CNG-040]
        return dataclasses.replace(super().station_config(parameters), neighbor_expiry_ms=500)


def _faults() -> dict[str, Fault]:
    items = [
        Fault(
            "no-replay-check",
            "accepts any frame seen before: the replay cache is never consulted",
            ("RPL-001", "RPL-002", "RPL-004"),
            _station_iut(ReferenceStation, "no-replay-check", replace_check(RECEIVE_CHECKS, "replay", _no_replay_check)),
            # RPL-001-c, -d: the replayed PROPOSE / COMMIT is still rejected, by the
            # lifecycle (NON-STRICT); RPL-002-b likewise by the signature
            ("RPL-001-a", "RPL-001-b", "RPL-001-e", "RPL-002-c", "RPL-004-a", "TRC-042-c", "TRC-042-d", "TRC-042-g", "TRC-042-h", "WSM-008-c")
            + ("RPL-004-b", "RPL-004-c", "RPL-004-e", "RPL-004-f"),
        ),
        Fault(
            "clock-tolerance-5s",
            "accepts frames generated up to 5 s in the future (the tolerance is 100 ms)",
            ("RLV-001",),
            _WideClockIut,
            ("RLV-001-b", "RLV-001-c", "RLV-001-d", "RLV-001-f", "RLV-001-h"),
        ),
        Fault(
            "stale-as-fresh",
            "ignores the information age: stale frames are neither degraded nor rejected",
            ("RLV-002", "DEG-001"),
            _StaleAsFreshIut,
            # GEN-003-a, RCV-001-a: still rejected, for another reason (NON-STRICT)
            ("RLV-002-a", "RLV-002-b", "RLV-002-c", "RLV-002-d", "RLV-002-e", "RCV-010-a", "DEG-001-a", "SEQ-004-a", "HAZ-011-b")
            # the boundary cases of the maximum ages and the deadline (conformance/cases/pinning.py)
            + ("DEG-001-d", "DEG-001-e", "DEG-006-d", "DEG-006-g", "RLV-002-f", "RLV-002-g", "RLV-002-h", "RLV-002-i", "RLV-005-c", "RLV-005-e", "LIF-008-c", "SEQ-004-d", "RPL-004-g")
            # its day-long windows keep the sequence memory past 10 s of silence (conformance/cases/audit.py)
            + ("SEQ-004-y",),
        ),
        Fault(
            "commitments-never-expire",
            "a commitment stays committed after its validity window ends",
            ("LIF-006", "GEN-005"),
            _station_iut(NeverExpireStation, "commitments-never-expire"),
            ("LIF-006-a", "LIF-006-c", "LIF-006-d"),
        ),
        Fault(
            "commit-from-non-participant",
            "takes a COMMIT or ABORT from a station outside the participants as a responder's",
            ("LIF-003",),
            _station_iut(ReferenceStation, "commit-from-non-participant", replace_check(RECEIVE_CHECKS, "lifecycle", _outsider_lifecycle)),
            ("LIF-003-a", "LIF-003-b", "LIF-010-x"),
        ),
        Fault(
            "signature-over-reencoding",
            "verifies the signature over a re-encoding of the parsed header, not the received tbsData",
            ("SEC-011", "TRU-005"),
            _station_iut(ReferenceStation, "signature-over-reencoding", replace_check(RECEIVE_CHECKS, "signature", _signature_over_reencoding)),
            # and the mut-security family's headers with components the profile reads and ignores
            ("SEC-011-a", "SEC-006-b", *(f"SEC-006-{x}" for x in "efghijkl")),
        ),
        Fault(
            "no-signature-check",
            "resolves the signer and builds the chain, but verifies no signature (frame or certificate)",
            ("TRU-005", "SEC-010"),
            _NoSignatureIut,
            # TRU-005-e is rejected by the lifecycle (NON-STRICT); RPL-002-a's forged
            # preamble is accepted (INCONCLUSIVE)
            ("TRU-005-a", "TRU-005-b", "TRU-005-c", "TRU-005-d", "DEG-007-a", "PKI-023-a", "PKI-002-a", "HAZ-005-v")
            # the scenario traces' forged spoofs, tampered and refreshed replays
            + ("TRC-042-a", "TRC-042-b", "TRC-042-c", "TRC-042-d", "TRC-042-g", "TRC-042-h")
            # a relayed hazard's forged origin [HAZ-005]
            + ("HAZ-005-a",),
        ),
        Fault(
            "ssp-ignored",
            "reads every SSP as granting every coordination function",
            ("TRU-007", "PKI-011", "PKI-012"),
            _station_iut(SspIgnoredStation, "ssp-ignored", replace_check(RECEIVE_CHECKS, "ssp", _ssp_ignored)),
            ("TRU-007-a", "TRU-007-c", "TRU-007-d", "PKI-012-a", "PKI-012-b", "TRC-042-a", "TRC-042-b", "TRC-042-h", "HAZ-004-a", "PKI-012-c", "TRU-007-e"),
        ),
        Fault(
            "psid-ignored",
            "accepts a ticket whose chain validates but that does not grant the PSID",
            ("TRU-004", "SEC-032"),
            _station_iut(ReferenceStation, "psid-ignored", replace_check(RECEIVE_CHECKS, "psid-permission", _psid_ignored)),
            # SEC-030-c: the forged frame is still rejected, by the signature (NON-STRICT);
            # PKI-005-u: a ticket whose appPermissions is 01 00 grants no PSID [SEC-032];
            # TRU-004-c/d (reader-lists): tickets granting only PSIDs of two and three octets
            ("TRU-004-a", "SEC-032-a", "SEC-032-b", "PKI-005-u", "TRU-004-c", "TRU-004-d"),
        ),
        Fault(
            "lenient-coer",
            "judges frames and certificates with asn1tools' tolerant OER decoder: non-canonical encodings pass",
            ("SEC-001", "PKI-004"),
            _station_iut(ReferenceStation, "lenient-coer", replace_check(RECEIVE_CHECKS, "envelope", _lenient_envelope)),
            LENIENT_FAILURES,
        ),
        Fault(
            "sequence-wrap-bug",
            "compares sequence numbers as plain integers: 0 after 65535 is taken as older",
            ("SEQ-001",),
            _station_iut(SequenceWrapBugStation, "sequence-wrap-bug"),
            ("SEQ-001-a", "SEQ-001-b", "SEQ-001-c", "SEQ-001-d", "SEQ-001-g", "SEQ-001-h"),
        ),
        Fault(
            "certificate-validity-ignored",
            "checks the chain but not that the ticket is valid at the generation time",
            ("TRU-003", "PKI-024"),
            _station_iut(ReferenceStation, "certificate-validity-ignored", replace_check(RECEIVE_CHECKS, "validity", _certificate_validity_ignored)),
            ("TRU-003-a", "TRU-003-b", "RPL-001-f", *(f"TIM-004-{x}" for x in "ikmoqsu"), "TRU-003-s", "TRU-003-t", "TRU-003-y", "TRU-003-z"),
        ),
        Fault(
            "accepts-stale-relays",
            "takes relayed hazards whatever their age, and duplicates and older revisions of known hazards",
            ("HAZ-008", "HAZ-009", "HAZ-010"),
            _station_iut(StaleRelayStation, "accepts-stale-relays"),
            ("HAZ-009-a", "HAZ-009-b", "HAZ-010-a", "HAZ-010-b", "HAZ-008-a", "CTX-004-a") + tuple(f"HAZ-014-{x}" for x in "abcd"),
        ),
        Fault(
            "relay-origin-unchecked",
            "takes a relayed hazard whose originator's ticket does not permit declaring it",
            ("HAZ-006", "HAZ-002"),
            _station_iut(UncheckedOriginStation, "relay-origin-unchecked"),
            ("HAZ-006-a",),
        ),
        Fault(
            "beacon-sequence-stuck",
            "sends every beacon with the same sequence number",
            ("TX-002", "MSG-012"),
            _station_iut(StuckBeaconSequenceStation, "beacon-sequence-stuck"),
            ("TX-002-a", "TX-005-a", "TX-001-b", "TX-001-c"),
        ),
        Fault(
            "always-digest",
            "never includes its full certificate as signer, only the digest",
            ("TX-005", "SEC-022"),
            _station_iut(AlwaysDigestStation, "always-digest"),
            # TX-001-a, TX-007-b, TX-007-d: a preamble beacon or proposal fails (INCONCLUSIVE)
            ("TX-003-a", "TX-002-a", "TX-005-a", "TX-001-b", "TX-004-a", "TX-006-a", "TX-007-a"),
        ),
        Fault(
            "no-prioritisation",
            "one send queue without classes: first in, first out, every frame under the beacon class's budget",
            ("CNG-001", "CNG-002", "CNG-030", "CNG-033"),
            _scheduler_iut(_OneQueueScheduler, "no-prioritisation"),
            ("CNG-030-a", "CNG-030-b", "CNG-031-a", "CNG-012-a", "CNG-002-a", "CNG-033-a", "CNG-011-z"),
        ),
        Fault(
            "beacons-never-adapted",
            "beacons at the configured rate whatever the channel load",
            ("CNG-020",),
            _scheduler_iut(_FixedRateScheduler, "beacons-never-adapted"),
            ("CNG-020-a", "CNG-020-b"),
        ),
        Fault(
            "late-sends",
            "sends queued frames however long they waited, past their queue delay",
            ("CNG-032", "CNG-022"),
            _scheduler_iut(_LateScheduler, "late-sends"),
            ("CNG-032-a", "CNG-022-a", "CNG-032-z"),
        ),
        Fault(
            "neighbor-expiry-10hz",
            "expires a neighbour after 500 ms of silence, as if every sender beaconed at 10 Hz",
            ("CNG-040", "BEL-002"),
            _TenHzExpiryIut,
            # BEL-002-b..d (pinning.py): the neighbour expiry at and around its bound
            ("CNG-040-a", "BEL-002-a", "BEL-002-b", "BEL-002-c", "BEL-002-d"),
        ),
    ]
    # the mut-station cases (conformance/cases/mut_station.py) that catch these faults too
    caught = {
        "clock-tolerance-5s": ("HAZ-008-q",),
        "stale-as-fresh": ("HAZ-012-m",),
        "no-signature-check": ("HAZ-005-o",),
        "certificate-validity-ignored": ("RCV-005-t",),
        "accepts-stale-relays": ("HAZ-008-n", "HAZ-012-m", "HAZ-014-m"),
        "always-digest": ("CNG-011-n", "CNG-011-o", "TX-005-m"),
        "no-prioritisation": ("CNG-002-m", "CNG-002-n", "CNG-012-m", "CNG-030-m", "CNG-033-m"),
        "beacons-never-adapted": ("CNG-002-m", "CNG-010-m", "CNG-020-m", "CNG-020-n", "CNG-020-o", "CNG-020-p"),
        "late-sends": ("CNG-012-m", "CNG-032-m", "CNG-032-n", "CNG-032-o", "CNG-033-m"),
    }
    # the waiting family (cases/waiting.py): its replay cases' floor, its relays' second copy (HAZ-009)
    for name, ids in {"no-replay-check": ("RPL-004-h", "RPL-004-i"), "accepts-stale-relays": ("HAZ-005-d", "PKI-001-aa", "HAZ-005-e")}.items():
        caught[name] = caught.get(name, ()) + ids
    items = [dataclasses.replace(f, expected_failures=f.expected_failures + caught.get(f.name, ())) for f in items]
    # the spec-gaps cases (conformance/cases/spec_gaps.py) that catch these faults too
    gaps = {"beacons-never-adapted": ("CNG-020-u",)}
    items = [dataclasses.replace(f, expected_failures=f.expected_failures + gaps.get(f.name, ())) for f in items]
    return {f.name: f for f in items}


#: name -> fault, in the order ``v2v iut --list-faults`` shows them.
FAULTS: dict[str, Fault] = _faults()
