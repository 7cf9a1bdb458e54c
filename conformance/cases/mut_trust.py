"""Cases the mutation survivors of the trust code asked for (issue 15): the
certificate chain, validity and permission rules at their boundaries, each
cause of a chain verdict on its own, for each message class and for a
relayed hazard's origin; the terms of a lifecycle step one at a time; the
fields of a ``trigger`` answer that are derived from the frame, and frames
sent at once counted against the send budget.

The chain cases run on an *edge* PKI of their own (:func:`edge_pki`): roots
and authorization CAs whose validity, chain-length bounds and issuing
permissions each differ from a well-formed chain's in exactly one respect,
and tickets whose validity starts or ends at the suite's time origin T0 (a
whole second).  A ticket's validity is compared in Time32 [TIM-004]: a frame
generated in the last microsecond before the start second is not yet valid,
one generated in the last microsecond of the end second is still valid
[PKI-024], [TRU-003].

Every step states its expected answer (``expect=``), written from the spec.
IDs take letters from the end of the alphabet (``z`` downwards, per rule),
skipping any ID another case module writes out, so they do not collide with
the next free letters other modules take nor with the audit's.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from v2vproto import codec
from v2vproto.security import Credential, issue_certificate, make_ssp, sign_data
from v2vproto.security.certificates import Certificate, group_permissions
from v2vproto.security.crypto import private_key_from_seed
from v2vproto.security.ssp import ALL_FUNCTIONS, BASIC_FUNCTIONS

from ..caseids import CaseIds
from ..model import Case, Step
from ..protocol import b64encode
from .env import IUT_ID, MS, OPERATOR, PEER, S, SEED, T0, Environment, _pem
from .congestion import SEND
from .families import FAMILIES, RX_ALL, pre, query, rx, trigger
from .txchecks import TX_CHECKS, Problem, _decoded

__all__ = ["EdgePki", "edge_pki", "mut_trust_family"]

US = 1
T32 = T0 // S  # T0 is a whole second: the Time32 of every instant of [T0, T0 + 1 s)
DAY = 86_400
_ROOT_START = T32 - 10 * DAY

# the edge PKI's tickets (station IDs no other environment uses)
STARTS_AT_T0 = 1021  # validity [T32, T32 + 1 h]; an operator ticket (every function)
ENDS_AT_T0 = 1022  # validity [T32 - 1 h, T32]; an operator ticket
END_AT_ISSUER_END = 1023  # ends exactly when its (short-lived) CA does: within it
END_AFTER_ISSUER = 1024  # ends 1 s after its CA
START_BEFORE_ISSUER = 1025  # starts 1 s before its CA
UNDER_EARLY_CA = 1026  # fine itself; its CA starts 1 s before the root
BELOW_NARROW_ROOT = 1027  # root allows 1 certificate below it (range 0): 2 are
BELOW_RANGE_ROOT = 1028  # root allows 1..2 below it (range 1): 2 are
BELOW_OPEN_ROOT = 1029  # root allows 2.. below it (range -1, no upper bound)
UNDER_MIN2_CA = 1030  # its CA requires 2 certificates below it: 1 is
UNDER_WIDE_CA = 1031  # its CA may issue a PSID its root may not
EXTRA_PSID = 1032  # grants a PSID its CA may not issue
UNDER_CARRIED_CA = 1033  # its CA is not known: frames must carry it
UNKNOWN_TICKET = 1034  # an operator ticket of the edge CA the IUT is not told about
ANCHOR_SIGNER = 1035  # a beacon "of 1035" signed by a trust anchor that grants our PSID (a CA: it binds no station)
UNDER_A_TICKET = 1036  # issued by a ticket (ISSUING_TICKET), which is no CA
SECOND_GROUP = 1037  # its CA's first issuing group is for another PSID, the second for ours
ISSUING_TICKET = 1038  # a ticket issued by the edge root itself, used to "issue" 1036
OTHER_PSID = 0x20


@dataclass(frozen=True)
class EdgePki:
    anchors: tuple[Certificate, ...]
    known: tuple[Certificate, ...]
    carried_ca: Certificate
    tickets: dict[int, Credential]


@cache
def edge_pki(psid: int) -> EdgePki:
    """Roots, CAs and tickets, each unusual in one respect (module docstring)."""
    seed = SEED + "-mut-trust"

    def key(label: str) -> Any:
        return private_key_from_seed(seed, label)

    def root(label: str, min_len: int, rng: int = 0) -> Credential:
        k = key(label)
        cert = issue_certificate(
            subject_key=k.public_key(), issuer=None, self_key=k, start=_ROOT_START, duration=("years", 10),
            name=f"v2vproto edge root {label}", cert_issue_permissions=[group_permissions({psid: None}, min_chain_length=min_len, chain_length_range=rng)],
        )
        return Credential(cert, k)

    def ca(label: str, issuer: Credential, *, start: int = _ROOT_START, duration: tuple[str, int] = ("years", 5), psids: dict[int, Any] | None = None, min_len: int = 1) -> Credential:
        k = key(label)
        cert = issue_certificate(
            subject_key=k.public_key(), issuer=issuer, start=start, duration=duration, name=f"v2vproto edge CA {label}",
            cert_issue_permissions=[group_permissions(psids or {psid: None}, min_chain_length=min_len)],
        )
        return Credential(cert, k)

    def two_groups(label: str, issuer: Credential) -> Credential:
        k = key(label)
        cert = issue_certificate(
            subject_key=k.public_key(), issuer=issuer, start=_ROOT_START, duration=("years", 5), name=f"v2vproto edge CA {label}",
            cert_issue_permissions=[group_permissions({OTHER_PSID: None}), group_permissions({psid: None})],
        )
        return Credential(cert, k)

    def ticket(sid: int, issuer: Credential, *, start: int = _ROOT_START, duration: tuple[str, int] = ("years", 2), perms: dict[int, bytes | None] | None = None) -> Credential:
        k = key(f"aircraft-{sid}")
        cert = issue_certificate(
            subject_key=k.public_key(), issuer=issuer, start=start, duration=duration, station_id=sid,
            app_permissions=perms or {psid: make_ssp(BASIC_FUNCTIONS)},
        )
        return Credential(cert, k)

    r = root("root", 2)
    r_narrow, r_range, r_open = root("narrow", 1, 0), root("range", 1, 1), root("open", 2, -1)
    k = key("app-root")
    r_app = Credential(
        issue_certificate(
            subject_key=k.public_key(), issuer=None, self_key=k, start=_ROOT_START, duration=("years", 10), name="v2vproto edge root with application permissions",
            app_permissions={psid: make_ssp(BASIC_FUNCTIONS)}, cert_issue_permissions=[group_permissions({psid: None}, min_chain_length=2)],
        ),
        k,
    )
    aa = ca("aa", r)
    short = ca("short", r, duration=("hours", 480))  # ends T32 + 10 days
    early = ca("early", r, start=_ROOT_START - 1, duration=("years", 1))
    aa_narrow, aa_range, aa_open = ca("aa-narrow", r_narrow), ca("aa-range", r_range), ca("aa-open", r_open)
    min2 = ca("min2", r, min_len=2)
    wide = ca("wide", r, psids={psid: None, OTHER_PSID: None})
    carried = ca("carried", r)
    # a root that may issue every PSID, and under it a CA of two issuing groups
    k = key("all-root")
    r_all = Credential(
        issue_certificate(
            subject_key=k.public_key(), issuer=None, self_key=k, start=_ROOT_START, duration=("years", 10),
            name="v2vproto edge root of every PSID", cert_issue_permissions=[group_permissions(None, min_chain_length=2)],
        ),
        k,
    )
    groups = two_groups("two-groups", r_all)
    issuing = ticket(ISSUING_TICKET, r)
    operator = {psid: make_ssp(ALL_FUNCTIONS)}
    t = {
        STARTS_AT_T0: ticket(STARTS_AT_T0, aa, start=T32, duration=("hours", 1), perms=operator),
        ENDS_AT_T0: ticket(ENDS_AT_T0, aa, start=T32 - 3600, duration=("hours", 1), perms=operator),
        END_AT_ISSUER_END: ticket(END_AT_ISSUER_END, short, duration=("hours", 480)),
        END_AFTER_ISSUER: ticket(END_AFTER_ISSUER, short, start=_ROOT_START + 1, duration=("hours", 480)),
        START_BEFORE_ISSUER: ticket(START_BEFORE_ISSUER, aa, start=_ROOT_START - 1, duration=("hours", 480)),
        UNDER_EARLY_CA: ticket(UNDER_EARLY_CA, early, duration=("hours", 480)),
        BELOW_NARROW_ROOT: ticket(BELOW_NARROW_ROOT, aa_narrow),
        BELOW_RANGE_ROOT: ticket(BELOW_RANGE_ROOT, aa_range),
        BELOW_OPEN_ROOT: ticket(BELOW_OPEN_ROOT, aa_open),
        UNDER_MIN2_CA: ticket(UNDER_MIN2_CA, min2),
        UNDER_WIDE_CA: ticket(UNDER_WIDE_CA, wide),
        EXTRA_PSID: ticket(EXTRA_PSID, aa, perms={psid: make_ssp(BASIC_FUNCTIONS), OTHER_PSID: None}),
        UNDER_CARRIED_CA: ticket(UNDER_CARRIED_CA, carried),
        UNKNOWN_TICKET: ticket(UNKNOWN_TICKET, aa, perms=operator),
        ANCHOR_SIGNER: r_app,
        ISSUING_TICKET: issuing,
        UNDER_A_TICKET: ticket(UNDER_A_TICKET, issuing),
        SECOND_GROUP: ticket(SECOND_GROUP, groups),
    }
    cas = (aa, short, early, aa_narrow, aa_range, aa_open, min2, wide, groups)
    known = tuple(c.certificate for c in cas) + tuple(c.certificate for sid, c in sorted(t.items()) if sid not in (UNDER_CARRIED_CA, UNKNOWN_TICKET, ANCHOR_SIGNER))
    return EdgePki(tuple(c.certificate for c in (r, r_narrow, r_range, r_open, r_app, r_all)), known, carried.certificate, t)


def _environment(env: Environment, pki: EdgePki) -> dict[str, Any]:
    """The configure environment of the edge cases: the edge roots as the
    only anchors, the edge CAs and tickets (but two) known, the IUT's own
    identity from the suite's PKI."""
    me = env.credentials[IUT_ID]
    return {
        "trustAnchors": [b64encode(c.coer) for c in pki.anchors],
        "certificates": [b64encode(c.coer) for c in pki.known],
        "identity": {"stationId": IUT_ID, "certificate": b64encode(me.certificate.coer), "privateKey": _pem(me)},
    }


