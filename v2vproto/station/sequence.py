"""Per-sender sequence numbers with wrap-around [SEQ-001]..[SEQ-004].

Sequence numbers are 16-bit serial numbers (RFC 1982 style, half range):
``a`` is newer than ``b`` when ``0 < (a - b) mod 65536 < 32768``.  At exactly
half the range neither is newer, so such a number is never "newer" [SEQ-001].

:class:`SequenceTracker` remembers, per (sender, message class), the last
sequence number and generation time the station accepted, for at most
``max_senders`` entries and forgets a sender after ``memory_us`` of silence
[SEQ-004].
"""

from __future__ import annotations

from collections import OrderedDict

__all__ = ["HALF_RANGE", "SEQ_MODULUS", "SequenceTracker", "seq_newer"]

SEQ_MODULUS = 1 << 16
HALF_RANGE = SEQ_MODULUS >> 1


def seq_newer(a: int, b: int) -> bool:
    """Whether sequence number ``a`` is newer than ``b`` [SEQ-001]."""
    d = (a - b) % SEQ_MODULUS
    return 0 < d < HALF_RANGE


class SequenceTracker:
    """Last accepted (sequence, generation time) per (sender, class)."""

    def __init__(self, memory_us: int, max_senders: int) -> None:
        self.memory_us = memory_us
        self.max_entries = 2 * max_senders  # one per class
        # (sender, kind) -> (sequence, generation time µs, last heard µs); oldest first
        self._last: OrderedDict[tuple[int, str], tuple[int, int, int]] = OrderedDict()

    def __len__(self) -> int:
        return len(self._last)

    def last(self, sender: int, kind: str) -> tuple[int, int] | None:
        entry = self._last.get((sender, kind))
        return None if entry is None else (entry[0], entry[1])

    def coordination_in_order(self, sender: int, seq: int) -> bool:
        """A coordination message must be newer than the last one accepted [SEQ-002]."""
        entry = self._last.get((sender, "coordination"))
        return entry is None or seq_newer(seq, entry[0])

    def beacon_is_newer(self, sender: int, seq: int, generation_time: int) -> bool:
        """A beacon updates belief only when newer in sequence and in time [SEQ-003]."""
        entry = self._last.get((sender, "beacon"))
        return entry is None or (seq_newer(seq, entry[0]) and generation_time > entry[1])

    def record(self, sender: int, kind: str, seq: int, generation_time: int, now: int) -> None:
        key = (sender, kind)
        self._last[key] = (seq, generation_time, now)
        self._last.move_to_end(key)
        while len(self._last) > self.max_entries:
            self._last.popitem(last=False)

    def purge(self, now: int) -> None:
        """Forget senders silent for longer than the memory [SEQ-004]."""
        horizon = now - self.memory_us
        last = self._last
        while last:
            key, entry = next(iter(last.items()))
            if entry[2] >= horizon:
                break
            del last[key]
