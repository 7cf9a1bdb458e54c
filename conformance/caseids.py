"""Conformance case IDs: ``<RULE>-<suffix>`` (spec/iut-protocol.md IUT-021).

The rule is the spec rule the case is mainly about (its first rule); the
suffix numbers that rule's cases in bijective base 26 over the lower-case
letters: ``a`` is 1, ``z`` is 26, then ``aa`` (27), ``ab``, ... ``az``,
``ba``, ... ``zz`` (702), ``aaa``, ... .  Every string of lower-case letters
is the one spelling of exactly one number, so the scheme never runs out and
every one-letter ID written before it was widened keeps its meaning.

IDs are ordered by rule, then by the suffix's number (:func:`sort_key`):
``PKI-001-z`` comes before ``PKI-001-aa``, which plain string order gets
wrong.  :class:`CaseIds` is the one helper the case builders number their
cases with; :func:`check_case_ids` is the catalog's check of the whole list.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping

__all__ = [
    "CASE_ID",
    "CaseIdError",
    "CaseIds",
    "WITHDRAWN",
    "case_id",
    "check_case_ids",
    "is_case_id",
    "parse_case_id",
    "sort_key",
    "suffix",
    "suffix_number",
]

#: a well-formed case ID: the rule, then the suffix [IUT-021]
CASE_ID = re.compile(r"([A-Z]{2,4}-\d{3})-([a-z]+)")

#: IDs of withdrawn cases: never handed out again, and counted as used
WITHDRAWN: frozenset[str] = frozenset()

_LETTERS = 26


class CaseIdError(ValueError):
    """A malformed case ID or suffix, or an allocator with no ID left."""


def suffix(n: int) -> str:
    """The suffix numbered ``n`` (1 -> ``a``, 26 -> ``z``, 27 -> ``aa``)."""
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise CaseIdError(f"a case suffix is numbered from 1, not {n!r} [IUT-021]")
    out = []
    while n:
        n, r = divmod(n - 1, _LETTERS)
        out.append(chr(ord("a") + r))
    return "".join(reversed(out))


def suffix_number(s: str) -> int:
    """The number of suffix ``s`` (``a`` -> 1, ``z`` -> 26, ``aa`` -> 27)."""
    if not isinstance(s, str) or not re.fullmatch(r"[a-z]+", s):
        raise CaseIdError(f"a case suffix is one or more lower-case letters, not {s!r} [IUT-021]")
    n = 0
    for ch in s:
        n = n * _LETTERS + (ord(ch) - ord("a") + 1)
    return n


def case_id(rule: str, n: int) -> str:
    """The ID of case number ``n`` of ``rule``."""
    cid = f"{rule}-{suffix(n)}"
    if not CASE_ID.fullmatch(cid):
        raise CaseIdError(f"{rule!r} is not a rule ID (two to four capitals, a hyphen, three digits) [IUT-021]")
    return cid


def parse_case_id(cid: str) -> tuple[str, int]:
    """``(rule, number)`` of a case ID; :class:`CaseIdError` when malformed."""
    m = CASE_ID.fullmatch(cid) if isinstance(cid, str) else None
    if not m:
        raise CaseIdError(f"{cid!r} is not a case ID (<RULE>-<letters>, e.g. RPL-001-a or PKI-001-aa) [IUT-021]")
    return m.group(1), suffix_number(m.group(2))


def is_case_id(text: str) -> bool:
    """Whether ``text`` is a well-formed case ID."""
    return isinstance(text, str) and CASE_ID.fullmatch(text) is not None


def sort_key(cid: str) -> tuple[str, int, str]:
    """The scheme's order: by rule, then by suffix number (``z`` < ``aa``).
    A string that is not a case ID sorts by itself, after its rule's IDs."""
    try:
        rule, n = parse_case_id(cid)
    except CaseIdError:
        return (str(cid), 0, str(cid))
    return (rule, n, "")


class CaseIds:
    """Hands out the next free case ID of a rule [IUT-021].

    Each rule starts at ``first[rule]`` (the first suffix free when the
    calling module was written; ``default`` for the others) and goes up
    through the scheme (``y``, ``z``, ``aa``, ``ab``, ...), skipping the IDs in
    ``taken``, the withdrawn ones and those it already gave, so it never runs
    out.  ``downward=True`` is the older modules' way of taking letters from
    ``z`` down; it keeps their IDs as they were and stops, with an error, at
    ``a``: new cases number upward.
    """

    def __init__(self, first: Mapping[str, str] | None = None, *, default: str = "a", downward: bool = False, taken: Iterable[str] = ()) -> None:
        self._next = {rule: suffix_number(s) for rule, s in (first or {}).items()}
        self._default = suffix_number(default)
        self._step = -1 if downward else 1
        self._taken = set(taken) | set(WITHDRAWN)

    def start_at(self, rule: str, s: str) -> None:
        """Number ``rule``'s next cases from suffix ``s`` on."""
        self._next[rule] = suffix_number(s)

    def __call__(self, rule: str) -> str:
        n = self._next.get(rule, self._default)
        while True:
            if n < 1:
                raise CaseIdError(f"no case ID left below {rule}-a for this module's downward numbering; number new cases upward [IUT-021]")
            cid = case_id(rule, n)
            n += self._step
            if cid not in self._taken:
                break
        self._next[rule] = n
        self._taken.add(cid)
        return cid


def check_case_ids(ids: Iterable[str], withdrawn: Iterable[str] = WITHDRAWN) -> list[str]:
    """What is wrong with a catalog's IDs, in catalog order (empty: nothing).

    Every ID is well formed and unique, and a rule's IDs past ``z`` follow
    the scheme: they appear only once ``a`` to ``z`` are all in use (by a
    case or a withdrawn ID) and, in catalog order, are ``aa``, ``ab``, ...
    with none skipped, as :class:`CaseIds` hands them out."""
    problems: list[str] = []
    seen: set[str] = set()
    used: dict[str, set[int]] = {}
    long_form: dict[str, list[tuple[int, str]]] = {}
    for cid in ids:
        try:
            rule, n = parse_case_id(cid)
        except CaseIdError as exc:
            problems.append(str(exc))
            continue
        if cid in seen:
            problems.append(f"duplicate case ID {cid} [IUT-021]")
            continue
        seen.add(cid)
        used.setdefault(rule, set()).add(n)
        if n > _LETTERS:
            long_form.setdefault(rule, []).append((n, cid))
    for cid in withdrawn:
        rule, n = parse_case_id(cid)
        used.setdefault(rule, set()).add(n)
    for rule, entries in long_form.items():
        free = [suffix(k) for k in range(1, _LETTERS + 1) if k not in used[rule]]
        if free:
            problems.append(f"{entries[0][1]}: {rule} still has {', '.join(free)} free; an ID past {rule}-z comes only after them [IUT-021]")
        for i, (n, cid) in enumerate(entries):
            want = case_id(rule, _LETTERS + 1 + i)
            if cid != want:
                problems.append(f"{cid}: the next ID of {rule} past z is {want} (catalog order) [IUT-021]")
                break
    return problems
