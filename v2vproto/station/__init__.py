"""The sans-IO reference station (spec/station.md).

All instants are Time64 (TAI µs since 2004-01-01); configured durations are
milliseconds.  See :mod:`.station` for the station and :mod:`.checks` for
its receive pipeline, one ordered table of named checks.
"""

from __future__ import annotations

from .checks import RECEIVE_CHECKS, Check, replace_check, select_checks
from .config import DEFAULT_CONFIG, StationConfig
from .lifecycle import TERMINAL, TRANSITIONS, LifecycleError, Role, TxInput, TxState, transition
from .neighbors import NeighborEntry
from .peek import PayloadHeader, PeekError, peek_payload, rewrite_header
from .scheduler import DEFAULT_CONGESTION, CongestionConfig, SendScheduler, frame_priority, message_priority
from .sequence import seq_newer
from .station import LocalProtocolError, ReferenceStation
from .transactions import TransactionInfo
from .verdict import (
    AUTHORITY_LEVELS,
    Event,
    InteractionAborted,
    InteractionCleared,
    InteractionCommitted,
    InteractionExpired,
    InteractionProposed,
    NeighborExpired,
    NeighborUpdated,
    ResponderCommitted,
    TxKey,
    Verdict,
)

__all__ = [
    "AUTHORITY_LEVELS",
    "Check",
    "CongestionConfig",
    "DEFAULT_CONFIG",
    "DEFAULT_CONGESTION",
    "RECEIVE_CHECKS",
    "TERMINAL",
    "TRANSITIONS",
    "Event",
    "InteractionAborted",
    "InteractionCleared",
    "InteractionCommitted",
    "InteractionExpired",
    "InteractionProposed",
    "LifecycleError",
    "LocalProtocolError",
    "NeighborEntry",
    "NeighborExpired",
    "NeighborUpdated",
    "PayloadHeader",
    "PeekError",
    "ReferenceStation",
    "ResponderCommitted",
    "Role",
    "SendScheduler",
    "StationConfig",
    "TransactionInfo",
    "TxInput",
    "TxKey",
    "TxState",
    "Verdict",
    "frame_priority",
    "message_priority",
    "peek_payload",
    "replace_check",
    "rewrite_header",
    "select_checks",
    "seq_newer",
    "transition",
]
