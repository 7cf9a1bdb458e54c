"""A faster ``__init__`` for the frozen dataclasses the receive path builds per frame.

A frozen dataclass's generated ``__init__`` stores each field through
``object.__setattr__`` (a global look-up, an attribute look-up and a call per
field): a 15-field :class:`~v2vproto.station.verdict.Verdict` costs about
4 µs to build, which the station paid on every frame.  :func:`fast_init`
replaces only that ``__init__`` with one of the same signature (the same
parameters, order and defaults) that stores each field straight through the
class's slot descriptor (``slots=True``) or into the instance ``__dict__``
(without slots): about a third of the cost.  Everything else stays the
dataclass's own: ``fields``, ``replace``, ``asdict``, equality, hashing,
``repr``, pickling and the frozen ``__setattr__``.

The dataclass's own ``__init__`` is kept as ``__dataclass_init__`` so that a
test can build every value both ways and compare them
(``tests/test_fast_init.py``).  A class the helper cannot rebuild exactly
(``__post_init__``, a ``default_factory``, ``InitVar`` or ``init=False``
fields) is returned unchanged.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

__all__ = ["fast_init"]

T = TypeVar("T")


def fast_init(cls: type[T]) -> type[T]:
    """Give the frozen dataclass ``cls`` a faster, equivalent ``__init__`` (see the module doc)."""
    if not dataclasses.is_dataclass(cls) or hasattr(cls, "__post_init__"):
        return cls
    fields = dataclasses.fields(cls)
    if any(not f.init or f.default_factory is not dataclasses.MISSING for f in fields):
        return cls
    if len(fields) != len(cls.__dataclass_fields__):  # type: ignore[attr-defined]
        return cls  # InitVar / ClassVar pseudo-fields
    namespace: dict[str, Any] = {}
    params = []
    for i, f in enumerate(fields):
        if f.default is dataclasses.MISSING:
            params.append(f.name)
        else:
            namespace[f"_d{i}"] = f.default
            params.append(f"{f.name}=_d{i}")
    slotted = "__slots__" in cls.__dict__
    if slotted:
        for i, f in enumerate(fields):
            namespace[f"_s{i}"] = cls.__dict__[f.name].__set__
        body = [f"    _s{i}(self, {f.name})" for i, f in enumerate(fields)]
    else:
        body = ["    d = self.__dict__"] + [f"    d[{f.name!r}] = {f.name}" for f in fields]
    source = f"def __init__(self, {', '.join(params)}):\n" + "\n".join(body or ["    pass"]) + "\n"
    exec(compile(source, f"<fast_init {cls.__qualname__}>", "exec"), namespace)  # noqa: S102 -- our own generated code
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__module__ = cls.__module__
    init.__doc__ = cls.__init__.__doc__
    cls.__dataclass_init__ = cls.__init__  # type: ignore[attr-defined]
    cls.__init__ = init  # type: ignore[misc]
    return cls
