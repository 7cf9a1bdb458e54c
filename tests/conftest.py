"""Shared fixtures: a test PKI made once per session, trust stores, and a
``FrameFactory`` that builds signed frames so each test states only what
differs.  Generic on purpose: any test of the receive side can use them.

Times are Time64 (TAI µs since 2004-01-01); :data:`T0` is the example
messages' time (2026-06-01T12:00:00Z).
"""

from __future__ import annotations

import copy
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import pytest

from v2vproto import messages
from v2vproto.codec import encode_pdu
from v2vproto.security.certificates import Credential, issue_certificate
from v2vproto.security.crypto import private_key_from_seed
from v2vproto.security.envelope import DEFAULT_PSID, sign_data
from v2vproto.security.pki import PkiInfo, build_pki, init_pki
from v2vproto.security.time import iso_to_time64
from v2vproto.security.trust import TrustStore

#: The example messages' time as a Time64 (µs).
T0 = messages.EXAMPLE_TIME_MS * 1000
MS = 1000
#: Aircraft of the session PKI; 1001 is an operator (every function).
STATIONS = (1001, 1002, 1003, 1004, 1005, 1006)
PKI_START = iso_to_time64("2026-01-01T00:00:00Z") // 1_000_000  # Time32


@pytest.fixture(scope="session")
def pki(tmp_path_factory: pytest.TempPathFactory) -> PkiInfo:
    """A deterministic test PKI on disk (root, AA, six aircraft tickets)."""
    return init_pki(tmp_path_factory.mktemp("pki"), station_ids=STATIONS, operators=[1001], start=PKI_START)


@pytest.fixture(scope="session")
def special_credentials(pki: PkiInfo) -> dict[str, Credential]:
    """Tickets issued by the PKI's AA that break one trust rule each."""
    t32 = T0 // 1_000_000
    from v2vproto.security.ssp import BASIC_FUNCTIONS, make_ssp

    def ticket(label: str, **kw: Any) -> Credential:
        key = private_key_from_seed("station-tests", label)
        kw.setdefault("app_permissions", {DEFAULT_PSID: make_ssp(BASIC_FUNCTIONS)})
        cert = issue_certificate(subject_key=key.public_key(), issuer=pki.aa, **kw)
        return Credential(cert, key)

    other = build_pki(seed="an-untrusted-pki", station_ids=[1001], start=PKI_START)
    return {
        "expired": ticket("expired", start=t32 - 7200, duration=("hours", 1), station_id=1007),
        "not_yet_valid": ticket("future", start=t32 + 3600, duration=("hours", 1), station_id=1008),
        "no_station": ticket("named", start=PKI_START, duration=("years", 1), name="not-an-aircraft"),
        "yield_only": ticket(
            "yield-only", start=PKI_START, duration=("years", 1), station_id=1009, app_permissions={DEFAULT_PSID: make_ssp(["yieldPass"])}
        ),
        "untrusted": other.aircraft[1001],
    }


@pytest.fixture
def trust_store(pki: PkiInfo, special_credentials: dict[str, Credential]) -> TrustStore:
    """A fresh store trusting the session PKI, its certificates and the special
    tickets cached (the untrusted PKI's ticket is not)."""
    store = TrustStore.from_pki_dir(pki.path)
    for name, cred in special_credentials.items():
        if name != "untrusted":
            store.add_certificate(cred.certificate)
    return store