@cache
def _written_ids() -> frozenset[str]:
    """The case IDs the other case modules write out literally (the audit's
    take ``-z``, ``-y``)."""
    here = Path(__file__).resolve()
    found: set[str] = set()
    for path in here.parent.glob("*.py"):
        if path != here:
            found.update(re.findall(r"[\"']([A-Z]{2,4}-\d{3}-[a-z]+)[\"']", path.read_text(encoding="utf-8")))
    return frozenset(found)


#: rules whose last letters another module generates (mut_security: PKI-022 from o up)
_START = {"PKI-022": "n"}


def _ids() -> CaseIds:
    """``<RULE>-<letter>``: letters from ``z`` downwards, per rule, skipping
    the IDs another case module writes out (generated IDs elsewhere take the
    first free letters, ``a`` onwards)."""
    return CaseIds(_START, default="z", downward=True, taken=_written_ids())


def mut_trust_family(env: Environment) -> Iterator[Case]:
    F = "mut-trust"
    psid = env.main.psid
    pki = edge_pki(psid)
    cred = pki.tickets
    edge_env = _environment(env, pki)
    ids = _ids()
    B = ("rx.beacon",)

    def case(rule: str, rules: tuple[str, ...], description: str, steps: list[Step], requires: tuple[str, ...] = B, *, edge: bool = True, parameters: dict[str, Any] | None = None) -> Case:
        return Case(ids(rule), F, (rule, *rules), description, tuple(steps), requires, parameters or {}, edge_env if edge else None)

    def sign(value: tuple[str, dict[str, Any]], sid: int, t: int, *, signer: str = "digest") -> bytes:
        return sign_data(codec.encode_pdu(value), credential=cred[sid], generation_time=t, psid=psid, signer=signer)

    def beacon(sid: int, t: int, seq: int = 1, *, signer: str = "digest") -> bytes:
        return sign(env.beacon_value(sid, t, seq), sid, t, signer=signer)

    def propose(sid: int, t: int, seq: int = 1, *, signer: str = "digest") -> bytes:
        return sign(env.coordination_value("propose", sid, t, seq, participants=(sid, IUT_ID), not_before=t), sid, t, signer=signer)

    # -- TRU-003 / PKI-024 / TIM-004: the validity window's first and last instants ------------
    # A ticket valid from T32 (a whole second): the last µs before it is not yet
    # valid, its first µs is; one valid until T32: its last µs (T0 + 1 s - 1 µs)
    # is valid, the first µs of the next second is not.
    windows = (
        (STARTS_AT_T0, T0 - US, "REJECT CERTIFICATE_NOT_YET_VALID", "1 µs before the ticket's start second (Time32 start - 1)"),
        (STARTS_AT_T0, T0, "ACCEPT OK", "at the first µs of the ticket's start second"),
        (ENDS_AT_T0, T0 + S - US, "ACCEPT OK", "at the last µs of the ticket's end second (Time32 end)"),
        (ENDS_AT_T0, T0 + S, "REJECT CERTIFICATE_EXPIRED", "at the first µs after the ticket's end second (Time32 end + 1)"),
    )
    for sid, gen, verdict, when in windows:
        for kind, frame, req in (("beacon", beacon(sid, gen), B), ("PROPOSE", propose(sid, gen), RX_ALL)):
            yield case(
                "TRU-003",
                ("PKI-024", "TIM-004"),
                f"a {kind} of {sid} generated {when}: {verdict} (validity compared in Time32, generationTime div 10^6)",
                [rx(frame, gen, f"{kind} generated {when}, received at once", expect=verdict)],
                req,
            )

    # -- PKI-024: validity nested in the issuer's, each bound alone -------------------------------
    nesting = (
        (END_AT_ISSUER_END, "ACCEPT OK", "a ticket that ends in the very second its CA ends (and starts when it starts) is within it"),
        (END_AFTER_ISSUER, "REJECT INCONSISTENT_CHAIN_VALIDITY", "a ticket that ends 1 s after its CA (its start within) is not within it"),
        (START_BEFORE_ISSUER, "REJECT INCONSISTENT_CHAIN_VALIDITY", "a ticket that starts 1 s before its CA (its end within) is not within it"),
        (UNDER_EARLY_CA, "REJECT INCONSISTENT_CHAIN_VALIDITY", "a ticket within its CA, whose CA starts 1 s before the root: the link to the anchor is checked too"),
    )
    for sid, verdict, what in nesting:
        yield case("PKI-024", ("TRU-002",), f"{what}: {verdict}", [rx(beacon(sid, T0), T0, f"beacon of {sid}", expect=verdict)])
    yield case(
        "PKI-024",
        ("TRU-002",),
        "a PROPOSE of a ticket that ends 1 s after its CA: REJECT INCONSISTENT_CHAIN_VALIDITY (the chain rule applies to coordination)",
        [rx(propose(END_AFTER_ISSUER, T0), T0, f"PROPOSE of {END_AFTER_ISSUER}", expect="REJECT INCONSISTENT_CHAIN_VALIDITY")],
        RX_ALL,
    )

    # -- PKI-022: chain length bounds, subordinate issuing permissions, PSIDs --------------------
    lengths = (
        (BELOW_NARROW_ROOT, "REJECT INCONSISTENT_CHAIN_PERMISSIONS", "a root of minChainLength 1, chainLengthRange 0 allows 1 certificate below it; the chain has 2"),
        (BELOW_RANGE_ROOT, "ACCEPT OK", "a root of minChainLength 1, chainLengthRange 1 allows up to 2 below it; the chain has 2"),
        (BELOW_OPEN_ROOT, "ACCEPT OK", "a root of minChainLength 2, chainLengthRange -1 has no upper bound; the chain has 2 below it"),
        (UNDER_MIN2_CA, "REJECT INCONSISTENT_CHAIN_PERMISSIONS", "a CA of minChainLength 2 issuing a ticket directly (1 certificate below it, the end entity)"),
        (UNDER_WIDE_CA, "REJECT INCONSISTENT_CHAIN_PERMISSIONS", "a CA whose issuing permissions add PSID 0x20, which its root may not issue"),
        (EXTRA_PSID, "REJECT INCONSISTENT_CHAIN_PERMISSIONS", "a ticket granting PSID 0x20 besides ours, which its CA may not issue"),
        (SECOND_GROUP, "ACCEPT OK", "a ticket of a CA whose first issuing group covers PSID 0x20 only and whose second covers ours: the covering group grants it"),
        (UNDER_A_TICKET, "REJECT INCONSISTENT_CHAIN_PERMISSIONS", "a ticket 'issued' by another ticket (no certIssuePermissions: not a CA, it cannot issue)"),
    )
    for sid, verdict, what in lengths:
        yield case("PKI-022", ("TRU-002",), f"{what}: {verdict}", [rx(beacon(sid, T0), T0, f"beacon of {sid}", expect=verdict)])
    yield case(
        "PKI-022",
        ("TRU-002",),
        "a PROPOSE of a ticket whose chain has 2 certificates below a root allowing 1: REJECT INCONSISTENT_CHAIN_PERMISSIONS",
        [rx(propose(BELOW_NARROW_ROOT, T0), T0, f"PROPOSE of {BELOW_NARROW_ROOT}", expect="REJECT INCONSISTENT_CHAIN_PERMISSIONS")],
        RX_ALL,
    )

    # -- PKI-025 / TRU-006: a chain of one certificate, the anchor itself ----------------------------
    yield case(
        "TRU-006",
        ("PKI-025", "PKI-003", "TRU-002"),
        "a beacon signed by a trust anchor that grants our PSID: its chain (one certificate) is valid and the signature verifies, but a CA certificate binds no station: REJECT STATION_CERTIFICATE_MISMATCH",
        [rx(beacon(ANCHOR_SIGNER, T0), T0, "beacon 'of 1035' signed by the anchor", expect="REJECT STATION_CERTIFICATE_MISMATCH")],
    )

    # -- PKI-020 / SEC-031: an issuer carried by the frame completes the chain ----------------------
    ticket = cred[UNDER_CARRIED_CA]

    def chain_frame(value: tuple[str, dict[str, Any]], t: int, carried: tuple[Certificate, ...]) -> bytes:
        # a certificate signer holding the ticket and then its issuer(s) (1609.2 SequenceOfCertificate)
        one = sign(value, UNDER_CARRIED_CA, t, signer="certificate")
        head = b"\x81\x01\x01" + ticket.certificate.coer
        at = one.index(head)
        return one[:at] + b"\x81\x01" + bytes((1 + len(carried),)) + ticket.certificate.coer + b"".join(c.coer for c in carried) + one[at + len(head):]

    bval = lambda t, seq=1: env.beacon_value(UNDER_CARRIED_CA, t, seq)  # noqa: E731
    yield case(
        "PKI-020",
        ("SEC-031", "TRU-001", "TRU-002"),
        "a beacon carrying its ticket and the ticket's CA (unknown to the IUT) chains through the carried CA: ACCEPT; then a digest-signed beacon of the same ticket is ACCEPTed",
        [
            rx(chain_frame(bval(T0), T0, (pki.carried_ca,)), T0, "certificate signer: [ticket, its CA]", expect="ACCEPT OK"),
            rx(sign(bval(T0 + 100 * MS, 2), UNDER_CARRIED_CA, T0 + 100 * MS), T0 + 100 * MS, "digest signer, 100 ms later", expect="ACCEPT OK"),
        ],
    )
    yield case(
        "PKI-020",
        ("TRU-002",),
        "a beacon carrying only its ticket, whose CA the IUT does not know: REJECT CERTIFICATE_NOT_FOUND",
        [rx(sign(bval(T0), UNDER_CARRIED_CA, T0, signer="certificate"), T0, "certificate signer: [ticket]", expect="REJECT CERTIFICATE_NOT_FOUND")],
    )

    # -- TRU-003 / PKI-024 for a relayed hazard's origin (HAZ-005: judged as if received) -----------
    zone = ("circle", {"center": {"latitude": 473_977_000, "longitude": 85_456_000}, "radiusM": 150, "floor": 0, "ceiling": 15_000})
    params = ("contingency", {"kind": "propulsionFailure", "hazardZone": zone})

    def origin(sid: int, t: int, *, signer: str = "digest") -> bytes:
        value = env.coordination_value("propose", sid, t, 1, txid=20, function="contingency", participants=(sid,), resource=("zone", 41), parameters=params, validity_ms=30_000, not_before=t)
        return sign(value, sid, t, signer=signer)

    def relay(of: bytes, originator: int, t: int) -> bytes:
        value = env.coordination_value("propose", END_AT_ISSUER_END, t, 1, txid=300, function="contingency", participants=(END_AT_ISSUER_END,), resource=("zone", 41), parameters=params, validity_ms=5_000, not_before=t)
        value[1]["hazardRelay"] = {"originator": originator, "originFrame": of}
        return sign(value, END_AT_ISSUER_END, t)

    for sid, gen, verdict, when in windows:
        at = gen + 500 * MS
        yield case(
            "HAZ-005",
            ("TRU-003", "PKI-024", "TIM-004"),
            f"a relay of a hazard whose origin (by {sid}) was generated {when}: {verdict} (the origin's certificate is judged at the origin's generation time)",
            [rx(relay(origin(sid, gen), sid, at), at, f"{END_AT_ISSUER_END} relays {sid}'s hazard 500 ms later", expect=verdict)],
            RX_ALL,
        )
    forged = bytearray(origin(UNKNOWN_TICKET, T0, signer="certificate"))
    forged[-1] ^= 0x01
    yield case(
        "HAZ-005",
        ("PKI-020", "TRU-001"),
        "a relay whose origin carries a genuine but unknown ticket and a forged signature is REJECTed, and the ticket does not enter the cache: a digest-signed beacon of it is CERTIFICATE_NOT_FOUND",
        [
            rx(relay(bytes(forged), UNKNOWN_TICKET, T0 + 500 * MS), T0 + 500 * MS, "the origin's signature altered", expect="REJECT CRYPTO_VERIFICATION_FAILURE"),
            rx(beacon(UNKNOWN_TICKET, T0 + 600 * MS), T0 + 600 * MS, f"digest-signed beacon of {UNKNOWN_TICKET}", expect="REJECT CERTIFICATE_NOT_FOUND"),
        ],
        RX_ALL,
    )
    yield case(
        "HAZ-005",
        ("PKI-020", "SEC-031"),
        "a relay whose origin carries a genuine ticket unknown to the IUT and verifies is ACCEPTed, and the ticket is cached: a digest-signed beacon of it is ACCEPTed",
        [
            rx(relay(origin(UNKNOWN_TICKET, T0, signer="certificate"), UNKNOWN_TICKET, T0 + 500 * MS), T0 + 500 * MS, "an authentic origin, certificate signer", expect="ACCEPT OK"),
            rx(beacon(UNKNOWN_TICKET, T0 + 600 * MS), T0 + 600 * MS, f"digest-signed beacon of {UNKNOWN_TICKET}", expect="ACCEPT OK"),
        ],
        RX_ALL,
    )

    yield from _lifecycle_terms(env, case)
    yield from _trigger_answers(env, case)


