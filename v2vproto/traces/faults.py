"""Fault injection: what an attacker or a faulty link does to received frames
[TRC-040]..[TRC-049].

Faults are applied per genuine delivery (one receiver receiving one genuine
frame): with the family's rate (``coordination_weight`` times that for a
coordination message, which are rare) the delivery gets one fault.  A fault
either *adds* frames (spoof, replay, duplicate, future), or *replaces* the
delivery (tamper, stale, reorder).

The attacker is modelled honestly [TRC-041]: it has no private key of the
PKI's aircraft (except the ``insider``, a legitimate but misbehaving
station, and its own ``rogue`` credential from a CA nobody trusts), so it can
edit any header or payload field but cannot produce a valid signature for an
edited frame.  What it edits it edits well: a rewritten frame carries a fresh
generation time (header and payload, MSG-013), the next sequence number and
a consistent ``authority.validUntil`` -- exactly what a receiver without
authentication cannot tell from the real thing.

Families and variants, with the reference station's expected verdict
(authentication on):

=========  ================  ==============================================  =====================================
family     variant           what                                            expected (auth on)
=========  ================  ==============================================  =====================================
spoof      forged            victim's ID and HashedId8, edited content,      REJECT CRYPTO_VERIFICATION_FAILURE
                             signature of random octets
spoof      unknown-signer    victim's ID, validly signed by a certificate    REJECT CERTIFICATE_NOT_FOUND
                             of an untrusted CA
spoof      wrong-id          insider's valid certificate, victim's ID        REJECT STATION_CERTIFICATE_MISMATCH
spoof      no-ssp            insider (no CONTINGENCY bit) declares a         REJECT FUNCTION_NOT_PERMITTED_BY_SSP
                             contingency
replay     fresh             verbatim copy inside the freshness window       REJECT REPLAYED_SPDU
replay     old               verbatim copy beyond the maximum age            REJECT GENERATION_TIME_TOO_FAR_IN_PAST
replay     refreshed         copy with generation time and sequence          REJECT CRYPTO_VERIFICATION_FAILURE
                             rewritten (signature no longer matches)
duplicate  -                 the link delivers the same frame twice          REJECT REPLAYED_SPDU
reorder    -                 the frame is held back (still fresh)            ACCEPT or DEGRADE (genuine)
tamper     payload           bit flips in the payload body after signing     REJECT CRYPTO_VERIFICATION_FAILURE
tamper     signature         bit flips in the signature                      REJECT CRYPTO_VERIFICATION_FAILURE
stale      -                 the frame is delivered after its maximum age    REJECT GENERATION_TIME_TOO_FAR_IN_PAST
future     -                 generation time moved beyond the tolerance      REJECT GENERATION_TIME_TOO_FAR_IN_FUTURE
mixed      (any of above)    a weighted mix of the families above            as the family chosen
=========  ================  ==============================================  =====================================
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Any

from ..codec import decode_pdu, encode_pdu
from ..security import Credential, parse_envelope, sign_data
from .labels import ACCEPTABLE, REJECT_ONLY, Label

__all__ = [
    "FAMILIES",
    "FaultConfig",
    "FaultInjector",
    "Delivery",
    "parse_fault_spec",
]

FAMILIES = ("spoof", "replay", "duplicate", "reorder", "tamper", "stale", "future", "mixed")
#: the families "mixed" draws from, with their weights
MIXED_WEIGHTS: dict[str, float] = {
    "spoof": 3.0,
    "replay": 3.0,
    "tamper": 1.0,
    "stale": 1.0,
    "future": 1.0,
    "duplicate": 1.0,
    "reorder": 1.0,
}
SPOOF_VARIANTS = ("forged", "unknown-signer", "wrong-id", "no-ssp")
REPLAY_VARIANTS = ("fresh", "old", "refreshed")
TAMPER_VARIANTS = ("payload", "signature")

_EXPECT: dict[tuple[str, str | None], str | None] = {
    ("spoof", "forged"): "CRYPTO_VERIFICATION_FAILURE",
    ("spoof", "unknown-signer"): "CERTIFICATE_NOT_FOUND",
    ("spoof", "wrong-id"): "STATION_CERTIFICATE_MISMATCH",
    ("spoof", "no-ssp"): "FUNCTION_NOT_PERMITTED_BY_SSP",
    ("replay", "fresh"): "REPLAYED_SPDU",
    ("replay", "old"): "GENERATION_TIME_TOO_FAR_IN_PAST",
    ("replay", "refreshed"): "CRYPTO_VERIFICATION_FAILURE",
    ("duplicate", None): "REPLAYED_SPDU",
    ("tamper", "payload"): "CRYPTO_VERIFICATION_FAILURE",
    ("tamper", "signature"): "CRYPTO_VERIFICATION_FAILURE",
    ("stale", None): "GENERATION_TIME_TOO_FAR_IN_PAST",
    ("future", None): "GENERATION_TIME_TOO_FAR_IN_FUTURE",
}


def expected_reason(family: str, variant: str | None) -> str | None:
    """The reason the reference station gives (auth on) for a fault [TRC-042]."""
    return _EXPECT.get((family, variant))


@dataclass(frozen=True)
class FaultConfig:
    """Which faults, how often, and the receiver timing they are designed against."""

    #: family -> probability per genuine delivery
    rates: dict[str, float] = field(default_factory=dict)
    #: rate multiplier for coordination messages (they are rare)
    coordination_weight: float = 5.0
    spoof_weights: dict[str, float] = field(default_factory=lambda: {v: 1.0 for v in SPOOF_VARIANTS})
    replay_weights: dict[str, float] = field(default_factory=lambda: {v: 1.0 for v in REPLAY_VARIANTS})
    tamper_weights: dict[str, float] = field(default_factory=lambda: {v: 1.0 for v in TAMPER_VARIANTS})
    mixed_weights: dict[str, float] = field(default_factory=lambda: dict(MIXED_WEIGHTS))
    # receiver timing (the reference station's defaults, spec/station.md RLV-001/002)
    max_age_beacon_ms: int = 1000
    max_age_coordination_ms: int = 2000
    future_tolerance_ms: int = 100
    #: bits flipped by a tamper
    tamper_bits: int = 3

    def __post_init__(self) -> None:
        for fam, rate in self.rates.items():
            if fam not in FAMILIES:
                raise ValueError(f"unknown fault family {fam!r}; expected one of {', '.join(FAMILIES)}")
            if not 0.0 <= rate <= 1.0:
                raise ValueError(f"fault rate {fam}={rate} must be within 0..1")
        if sum(self.rates.values()) > 1.0:
            raise ValueError("fault rates add up to more than 1")

    def max_age_ms(self, kind: str) -> int:
        return self.max_age_beacon_ms if kind == "beacon" else self.max_age_coordination_ms

    @property
    def max_extra_delay_ms(self) -> int:
        """The longest a fault holds a frame back (bounds the reorder buffer)."""
        return 2 * max(self.max_age_beacon_ms, self.max_age_coordination_ms) + 1000

    def to_dict(self) -> dict[str, Any]:
        return {
            "rates": dict(self.rates),
            "coordination_weight": self.coordination_weight,
            "spoof_weights": dict(self.spoof_weights),
            "replay_weights": dict(self.replay_weights),
            "tamper_weights": dict(self.tamper_weights),
            "mixed_weights": dict(self.mixed_weights),
            "max_age_beacon_ms": self.max_age_beacon_ms,
            "max_age_coordination_ms": self.max_age_coordination_ms,
            "future_tolerance_ms": self.future_tolerance_ms,
            "tamper_bits": self.tamper_bits,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FaultConfig:
        return cls(**d)


def parse_fault_spec(text: str, default_rate: float = 0.05) -> dict[str, float]:
    """``"spoof,replay=0.02"`` -> ``{"spoof": 0.05, "replay": 0.02}`` ('' or 'none': no faults)."""
    rates: dict[str, float] = {}
    if not text or text.strip().lower() == "none":
        return rates
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        name, _, value = part.partition("=")
        name = name.strip().lower()
        if name not in FAMILIES:
            raise ValueError(f"unknown fault family {name!r}; expected one of {', '.join(FAMILIES)}")
        try:
            rates[name] = float(value) if value else default_rate
        except ValueError:
            raise ValueError(f"fault rate {value!r} of {name} is not a number") from None
    return rates


@dataclass(slots=True)
class Delivery:
    """One genuine frame reaching one receiver."""

    receiver: int
    rx_time64: int
    tx_time64: int
    frame: bytes
    kind: str  # beacon | coordination
    message: tuple[str, dict[str, Any]]
    sender: int
    distance_m: float


Out = tuple[int, bytes, Label]


def _pick(rng: random.Random, weights: dict[str, float]) -> str:
    names = [k for k, w in weights.items() if w > 0]
    return rng.choices(names, [weights[n] for n in names])[0]


class FaultInjector:
    """Applies a :class:`FaultConfig` to genuine deliveries (one RNG per receiver)."""

    def __init__(
        self,
        config: FaultConfig,
        *,
        digests: dict[int, bytes],
        insider: tuple[int, Credential],
        rogue: Credential,
        seed: int,
    ) -> None:
        self.cfg = config
        self.digests = digests
        self.insider_id, self.insider = insider
        self.rogue = rogue
        self._seed = seed
        self._rngs: dict[int, random.Random] = {}
        self._insider_seq = {"beacon": 0, "coordination": 0}
        self._insider_txid = 0
        self._families = [(f, r) for f, r in config.rates.items() if r > 0]

    @property
    def active(self) -> bool:
        return bool(self._families)

    def _rng(self, receiver: int) -> random.Random:
        rng = self._rngs.get(receiver)
        if rng is None:
            rng = self._rngs[receiver] = random.Random(f"v2v-faults/{self._seed}/{receiver}")
        return rng

    # -- the attacker's tools ------------------------------------------------------

    @staticmethod
    def _tbs(payload: bytes, gen_time64: int, helper: Credential) -> bytes:
        """The ToBeSignedData octets of ``payload`` (via a self-signed envelope)."""
        env = sign_data(payload, credential=helper, generation_time=gen_time64, signer="self")
        return env[3 : len(env) - 1 - 66]

    def _forge(self, payload: bytes, gen_time64: int, signer_enc: bytes, rng: random.Random) -> bytes:
        """An envelope around ``payload`` with ``signer_enc`` and a signature that
        is not one (the attacker has no key)."""
        sig = bytes(rng.getrandbits(8) for _ in range(64))
        return b"\x03\x81\x00" + self._tbs(payload, gen_time64, self.rogue) + signer_enc + b"\x80\x80" + sig

    @staticmethod
    def _original_signer(frame: bytes) -> tuple[bytes, bytes]:
        """(signer identifier octets, signature octets) of a frame."""
        env = parse_envelope(frame)
        if env.signer_kind == "digest":
            signer = b"\x80" + (env.signer_digest or b"")
        else:
            signer = b"\x81\x01\x01" + (env.signer_certificate or b"")
        return signer, b"\x80\x80" + env.signature.r + env.signature.s

    @staticmethod
    def _refresh(message: tuple[str, dict[str, Any]], gen_ms: int, seq: int, **edits: Any) -> tuple[str, dict[str, Any]]:
        kind, value = message
        v = dict(value)
        old = v["generationTime"]
        v["generationTime"] = gen_ms
        v["sequenceNumber"] = seq
        if kind == "beacon":
            v["authority"] = {**v["authority"], "validUntil": gen_ms + (v["authority"]["validUntil"] - old)}
        elif v["validity"]["notAfter"] <= gen_ms:
            # keep the transaction's terms unless they would have lapsed
            span = v["validity"]["notAfter"] - v["validity"]["notBefore"]
            v["validity"] = {"notBefore": gen_ms, "notAfter": gen_ms + span}
        v.update(edits)
        return (kind, v)

    # -- applying --------------------------------------------------------------------

    def apply(self, d: Delivery) -> list[Out]:
        """The frames the receiver gets for delivery ``d`` (the original included
        unless the fault replaces it)."""
        genuine = Label("genuine", d.kind, d.sender, False, ACCEPTABLE if d.kind == "beacon" else ("ACCEPT", "DEGRADE", "REJECT"), None, None, d.distance_m, d.tx_time64)
        original: Out = (d.rx_time64, d.frame, genuine)
        if not self._families:
            return [original]
        rng = self._rng(d.receiver)
        weight = self.cfg.coordination_weight if d.kind == "coordination" else 1.0
        u = rng.random()
        family = None
        acc = 0.0
        for fam, rate in self._families:
            acc += min(1.0, rate * weight)
            if u < acc:
                family = fam
                break
        if family is None:
            return [original]
        if family == "mixed":
            family = _pick(rng, self.cfg.mixed_weights)
        return getattr(self, "_" + family)(d, rng, original)

    def _label(self, family: str, variant: str | None, d: Delivery, *, sender: int | None = None, kind: str | None = None) -> Label:
        reason = expected_reason(family, variant)
        if reason == "REPLAYED_SPDU" and d.kind == "coordination":
            # a genuine coordination message may have been refused before its
            # key was recorded (stale on arrival, say) [RPL-002]: the copy is
            # refused, for the original's reason or as a replay
            reason = None
        return Label(
            family,
            kind or d.kind,
            d.sender if sender is None else sender,
            True,
            REJECT_ONLY,
            reason,
            variant,
            d.distance_m,
            d.tx_time64,
        )

    def _spoof(self, d: Delivery, rng: random.Random, original: Out) -> list[Out]:
        variant = _pick(rng, self.cfg.spoof_weights)
        at = d.rx_time64 + rng.randint(5_000, 60_000)
        gen64 = at - rng.randint(2_000, 20_000)
        gen_ms = gen64 // 1000
        gen64 = gen_ms * 1000
        seq = (d.message[1]["sequenceNumber"] + 1) % 65536
        kind, value = d.message
        if variant == "no-ssp":
            self._insider_txid += 1
            sid = self.insider_id
            msg = (
                "coordination",
                {
                    "sender": sid,
                    "generationTime": gen_ms,
                    "sequenceNumber": self._next_insider("coordination"),
                    "initiator": sid,
                    "transactionId": self._insider_txid,
                    "lifecycle": "propose",
                    "function": "contingency",
                    "participants": [sid, d.receiver],
                    "resource": ("zone", 900),
                    "validity": {"notBefore": gen_ms, "notAfter": gen_ms + 10_000},
                    "parameters": (
                        "contingency",
                        {"kind": "flyaway", "hazardZone": ("circle", {"center": {"latitude": value.get("kinematics", {}).get("position", {}).get("latitude", 473_977_000), "longitude": value.get("kinematics", {}).get("position", {}).get("longitude", 85_456_000)}, "radiusM": 500, "floor": 0, "ceiling": 20_000})},
                    ),
                },
            )
            frame = sign_data(encode_pdu(msg), credential=self.insider, generation_time=gen64, signer="certificate")
            return [original, (at, frame, self._label("spoof", variant, d, sender=sid, kind="coordination"))]
        if kind == "beacon":
            pos = value["kinematics"]["position"]
            edits = {"kinematics": {**value["kinematics"], "position": {**pos, "latitude": pos["latitude"] + rng.choice((-1, 1)) * rng.randint(5_000, 20_000)}}}
        else:
            edits = {"lifecycle": "abort", "abortReason": "safetyOverride"}
            edits["parameters"] = None
        msg = self._refresh(d.message, gen_ms, seq, **edits)
        if msg[0] == "coordination":
            v = {k: val for k, val in msg[1].items() if val is not None}
            v.pop("clearOutcome", None)
            msg = ("coordination", v)
        payload = encode_pdu(msg)
        if variant == "forged":
            frame = self._forge(payload, gen64, b"\x80" + self.digests[d.sender], rng)
        elif variant == "unknown-signer":
            frame = sign_data(payload, credential=self.rogue, generation_time=gen64, signer="certificate")
        else:  # wrong-id: the insider's valid certificate, the victim's ID
            frame = sign_data(payload, credential=self.insider, generation_time=gen64, signer="certificate")
        return [original, (at, frame, self._label("spoof", variant, d))]

    def _next_insider(self, kind: str) -> int:
        v = self._insider_seq[kind]
        self._insider_seq[kind] = (v + 1) % 65536
        return v

    def _replay(self, d: Delivery, rng: random.Random, original: Out) -> list[Out]:
        variant = _pick(rng, self.cfg.replay_weights)
        max_age_us = self.cfg.max_age_ms(d.kind) * 1000
        gen64 = parse_envelope(d.frame).generation_time or d.tx_time64
        if variant == "fresh":
            # after the original, well inside the window
            lo = d.rx_time64 + 1_000
            hi = max(lo, gen64 + max_age_us * 6 // 10)
            return [original, (rng.randint(lo, hi), d.frame, self._label("replay", variant, d))]
        if variant == "old":
            at = gen64 + max_age_us + rng.randint(200_000, 1_000_000)
            return [original, (at, d.frame, self._label("replay", variant, d))]
        # refreshed: new generation time and sequence, old signature
        at = d.rx_time64 + rng.randint(50_000, 500_000)
        gen_ms = (at - rng.randint(2_000, 20_000)) // 1000
        seq = (d.message[1]["sequenceNumber"] + rng.randint(1, 3)) % 65536
        msg = self._refresh(d.message, gen_ms, seq)
        signer, sig = self._original_signer(d.frame)
        frame = b"\x03\x81\x00" + self._tbs(encode_pdu(msg), gen_ms * 1000, self.rogue) + signer + sig
        return [original, (at, frame, self._label("replay", variant, d))]

    def _duplicate(self, d: Delivery, rng: random.Random, original: Out) -> list[Out]:
        return [original, (d.rx_time64 + rng.randint(100, 20_000), d.frame, self._label("duplicate", None, d))]

    def _reorder(self, d: Delivery, rng: random.Random, original: Out) -> list[Out]:
        max_age_us = self.cfg.max_age_ms(d.kind) * 1000
        gen64 = d.tx_time64
        hi = max(d.rx_time64 + 1, gen64 + max_age_us // 2)
        at = rng.randint(min(d.rx_time64 + 100_000, hi), hi)
        genuine = original[2]
        label = Label("reorder", d.kind, d.sender, False, genuine.outcomes, None, None, d.distance_m, d.tx_time64)
        return [(at, d.frame, label)]

    def _tamper(self, d: Delivery, rng: random.Random, original: Out) -> list[Out]:
        variant = _pick(rng, self.cfg.tamper_weights)
        frame = bytearray(d.frame)
        env = parse_envelope(d.frame)
        if variant == "payload":
            # the payload body after its 14-octet header region (sender, time,
            # sequence sit in the first 105 bits), so only the signature can tell
            at = d.frame.find(env.payload, 3)
            start, end = at + 14, at + len(env.payload)
            if end - start < 2:
                start = at
        else:
            start, end = len(frame) - 64, len(frame)
        for _ in range(self.cfg.tamper_bits):
            pos = rng.randrange(start, end)
            frame[pos] ^= 1 << rng.randrange(8)
        if bytes(frame) == d.frame:  # flips cancelled out
            frame[start] ^= 0x01
        return [(d.rx_time64, bytes(frame), self._label("tamper", variant, d))]

    def _stale(self, d: Delivery, rng: random.Random, original: Out) -> list[Out]:
        max_age_us = self.cfg.max_age_ms(d.kind) * 1000
        at = d.tx_time64 + max_age_us + rng.randint(100_000, 1_000_000)
        return [(max(at, d.rx_time64), d.frame, self._label("stale", None, d))]

    def _future(self, d: Delivery, rng: random.Random, original: Out) -> list[Out]:
        at = d.rx_time64 + rng.randint(5_000, 50_000)
        gen_ms = (at + self.cfg.future_tolerance_ms * 1000 + rng.randint(500_000, 5_000_000)) // 1000
        seq = (d.message[1]["sequenceNumber"] + 1) % 65536
        msg = self._refresh(d.message, gen_ms, seq)
        signer, sig = self._original_signer(d.frame)
        frame = b"\x03\x81\x00" + self._tbs(encode_pdu(msg), gen_ms * 1000, self.rogue) + signer + sig
        return [original, (at, frame, self._label("future", None, d))]
