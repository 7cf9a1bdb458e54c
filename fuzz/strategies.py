"""Hypothesis strategies derived from the ASN.1 schema, not hand-listed fields.

The walker reads the codec-independent description that
``asn1tools.parse_files`` gives of the codec's modules (modules -> types with
``type``, ``members``, ``restricted-to``, ``size``, ``values``, ``named-bits``,
``optional``, ``default``, ``element``, imports, value assignments...) and
turns every named type into a strategy of *valid* values in asn1tools' value
forms, so a schema change is fuzzed without editing this file.

Public API::

    from fuzz.strategies import values_for, coverage, normalize, Options

    values_for(codec, "TacticalBeacon")        # SearchStrategy of valid values
    values_for(codec, "V2V-Tactical.Waypoint")  # qualified name, when ambiguous
    coverage(codec)                             # {type: TypeCoverage} -- what is
                                                # generated, what is skipped, why
    normalize(codec, "TacticalBeacon", value)   # canonical form for equality

Value forms (asn1tools): SEQUENCE/SET = dict (absent OPTIONAL/DEFAULT members
left out), SEQUENCE OF/SET OF = list, CHOICE = ``(alternative, value)``,
ENUMERATED = ``str``, BIT STRING = ``(bytes, number_of_bits)`` with unused
bits zero, OCTET STRING = ``bytes``, NULL = ``None``, open type = encoded
``bytes``.

What is generated
  INTEGER (unions of ranges, single values, MIN/MAX, value references, named
  numbers mixed in, range boundaries biased), BOOLEAN, NULL, ENUMERATED (root
  and extension values), BIT STRING (SIZE sets, named bits), OCTET STRING
  (fixed and ranged SIZE), character strings (IA5, Visible, Printable,
  Numeric, UTF8, BMP, Universal; SIZE and FROM), SEQUENCE/SET (OPTIONAL,
  DEFAULT, extension additions and ``[[ ]]`` version groups, a second root
  after the extension markers, WITH COMPONENTS PRESENT/ABSENT), SEQUENCE OF /
  SET OF (SIZE), CHOICE (root and extension alternatives, groups), OBJECT
  IDENTIFIER, REAL, information-object class fields (value fields by their
  declared type, open types as opaque bytes), parameterized type
  instantiations, tagged types, and recursive types (bounded recursion).

Constraints are intersected along a reference chain: ``version Uint8 (3)``
generates only 3, ``Latitude ::= NinetyDegreeInt`` keeps the referenced range.
Extensible constraints (``(0..10, ...)``) generate root values (and listed
extension values); values outside a root that is merely extensible are for
the decoder fuzzing, not for the valid-value strategies.

Additions follow the ASN.1 version model that asn1tools implements: a value
carries the additions of some version ``k`` -- every mandatory addition up to
``k`` present, optional ones free, nothing after ``k``.

What is skipped (see :func:`coverage` for the reasons per type): parameterized
type *definitions* (their instantiations are generated), time types, ANY,
EMBEDDED PDV/EXTERNAL and any construct the walker does not know.  An
alternative, OPTIONAL member or extension addition that cannot be generated is
left out of the values and reported as a partial-coverage note; a mandatory
member that cannot be generated makes the whole type skipped.

Later fuzzing (station properties, the lifecycle state machine, fuzzing an
IUT) reuses :func:`values_for` for message fields and the profiles in
``fuzz/conftest.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Callable, Iterable

import asn1tools
from hypothesis import strategies as st

__all__ = [
    "Options",
    "Schema",
    "TypeCoverage",
    "Unsupported",
    "coverage",
    "normalize",
    "options_for",
    "schema_for",
    "type_names",
    "values_for",
]

# -- Options -------------------------------------------------------------------


@dataclass(frozen=True)
class Options:
    """Bounds for what is unbounded in the schema (and the recursion depth)."""

    #: INTEGER with no upper/lower bound: values stay within +-2**int_bits.
    int_bits: int = 72
    #: OCTET STRING / character string / BIT STRING octets with no upper SIZE bound.
    max_octets: int = 40
    #: SEQUENCE OF / SET OF with no upper SIZE bound.
    max_items: int = 4
    #: How many times a type may re-enter itself on one path before the walker
    #: forces the shortest way out (OPTIONAL absent, minimum SIZE, a
    #: non-recursive CHOICE alternative).
    max_recursion: int = 2
    #: Generate values of every version (a prefix of the extension additions).
    #: False: all additions or none -- set for OER, where asn1tools writes a
    #: wrong presence bitmap for a prefix (fuzz/test_known_issues.py).
    addition_versions: bool = True


DEFAULT_OPTIONS = Options()

# -- Errors and coverage ---------------------------------------------------------


class Unsupported(Exception):
    """A construct the walker cannot generate values for (with the reason)."""


class _Infeasible(Unsupported):
    """No finite value exists on this path (mandatory recursion)."""


@dataclass
class TypeCoverage:
    """How completely one named type is generated."""

    name: str
    module: str
    #: "full", "partial" (some alternative / optional member left out) or "skipped".
    status: str
    reasons: list[str] = field(default_factory=list)


# -- Schema: parse_files output with reference resolution -------------------------

_BUILTIN_STRINGS = {
    "IA5String": "".join(chr(c) for c in range(128)),
    "VisibleString": "".join(chr(c) for c in range(32, 127)),
    "ISO646String": "".join(chr(c) for c in range(32, 127)),
    "PrintableString": "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789 '()+,-./:=?",
    "NumericString": "0123456789 ",
}
_UNICODE_STRINGS = {"UTF8String": 0x10FFFF, "UniversalString": 0x10FFFF, "BMPString": 0xFFFF}
_BUILTINS = {
    "INTEGER",
    "BOOLEAN",
    "NULL",
    "ENUMERATED",
    "BIT STRING",
    "OCTET STRING",
    "SEQUENCE",
    "SET",
    "SEQUENCE OF",
    "SET OF",
    "CHOICE",
    "OBJECT IDENTIFIER",
    "RELATIVE-OID",
    "REAL",
    "OpenType",
    *_BUILTIN_STRINGS,
    *_UNICODE_STRINGS,
}
_NOT_GENERATED = {
    "UTCTime": "time type (asn1tools uses datetime objects; not generated yet)",
    "GeneralizedTime": "time type (asn1tools uses datetime objects; not generated yet)",
    "DATE": "time type (not generated yet)",
    "TIME-OF-DAY": "time type (not generated yet)",
    "DATE-TIME": "time type (not generated yet)",
    "DURATION": "time type (not generated yet)",
    "TIME": "time type (not generated yet)",
    "ANY": "ANY has no schema to generate from",
    "ANY DEFINED BY": "ANY has no schema to generate from",
    "EXTERNAL": "EXTERNAL is not generated",
    "EMBEDDED PDV": "EMBEDDED PDV is not generated",
    "CHARACTER STRING": "unrestricted CHARACTER STRING is not generated",
    "GeneralString": "character set not modelled",
    "GraphicString": "character set not modelled",
    "TeletexString": "character set not modelled",
    "T61String": "character set not modelled",
    "VideotexString": "character set not modelled",
    "ObjectDescriptor": "character set not modelled",
}
#: Keys of a type description that constrain or describe it; anything else in
#: a description is reported as ignored.
_KNOWN_KEYS = {
    "type",
    "name",
    "members",
    "element",
    "values",
    "restricted-to",
    "size",
    "named-bits",
    "named-numbers",
    "optional",
    "default",
    "tag",
    "with-components",
    "from",
    "parameters",
    "actual-parameters",
    "table",
}


class Schema:
    """The parse_files view of a set of modules, with cross-module resolution."""

    def __init__(self, files: Iterable[str]) -> None:
        self.files = tuple(str(f) for f in files)
        self.modules: dict[str, dict[str, Any]] = asn1tools.parse_files(list(self.files))

    def named_types(self) -> list[tuple[str, str]]:
        """Every (module, type name) defined, in module order."""
        return [(m, t) for m, mod in self.modules.items() for t in mod["types"]]

    def find(self, name: str) -> tuple[str, str]:
        """(module, type) for ``Type`` or ``Module.Type``."""
        if name.count(".") == 1 and name.split(".")[0] in self.modules:
            module, type_name = name.split(".")
            if type_name in self.modules[module]["types"]:
                return module, type_name
        hits = [m for m, mod in self.modules.items() if name in mod["types"]]
        if not hits:
            raise KeyError(f"no ASN.1 type {name!r} in {', '.join(self.modules)}")
        return hits[0], name

    def _lookup(self, module: str, name: str, kind: str, seen: frozenset = frozenset()) -> tuple[str, Any]:
        mod = self.modules[module]
        if name in mod[kind]:
            return module, mod[kind][name]
        for source, names in mod.get("imports", {}).items():
            if name in names and source in self.modules and (source, name) not in seen:
                return self._lookup(source, name, kind, seen | {(source, name)})
        raise Unsupported(f"{kind[:-1]} {name!r} is not defined in or imported into {module}")

    def resolve_type(self, module: str, name: str) -> tuple[str, dict[str, Any]]:
        return self._lookup(module, name, "types")

    def resolve_value(self, module: str, ref: Any) -> Any:
        """A constraint bound: int, 'MIN'/'MAX' (as None), or a value reference."""
        if isinstance(ref, (int, float)) or ref is None:
            return ref
        if ref in ("MIN", "MAX"):
            return None
        if isinstance(ref, str):
            try:
                return int(ref)
            except ValueError:
                pass
            _, value = self._lookup(module, ref, "values")
            return self.resolve_value(module, value["value"])
        raise Unsupported(f"constraint bound {ref!r} is not understood")

    def object_class_field(self, module: str, ref: str) -> dict[str, Any]:
        """The member description of ``CLASS.&field``."""
        cls, _, fld = ref.partition(".")
        _, desc = self._lookup(module, cls, "object-classes")
        for member in desc.get("members", []):
            if member and member.get("name") == fld:
                return member
        raise Unsupported(f"class field {ref!r} not found")


@lru_cache(maxsize=None)
def _schema(files: tuple[str, ...]) -> Schema:
    return Schema(files)


def _codec_files(codec: Any) -> tuple[str, ...]:
    files = getattr(codec, "files", None) or getattr(codec, "_files", None)
    if not files:
        raise TypeError(f"{codec!r} does not say which ASN.1 files it compiles")
    return tuple(str(f) for f in files)


def schema_for(codec: Any) -> Schema:
    """The :class:`Schema` of a :class:`v2vproto.codec.Codec` (cached)."""
    return _schema(_codec_files(codec))


def type_names(codec: Any) -> list[str]:
    """Every named type of the codec's modules (qualified if ambiguous)."""
    schema = schema_for(codec)
    counts: dict[str, int] = {}
    for _, t in schema.named_types():
        counts[t] = counts.get(t, 0) + 1
    return [t if counts[t] == 1 else f"{m}.{t}" for m, t in schema.named_types()]


