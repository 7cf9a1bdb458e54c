"""The transaction lifecycle as data [LIF-001]..[LIF-008].

Rules (spec/station.md, "Lifecycle"):

* A transaction starts with its initiator's PROPOSE, becomes COMMITTED when
  every other participant (every *responder*) has sent COMMIT, and ends with a
  participant's CLEAR.  ABORT ends it from PROPOSED or COMMITTED.
* Only participants commit, abort or clear; an initiator's consent is its
  PROPOSE, so it does not COMMIT.
* A proposal without every answer times out (``TIMEOUT``); a commitment ends
  at the end of its validity window (``VALIDITY_END``): both go to EXPIRED.
* ABORTED, CLEARED and EXPIRED are terminal and absorb every input.

:data:`TRANSITIONS` maps ``(state, (input, role))`` to the next state; a pair
that is not a key is a protocol error (:class:`LifecycleError`), and the state
does not change.  :func:`transition` is the only code that reads the table.
"""

from __future__ import annotations

import enum

from ..errors import RuleError
from ..reasons import Reason

__all__ = [
    "TERMINAL",
    "TRANSITIONS",
    "LifecycleError",
    "Role",
    "TxInput",
    "TxState",
    "input_for",
    "transition",
]


class _Enum(enum.Enum):
    # Enum's own __hash__ is a Python-level function (the hash of the name); the
    # transition table is read with tuples of these members on every coordination
    # frame and timer, so they hash by identity, in C.  Members are singletons
    # that compare by identity, so the two agree.
    __hash__ = object.__hash__


class TxState(_Enum):
    NONE = "NONE"  # no transaction with this key is known
    PROPOSED = "PROPOSED"
    COMMITTED = "COMMITTED"
    ABORTED = "ABORTED"
    CLEARED = "CLEARED"
    EXPIRED = "EXPIRED"


class TxInput(_Enum):
    PROPOSE = "propose"
    COMMIT = "commit"
    ABORT = "abort"
    CLEAR = "clear"
    TIMEOUT = "timeout"  # local timer: the proposal was not answered in time
    VALIDITY_END = "validity-end"  # local timer: the commitment's window ended


class Role(_Enum):
    """The role of the station an input comes from, in this transaction."""

    INITIATOR = "initiator"
    RESPONDER = "responder"  # a participant that has not committed, other responders outstanding
    FINAL_RESPONDER = "final-responder"  # the last responder that has not committed
    COMMITTED_RESPONDER = "committed-responder"  # a responder that has committed already
    OUTSIDER = "outsider"  # not a participant
    TIMER = "timer"  # the station's own clock


S, I, R = TxState, TxInput, Role

#: Terminal states absorb: no key of TRANSITIONS starts from one [LIF-007].
TERMINAL = frozenset({S.ABORTED, S.CLEARED, S.EXPIRED})

#: (state, (input, role)) -> next state.
TRANSITIONS: dict[tuple[TxState, tuple[TxInput, Role]], TxState] = {
    (S.NONE, (I.PROPOSE, R.INITIATOR)): S.PROPOSED,
    (S.PROPOSED, (I.COMMIT, R.RESPONDER)): S.PROPOSED,
    (S.PROPOSED, (I.COMMIT, R.FINAL_RESPONDER)): S.COMMITTED,
    (S.PROPOSED, (I.ABORT, R.INITIATOR)): S.ABORTED,
    (S.PROPOSED, (I.ABORT, R.RESPONDER)): S.ABORTED,
    (S.PROPOSED, (I.ABORT, R.FINAL_RESPONDER)): S.ABORTED,
    (S.PROPOSED, (I.ABORT, R.COMMITTED_RESPONDER)): S.ABORTED,
    (S.PROPOSED, (I.TIMEOUT, R.TIMER)): S.EXPIRED,
    (S.COMMITTED, (I.ABORT, R.INITIATOR)): S.ABORTED,
    (S.COMMITTED, (I.ABORT, R.COMMITTED_RESPONDER)): S.ABORTED,
    (S.COMMITTED, (I.CLEAR, R.INITIATOR)): S.CLEARED,
    (S.COMMITTED, (I.CLEAR, R.COMMITTED_RESPONDER)): S.CLEARED,
    (S.COMMITTED, (I.VALIDITY_END, R.TIMER)): S.EXPIRED,
}


class LifecycleError(RuleError):
    """A (state, input, role) that is not in the table: ``(reason, rule, detail)``."""


def _refusal(state: TxState, inp: TxInput, role: Role) -> LifecycleError:
    """The reason a missing key is reported with: the most specific one."""
    what = f"{inp.value} by {role.value} in {state.value}"
    if inp is I.PROPOSE and state is not S.NONE:
        return LifecycleError(Reason.TRANSACTION_ID_REUSED, "LIF-008", what)
    if role is R.OUTSIDER:
        return LifecycleError(Reason.NOT_A_PARTICIPANT, "LIF-003", what)
    if state is S.NONE:
        return LifecycleError(Reason.UNKNOWN_TRANSACTION, "LIF-002", what)
    if state is S.EXPIRED:
        return LifecycleError(Reason.TRANSACTION_EXPIRED, "LIF-006", what)
    if state in TERMINAL:
        return LifecycleError(Reason.INVALID_LIFECYCLE_TRANSITION, "LIF-007", what)
    return LifecycleError(Reason.INVALID_LIFECYCLE_TRANSITION, "LIF-001", what)


def transition(state: TxState, inp: TxInput, role: Role) -> TxState:
    """The next state, or :class:`LifecycleError` when the table has no such key."""
    try:
        return TRANSITIONS[(state, (inp, role))]
    except KeyError:
        raise _refusal(state, inp, role) from None


_INPUTS = {"propose": I.PROPOSE, "commit": I.COMMIT, "abort": I.ABORT, "clear": I.CLEAR}


def input_for(lifecycle: str) -> TxInput:
    """The table input of a message's ``lifecycle`` field."""
    return _INPUTS[lifecycle]