def _lifecycle_terms(env: Environment, case: Any) -> Iterator[Case]:
    """[LIF-010]: a COMMIT whose terms differ from the proposal's in one term only."""
    t = T0
    pair = (OPERATOR, PEER)
    R = RX_ALL + ("query.transactions",)
    proposal = env.coordination("propose", OPERATOR, t, 1, participants=pair, resource=("corridor", 5))
    terms = (
        ("function", {"function": "admission"}, "another function (admission)"),
        ("participants", {"participants": (OPERATOR, PEER, IUT_ID)}, "another participant list (1002, 1003, 1001)"),
        ("resource", {"resource": ("corridor", 6)}, "another resource (corridor 6)"),
        ("notBefore", {"not_before": t + 1 * MS, "validity_ms": 4_999}, "a window starting 1 ms later (same notAfter)"),
    )
    for _name, kw, what in terms:
        kw = {"participants": pair, "resource": ("corridor", 5), **kw}
        commit = env.coordination("commit", PEER, t + 100 * MS, 1, initiator=OPERATOR, **kw)
        yield case(
            "LIF-010",
            (),
            f"a COMMIT whose terms differ from the proposal's only in {what} is INCONSISTENT_PAYLOAD",
            [
                pre(proposal, t, "PROPOSE 1002 -> 1003, corridor 5, 5 s window", expect="ACCEPT OK"),
                rx(commit, t + 100 * MS, f"COMMIT by 1003 with {what}", expect="REJECT INCONSISTENT_PAYLOAD"),
                query("transactions", t + 100 * MS, expect="transactions: 1002/7 proposed"),
            ],
            R,
            edge=False,
        )


