"""Hazard context and relayed hazards on the receive side [HAZ-001]..[HAZ-014].

A *hazard* is a zone an authorized station declares (a CONTINGENCY PROPOSE
whose resource is a ``zone``), changes (a newer CONTINGENCY PROPOSE for the
same zone) or clears (a HAZARD_CLEAR PROPOSE for it).  Its identity is
(originator, zone number) and its state is that of the newest origin message,
ordered by the origin's generation time [HAZ-001].

Aircraft that know a hazard *relay* it: a coordination message of their own
carrying ``hazardRelay`` (an extension addition of CoordinationMessage) with
the originator's signed PROPOSE verbatim [HAZ-003].  A receiver judges the
relay itself (signed, fresh, its sender's, its SSP granting hazard
information [HAZ-004]) *and* the embedded origin as if it had received it --
authentic, bound to its originator, permitted by the originator's SSP
[HAZ-005], [HAZ-006] -- but with the hazard relay maximum age instead of the
coordination one [HAZ-008].  A relay of a revision the receiver already holds
is a duplicate (REPLAYED_SPDU, [HAZ-009]); a relay of an older revision than
the one it holds is superseded (SEQUENCE_REGRESSION, [HAZ-010]), so a relayed
"appear" can never resurrect a hazard that was cleared.

The station calls :meth:`HazardTable.receive_relay` from one place in its
receive path (after station binding, instead of the SSP check, which a relay
replaces by [HAZ-004]) and :meth:`HazardTable.learn_origin` once a direct
origin was accepted [HAZ-012].  Like the rest of the station it does no I/O
and reads no clock.  The checks are methods so that a deliberately faulty
IUT can change exactly one of them (``conformance/faulty.py``).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..codec import DecodeError, decode_pdu
from ..errors import RuleError
from ..reasons import Outcome, Reason
from ..security.envelope import EnvelopeError, parse_envelope, verify_signature
from ..security.errors import SecurityError
from ..security.ssp import ssp_permits
from ..security.time import time64_to_time32
from ..semantics import check_message
from .degrade import CAUSE_RULE, degrade_causes, reduced_authority

if TYPE_CHECKING:  # pragma: no cover
    from .verdict import Verdict

__all__ = [
    "HAZARD_FUNCTIONS",
    "HAZARD_RELAY_MAX_AGE_MS",
    "MAX_HAZARDS",
    "RELAY_PERMISSION",
    "HazardEntry",
    "HazardTable",
    "HazardUpdated",
    "hazard_key",
]

#: the functions that originate hazard context: appear / change, and clear [HAZ-002]
HAZARD_FUNCTIONS = ("contingency", "hazardClear")
#: the SSP function bit a relayer needs: hazard information, which every
#: ticket of the test PKI grants (PKI-011 reserves only contingency and priority) [HAZ-004]
RELAY_PERMISSION = "hazardClear"
#: how old an origin may be when a relay of it is received, ms [HAZ-008]
HAZARD_RELAY_MAX_AGE_MS = 30_000
#: hazards a station holds at most; the least recently updated is dropped [HAZ-014]
MAX_HAZARDS = 256

HazardKey = tuple[int, int]  # (originator station ID, zone number)


@dataclass(frozen=True, slots=True)
class HazardUpdated:
    """The receiver learnt a hazard revision [HAZ-011], [HAZ-012]: ``state``
    "active" (appeared or changed) or "cleared"; ``relayed_by`` is the relaying
    station, None when the origin itself was received."""

    originator: int
    zone: int
    state: str
    origin_time: int  # Time64 µs, the origin's generation time (the revision)
    relayed_by: int | None = None


@dataclass(slots=True)
class HazardEntry:
    originator: int
    zone: int
    function: str
    origin_time: int  # Time64 µs
    parameters: Any
    learned_at: int
    relayed_by: int | None

    @property
    def state(self) -> str:
        return "cleared" if self.function == "hazardClear" else "active"


def hazard_key(body: dict[str, Any]) -> HazardKey | None:
    """(originator, zone) of a hazard origin or relay body, None when it is not
    one: a PROPOSE of CONTINGENCY / HAZARD_CLEAR whose resource is a zone [HAZ-001]."""
    resource = body.get("resource")
    if body.get("lifecycle") != "propose" or body.get("function") not in HAZARD_FUNCTIONS:
        return None
    if not (isinstance(resource, tuple) and len(resource) == 2 and resource[0] == "zone"):
        return None
    relay = body.get("hazardRelay")
    return (int(relay["originator"]) if relay else int(body["sender"]), int(resource[1]))


class _Refused(RuleError):
    """A relay check failed: ``(reason, rule, detail)``, a REJECT verdict."""


class HazardTable:
    """The hazards a station knows, bounded [HAZ-014], and the relay checks."""

    max_age_us = HAZARD_RELAY_MAX_AGE_MS * 1000

    def __init__(self, max_hazards: int = MAX_HAZARDS) -> None:
        self.max_hazards = max_hazards
        self._entries: OrderedDict[HazardKey, HazardEntry] = OrderedDict()

    def __len__(self) -> int:
        return len(self._entries)

    def get(self, key: HazardKey) -> HazardEntry | None:
        return self._entries.get(key)

    def snapshot(self) -> dict[HazardKey, HazardEntry]:
        return dict(self._entries)

    # -- learning ------------------------------------------------------------------

    def _store(self, entry: HazardEntry) -> None:
        key = (entry.originator, entry.zone)
        self._entries.pop(key, None)
        self._entries[key] = entry
        while len(self._entries) > self.max_hazards:  # HAZ-014
            self._entries.popitem(last=False)

    def learn_origin(self, body: dict[str, Any], sender: int, gen: int, now: int, events: list[Any]) -> None:
        """An accepted (or degraded) direct origin updates the table when it is
        newer than what is held [HAZ-012]; anything else is left alone."""
        key = hazard_key(body)
        if key is None or body.get("hazardRelay") is not None:
            return
        held = self._entries.get(key)
        if held is not None and held.origin_time >= gen:
            return
        entry = HazardEntry(key[0], key[1], body["function"], gen, body.get("parameters"), now, None)
        self._store(entry)
        events.append(HazardUpdated(key[0], key[1], entry.state, gen, None))

    # -- the checks (one method each, so a faulty IUT can change one) ----------

    def relayer_permitted(self, ssp: bytes | None) -> bool:
        """[HAZ-004]: the relayer's SSP grants hazard information."""
        return ssp_permits(ssp, RELAY_PERMISSION)

    def origin_permitted(self, ssp: bytes | None, function: str) -> bool:
        """[HAZ-006]: the originator's SSP grants the origin's function."""
        return ssp_permits(ssp, function)

    def superseded(self, held: HazardEntry | None, origin_time: int) -> str | None:
        """[HAZ-009] / [HAZ-010]: the rule refusing an origin the table already
        holds (the same revision) or holds a newer revision of, else None."""
        if held is None:
            return None
        if origin_time == held.origin_time:
            return "HAZ-009"
        if origin_time < held.origin_time:
            return "HAZ-010"
        return None

    def origin_too_old(self, origin_time: int, now: int) -> bool:
        """[HAZ-008]: the origin is older than the hazard relay maximum age."""
        return now - origin_time > self.max_age_us

    # -- the relay -------------------------------------------------------------------

    def _origin(self, st: Any, relay: dict[str, Any], now: int) -> tuple[dict[str, Any], int]:
        """Parse and authenticate the embedded origin [HAZ-005], [HAZ-006];
        (its body, its generation time)."""
        cfg = st.config
        try:
            osf = parse_envelope(bytes(relay["originFrame"]))
        except EnvelopeError as exc:
            raise _Refused(exc.reason, "HAZ-005", f"origin frame: {exc.detail} [{exc.rule}]") from None
        if osf.psid != cfg.psid:
            raise _Refused(Reason.UNAUTHORIZED_PSID, "HAZ-005", f"origin frame PSID {osf.psid}")
        ogen = osf.generation_time
        if ogen is None:
            raise _Refused(Reason.INVALID_INPUT, "HAZ-005", "origin frame carries no generationTime")
        # freshness before any verify [HAZ-008], as [RCV-006] for frames
        if ogen > now + cfg.us.future_tolerance:
            raise _Refused(Reason.GENERATION_TIME_TOO_FAR_IN_FUTURE, "HAZ-008", f"origin {ogen - now} µs ahead")
        if self.origin_too_old(ogen, now):
            raise _Refused(Reason.GENERATION_TIME_TOO_FAR_IN_PAST, "HAZ-008", f"origin {(now - ogen) // 1000} ms old")
        cert = None
        if cfg.authenticate:
            cert = self._authenticate(st, osf)
        try:
            okind, obody = decode_pdu(osf.payload)
        except DecodeError as exc:
            raise _Refused(Reason.INVALID_PAYLOAD, "HAZ-005", f"origin payload: {exc}") from None
        if okind != "coordination" or hazard_key(obody) is None or obody.get("hazardRelay") is not None:
            raise _Refused(Reason.INCONSISTENT_PAYLOAD, "HAZ-005", "the origin is not a hazard PROPOSE of its own")
        if obody["generationTime"] != ogen // 1000:
            raise _Refused(Reason.INCONSISTENT_PAYLOAD, "HAZ-005", "origin payload generationTime != its header's (MSG-013)")
        violation = check_message((okind, obody))
        if violation is not None:
            raise _Refused(Reason.INCONSISTENT_PAYLOAD, "HAZ-005", f"origin: {violation} [{violation.rule}]")
        if now // 1000 > obody["validity"]["notAfter"]:
            raise _Refused(Reason.EXPIRY_TIME_IN_PAST, "HAZ-008", "the origin's validity.notAfter passed")
        if cert is not None:
            if cert.station_id != obody["sender"]:
                raise _Refused(Reason.STATION_CERTIFICATE_MISMATCH, "HAZ-005", f"origin sender {obody['sender']} is not its certificate's")
            if not self.origin_permitted(cert.psid_ssps.get(cfg.psid), obody["function"]):
                raise _Refused(Reason.FUNCTION_NOT_PERMITTED_BY_SSP, "HAZ-006", f"the originator's SSP does not grant {obody['function']}")
        return obody, ogen

    def _authenticate(self, st: Any, osf: Any) -> Any:
        store = st.trust_store
        try:
            if osf.signer_kind == "certificate":
                read = osf.certificates[0] if osf.certificates else None  # the parse read it already
                cert = store.certificate_from_bytes(osf.signer_certificate or b"", digest=osf.signer_digest, decoded=read)
            elif osf.signer_kind == "digest":
                cert = store.lookup(osf.signer_digest)
            else:
                cert = None
        except SecurityError as exc:
            raise _Refused(exc.reason, "HAZ-005", f"origin signer: {exc.detail}") from None
        if cert is None:
            raise _Refused(Reason.CERTIFICATE_NOT_FOUND, "HAZ-005", "the origin's signer is unknown")
        assert osf.generation_time is not None
        # the chain enters the cache only once the origin's signature verified [PKI-020]
        chain = store.validate_chain(cert, time64_to_time32(osf.generation_time), (), remember=False)
        if not chain.ok:
            raise _Refused(chain.reason, "HAZ-005", f"origin chain: {chain.detail}")
        if st.config.psid not in cert.psid_ssps:
            raise _Refused(Reason.UNAUTHORIZED_PSID, "HAZ-005", "the origin's certificate does not grant the PSID")
        st.verify_count += 1
        if not verify_signature(osf, cert.public_key, cert.coer, signer_cert_hash=cert.sha256):
            raise _Refused(Reason.CRYPTO_VERIFICATION_FAILURE, "HAZ-005", "the origin's signature does not verify")
        store.remember(chain)
        return cert

    def receive_relay(self, st: Any, body: dict[str, Any], cert: Any, info: Any, events: list[Any], age: int, now: int) -> Verdict:
        """Judge a relay (a coordination message carrying ``hazardRelay``)
        after the station's checks up to station binding: the verdict."""
        try:
            return self._relay(st, body, cert, info, events, age, now)
        except _Refused as ref:
            return st._verdict(Outcome.REJECT, ref.reason, ref.rule, info, events, detail=ref.detail)

    def _relay(self, st: Any, body: dict[str, Any], cert: Any, info: Any, events: list[Any], age: int, now: int) -> Verdict:
        cfg = st.config
        sender, seq, gen = info.sender, info.seq, info.gen
        relay = body["hazardRelay"]
        # -- form [HAZ-003]
        key = hazard_key(body)
        if key is None or body["initiator"] != sender or list(body["participants"]) != [sender]:
            raise _Refused(Reason.INCONSISTENT_PAYLOAD, "HAZ-003", "a relay is a zone PROPOSE of CONTINGENCY / HAZARD_CLEAR by its sender alone")
        if relay["originator"] == sender:
            raise _Refused(Reason.INCONSISTENT_PAYLOAD, "HAZ-003", "a station does not relay its own hazard")
        # -- the relayer's permission, instead of [TRU-007] [HAZ-004]
        if cert is not None and not self.relayer_permitted(cert.psid_ssps.get(cfg.psid)):
            raise _Refused(Reason.FUNCTION_NOT_PERMITTED_BY_SSP, "HAZ-004", "the relayer's SSP does not grant hazard information")
        # -- the relay's own sequence [SEQ-002]
        if not st._seq.coordination_in_order(sender, seq):
            raise _Refused(Reason.SEQUENCE_REGRESSION, "SEQ-002", f"sequence {seq} is not newer")
        # -- duplicates and superseded revisions: the origin's time is read
        # before its signature is verified (cheap checks first, [RCV-006])
        origin, ogen = self._origin_checked(st, relay, key, now)
        # -- the relay says what its origin says [HAZ-007]
        if (
            origin["sender"] != relay["originator"]
            or origin["function"] != body["function"]
            or origin.get("resource") != body.get("resource")
            or origin.get("parameters") != body.get("parameters")
        ):
            raise _Refused(Reason.INCONSISTENT_PAYLOAD, "HAZ-007", "the relay's function, zone or parameters differ from its origin's")
        # -- degrade the relay itself [DEG-001] .. [DEG-006]
        causes = degrade_causes(cfg, "coordination", body, age)
        # -- commit [HAZ-011]: sequence, replay key (ablation), the table, the event
        if cert is None:
            st._replay.record(sender, "coordination", gen, seq, now)
        st._seq.record(sender, "coordination", seq, gen, now)
        entry = HazardEntry(key[0], key[1], origin["function"], ogen, origin.get("parameters"), now, sender)
        self._store(entry)
        events.append(HazardUpdated(key[0], key[1], entry.state, ogen, sender))
        if causes:
            cap, factor = reduced_authority(cfg, causes)
            return st._verdict(Outcome.DEGRADE, causes[0], CAUSE_RULE[causes[0]], info, events, causes=causes, authority=cap, factor=factor)
        return st._verdict(Outcome.ACCEPT, Reason.OK, "HAZ-011", info, events, authority="full", factor=1.0)

    def _origin_checked(self, st: Any, relay: dict[str, Any], key: HazardKey, now: int) -> tuple[dict[str, Any], int]:
        # the origin header's generation time decides duplicates and order; a
        # frame that does not even parse is refused by _origin with its reason
        try:
            ogen_hdr = parse_envelope(bytes(relay["originFrame"])).generation_time
        except EnvelopeError:
            ogen_hdr = None
        if ogen_hdr is not None:
            rule = self.superseded(self._entries.get(key), ogen_hdr)
            if rule == "HAZ-009":
                raise _Refused(Reason.REPLAYED_SPDU, rule, "this hazard revision is known already")
            if rule == "HAZ-010":
                raise _Refused(Reason.SEQUENCE_REGRESSION, rule, "a newer revision of this hazard is known")
        return self._origin(st, relay, now)