class FrameFactory:
    """Builds signed frames; each call states only what differs from a valid one.

    ``seq`` defaults to a per (sender, class) counter, a coordination
    message's ``initiator`` to the first participant, ``at`` (Time64) to
    :data:`T0`; ``credential`` to the sender's ticket.  ``mutate`` edits the
    message body in place before encoding.
    """

    def __init__(self, pki: PkiInfo) -> None:
        self.pki = pki
        self._seq: dict[tuple[int, str], int] = defaultdict(int)

    def credential(self, station: int) -> Credential:
        return self.pki.aircraft[station]

    def next_seq(self, sender: int, kind: str) -> int:
        seq = self._seq[(sender, kind)]
        self._seq[(sender, kind)] = (seq + 1) % 65536
        return seq

    def sign(
        self,
        payload: bytes,
        *,
        credential: Credential,
        at: int = T0,
        header_time: int | None = None,
        signer: str = "digest",
        expiry: int | None = None,
        psid: int = DEFAULT_PSID,
    ) -> bytes:
        return sign_data(
            payload,
            credential=credential,
            generation_time=at if header_time is None else header_time,
            psid=psid,
            expiry_time=expiry,
            signer=signer,
        )

    def beacon_body(self, sender: int = 1001, at: int = T0, seq: int | None = None, **fields: Any) -> dict[str, Any]:
        _, body = messages.example_beacon(generationTime=at // MS)
        body.update(stationId=sender, sequenceNumber=self.next_seq(sender, "beacon") if seq is None else seq)
        body.update(fields)
        return body

    def beacon(
        self,
        sender: int = 1001,
        *,
        at: int = T0,
        seq: int | None = None,
        credential: Credential | None = None,
        mutate: Callable[[dict[str, Any]], None] | None = None,
        **sign_kw: Any,
    ) -> bytes:
        body = self.beacon_body(sender, at, seq)
        if mutate is not None:
            mutate(body)
        payload = encode_pdu(("beacon", body))
        return self.sign(payload, credential=credential or self.credential(sender), at=at, **sign_kw)

    def coordination_body(
        self,
        lifecycle: str = "propose",
        *,
        sender: int = 1001,
        initiator: int | None = None,
        txid: int = 7,
        participants: tuple[int, ...] = (1001, 1002),
        function: str = "yieldPass",
        at: int = T0,
        seq: int | None = None,
        window: tuple[int, int] | None = None,
        **fields: Any,
    ) -> dict[str, Any]:
        at_ms = at // MS
        nb, na = window if window is not None else (T0 // MS, T0 // MS + 5000)
        _, body = messages.example_coordination(
            lifecycle,
            function,
            sender=sender,
            generationTime=at_ms,
            sequenceNumber=self.next_seq(sender, "coordination") if seq is None else seq,
            initiator=participants[0] if initiator is None else initiator,
            transactionId=txid,
            participants=list(participants),
            validity={"notBefore": nb, "notAfter": na},
        )
        body.update(fields)
        return body

    def coordination(
        self,
        lifecycle: str = "propose",
        *,
        credential: Credential | None = None,
        mutate: Callable[[dict[str, Any]], None] | None = None,
        signer: str = "digest",
        expiry: int | None = None,
        header_time: int | None = None,
        psid: int = DEFAULT_PSID,
        **kw: Any,
    ) -> bytes:
        body = self.coordination_body(lifecycle, **kw)
        if mutate is not None:
            mutate(body)
        payload = encode_pdu(("coordination", body))
        return self.sign(
            payload,
            credential=credential or self.credential(body["sender"]),
            at=kw.get("at", T0),
            header_time=header_time,
            signer=signer,
            expiry=expiry,
            psid=psid,
        )


def tamper_signature(frame: bytes) -> bytes:
    """The frame with one bit of its signature's s flipped."""
    return frame[:-1] + bytes((frame[-1] ^ 0x01,))


def deep(body: dict[str, Any]) -> dict[str, Any]:
    return copy.deepcopy(body)


@pytest.fixture
def frames(pki: PkiInfo) -> FrameFactory:
    return FrameFactory(pki)


@pytest.fixture
def make_station(trust_store: TrustStore) -> Callable[..., Any]:
    """``make_station(credential=None, **config)`` -> a fresh ReferenceStation."""
    from v2vproto.station import ReferenceStation, StationConfig

    def make(credential: Credential | None = None, **config: Any) -> ReferenceStation:
        return ReferenceStation(StationConfig(**config), trust_store, credential)

    return make


@pytest.fixture
def station(make_station: Callable[..., Any]) -> Any:
    """A receiving station with the default configuration."""
    return make_station()