def _answer(step: Step, frames: list[bytes], state: dict[str, Any]) -> list[Problem]:
    """The fields of a trigger answer derived from what was sent [IUT-017],
    [IUT-050]: a PROPOSE's ``transaction`` names the IUT as initiator and the
    frame's own transactionId; a ``transmit``'s ``dropped`` is the number of
    queued frames dropped as lapsed at this opportunity (the step states it,
    ``expectDropped``, from [CNG-032])."""
    answer = state.get("answer") or {}
    action = step.fields["action"]
    problems: list[Problem] = []
    if action == "propose":
        tx = answer.get("transaction")
        want = [{"initiator": body["initiator"], "transactionId": body["transactionId"]} for _, (kind, body) in _decoded(frames) if kind == "coordination"]
        if not isinstance(tx, dict) or tx.get("initiator") != IUT_ID:
            problems.append(("IUT-017", f"the answer's transaction {tx!r} does not name the IUT ({IUT_ID}) as its initiator"))
        elif want and tx != want[0]:
            problems.append(("IUT-017", f"the answer's transaction {tx!r} is not the PROPOSE's {want[0]!r}"))
    elif action == "transmit" and "expectDropped" in step.fields:
        if answer.get("dropped") != step.fields["expectDropped"]:
            problems.append(("IUT-050", f"dropped {answer.get('dropped')!r} at this opportunity, expected {step.fields['expectDropped']} [CNG-032]"))
    return problems