# -- Constraint sets --------------------------------------------------------------

Interval = tuple[Any, Any]  # (lo or None, hi or None), inclusive


def _intervals(schema: Schema, module: str, spec: list[Any], *, root_only: bool = False) -> list[Interval]:
    """Turn ``[(0, 10), 7, None, (20, 30)]`` into intervals (extension part kept
    unless ``root_only``)."""
    out: list[Interval] = []
    for item in spec:
        if item is None:
            if root_only:
                break
            continue
        if isinstance(item, tuple):
            lo, hi = (schema.resolve_value(module, v) for v in item)
        elif isinstance(item, (list, dict)):
            raise Unsupported(f"constraint {item!r} is not understood")
        else:
            lo = hi = schema.resolve_value(module, item)
        out.append((lo, hi))
    return out


def _intersect(a: list[Interval], b: list[Interval]) -> list[Interval]:
    out = []
    for alo, ahi in a:
        for blo, bhi in b:
            lo = blo if alo is None else alo if blo is None else max(alo, blo)
            hi = bhi if ahi is None else ahi if bhi is None else min(ahi, bhi)
            if lo is None or hi is None or lo <= hi:
                out.append((lo, hi))
    return out


# -- The walker -------------------------------------------------------------------


@dataclass(frozen=True)
class _Ctx:
    module: str
    #: Named types on the current path (for recursion counting).
    stack: tuple[tuple[str, str], ...] = ()
    level: int = 0
    minimal: bool = False
    #: Named types on the path since minimal mode started (cycle = no finite value).
    minimal_stack: tuple[tuple[str, str], ...] = ()
    #: Parameter name -> (module, description) of the actual parameter.
    bindings: tuple[tuple[str, tuple[str, Any]], ...] = ()
    where: str = ""


