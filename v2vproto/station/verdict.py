"""Verdicts and events: the data the station's receive side answers with.

A :class:`Verdict` is the classification of one received frame [GEN-002]:
an :class:`~v2vproto.reasons.Outcome`, exactly one
:class:`~v2vproto.reasons.Reason`, the spec rule that decided it and the
events the frame caused.  Events are also what :meth:`handle_timer` returns.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

from .._frozen import fast_init
from ..reasons import Outcome, Reason

__all__ = [
    "AUTHORITY_LEVELS",
    "Event",
    "InteractionAborted",
    "InteractionCleared",
    "InteractionCommitted",
    "InteractionExpired",
    "InteractionProposed",
    "NeighborExpired",
    "NeighborUpdated",
    "ResponderCommitted",
    "TxKey",
    "Verdict",
]

#: A transaction's identity: (initiator station ID, transaction ID) [MSG-030].
TxKey = tuple[int, int]

#: AuthorityLevel of asn1/V2V-Tactical.asn, lowest first.
AUTHORITY_LEVELS: tuple[str, ...] = ("none", "advisory", "limited", "full")


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True, slots=True)
class NeighborUpdated:
    """A beacon became the neighbor's latest usable state [BEL-001]."""

    station_id: int
    generation_time: int  # Time64 µs
    degrade_causes: tuple[Reason, ...] = ()


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True, slots=True)
class NeighborExpired:
    """A neighbor fell silent (or was evicted) and left the table [BEL-002], [BEL-003]."""

    station_id: int
    last_heard: int  # Time64 µs


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True, slots=True)
class InteractionProposed:
    key: TxKey
    function: str
    participants: tuple[int, ...]


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True, slots=True)
class ResponderCommitted:
    """One responder committed; others are still outstanding [LIF-004]."""

    key: TxKey
    by: int


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True, slots=True)
class InteractionCommitted:
    """Every responder committed: the commitment holds until ``not_after`` [LIF-004]."""

    key: TxKey
    by: int
    not_after: int  # Time64 µs: the first instant the commitment no longer holds


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True, slots=True)
class InteractionAborted:
    key: TxKey
    by: int
    reason: str  # AbortReason


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True, slots=True)
class InteractionCleared:
    key: TxKey
    by: int
    outcome: str  # ClearOutcome


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True, slots=True)
class InteractionExpired:
    """A proposal timed out or a commitment's window ended [LIF-005], [LIF-006]."""

    key: TxKey
    previous_state: str


Event = Union[
    NeighborUpdated,
    NeighborExpired,
    InteractionProposed,
    ResponderCommitted,
    InteractionCommitted,
    InteractionAborted,
    InteractionCleared,
    InteractionExpired,
]


@fast_init  # the dataclass's own __init__, faster (built per frame)
@dataclass(frozen=True, slots=True)
class Verdict:
    """The station's classification of one frame.

    ``authority`` is the highest AuthorityLevel the frame's content may be used
    with and ``authority_factor`` (0..1) how much weight it keeps: ACCEPT is
    ("full", 1.0), REJECT ("none", 0.0), DEGRADE the cap and product of its
    causes [DEG-006].  For a beacon the neighbor entry further caps the
    sender's claimed authority by this level [BEL-004].
    """

    outcome: Outcome
    reason: Reason
    rule: str
    events: tuple[Event, ...] = ()
    kind: str | None = None  # "beacon" | "coordination" once the payload header was read
    sender: int | None = None
    signer_digest: bytes | None = None
    generation_time: int | None = None  # Time64 µs (envelope header)
    sequence: int | None = None
    transaction: TxKey | None = None
    degrade_causes: tuple[Reason, ...] = ()
    authority: str = "none"
    authority_factor: float = 0.0
    authenticated: bool = False  # signature and trust checked [ABL-001]
    detail: str = ""

    @property
    def accepted(self) -> bool:
        """ACCEPT or DEGRADE: the frame passed every reject check."""
        return self.outcome is not Outcome.REJECT