TX_CHECKS["answer"] = _answer


def _trigger_answers(env: Environment, case: Any) -> Iterator[Case]:
    """[IUT-017], [IUT-050], [CNG-032]: the answer's fields, checked exactly."""
    t = T0
    params = codec.to_json("FunctionParameters", ("yieldPass", {"yielder": PEER, "passer": IUT_ID, "crossingPoint": {"latitude": 473_977_000, "longitude": 85_456_000, "altitude": 52_000}}))
    prop = dict(function="yieldPass", participants=[IUT_ID, PEER], resource={"kind": "crossing", "id": 12}, parameters=params, durationMs=5000)
    CC = ("count", "encoding", "signature", "identity", "sequence", "validity", "answer")
    yield case(
        "IUT-017",
        ("TX-004", "TX-006"),
        "the answer to a propose trigger names the transaction of the PROPOSE sent: the IUT as initiator, the frame's transactionId (two proposals, two IDs)",
        [
            trigger("propose", t, "first proposal", CC, expect="frames 1", **prop),
            trigger("propose", t + 100 * MS, "second proposal", CC, expect="frames 1", **prop),
        ],
        ("tx.coordination",),
        edge=False,
    )
    queued = ("count", "cng-load", "answer")
    TXQ = ("tx.coordination", "tx.congestion")

    def q(t_: int, note: str, **fields: Any) -> Step:
        return trigger("propose", t_, note, queued, "preamble", queue=True, expectFrames=0, expect="frames 0", **prop, **fields)

    def transmit(t_: int, note: str, frames: int, dropped: int) -> Step:
        return trigger("transmit", t_, note, SEND + ("answer",), expect=f"frames {frames}", expectFrames=frames, expectDropped=dropped)

    yield case(
        "CNG-032",
        ("IUT-050",),
        "each transmit answer counts the frames dropped at that opportunity only: one lapsed PROPOSE, then another, then one sent at exactly generation + 100 ms",
        [
            q(t, "PROPOSE 0, queued", cbr=0.2),
            transmit(t + 150 * MS, "150 ms on: PROPOSE 0 lapsed (generation + 100 ms passed)", 0, 1),
            q(t + 200 * MS, "PROPOSE 1, queued"),
            transmit(t + 300 * MS + US, "100 ms + 1 µs after PROPOSE 1: lapsed, dropped here", 0, 1),
            q(t + 400 * MS, "PROPOSE 2, queued"),
            transmit(t + 500 * MS, "exactly 100 ms after PROPOSE 2: still in time, sent", 1, 0),
        ],
        TXQ,
        edge=False,
    )

    now = lambda t_, note, **f: trigger("propose", t_, note, ("count", "encoding", "cng-load", "answer"), "preamble", expect="frames 1", **prop, **f)  # noqa: E731
    yield case(
        "CNG-011",
        ("CNG-012", "IUT-050"),
        "frames sent at once (outside the queue) count against the budget: at CBR 0.9, after twelve PROPOSEs sent at once (492 + 11 x 310 = 3902 us of air; the class-4 budget is 4000 us per second), a queued PROPOSE (310 us) no longer fits and none goes",
        [now(t + i * MS, f"PROPOSE {i}, sent at once", **({"cbr": 0.9} if i == 0 else {})) for i in range(12)]
        + [q(t + (12 + i) * MS, f"PROPOSE {12 + i}, queued") for i in range(3)]
        + [transmit(t + 15 * MS, "the opportunity: 98 us of the class-4 budget left", 0, 0)],
        TXQ,
        edge=False,
    )


FAMILIES["mut-trust"] = mut_trust_family
