"""The suite's environment: time origin, test PKIs, identities, and a frame
factory that signs what a case needs.

Everything is derived from fixed seeds and fixed times, so the same catalog
is built byte for byte on every machine (deterministic ECDSA where the
``cryptography`` build offers it; the oracle's answers do not depend on the
signature bytes either way).

Stations:

* **1001** is the implementation under test (its own identity);
* **1002** (an operator: every coordination function) and **1003**, **1004**
  (basic functions) are trusted peers;
* **1005** holds a ticket that expired before the suite's time origin,
  **1006** one that is not yet valid (each from its own trusted root);
* **1007** holds a ticket whose SSP is of an unknown version (outside its CA's
  range), **1008** one whose SSP grants no coordination function, **1015**
  one whose SSP grants hazardClear only (the last bit: `01 01`);
* the *rogue* PKI re-issues 1002 under a root nobody trusts;
* the *wide* PKI (a trusted root whose authorization CA may also issue the
  PSIDs :data:`OTHER_PSIDS`, and SSPs of any version and length for ours)
  issues **1009** a ticket granting only PSID 0x20, **1010** one granting
  0x20 and 0x21, **1011** one granting ours (basic functions) and 0x20,
  **1012** one whose SSP for ours is of version 2 (`02 FF`) and **1013** one
  whose SSP for ours is three octets long (`01 F9 00`).  Their chains
  validate, so what refuses them is the PSID permission [SEC-032], [TRU-004]
  or the SSP [PKI-012], not the chain;
* the *deep* PKI (a trusted root, a CA, a subordinate authorization CA)
  issues **1014** a ticket whose chain is four certificates long.  Every
  certificate's permissions, chain-length bounds and validity are within its
  issuer's, so the only thing wrong with it is the length: one more than the
  trust store's default maximum of 3 [PKI-025].  Both CAs are known
  certificates (configure), so the chain is found whole.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from functools import cache
from typing import Any

from cryptography.hazmat.primitives import serialization

from v2vproto import codec, messages
from v2vproto.security import Credential, _oer, issue_certificate, make_ssp, sign_data
from v2vproto.security.crypto import sign_1609
from v2vproto.security.ssp import BASIC_FUNCTIONS
from v2vproto.security.pki import BuiltPki, build_pki, issue_ticket
from v2vproto.security.time import iso_to_time64, ms_to_time64, time64_to_time32

from ..protocol import b64encode

__all__ = ["DEEP_CHAIN_ID", "HAZARD_ONLY_ID", "IUT_ID", "OPERATOR", "OTHER_PSIDS", "PEER", "PEER2", "T0", "Environment", "environment"]

#: The suite's time origin: 2026-06-01T12:00:00Z as Time64 (µs).
T0 = ms_to_time64(messages.EXAMPLE_TIME_MS)
MS = 1000
S = 1_000_000

IUT_ID = 1001
OPERATOR = 1002
PEER = 1003
PEER2 = 1004
EXPIRED_ID = 1005
FUTURE_ID = 1006
BAD_SSP_ID = 1007
NO_FUNCTION_ID = 1008
NO_PSID_ID = 1009
OTHER_PSIDS_ID = 1010
MULTI_PSID_ID = 1011
V2_SSP_ID = 1012
LONG_SSP_ID = 1013
DEEP_CHAIN_ID = 1014
HAZARD_ONLY_ID = 1015

#: PSIDs other than the protocol's that the wide PKI's CA may issue.
OTHER_PSIDS = (0x20, 0x21)

SEED = "v2vproto-conformance"


def _t32(iso: str) -> int:
    return time64_to_time32(iso_to_time64(iso))


def _pem(cred: Credential) -> str:
    return cred.private_key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    ).decode("ascii")


@dataclass
class Environment:
    main: BuiltPki
    expired: BuiltPki
    future: BuiltPki
    rogue: BuiltPki
    credentials: dict[int, Credential]
    rogue_credentials: dict[int, Credential] = field(default_factory=dict)
    wide: BuiltPki | None = None
    #: the deep PKI's root (a trust anchor) and its two CAs (known certificates)
    deep_root: Credential | None = None
    deep_cas: tuple[Credential, ...] = ()

    # -- configure ------------------------------------------------------------
    def configure(self, parameters: dict[str, Any], time: int = T0) -> dict[str, Any]:
        """The fields of the ``configure`` request [IUT-012]."""
        anchors = [self.main.root, self.expired.root, self.future.root]
        known = [self.main.aa, self.expired.aa, self.future.aa, self.rogue.aa, self.rogue.root]
        if self.wide is not None:
            anchors.append(self.wide.root)
            known.append(self.wide.aa)
        if self.deep_root is not None:
            anchors.append(self.deep_root)
            known += list(self.deep_cas)
        # 1004's ticket is not known in advance: it must be learnt from a
        # certificate-signed frame [SEC-031]
        known += [c for sid, c in sorted(self.credentials.items()) if sid not in (IUT_ID, PEER2)]
        me = self.credentials[IUT_ID]
        return {
            "time": time,
            "trustAnchors": [b64encode(c.certificate.coer) for c in anchors],
            "certificates": [b64encode(c.certificate.coer) for c in known],
            "identity": {"stationId": IUT_ID, "certificate": b64encode(me.certificate.coer), "privateKey": _pem(me)},
            "parameters": dict(parameters),
        }

    # -- messages -------------------------------------------------------------
    def beacon_value(self, sender: int, t: int, seq: int, **overrides: Any) -> tuple[str, dict[str, Any]]:
        """A valid beacon of ``sender`` generated at Time64 ``t``."""
        ms = t // MS
        kind, body = messages.example_beacon(generationTime=ms, stationId=sender, sequenceNumber=seq)
        body["authority"]["validUntil"] = ms + 2_000
        body["awareness"]["tracks"] = [tr for tr in body["awareness"]["tracks"] if tr.get("stationId") != sender]
        for key, value in overrides.items():
            _set_path(body, key, value)
        return kind, body

    def coordination_value(
        self,
        lifecycle: str,
        sender: int,
        t: int,
        seq: int,
        *,
        initiator: int | None = None,
        txid: int = 7,
        function: str = "yieldPass",
        participants: tuple[int, ...] = (OPERATOR, IUT_ID),
        validity_ms: int = 5_000,
        not_before: int | None = None,
        **overrides: Any,
    ) -> tuple[str, dict[str, Any]]:
        ms = t // MS
        initiator = sender if initiator is None else initiator
        kind, body = messages.example_coordination(lifecycle, function, generationTime=ms)
        # every transaction of the suite has its window start at T0 unless told
        nb = T0 // MS if not_before is None else not_before // MS
        body.update(
            sender=sender,
            sequenceNumber=seq,
            initiator=initiator,
            transactionId=txid,
            participants=list(participants),
            validity={"notBefore": nb, "notAfter": nb + validity_ms},
        )
        if function == "yieldPass" and "parameters" in body:
            body["parameters"] = ("yieldPass", {**body["parameters"][1], "yielder": participants[-1], "passer": participants[0]})
        for key, value in overrides.items():
            _set_path(body, key, value)
        return kind, body

    # -- frames ---------------------------------------------------------------
    def sign(
        self,
        value: tuple[str, dict[str, Any]] | bytes,
        signer_id: int,
        t: int,
        *,
        signer: str = "digest",
        rogue: bool = False,
        **kwargs: Any,
    ) -> bytes:
        """Encode (if a value) and sign with ``signer_id``'s credential,
        envelope generation time ``t``."""
        payload = value if isinstance(value, bytes) else codec.encode_pdu(value)
        cred = (self.rogue_credentials if rogue else self.credentials)[signer_id]
        return sign_data(payload, credential=cred, generation_time=t, signer=signer, **kwargs)

    def sign_header(
        self,
        value: tuple[str, dict[str, Any]],
        signer_id: int,
        header: dict[str, Any],
        *,
        signed_header: dict[str, Any] | None = None,
    ) -> bytes:
        """A digest-signed frame with exactly ``header`` as its headerInfo (for
        headers ``sign_data`` refuses to make).  The signature is over the
        tbsData as sent, or over the one with ``signed_header`` instead (a
        frame whose header differs from what was signed)."""
        cred = self.credentials[signer_id]
        payload = {"data": {"protocolVersion": 3, "content": ("unsecuredData", codec.encode_pdu(value))}}
        sent = _oer.encode("ToBeSignedData", {"payload": payload, "headerInfo": header})
        signed = sent if signed_header is None else _oer.encode("ToBeSignedData", {"payload": payload, "headerInfo": signed_header})
        r, s = sign_1609(cred.private_key, signed, cred.certificate.coer)
        return b"\x03\x81\x00" + sent + b"\x80" + cred.hashed_id8 + b"\x80\x80" + r + s

    def beacon(self, sender: int, t: int, seq: int, *, signer_id: int | None = None, signer: str = "digest", envelope_time: int | None = None, **overrides: Any) -> bytes:
        value = self.beacon_value(sender, t, seq, **overrides)
        return self.sign(value, sender if signer_id is None else signer_id, t if envelope_time is None else envelope_time, signer=signer)

    def coordination(self, lifecycle: str, sender: int, t: int, seq: int, *, signer_id: int | None = None, signer: str = "digest", **kw: Any) -> bytes:
        value = self.coordination_value(lifecycle, sender, t, seq, **kw)
        return self.sign(value, sender if signer_id is None else signer_id, t, signer=signer)


def _set_path(body: dict[str, Any], path: str, value: Any) -> None:
    """Set ``a.b.c`` (written ``a__b__c`` in keyword arguments) in a nested dict."""
    parts = path.replace("__", ".").split(".")
    target = body
    for p in parts[:-1]:
        target = target[p]
    target[parts[-1]] = copy.deepcopy(value)


@cache
def environment() -> Environment:
    """The suite's environment (built once per process)."""
    main = build_pki(seed=SEED, start=_t32("2026-01-01T00:00:00Z"), station_ids=[IUT_ID, OPERATOR, PEER, PEER2], operators=[OPERATOR])
    expired = build_pki(seed=SEED + "-expired", start=_t32("2023-01-01T00:00:00Z"), station_ids=[EXPIRED_ID], operators=[])
    future = build_pki(seed=SEED + "-future", start=_t32("2027-01-01T00:00:00Z"), station_ids=[FUTURE_ID], operators=[])
    rogue = build_pki(seed=SEED + "-rogue", start=_t32("2026-01-01T00:00:00Z"), station_ids=[OPERATOR], operators=[OPERATOR])
    creds: dict[int, Credential] = dict(main.aircraft)
    creds[EXPIRED_ID] = expired.aircraft[EXPIRED_ID]
    creds[FUTURE_ID] = future.aircraft[FUTURE_ID]
    from v2vproto.security.crypto import private_key_from_seed

    # 1007: an SSP of an unknown format version, outside the CA's range [PKI-022];
    # 1008: an SSP of the right version granting no function [PKI-010]
    # 1015: only the last function bit, hazardClear [PKI-010]
    for sid, ssp in ((BAD_SSP_ID, bytes((2, 0xFF))), (NO_FUNCTION_ID, bytes((1, 0x00))), (HAZARD_ONLY_ID, bytes((1, 0x01)))):
        key = private_key_from_seed(SEED, f"aircraft-{sid}")
        cert = issue_certificate(
            subject_key=key.public_key(),
            issuer=main.aa,
            start=main.start,
            duration=("years", 2),
            station_id=sid,
            app_permissions={main.psid: ssp},
        )
        creds[sid] = Credential(cert, key)
    # the wide PKI: chains that validate for tickets that do not grant our
    # PSID [SEC-032], [TRU-004], or carry an SSP of another version or length
    # [PKI-012]
    psid = main.psid
    wide = build_pki(
        seed=SEED + "-wide",
        start=_t32("2026-01-01T00:00:00Z"),
        station_ids=[],
        operators=[],
        aa_psids={psid: None, **{p: None for p in OTHER_PSIDS}},
    )
    other, other2 = OTHER_PSIDS
    for sid, perms in (
        (NO_PSID_ID, {other: None}),
        (OTHER_PSIDS_ID, {other: None, other2: bytes((1, 0xFF))}),
        (MULTI_PSID_ID, {psid: make_ssp(BASIC_FUNCTIONS), other: None}),
        (V2_SSP_ID, {psid: bytes((2, 0xFF))}),
        (LONG_SSP_ID, {psid: bytes((1, 0xF9, 0x00))}),
    ):
        creds[sid] = issue_ticket(wide, sid, perms)
    deep_root, deep_cas, creds[DEEP_CHAIN_ID] = _deep_chain(psid, main.start)
    return Environment(main, expired, future, rogue, creds, {OPERATOR: rogue.aircraft[OPERATOR]}, wide, deep_root, deep_cas)


