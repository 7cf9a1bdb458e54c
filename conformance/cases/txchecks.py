"""Transmit-side checks: what the frames an IUT emits on ``trigger`` must be.

Frames are not compared byte for byte with the oracle's (signatures and a
vendor's encoder choices may differ); each named check below reads the
frames themselves.  ``state`` persists across the trigger steps of one case
(previous sequence numbers, when the certificate was last included, the
terms of a proposal).  A check returns ``(rule, problem)`` pairs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from v2vproto.codec import DecodeError, decode_pdu
from v2vproto.security import EnvelopeError, parse_envelope, verify_signature
from v2vproto.semantics import check_message
from v2vproto.station import DEFAULT_CONFIG

from ..model import Step
from ..protocol import ProtocolError, b64decode
from .env import IUT_ID, environment

__all__ = ["TX_CHECKS", "check_trigger"]

Problem = tuple[str, str]


def _decoded(frames: list[bytes]) -> list[tuple[Any, tuple[str, dict[str, Any]]]]:
    envelopes = [parse_envelope(f) for f in frames]
    return [(sf, decode_pdu(sf.payload)) for sf in envelopes]


def _count(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    want = step.fields.get("expectFrames", 1)
    if len(frames) != want:
        return [("IUT-017", f"{len(frames)} frame(s) emitted, expected {want}")]
    return []


def _encoding(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    problems = []
    for i, f in enumerate(frames):
        try:
            sf = parse_envelope(f)
        except EnvelopeError as exc:
            problems.append((exc.rule, f"frame {i}: envelope does not parse: {exc.detail}"))
            continue
        try:
            msg = decode_pdu(sf.payload)
        except DecodeError as exc:
            problems.append((exc.rule, f"frame {i}: payload does not decode: {exc}"))
            continue
        v = check_message(msg)
        if v is not None:
            problems.append((v.rule, f"frame {i}: {v}"))
        if sf.psid != DEFAULT_CONFIG.psid:
            problems.append(("SEC-040", f"frame {i}: PSID {sf.psid}, expected {DEFAULT_CONFIG.psid}"))
        if sf.signer_kind == "self":
            problems.append(("SEC-020", f"frame {i}: self-signed frame sent on the sidelink"))
    return problems


def _signature(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    cred = environment().credentials[IUT_ID]
    problems = []
    for i, f in enumerate(frames):
        sf = parse_envelope(f)
        if sf.signer_kind == "certificate" and sf.signer_certificate != cred.certificate.coer:
            problems.append(("SEC-020", f"frame {i}: signed with a certificate that is not the IUT's ticket"))
        elif sf.signer_kind == "digest" and sf.signer_digest != cred.hashed_id8:
            problems.append(("SEC-020", f"frame {i}: signer digest {sf.signer_digest.hex() if sf.signer_digest else None} is not the IUT's ticket"))
        elif not verify_signature(sf, cred.certificate.public_key, cred.certificate.coer):
            problems.append(("SEC-010", f"frame {i}: signature does not verify over the sent tbsData"))
    return problems


def _identity(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    now = step.fields["time"]
    problems = []
    for i, (sf, (kind, body)) in enumerate(_decoded(frames)):
        who = body["stationId"] if kind == "beacon" else body["sender"]
        if who != IUT_ID:
            problems.append(("TX-003", f"frame {i}: station {who}, the IUT is {IUT_ID} [MSG-011]"))
        if sf.generation_time != now:
            problems.append(("TX-003", f"frame {i}: envelope generationTime {sf.generation_time}, the trigger time is {now} [IUT-005]"))
        if body["generationTime"] != now // 1000:
            problems.append(("TX-003", f"frame {i}: payload generationTime {body['generationTime']} ms, expected {now // 1000} [MSG-013]"))
        expect = "beacon" if step.fields["action"] == "beacon" else "coordination"
        if kind != expect:
            problems.append(("IUT-017", f"frame {i}: a {kind}, expected a {expect}"))
        elif kind == "coordination" and body["lifecycle"] != step.fields["action"]:
            problems.append(("TX-007", f"frame {i}: lifecycle {body['lifecycle']}, expected {step.fields['action']}"))
    return problems


def _sequence(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    problems = []
    last = state.setdefault("seq", {})
    for i, (_, (kind, body)) in enumerate(_decoded(frames)):
        seq = body["sequenceNumber"]
        prev = last.get(kind)
        if prev is not None and seq != (prev + 1) % 65536:
            problems.append(("TX-002", f"frame {i}: {kind} sequence {seq} after {prev} (expected {(prev + 1) % 65536})"))
        last[kind] = seq
    return problems


def _certificate(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    """Full certificate at least once per period, the digest otherwise [SEC-022], [TX-005]."""
    period = DEFAULT_CONFIG.certificate_period_ms
    now_ms = step.fields["time"] // 1000
    problems = []
    for i, f in enumerate(frames):
        sf = parse_envelope(f)
        last = state.get("cert_ms")
        due = last is None or now_ms - last >= period
        if sf.signer_kind == "certificate":
            if not due:
                problems.append(("TX-005", f"frame {i}: full certificate again {now_ms - last} ms after the last (period {period} ms): the digest is required"))
            state["cert_ms"] = now_ms
        elif due:
            since = "the first frame" if last is None else f"{now_ms - last} ms since the last certificate"
            problems.append(("TX-005", f"frame {i}: digest signer at {since} (period {period} ms): the full certificate is required"))
    return problems


def _validity(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    now_ms = step.fields["time"] // 1000
    problems = []
    for i, (_, (kind, body)) in enumerate(_decoded(frames)):
        if kind == "beacon":
            if not 0 < body["validityMs"] <= DEFAULT_CONFIG.max_age_beacon_ms:
                problems.append(("TX-003", f"frame {i}: beacon validityMs {body['validityMs']} outside (0, {DEFAULT_CONFIG.max_age_beacon_ms}]"))
            continue
        window = body["validity"]
        length = window["notAfter"] - window["notBefore"]
        if length > DEFAULT_CONFIG.max_commitment_validity_ms:
            problems.append(("TX-004", f"frame {i}: validity window {length} ms exceeds {DEFAULT_CONFIG.max_commitment_validity_ms} ms"))
        if window["notAfter"] < now_ms:
            problems.append(("TX-004", f"frame {i}: validity ended before the frame was sent"))
        if body["lifecycle"] == "propose":
            want = step.fields.get("durationMs")
            if want is not None and length != want:
                problems.append(("TX-004", f"frame {i}: validity window {length} ms, {want} ms requested"))
            state["terms"] = (body["function"], tuple(body["participants"]), window["notBefore"], window["notAfter"])
        elif "terms" in state:
            terms = (body["function"], tuple(body["participants"]), window["notBefore"], window["notAfter"])
            if terms != state["terms"]:
                problems.append(("LIF-010", f"frame {i}: terms {terms} differ from the proposal's {state['terms']}"))
    return problems


def _rsig(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    """The signature is ecdsaNistP256Signature with rSig x-only [SEC-012]: the
    frame ends ``80 80 r s`` (the signature is the envelope's last component)."""
    problems = []
    for i, f in enumerate(frames):
        if len(f) < 66 or f[-66] != 0x80 or f[-65] != 0x80:
            form = f"{f[-65]:02x}" if len(f) >= 65 else "?"
            problems.append(("SEC-012", f"frame {i}: rSig is not in the x-only form (CHOICE octet {form}, expected 80)"))
    return problems


def _accepted(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    """A reference receiver (another station) accepts the frames [TX-002]."""
    from ..iut import ReferenceIut
    from . import configure_for_receiver

    rx = state.get("receiver")
    if rx is None:
        rx = state["receiver"] = ReferenceIut()
        rx.handle({"id": 0, "op": "configure", **configure_for_receiver()})
    problems = []
    for i, f in enumerate(frames):
        verdict = rx.receive(rx.station, f, step.fields["time"])
        if verdict.outcome.value != "ACCEPT":
            problems.append((verdict.rule, f"frame {i}: a reference receiver gives {verdict.outcome.value} {verdict.reason.name} [{verdict.rule}]: {verdict.detail}"))
    return problems


#: name -> check; the order is the order they run (the first problem is reported).
TX_CHECKS: dict[str, Callable[[Step, list[bytes], dict[str, Any]], list[Problem]]] = {
    "count": _count,
    "encoding": _encoding,
    "signature": _signature,
    "identity": _identity,
    "sequence": _sequence,
    "certificate": _certificate,
    "validity": _validity,
    "rsig": _rsig,
    "accepted": _accepted,
}

#: Checks every trigger step gets unless it names its own.
DEFAULT_CHECKS = ("count", "encoding", "signature", "identity")


def check_trigger(step: Step, observed: dict[str, Any], state: dict[str, Any]) -> list[Problem]:
    """Every problem of one trigger step's frames (the runner's ``tx_checker``)."""
    try:
        frames = [b64decode(f, "frames") for f in observed["frames"]]
    except ProtocolError as exc:
        return [(exc.rule, exc.detail)]
    state["answer"] = observed  # for checks of the answer's own fields (conformance/cases/mut_trust.py)
    names = step.tx_checks or DEFAULT_CHECKS
    problems = _count(step, frames, state) if "count" in names else []
    if problems:
        return problems
    # structural checks gate the rest: a frame that does not parse cannot be read further
    problems = _encoding(step, frames, state)
    if problems:
        return problems
    for name in names:
        if name in ("count", "encoding"):
            continue
        problems += TX_CHECKS[name](step, frames, state)
    return problems
