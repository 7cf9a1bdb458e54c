"""The transaction table [LIF-005], [LIF-006], [LIF-008], [LIF-012], [BEL-005].

Transactions are keyed by (initiator, transaction ID).  Each holds its state
(see :mod:`.lifecycle`), the proposal's terms and a deadline: the proposal
timeout while PROPOSED, the end of the validity window while COMMITTED.
Terminal transactions are kept for a retention time so that a reused
transaction ID is recognised [LIF-008], then dropped.  The table holds at
most ``max_transactions``; to make room the oldest terminal one goes first,
and when none is terminal a new proposal is refused [LIF-012].
"""

from __future__ import annotations

import heapq
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

from .lifecycle import TERMINAL, TxState
from .verdict import TxKey

__all__ = ["Transaction", "TransactionInfo", "TransactionTable"]


@dataclass(slots=True)
class Transaction:
    """A transaction's mutable record (internal; queries get :class:`TransactionInfo`)."""

    key: TxKey
    state: TxState
    function: str
    participants: tuple[int, ...]
    resource: Any
    not_before: int  # Time64 µs, start of the validity window
    not_after: int  # Time64 µs, first instant after the validity window
    parameters: Any
    deadline: int  # Time64 µs of the next timer input
    committed: set[int] = field(default_factory=set)
    degraded: bool = False
    ended_at: int | None = None
    end: str | None = None  # abort reason, clear outcome or "expired"

    def info(self) -> TransactionInfo:
        return TransactionInfo(
            key=self.key,
            state=self.state,
            function=self.function,
            participants=self.participants,
            resource=self.resource,
            not_before=self.not_before,
            not_after=self.not_after,
            committed=frozenset(self.committed),
            degraded=self.degraded,
            ended_at=self.ended_at,
            end=self.end,
        )


@dataclass(frozen=True, slots=True)
class TransactionInfo:
    """A snapshot of one transaction (times in Time64 µs)."""

    key: TxKey
    state: TxState
    function: str
    participants: tuple[int, ...]
    resource: Any
    not_before: int
    not_after: int
    committed: frozenset[int]
    degraded: bool
    ended_at: int | None
    end: str | None

    def authoritative(self, now: int) -> bool:
        """A commitment is agreement only while COMMITTED and inside its window [GEN-005], [LIF-006]."""
        return self.state is TxState.COMMITTED and self.not_before <= now < self.not_after


class TransactionTable:
    """Transactions by key, with deadlines and bounded retention."""

    def __init__(self, retention_us: int, max_transactions: int) -> None:
        self.retention_us = retention_us
        self.max_transactions = max_transactions
        self._tx: dict[TxKey, Transaction] = {}
        self._heap: list[tuple[int, TxKey]] = []  # (deadline, key), lazily invalidated
        self._terminal: OrderedDict[TxKey, int] = OrderedDict()  # key -> ended_at, oldest first

    def __len__(self) -> int:
        return len(self._tx)

    def get(self, key: TxKey) -> Transaction | None:
        return self._tx.get(key)

    def snapshot(self) -> dict[TxKey, TransactionInfo]:
        return {k: t.info() for k, t in self._tx.items()}

    def has_room(self) -> bool:
        return len(self._tx) < self.max_transactions or bool(self._terminal)

    def add(self, tx: Transaction) -> None:
        """Insert a new (PROPOSED) transaction; the caller checked :meth:`has_room`."""
        while len(self._tx) >= self.max_transactions and self._terminal:
            old, _ = self._terminal.popitem(last=False)
            del self._tx[old]
        if len(self._tx) >= self.max_transactions:
            raise OverflowError("transaction table full")
        self._tx[tx.key] = tx
        self.schedule(tx)

    def schedule(self, tx: Transaction) -> None:
        if tx.state not in TERMINAL:
            heapq.heappush(self._heap, (tx.deadline, tx.key))

    def ended(self, tx: Transaction, now: int) -> None:
        """Record that ``tx`` reached a terminal state."""
        tx.ended_at = now
        self._terminal[tx.key] = now

    def next_deadline(self) -> int | None:
        heap = self._heap
        while heap:
            deadline, key = heap[0]
            tx = self._tx.get(key)
            if tx is None or tx.state in TERMINAL or tx.deadline != deadline:
                heapq.heappop(heap)
                continue
            return deadline
        return None

    def due(self, now: int) -> list[Transaction]:
        """Live transactions whose deadline is at or before ``now``, earliest first."""
        out = []
        heap = self._heap
        while True:
            deadline = self.next_deadline()
            if deadline is None or deadline > now:
                break
            _, key = heapq.heappop(heap)
            out.append(self._tx[key])
        return out

    def purge(self, now: int) -> None:
        """Drop terminal transactions older than the retention time [LIF-008]."""
        horizon = now - self.retention_us
        term = self._terminal
        while term:
            key, ended = next(iter(term.items()))
            if ended > horizon:
                break
            del term[key]
            self._tx.pop(key, None)