@dataclass
class _Layers:
    """Constraints collected along a chain of type references (outermost first)."""

    restricted: list[list[Interval]] = field(default_factory=list)
    size: list[list[Interval]] = field(default_factory=list)
    alphabet: list[str] = field(default_factory=list)
    named_numbers: dict[str, int] = field(default_factory=dict)
    named_bits: list[tuple[str, int]] = field(default_factory=list)
    with_components: dict[str, str] = field(default_factory=dict)


class _Walker:
    def __init__(self, schema: Schema, options: Options) -> None:
        self.schema = schema
        self.opt = options
        self.notes: list[str] = []
        self._memo: dict[Any, st.SearchStrategy] = {}

    # ---- entry points -----------------------------------------------------------

    def named(self, module: str, name: str, ctx: _Ctx | None = None) -> st.SearchStrategy:
        ctx = ctx or _Ctx(module=module, where=name)
        key = (module, name)
        ctx = self._enter(ctx, key)
        memo_key = (key, ctx.level) if not ctx.bindings and not ctx.minimal else None
        if memo_key in self._memo:
            return self._memo[memo_key]
        _, desc = self.schema.resolve_type(module, name)
        if "parameters" in desc and not ctx.bindings:
            raise Unsupported(f"{name} is a parameterized type definition (its instantiations are generated)")
        strategy = self.describe(desc, _replace(ctx, module=module))
        if memo_key is not None:
            self._memo[memo_key] = strategy
        return strategy

    # ---- descriptions -----------------------------------------------------------

    def describe(self, desc: dict[str, Any], ctx: _Ctx, layers: _Layers | None = None) -> st.SearchStrategy:
        """Strategy for an (anonymous or member) type description in ``ctx.module``."""
        layers = layers or _Layers()
        module = ctx.module
        while True:
            unknown = set(desc) - _KNOWN_KEYS
            if unknown:
                self._note(ctx, f"ignored unknown description keys {sorted(unknown)}")
            self._collect(desc, module, layers)
            type_name = desc["type"]
            binding = dict(ctx.bindings).get(type_name)
            if binding is not None:
                module, desc = binding
                ctx = _replace(ctx, module=module)
                continue
            if type_name in _BUILTINS:
                return self._builtin(type_name, desc, _replace(ctx, module=module), layers)
            if type_name in _NOT_GENERATED:
                raise Unsupported(f"{type_name}: {_NOT_GENERATED[type_name]}")
            if ".&" in type_name:
                member = self.schema.object_class_field(module, type_name)
                desc = {k: v for k, v in member.items() if k != "name"}
                continue
            if "actual-parameters" in desc:
                ref_module, ref_desc = self.schema.resolve_type(module, type_name)
                params = ref_desc.get("parameters", [])
                actual = desc["actual-parameters"]
                if len(params) != len(actual) or not all(isinstance(a, dict) and "type" in a for a in actual):
                    raise Unsupported(f"parameterized {type_name} with non-type parameters")
                bound = tuple((p, (module, a)) for p, a in zip(params, actual))
                ctx = _replace(ctx, module=ref_module, bindings=ctx.bindings + bound)
                module, desc = ref_module, {k: v for k, v in ref_desc.items() if k != "parameters"}
                continue
            if _has_constraints(desc) or layers_nonempty(layers):
                # A reference with its own constraints: walk into the referenced
                # type keeping the layers (recursion counted by name).
                ref_module, ref_desc = self.schema.resolve_type(module, type_name)
                key = (ref_module, type_name)
                if "parameters" in ref_desc and not ctx.bindings:
                    raise Unsupported(f"{type_name} is a parameterized type definition")
                ctx = self._enter(ctx, key)
                module, desc = ref_module, ref_desc
                ctx = _replace(ctx, module=module)
                continue
            ref_module, _ = self.schema.resolve_type(module, type_name)
            return self.named(ref_module, type_name, _replace(ctx, module=module))

    def _enter(self, ctx: _Ctx, key: tuple[str, str]) -> _Ctx:
        if ctx.minimal:
            if key in ctx.minimal_stack:
                raise _Infeasible(f"{key[1]} contains itself on every path (no finite value)")
            return _replace(ctx, minimal_stack=ctx.minimal_stack + (key,), stack=ctx.stack + (key,))
        if key in ctx.stack:
            if ctx.level + 1 > self.opt.max_recursion:
                return _replace(ctx, minimal=True, minimal_stack=(key,), stack=ctx.stack + (key,))
            return _replace(ctx, level=ctx.level + 1, stack=ctx.stack + (key,))
        return _replace(ctx, stack=ctx.stack + (key,))

    def _collect(self, desc: dict[str, Any], module: str, layers: _Layers) -> None:
        if "restricted-to" in desc:
            layers.restricted.append(_intervals(self.schema, module, desc["restricted-to"]))
        if "size" in desc:
            layers.size.append(_intervals(self.schema, module, desc["size"]))
        if "from" in desc:
            layers.alphabet.append(_alphabet(desc["from"]))
        for name, number in (desc.get("named-numbers") or {}).items():
            layers.named_numbers.setdefault(name, self.schema.resolve_value(module, number))
        if desc.get("named-bits") and not layers.named_bits:
            layers.named_bits = [(n, int(self.schema.resolve_value(module, b))) for n, b in desc["named-bits"]]
        for item in desc.get("with-components") or []:
            if isinstance(item, tuple) and len(item) == 2 and item[1] in ("PRESENT", "ABSENT"):
                layers.with_components.setdefault(item[0], item[1])

    def _note_once(self, text: str) -> None:
        if text not in self.notes:
            self.notes.append(text)

    def _note(self, ctx: _Ctx, text: str) -> None:
        note = f"{ctx.where}: {text}" if ctx.where else text
        if note not in self.notes:
            self.notes.append(note)

    # ---- built-in types ---------------------------------------------------------

    def _builtin(self, t: str, desc: dict[str, Any], ctx: _Ctx, layers: _Layers) -> st.SearchStrategy:
        if t == "INTEGER":
            return self._integer(layers)
        if t == "BOOLEAN":
            return st.booleans()
        if t == "NULL":
            return st.none()
        if t == "REAL":
            return st.floats(allow_nan=False, allow_infinity=False, width=64).map(lambda f: 0.0 if f == 0 else f)
        if t in ("OBJECT IDENTIFIER", "RELATIVE-OID"):
            # Arc 2 with a second arc >= 40 (e.g. 2.40) is decoded wrongly by
            # asn1tools (2.40 -> 3.0; fuzz/test_known_issues.py), so it is not generated.
            first = st.tuples(st.integers(0, 2), st.integers(0, 39))
            rest = st.lists(st.integers(0, 2**40), max_size=6)
            if t == "RELATIVE-OID":
                return st.lists(st.integers(0, 2**40), min_size=1, max_size=6).map(lambda a: ".".join(map(str, a)))
            return st.tuples(first, rest).map(lambda fr: ".".join(map(str, (*fr[0], *fr[1]))))
        if t == "ENUMERATED":
            names = [v[0] for v in desc["values"] if v is not None]
            return st.sampled_from(names)
        if t == "OCTET STRING":
            return self._sized(layers, self.opt.max_octets, lambda n: st.binary(min_size=n, max_size=n))
        if t == "BIT STRING":
            return self._bit_string(layers)
        if t in _BUILTIN_STRINGS or t in _UNICODE_STRINGS:
            return self._string(t, layers)
        if t == "OpenType":
            # The content of an open type is an encoding in its own right; the
            # walker does not follow object sets, so any octets stand in for it.
            return st.binary(min_size=1, max_size=self.opt.max_octets)
        if t in ("SEQUENCE", "SET"):
            return self._sequence(desc, ctx, layers)
        if t in ("SEQUENCE OF", "SET OF"):
            return self._sequence_of(desc, ctx, layers)
        if t == "CHOICE":
            return self._choice(desc, ctx)
        raise Unsupported(f"type {t!r} is not generated")

    def _integer(self, layers: _Layers) -> st.SearchStrategy:
        limit = 2**self.opt.int_bits
        allowed: list[Interval] = [(None, None)]
        for layer in layers.restricted:
            if len(layer) > 1:
                # asn1tools checks only the first range of a union such as
                # (1..3 | 10..20) and rejects the others (fuzz/test_known_issues.py).
                self._note_once(f"union constraint {layer}: only its first range is generated (asn1tools)")
                layer = layer[:1]
            allowed = _intersect(allowed, layer)
        if not allowed:
            raise Unsupported("INTEGER constraints have an empty intersection")
        parts = []
        special = set()
        for lo, hi in allowed:
            lo_c = -limit if lo is None else lo
            hi_c = limit if hi is None else hi
            parts.append(st.integers(lo_c, hi_c))
            special.update(v for v in (lo_c, hi_c, lo_c + 1, hi_c - 1, 0) if lo_c <= v <= hi_c)
        special.update(
            v for v in layers.named_numbers.values() if any(_within(v, lo, hi) for lo, hi in allowed)
        )
        return st.one_of(st.sampled_from(sorted(special)), *parts)

    def _size_bounds(self, layers: _Layers, cap: int) -> list[tuple[int, int]]:
        allowed: list[Interval] = [(0, None)]
        for layer in layers.size:
            allowed = _intersect(allowed, layer)
        bounds = []
        for lo, hi in allowed:
            lo = 0 if lo is None else lo
            if hi is None or hi - lo > 4 * cap:
                hi = lo + cap  # a huge or open SIZE range: keep examples small
            bounds.append((lo, hi))
        if not bounds:
            raise Unsupported("SIZE constraints have an empty intersection")
        return bounds

    def _sized(self, layers: _Layers, cap: int, make: Callable[[int], st.SearchStrategy]) -> st.SearchStrategy:
        sizes = st.one_of(*(st.integers(lo, hi) for lo, hi in self._size_bounds(layers, cap)))
        return sizes.flatmap(make)

    def _bit_string(self, layers: _Layers) -> st.SearchStrategy:
        def bits(n: int) -> st.SearchStrategy:
            nbytes = (n + 7) // 8
            if n == 0:
                return st.just((b"", 0))
            return st.integers(0, 2**n - 1).map(lambda v: ((v << (nbytes * 8 - n)).to_bytes(nbytes, "big"), n))

        return self._sized(layers, self.opt.max_octets * 8, bits)

    def _string(self, t: str, layers: _Layers) -> st.SearchStrategy:
        if t in _BUILTIN_STRINGS:
            alphabet: Any = _BUILTIN_STRINGS[t]
            for layer in layers.alphabet:
                alphabet = "".join(c for c in alphabet if c in layer)
            if not alphabet:
                raise Unsupported(f"{t} permitted alphabet is empty")
            chars = st.sampled_from(alphabet)
        else:
            top = _UNICODE_STRINGS[t]
            if layers.alphabet:
                alphabet = layers.alphabet[0]
                for layer in layers.alphabet[1:]:
                    alphabet = "".join(c for c in alphabet if c in layer)
                chars = st.sampled_from(alphabet)
            else:
                chars = st.characters(max_codepoint=top, exclude_categories=("Cs",))
        return self._sized(layers, self.opt.max_octets, lambda n: st.text(chars, min_size=n, max_size=n))

    def _member(self, member: dict[str, Any], ctx: _Ctx) -> st.SearchStrategy:
        desc = {k: v for k, v in member.items() if k not in ("name", "optional", "default")}
        return self.describe(desc, _replace(ctx, where=f"{ctx.where}.{member['name']}" if ctx.where else member["name"]))

    def _sequence(self, desc: dict[str, Any], ctx: _Ctx, layers: _Layers) -> st.SearchStrategy:
        members = desc.get("members", [])
        markers = [i for i, m in enumerate(members) if m is None]
        if len(markers) >= 2:
            root = members[: markers[0]] + members[markers[1] + 1 :]
            additions = members[markers[0] + 1 : markers[1]]
        elif markers:
            root, additions = members[: markers[0]], members[markers[0] + 1 :]
        else:
            root, additions = members, []

        required: list[tuple[str, st.SearchStrategy]] = []
        optional: list[tuple[str, st.SearchStrategy]] = []
        for m in root:
            name = m["name"]
            wc = layers.with_components.get(name)
            may_be_absent = bool(m.get("optional") or "default" in m)
            if wc == "ABSENT" and may_be_absent:
                continue
            if ctx.minimal and may_be_absent and wc != "PRESENT":
                continue  # the shortest way out of a recursion
            try:
                strategy = self._member(m, ctx)
            except Unsupported as exc:
                if may_be_absent and wc != "PRESENT":
                    self._note(ctx, f"{name} always absent: {exc}")
                    continue
                raise
            if may_be_absent and wc != "PRESENT":
                optional.append((name, strategy))
            else:
                required.append((name, strategy))

        # Additions: a list of (group of (name, strategy, mandatory)); values
        # carry a prefix of them (the additions of one version).
        groups: list[list[tuple[str, st.SearchStrategy, bool]]] = []
        if additions and not self.opt.addition_versions and len(additions) % 8 == 0:
            self._note(ctx, "extension additions never present: asn1tools OER loses them when their "
                       "number is a multiple of 8 (fuzz/test_known_issues.py)")
        elif not ctx.minimal:
            for addition in additions:
                entries = addition if isinstance(addition, list) else [addition]
                group = []
                try:
                    for m in entries:
                        if m is None:
                            continue
                        group.append((m["name"], self._member(m, ctx), not (m.get("optional") or "default" in m)))
                except Unsupported as exc:
                    if isinstance(addition, list) or not (addition.get("optional") or "default" in addition):
                        self._note(ctx, f"extension additions from {entries[0]['name']} on never present: {exc}")
                        break
                    self._note(ctx, f"{addition['name']} always absent: {exc}")
                    continue
                groups.append(group)

        @st.composite
        def sequence(draw: Any) -> dict[str, Any]:
            value = {name: draw(s) for name, s in required}
            for name, s in optional:
                if draw(st.booleans()):
                    value[name] = draw(s)
            if not groups:
                version = 0
            elif self.opt.addition_versions:
                version = draw(st.integers(0, len(groups)))
            else:
                version = draw(st.sampled_from((0, len(groups))))
            for group in groups[:version]:
                for name, s, mandatory in group:
                    if mandatory or draw(st.booleans()):
                        value[name] = draw(s)
            return value

        return sequence()

    def _sequence_of(self, desc: dict[str, Any], ctx: _Ctx, layers: _Layers) -> st.SearchStrategy:
        bounds = self._size_bounds(layers, self.opt.max_items)
        if ctx.minimal:
            shortest = min(lo for lo, _ in bounds)
            if shortest == 0:
                return st.just([])  # the shortest way out of a recursion
            bounds = [(shortest, shortest)]
        element_ctx = _replace(ctx, where=f"{ctx.where}[]")
        try:
            element = self.describe(desc["element"], element_ctx)
        except Unsupported as exc:
            if any(lo == 0 for lo, _ in bounds):
                self._note(ctx, f"always empty: {exc}")
                return st.just([])
            raise
        return st.one_of(*(st.lists(element, min_size=lo, max_size=hi) for lo, hi in bounds))

    def _choice(self, desc: dict[str, Any], ctx: _Ctx) -> st.SearchStrategy:
        alternatives = []
        reasons = []
        for member in desc.get("members", []):
            for m in member if isinstance(member, list) else [member]:
                if m is None:
                    continue
                try:
                    alternatives.append(st.tuples(st.just(m["name"]), self._member(m, ctx)))
                except Unsupported as exc:
                    reasons.append(f"alternative {m['name']} never chosen: {exc}")
        if not alternatives:
            raise (_Infeasible if ctx.minimal else Unsupported)("; ".join(reasons) or "CHOICE without alternatives")
        if not ctx.minimal:
            for r in reasons:
                self._note(ctx, r)
        return st.one_of(*alternatives)