def _deep_chain(psid: int, start: int) -> tuple[Credential, tuple[Credential, Credential], Credential]:
    """root -> CA -> authorization CA -> ticket of 1014: a chain of four
    certificates that is valid in every other respect [PKI-025].

    The root allows exactly three certificates below it (minChainLength 3),
    the CA two (minChainLength 2), the authorization CA one (the default);
    each may issue the PSID, the ticket grants it with the basic functions,
    and each validity lies within its issuer's.  Under a trust store of
    maximum chain length 4 the chain validates; under the default 3 it is
    CHAIN_WAS_TOO_LONG."""
    from v2vproto.security.certificates import group_permissions
    from v2vproto.security.crypto import private_key_from_seed

    seed = SEED + "-deep"
    chain: list[Credential] = []
    for label, years, name, below in (
        ("root", 10, "v2vproto deep test root CA", 3),
        ("ca", 8, "v2vproto deep test intermediate CA", 2),
        ("aa", 5, "v2vproto deep test authorization CA", 1),
    ):
        ca_key = private_key_from_seed(seed, label)
        issuer = chain[-1] if chain else None
        cert = issue_certificate(
            subject_key=ca_key.public_key(),
            issuer=issuer,
            self_key=None if issuer else ca_key,
            start=start,
            duration=("years", years),
            name=name,
            cert_issue_permissions=[group_permissions({psid: None}, min_chain_length=below)],
        )
        chain.append(Credential(cert, ca_key))
    root, ca, aa = chain
    key = private_key_from_seed(seed, f"aircraft-{DEEP_CHAIN_ID}")
    ticket = issue_certificate(
        subject_key=key.public_key(),
        issuer=aa,
        start=start,
        duration=("years", 2),
        station_id=DEEP_CHAIN_ID,
        app_permissions={psid: make_ssp(BASIC_FUNCTIONS)},
    )
    return root, (ca, aa), Credential(ticket, key)
