"""What the station fuzzing shares: a deterministic test PKI, trust stores,
stations, signed frames and frame mutations (as Hypothesis strategies).

Used by ``fuzz/test_station_*.py``, ``fuzz/test_lifecycle_*.py``, the station
corpus replay and ``fuzz/atheris_station.py``.  Frames are built with the
receive-side ``FrameFactory`` of ``tests/conftest.py`` (so a frame here is
the same kind of frame the unit tests use) on a PKI built from fixed seeds:
the same certificates, digests and signatures in every process, which is
what lets ``fuzz/corpus/station/`` store frames as bytes.

* :data:`PKI` -- root, AA and aircraft 1001..1004 (1001 an operator: every
  coordination function); :data:`UNTRUSTED` -- the same station IDs under a
  root no store trusts.
* :func:`trust_store`, :func:`make_station` -- a store trusting :data:`PKI`
  with every certificate cached; a fresh :class:`ReferenceStation`.
* :func:`valid_frames` -- (frame, receive time) the station accepts;
  :func:`schema_frames` -- schema-derived payloads (``values_for``) signed
  with the test PKI, stamped with the signer's ID and the header time so they
  reach the decoder and the semantic checks; :func:`mutated_frames` -- valid
  frames with bit flips, truncation, extension, length-ish octets and splices.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

from hypothesis import strategies as st

from fuzz.mutations import LENGTHISH, OPERATORS
from fuzz.strategies import values_for
from tests.conftest import MS, PKI_START, T0, FrameFactory
from v2vproto import codec
from v2vproto.security.envelope import EnvelopeError, SignedFrame, parse_envelope
from v2vproto.security.pki import BuiltPki, build_pki
from v2vproto.security.trust import TrustStore
from v2vproto.station import ReferenceStation, StationConfig

__all__ = [
    "MS",
    "PKI",
    "SENDERS",
    "T0",
    "UNTRUSTED",
    "Mutant",
    "factory",
    "make_station",
    "mutate",
    "mutated_frames",
    "regions",
    "schema_frames",
    "signed_part",
    "trust_store",
    "untrusted_frames",
    "valid_frames",
]

#: Stations of the fuzz PKI; 1001 is an operator (every function).
SENDERS = (1001, 1002, 1003, 1004)


@cache
def _pki() -> BuiltPki:
    return build_pki(station_ids=SENDERS, operators=[1001], start=PKI_START)


@cache
def _untrusted() -> BuiltPki:
    return build_pki(seed="an-untrusted-pki", station_ids=SENDERS, operators=[1001], start=PKI_START)


PKI = _pki()
UNTRUSTED = _untrusted()


def trust_store() -> TrustStore:
    """Trusts :data:`PKI`'s root, with its AA and every ticket cached (so
    digest-signed frames resolve).  Nothing of :data:`UNTRUSTED` is known."""
    store = TrustStore()
    store.add_anchor(PKI.root.certificate)
    for cred in (PKI.aa, *PKI.aircraft.values()):
        store.add_certificate(cred.certificate)
    return store


def make_station(**config: Any) -> ReferenceStation:
    """A fresh receiving reference station (no credential) on :func:`trust_store`."""
    return ReferenceStation(StationConfig(**config), trust_store())


def factory(pki: BuiltPki | None = None) -> FrameFactory:
    return FrameFactory(pki or PKI)  # type: ignore[arg-type]


# -- valid frames --------------------------------------------------------------

#: How late a valid frame may arrive in :func:`valid_frames` (µs): within the
#: tactical deadline (ACCEPT) and beyond it (DEGRADE), never stale.
_MAX_DELAY = 900 * MS


@st.composite
def valid_frames(draw: Any, pki: BuiltPki | None = None) -> tuple[bytes, int]:
    """(frame, receive time): a beacon or coordination message signed by a
    sender of ``pki`` (default :data:`PKI`), digest or certificate signer."""
    f = factory(pki)
    sender = draw(st.sampled_from(SENDERS))
    at = T0 + draw(st.integers(0, 10_000)) * MS
    delay = draw(st.integers(0, _MAX_DELAY))
    now = at + delay
    seq = draw(st.integers(0, 65535))
    signer = draw(st.sampled_from(["digest", "certificate"]))
    if draw(st.booleans()):
        return f.beacon(sender, at=at, seq=seq, signer=signer), now
    other = draw(st.sampled_from([s for s in SENDERS if s != sender]))
    frame = f.coordination(
        "propose",
        sender=sender,
        participants=(sender, other),
        txid=draw(st.integers(0, 2**32 - 1)),
        at=at,
        seq=seq,
        # the window must still be open when the frame is heard [RLV-005]
        window=(at // MS, at // MS + draw(st.integers(delay // MS + 1, 20_000))),
        signer=signer,
    )
    return frame, now


def untrusted_frames() -> st.SearchStrategy[tuple[bytes, int]]:
    """Valid-looking frames signed under :data:`UNTRUSTED` (a root nobody trusts)."""
    return valid_frames(UNTRUSTED)


@st.composite
def schema_frames(draw: Any) -> tuple[bytes, int]:
    """A schema-derived ``V2vMessage`` (fuzz/strategies.py) signed with the test
    PKI: its sender / stationId is the signer's and its generationTime the
    header's, so the frame passes the envelope checks and reaches the full
    decode, the semantic checks, the lifecycle and degrade."""
    app = codec.application()
    kind, body = draw(values_for(app, "V2vMessage"))
    sender = draw(st.sampled_from(SENDERS))
    at = T0 + draw(st.integers(0, 10_000)) * MS
    body = dict(body)
    body["stationId" if kind == "beacon" else "sender"] = sender
    body["generationTime"] = at // MS
    payload = codec.encode_pdu((kind, body))
    frame = factory().sign(payload, credential=PKI.aircraft[sender], at=at, signer=draw(st.sampled_from(["digest", "certificate"])))
    return frame, at + draw(st.integers(0, _MAX_DELAY))


# -- mutations -----------------------------------------------------------------


@dataclass(frozen=True)
class Mutant:
    original: bytes
    frame: bytes
    now: int
    how: tuple[str, ...]


def regions(frame: bytes) -> dict[str, tuple[int, int]]:
    """Where the parts of a signed frame are, as [lo, hi) octet offsets: the
    unsecured payload, the rest of tbsData (the header), the signer, the
    signature, and the whole frame."""
    whole = {"frame": (0, len(frame))}
    try:
        sf = parse_envelope(frame)
    except Exception:  # noqa: BLE001 - any frame that does not parse has only "frame"
        return whole
    tbs = frame.find(sf.tbs_octets)
    pay = frame.find(sf.payload, tbs)
    sig = len(frame) - 65  # r (tag + 32) and s (32): P-256, x-only r
    out = dict(whole)
    if tbs >= 0 and pay >= 0:
        out["payload"] = (pay, pay + len(sf.payload))
        out["header"] = (pay + len(sf.payload), tbs + len(sf.tbs_octets))
        out["signer"] = (tbs + len(sf.tbs_octets), sig)
        out["signature"] = (sig, len(frame))
    return {k: (lo, hi) for k, (lo, hi) in out.items() if hi > lo}


def _at(draw: Any, buf: bytearray, where: dict[str, tuple[int, int]]) -> int:
    """An offset in a region of the (original) frame, clipped to ``buf``."""
    lo, hi = where[draw(st.sampled_from(sorted(where)))]
    return min(draw(st.integers(lo, hi - 1)), max(len(buf) - 1, 0))


def mutate(draw: Any, data: bytes, other: bytes | None = None) -> tuple[bytes, tuple[str, ...]]:
    """``data`` with one to three mutations (fuzz/mutations.py's operators,
    each at an offset inside a region of the frame -- payload, header,
    signer, signature or anywhere -- so that most mutants still parse and
    reach the signature check), sometimes first spliced with ``other``."""
    where = regions(data)
    buf = bytearray(data)
    how = []
    if other is not None and draw(st.integers(0, 4)) == 0:
        cut = _at(draw, buf, where)
        o_where = regions(other)
        lo, hi = o_where[draw(st.sampled_from(sorted(o_where)))]
        buf = buf[:cut] + other[draw(st.integers(lo, hi)) :]
        how.append("splice")
    for _ in range(draw(st.integers(1, 3))):
        name = draw(st.sampled_from(["flip", "flip", "truncate", "append", "lengthish", "insert", "delete", "length-field"]))
        if name == "length-field":
            _length_field(buf, draw)
        elif name == "append":
            buf.extend(draw(st.binary(min_size=1, max_size=8)))
        elif buf:
            i = _at(draw, buf, where)
            if name == "flip":
                buf[i] ^= 0x80 >> draw(st.integers(0, 7))
            elif name == "truncate":
                del buf[i:]
            elif name == "lengthish":
                buf[i] = draw(st.sampled_from(LENGTHISH))
            elif name == "insert":
                buf.insert(i, draw(st.sampled_from(LENGTHISH)))
            else:
                del buf[i]
        how.append(name)
    return bytes(buf), tuple(how)


def _length_field(buf: bytearray, draw: Any) -> None:
    """Overwrite an octet that *is* a length determinant in a signed frame:
    the OER length of the unsecured payload, read from a real parse rather
    than guessed (fuzz/mutations.py's ``lengthish`` guesses)."""
    try:
        sf = parse_envelope(bytes(buf))
    except Exception:  # noqa: BLE001
        OPERATORS["lengthish"](buf, draw)
        return
    pay = bytes(buf).find(sf.payload)
    candidates = [i for i in range(max(pay - 3, 0), pay) if buf[i] in (len(sf.payload) & 0xFF, 0x81, 0x82)]
    if not candidates:
        OPERATORS["lengthish"](buf, draw)
        return
    i = draw(st.sampled_from(candidates))
    buf[i] = draw(st.sampled_from(LENGTHISH + ((buf[i] + 1) & 0xFF, (buf[i] - 1) & 0xFF)))


@st.composite
def mutated_frames(draw: Any, base: st.SearchStrategy[tuple[bytes, int]] | None = None) -> Mutant:
    """A valid frame, mutated (see :func:`mutate`), with its receive time."""
    if base is None:
        base = valid_frames()
    frame, now = draw(base)
    other, _ = draw(base)
    mutated, how = mutate(draw, frame, other)
    return Mutant(frame, mutated, now, how)


def signed_part(frame: bytes) -> tuple[bytes, bytes | None, bytes | None] | None:
    """What a signature vouches for: (tbsData octets, signer digest or
    certificate); None when the frame does not parse."""
    try:
        sf: SignedFrame = parse_envelope(frame)
    except EnvelopeError:
        return None
    return sf.tbs_octets, sf.signer_digest, sf.signer_certificate