def layers_nonempty(layers: _Layers) -> bool:
    return bool(layers.restricted or layers.size or layers.alphabet or layers.with_components)


def _has_constraints(desc: dict[str, Any]) -> bool:
    return any(k in desc for k in ("restricted-to", "size", "from", "with-components"))


def _within(v: int, lo: Any, hi: Any) -> bool:
    return (lo is None or v >= lo) and (hi is None or v <= hi)


def _alphabet(spec: list[Any]) -> str:
    chars = []
    for item in spec:
        if isinstance(item, tuple):
            chars.extend(chr(c) for c in range(ord(item[0]), ord(item[1]) + 1))
        elif isinstance(item, str):
            chars.extend(item)
        elif item is None:
            continue
        else:
            raise Unsupported(f"permitted alphabet {item!r} is not understood")
    return "".join(dict.fromkeys(chars))


def _replace(ctx: _Ctx, **changes: Any) -> _Ctx:
    from dataclasses import replace

    return replace(ctx, **changes)


# -- Public functions -------------------------------------------------------------


@lru_cache(maxsize=None)
def _values_for(files: tuple[str, ...], name: str, options: Options) -> tuple[st.SearchStrategy | None, str, str, tuple[str, ...]]:
    # A walker per top-level type, so that its notes are its own.
    walker = _Walker(_schema(files), options)
    module, type_name = walker.schema.find(name)
    before = 0
    try:
        strategy = walker.named(module, type_name)
        error = ""
    except Unsupported as exc:
        strategy, error = None, str(exc)
    return strategy, module, error, tuple(walker.notes[before:])


