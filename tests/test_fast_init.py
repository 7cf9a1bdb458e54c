"""The faster ``__init__`` of the per-frame frozen dataclasses builds exactly
what the dataclass's own ``__init__`` builds (v2vproto._frozen)."""

from __future__ import annotations

import dataclasses
import inspect
import pickle

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2vproto import _frozen
from v2vproto.reasons import Outcome, Reason
from v2vproto.security import envelope
from v2vproto.station import neighbors, verdict

CLASSES = [
    verdict.Verdict,
    verdict.NeighborUpdated,
    verdict.NeighborExpired,
    verdict.InteractionProposed,
    verdict.ResponderCommitted,
    verdict.InteractionCommitted,
    verdict.InteractionAborted,
    verdict.InteractionCleared,
    verdict.InteractionExpired,
    neighbors.NeighborEntry,
    envelope.SignedFrame,
    envelope.SignatureValue,
    envelope.Location,
]

values = st.one_of(st.integers(), st.text(max_size=4), st.binary(max_size=4), st.none(), st.sampled_from(list(Outcome)), st.sampled_from(list(Reason)))


def _reference(cls: type, args: tuple, kwargs: dict) -> object:
    obj = object.__new__(cls)
    cls.__dataclass_init__(obj, *args, **kwargs)
    return obj


def _state(obj: object) -> dict:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


@pytest.mark.rule("RCV-002")
@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_signature_is_the_dataclass_one(cls: type) -> None:
    assert cls.__init__ is not cls.__dataclass_init__
    fast, ref = inspect.signature(cls.__init__), inspect.signature(cls.__dataclass_init__)
    assert [(p.name, p.default, p.kind) for p in fast.parameters.values()] == [
        (p.name, p.default, p.kind) for p in ref.parameters.values()
    ]


@pytest.mark.rule("RCV-002")
@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_same_values_positional_keyword_and_defaults(cls: type, data: st.DataObject) -> None:
    fields = dataclasses.fields(cls)
    required = [f for f in fields if f.default is dataclasses.MISSING]
    n = data.draw(st.integers(len(required), len(fields)))
    chosen = [data.draw(values) for _ in range(n)]
    by_keyword = data.draw(st.booleans())
    if by_keyword:
        args, kwargs = (), {f.name: v for f, v in zip(fields, chosen)}
    else:
        args, kwargs = tuple(chosen), {}
    fast, ref = cls(*args, **kwargs), _reference(cls, args, kwargs)
    assert type(fast) is cls
    assert _state(fast) == _state(ref)
    assert fast == ref and repr(fast) == repr(ref)
    assert pickle.loads(pickle.dumps(fast)) == fast
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(fast, fields[0].name, 1)
    if fields:
        changed = dataclasses.replace(fast, **{fields[0].name: 7})
        assert getattr(changed, fields[0].name) == 7


@pytest.mark.rule("RCV-002")
@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_wrong_arguments_fail_as_the_dataclass_does(cls: type) -> None:
    for args, kwargs in (((), {}), (tuple(range(len(dataclasses.fields(cls)) + 1)), {}), ((), {"no_such_field": 1})):
        with pytest.raises(TypeError) as fast_err:
            cls(*args, **kwargs)
        with pytest.raises(TypeError):
            _reference(cls, args, kwargs)
        assert "__init__()" in str(fast_err.value)


@pytest.mark.rule("RCV-002")
def test_classes_it_cannot_rebuild_exactly_are_left_alone() -> None:
    @dataclasses.dataclass(frozen=True)
    class WithFactory:
        items: list = dataclasses.field(default_factory=list)

    @dataclasses.dataclass(frozen=True)
    class WithPostInit:
        a: int

        def __post_init__(self) -> None:
            object.__setattr__(self, "a", self.a + 1)

    for cls in (WithFactory, WithPostInit):
        init = cls.__init__
        assert _frozen.fast_init(cls).__init__ is init
    assert WithPostInit(1).a == 2
