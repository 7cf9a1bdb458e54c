"""The replay cache [RPL-001]..[RPL-004]: bounded in time and per sender.

A frame's replay key is (sender station ID, message class, envelope
generation time in µs, sequence number).  An exact retransmission has the
key of the original, so one check covers both.  The key is checked before the
signature is verified and recorded once the frame is known authentic and
bound to its sender, whatever its verdict, so a forged frame cannot poison
the cache and a refused authentic frame cannot be accepted later as a copy
[RPL-002].

Memory is bounded three ways and never grows with the length of a trace:

* time: an entry is dropped once its generation time is older than
  ``window_us`` (at least every maximum age, so a frame relevance would still
  let through is still remembered) [RPL-003];
* per sender: at most ``per_sender`` entries; when more are needed the oldest
  are dropped and the sender's *floor* is raised to the newest generation
  time dropped: a later frame of that sender generated at or before its floor
  is treated as a replay (conservatively) [RPL-004];
* senders: at most ``max_senders``; evicting one raises a global floor for
  senders the cache does not know, the same way [RPL-004].
"""

from __future__ import annotations

from collections import OrderedDict

__all__ = ["ReplayCache"]

_Key = tuple[str, int, int]  # (kind, generation time µs, sequence)


class _SenderMemory:
    __slots__ = ("keys", "floor", "newest")

    def __init__(self) -> None:
        self.keys: dict[_Key, int] = {}
        self.floor = -1
        self.newest = -1


class ReplayCache:
    """Seen-before keys, bounded by time, per sender and in senders."""

    def __init__(self, window_us: int, per_sender: int, max_senders: int) -> None:
        self.window_us = window_us
        self.per_sender = per_sender
        self.max_senders = max_senders
        self._senders: OrderedDict[int, _SenderMemory] = OrderedDict()
        self._global_floor = -1

    # -- queries ---------------------------------------------------------------

    def __len__(self) -> int:
        """Entries held, all senders together."""
        return sum(len(m.keys) for m in self._senders.values())

    @property
    def sender_count(self) -> int:
        return len(self._senders)

    def check(self, sender: int, kind: str, generation_time: int, seq: int) -> str | None:
        """The rule a frame breaks as a replay, or None when it is new."""
        mem = self._senders.get(sender)
        if mem is None:
            return "RPL-004" if generation_time <= self._global_floor else None
        if generation_time <= mem.floor:
            return "RPL-004"
        if (kind, generation_time, seq) in mem.keys:
            return "RPL-001"
        return None

    # -- updates ---------------------------------------------------------------

    def record(self, sender: int, kind: str, generation_time: int, seq: int, now: int) -> None:
        """Remember a frame's key (when: [RPL-002])."""
        senders = self._senders
        mem = senders.get(sender)
        if mem is None:
            mem = senders[sender] = _SenderMemory()
            if len(senders) > self.max_senders:
                _, evicted = senders.popitem(last=False)
                self._global_floor = max(self._global_floor, evicted.newest)
        else:
            senders.move_to_end(sender)
        mem.keys[(kind, generation_time, seq)] = generation_time
        if generation_time > mem.newest:
            mem.newest = generation_time
        if len(mem.keys) > self.per_sender:
            self._shrink(mem, now)

    def _shrink(self, mem: _SenderMemory, now: int) -> None:
        horizon = now - self.window_us
        keys = {k: g for k, g in mem.keys.items() if g >= horizon}
        if len(keys) > self.per_sender:
            ordered = sorted(keys.items(), key=lambda kv: kv[1])
            drop = len(ordered) - self.per_sender * 3 // 4
            mem.floor = max(mem.floor, ordered[drop - 1][1])
            keys = {k: g for k, g in ordered[drop:] if g > mem.floor}
        mem.keys = keys

    def purge(self, now: int) -> None:
        """Drop every entry older than the window [RPL-003]."""
        horizon = now - self.window_us
        for sender in list(self._senders):
            mem = self._senders[sender]
            if mem.newest < horizon:
                del self._senders[sender]
            elif any(g < horizon for g in mem.keys.values()):
                mem.keys = {k: g for k, g in mem.keys.items() if g >= horizon}
        if self._global_floor < horizon:
            self._global_floor = -1