def options_for(codec: Any, options: Options | None = None) -> Options:
    """The options to use with ``codec`` (asn1tools workarounds per encoding)."""
    options = options or DEFAULT_OPTIONS
    if getattr(codec, "encoding", None) == "oer" and options.addition_versions:
        from dataclasses import replace

        options = replace(options, addition_versions=False)
    return options


def values_for(codec: Any, type_name: str, options: Options | None = None) -> st.SearchStrategy:
    """A strategy of valid values of ``type_name`` in the codec's modules.

    Raises :class:`Unsupported` (with the reason) for a type the walker skips.
    """
    strategy, _, error, _ = _values_for(_codec_files(codec), type_name, options_for(codec, options))
    if strategy is None:
        raise Unsupported(f"{type_name}: {error}")
    return strategy


def coverage(codec: Any, options: Options | None = None) -> dict[str, TypeCoverage]:
    """What the walker generates for every named type of the codec's modules."""
    files = _codec_files(codec)
    options = options_for(codec, options)
    schema = _schema(files)
    out = {}
    for name in type_names(codec):
        strategy, module, error, notes = _values_for(files, name, options)
        if strategy is None:
            out[name] = TypeCoverage(name, module, "skipped", [error])
        else:
            out[name] = TypeCoverage(name, module, "partial" if notes else "full", list(notes))
    del schema
    return out


# -- Normal form for comparing values ---------------------------------------------


def normalize(codec: Any, type_name: str, value: Any) -> Any:
    """``value`` in a canonical form: two values of ``type_name`` are the same
    abstract value iff their normal forms are equal.

    Absent DEFAULT members are filled in with their default; BIT STRINGs with
    named bits become the set of their set bits (trailing zero bits are not
    significant, X.680 22.7); other BIT STRINGs keep their length and lose
    unused-bit garbage.  Everything else is kept as is.
    """
    schema = schema_for(codec)
    module, name = schema.find(type_name)
    return _Normalizer(schema).named(module, name, value, ())


class _Normalizer:
    def __init__(self, schema: Schema) -> None:
        self.schema = schema

    def named(self, module: str, name: str, value: Any, bindings: tuple) -> Any:
        ref_module, desc = self.schema.resolve_type(module, name)
        return self.desc(ref_module, desc, value, bindings)

    def desc(self, module: str, desc: dict[str, Any], value: Any, bindings: tuple, named_bits: bool = False) -> Any:
        while True:
            named_bits = named_bits or bool(desc.get("named-bits"))
            t = desc["type"]
            binding = dict(bindings).get(t)
            if binding is not None:
                module, desc = binding
                continue
            if ".&" in t:
                desc = self.schema.object_class_field(module, t)
                continue
            if t in _BUILTINS or t in _NOT_GENERATED:
                break
            if "actual-parameters" in desc:
                ref_module, ref_desc = self.schema.resolve_type(module, t)
                bindings = bindings + tuple(
                    (p, (module, a)) for p, a in zip(ref_desc.get("parameters", []), desc["actual-parameters"])
                )
                module, desc = ref_module, ref_desc
                continue
            module, desc = self.schema.resolve_type(module, t)
        if t == "BIT STRING" and isinstance(value, tuple) and len(value) == 2:
            data, n = value
            as_int = int.from_bytes(data, "big") >> (len(data) * 8 - n) if n else 0
            if named_bits:
                return ("named-bits", frozenset(i for i in range(n) if as_int >> (n - 1 - i) & 1))
            return ("bits", n, as_int)
        if t in ("SEQUENCE", "SET") and isinstance(value, dict):
            out = {}
            for m in desc.get("members", []):
                for member in m if isinstance(m, list) else [m]:
                    if member is None:
                        continue
                    key = member["name"]
                    if key in value:
                        out[key] = self.member(module, member, value[key], bindings)
                    elif "default" in member:
                        out[key] = self.member(module, member, self.default(module, member), bindings)
            extra = set(value) - set(out)
            for key in extra:
                out[key] = value[key]
            return out
        if t in ("SEQUENCE OF", "SET OF") and isinstance(value, list):
            return [self.desc(module, desc["element"], v, bindings) for v in value]
        if t == "CHOICE" and isinstance(value, tuple) and len(value) == 2:
            for m in desc.get("members", []):
                for member in m if isinstance(m, list) else [m]:
                    if member is not None and member["name"] == value[0]:
                        return (value[0], self.member(module, member, value[1], bindings))
        if t == "REAL" and isinstance(value, float) and math.isnan(value):
            return "nan"
        return value

    def member(self, module: str, member: dict[str, Any], value: Any, bindings: tuple) -> Any:
        desc = {k: v for k, v in member.items() if k not in ("name", "optional", "default")}
        return self.desc(module, desc, value, bindings)

    def default(self, module: str, member: dict[str, Any]) -> Any:
        """A parse-form DEFAULT value in asn1tools value form."""
        default = member["default"]
        builtin, layers = self._builtin_of(module, member)
        if builtin == "BIT STRING":
            if isinstance(default, list):  # named bits, e.g. ['app']
                positions = dict(layers.named_bits)
                bits = [positions[n] for n in default]
                n = max(bits, default=-1) + 1
                as_int = sum(1 << (n - 1 - b) for b in bits)
                nbytes = (n + 7) // 8
                return ((as_int << (nbytes * 8 - n)).to_bytes(nbytes, "big"), n)
            if isinstance(default, str) and default.startswith("0b"):
                n = len(default) - 2
                nbytes = (n + 7) // 8
                return ((int(default, 2) << (nbytes * 8 - n)).to_bytes(nbytes, "big") if n else b"", n)
        if builtin == "OCTET STRING" and isinstance(default, str) and default.startswith("0x"):
            return bytes.fromhex(default[2:])
        if builtin == "INTEGER" and isinstance(default, str):
            return layers.named_numbers.get(default, self.schema.resolve_value(module, default))
        return default

    def _builtin_of(self, module: str, desc: dict[str, Any]) -> tuple[str, _Layers]:
        layers = _Layers()
        walker = _Walker(self.schema, DEFAULT_OPTIONS)
        while True:
            walker._collect(desc, module, layers)
            if desc["type"] in _BUILTINS or desc["type"] in _NOT_GENERATED or ".&" in desc["type"]:
                return desc["type"], layers
            module, desc = self.schema.resolve_type(module, desc["type"])
