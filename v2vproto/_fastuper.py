"""A schema-specialised UPER fast path, generated from asn1tools' compiled type tree.

asn1tools stays the reference codec.  Its UPER decoder walks a Python string
of '0'/'1' characters (about 150 µs for a 124-byte beacon); this module walks
the *compiled* UPER type tree of a type once per process and generates one
Python function of straight-line integer bit arithmetic for it: the whole
PDU becomes one ``int.from_bytes``, every field a shift and a mask, with the
field offsets folded into constants between the points where the position
depends on the data (OPTIONAL members, CHOICE alternatives, SEQUENCE OF).

The fast path handles exactly the constructs that X.691 encodes as plain bit
fields in a value without extensions: SEQUENCE/SET (extension marker,
OPTIONAL/DEFAULT bitmap), constrained INTEGER (any bounds, including negative
lower bounds; no extensible constraint), BOOLEAN, NULL, ENUMERATED (root
values; extension marker allowed), BIT STRING and SEQUENCE OF with a bounded
SIZE, CHOICE (root alternatives; extension marker allowed).  A type that uses
anything else (strings, OCTET STRING, unconstrained INTEGER, recursion, ...)
gets no fast path at all.

The contract with the caller (:mod:`v2vproto.codec`) is one rule: the fast
path either returns exactly the value (or the bytes) asn1tools would, or it
raises :class:`Fallback`, and the caller then runs asn1tools, which produces
the value or the error with field path and rule exactly as before.  Fallback
is taken on *any* irregularity: an extension bit set (extension additions,
extension alternatives or enumeration values), a value outside its range or
SIZE, an enumeration or choice index outside the root, input shorter than
the value, trailing bytes or non-zero padding bits [ENC-003] -- and, when
encoding, anything that is not exactly the plain Python form (``bool`` for an
INTEGER, unknown dict keys, ...).  A hypothesis differential test checks
both directions against asn1tools (``tests/test_fastuper.py``).
"""

from __future__ import annotations

import re
from typing import Any, Callable

__all__ = ["Fallback", "Unsupported", "build_decoder", "build_encoder"]


class Fallback(Exception):
    """The fast path declines this input; run the reference codec instead."""


class Unsupported(Exception):
    """The type uses a construct the generator does not specialise."""


def _kind(t: Any) -> str:
    """The construct of an asn1tools UPER/PER compiled type object."""
    name = type(t).__name__
    if name in ("Sequence", "Set"):
        return "members"
    if name in ("SequenceOf", "SetOf"):
        return "array"
    if name in ("Integer", "Boolean", "Null", "Enumerated", "BitString", "Choice"):
        return name.lower()
    raise Unsupported(f"{name} ({getattr(t, 'name', '?')}) has no fast path")


def _int_bits(t: Any) -> tuple[int, int, int]:
    """(minimum, maximum, bits) of a constrained, non-extensible INTEGER."""
    if t.has_extension_marker or t.number_of_bits is None or not isinstance(t.minimum, int):
        raise Unsupported(f"INTEGER {t.name} is unconstrained or extensible")
    return t.minimum, t.maximum, t.number_of_bits


def _size_bits(t: Any) -> tuple[int, int, int]:
    """(minimum, maximum, length bits) of a SIZE-bounded, non-extensible array / BIT STRING."""
    if t.has_extension_marker or t.number_of_bits is None or t.minimum is None or t.maximum is None:
        raise Unsupported(f"{type(t).__name__} {t.name} has no fixed SIZE bound")
    bits = t.number_of_bits if t.minimum != t.maximum else 0
    return t.minimum, t.maximum, bits


#: A static read awaiting its stretch's resolution (see _Dec.bits).
_MARK = re.compile("\x00(\\d+)\x00")


class _Gen:
    """Source emitter shared by the decoder and encoder generators."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.consts: dict[str, Any] = {"_F": Fallback}
        self.n = 0

    def var(self, prefix: str = "x") -> str:
        self.n += 1
        return f"{prefix}{self.n}"

    def const(self, value: Any) -> str:
        name = f"_C{len(self.consts)}"
        self.consts[name] = value
        return name

    def emit(self, indent: int, line: str) -> None:
        self.lines.append("    " * indent + line)

    def compile(self, name: str) -> Callable[..., Any]:
        source = "\n".join(self.lines) + "\n"
        if _CAPTURE is not None:  # module_source() is collecting what it writes out
            _CAPTURE.append((source, dict(self.consts)))
        fn = _prebuilt(source, self.consts)
        if fn is None:
            namespace = dict(self.consts)
            exec(compile(source, f"<fastuper {name}>", "exec"), namespace)  # noqa: S102 -- our own generated code
            fn = namespace["_fast"]
        try:
            fn.__fast_source__ = source  # for debugging: print(fn.__fast_source__)
        except AttributeError:  # a compiled function may take no attributes
            pass
        return fn


# ---------------------------------------------------------------------------
# the generated code compiled at build time
# ---------------------------------------------------------------------------
#
# A wheel compiled by hatch_build.py also carries ``v2vproto._fastuper_built``:
# the very source this module generates for the application's PDU, written out
# by module_source() and compiled by Cython.  Each function there is keyed by
# the SHA-256 of its source and constants, and is used only when the source
# generated here at run time has that key -- exactly the same code, or the
# exec'd one.  V2V_PURE=1 never uses it.

_CAPTURE: list[tuple[str, dict[str, Any]]] | None = None


def _consts_text(consts: dict[str, Any]) -> str | None:
    """The constants as assignments (``_F`` is the Fallback class), or None
    when one of them does not survive ``repr`` (then nothing is prebuilt)."""
    lines = []
    for key in sorted(consts):
        if key == "_F":
            continue
        value = consts[key]
        text = repr(value)
        try:
            if eval(text, {}) != value:  # noqa: S307 -- a repr of our own constants
                return None
        except Exception:
            return None
        lines.append(f"{key} = {text}")
    return "\n".join(lines)


def fingerprint(source: str, consts: dict[str, Any]) -> str | None:
    """The key of a generated function: SHA-256 of its source and constants."""
    import hashlib

    text = _consts_text(consts)
    if text is None:
        return None
    return hashlib.sha256((source + "\0" + text).encode("utf-8")).hexdigest()


def _load_built() -> dict[str, Callable[[], Callable[..., Any]]]:
    from . import _pure

    if _pure.PURE:
        return {}
    try:
        from . import _fastuper_built  # type: ignore[attr-defined]
    except ImportError:
        return {}
    return dict(getattr(_fastuper_built, "FACTORIES", {}))


_BUILT: dict[str, Callable[[], Callable[..., Any]]] | None = None


def _prebuilt(source: str, consts: dict[str, Any]) -> Callable[..., Any] | None:
    global _BUILT
    if _BUILT is None:
        _BUILT = _load_built()
    if not _BUILT:
        return None
    key = fingerprint(source, consts)
    factory = _BUILT.get(key) if key is not None else None
    return factory() if factory is not None else None


def module_source(compiled_types: list[Any]) -> str:
    """The source of ``v2vproto._fastuper_built`` for asn1tools UPER compiled
    types: each type's generated decoder and encoder, each in a factory that
    returns its ``_fast`` (the generated functions become closures of it, with
    the constants), keyed by :func:`fingerprint`."""
    global _CAPTURE
    _CAPTURE = captured = []
    try:
        for compiled in compiled_types:
            for build in (build_decoder, build_encoder):
                try:
                    build(compiled)
                except Unsupported:
                    pass
    finally:
        _CAPTURE = None
    out = [
        '"""Generated at build time by hatch_build.py with v2vproto._fastuper.module_source (do not edit)."""',
        "",
        "from v2vproto._fastuper import Fallback as _Fallback",
        "",
    ]
    keys = []
    for i, (source, consts) in enumerate(captured):
        key = fingerprint(source, consts)
        if key is None:
            continue
        out.append(f"def _factory{i}():")
        out.append("    _F = _Fallback")
        out.extend("    " + line for line in (_consts_text(consts) or "").splitlines())
        out.extend(("    " + line) if line else "" for line in source.splitlines())
        out.append("    return _fast")
        out.append("")
        keys.append((key, f"_factory{i}"))
    out.append("FACTORIES = {")
    out.extend(f"    {key!r}: {name}," for key, name in keys)
    out.append("}")
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------------------
# decoder
# ---------------------------------------------------------------------------
#
# Generated code keeps ``v`` (the input as one big-endian int) and ``r`` (bits
# remaining after the synchronised position).  Between synchronisation points
# the generator tracks a static offset ``k``: the next field of width w sits
# at ``(v >> (r - k - w)) & mask``.  Reading past the end makes that shift
# count negative, which raises ValueError -- turned into Fallback by the
# wrapper, like every other exception of the generated code.
#
# Speed: a shift of ``v`` costs in proportion to the bits left in the input
# (a 124-octet beacon is a 992-bit int), so a stretch of static reads between
# two synchronisation points with more than one field first cuts its own bits
# out of ``v`` into a window ``w`` (one shift of ``v``) and reads each field
# from that small int.  The window covers the stretch's last bit, so it reads
# past the end (and falls back) exactly when a field of the stretch would.


class _Dec(_Gen):
    def __init__(self) -> None:
        super().__init__()
        self.k = 0
        # the open stretch of static reads: (index of its first line, indent),
        # and the lines that read from it
        self._stretch: tuple[int, int] | None = None
        self._reads: list[int] = []

    def sync(self, ind: int) -> None:
        if self.k:
            self._close_stretch()
            self.emit(ind, f"r -= {self.k}")
            self.k = 0

    def bits(self, ind: int, width: int) -> str:
        """The expression of the next ``width`` static bits, unmasked (the
        caller masks), for a line the caller emits next."""
        if self._stretch is None:
            self._stretch = (len(self.lines), ind)
        # every construct syncs before it opens a block, so a stretch is straight-line code
        assert self._stretch[1] == ind, "a stretch of static reads spans a block"
        self.k += width
        self._reads.append(len(self.lines))
        return f"\x00{self.k}\x00"

    def _close_stretch(self) -> None:
        """Resolve the open stretch's reads: from ``v`` for a single read, else
        from a window ``w`` of the stretch's ``k`` bits cut out first."""
        if self._stretch is None:
            return
        first, ind = self._stretch
        span = self.k
        single = len(self._reads) == 1

        def resolve(m: re.Match[str]) -> str:
            at = int(m.group(1))
            if single:
                return f"(v >> (r - {at}))"
            return "w" if at == span else f"(w >> {span - at})"

        for i in self._reads:
            self.lines[i] = _MARK.sub(resolve, self.lines[i])
        if not single:
            self.lines.insert(first, "    " * ind + f"w = (v >> (r - {span})) & {(1 << span) - 1:#x}")
        self._stretch = None
        self._reads = []

    def read(self, ind: int, width: int, target: str) -> None:
        self.emit(ind, f"{target} = {self.bits(ind, width)} & {(1 << width) - 1}")

    def node(self, t: Any, ind: int) -> str:
        """Emit code decoding ``t``; return the local holding its value."""
        kind = _kind(t)
        out = self.var()
        if kind == "integer":
            lo, hi, bits = _int_bits(t)
            if bits == 0:
                self.emit(ind, f"{out} = {lo}")
                return out
            self.read(ind, bits, out)
            if hi - lo + 1 < 1 << bits:
                self.emit(ind, f"if {out} > {hi - lo}: raise _F")
            if lo:
                self.emit(ind, f"{out} += {lo}")
        elif kind == "boolean":
            self.emit(ind, f"{out} = ({self.bits(ind, 1)} & 1) == 1")
        elif kind == "null":
            self.emit(ind, f"{out} = None")
        elif kind == "enumerated":
            if t.additions_index_to_data is not None:
                self.emit(ind, f"if {self.bits(ind, 1)} & 1: raise _F")
            names = tuple(t.root_index_to_data[i] for i in range(len(t.root_index_to_data)))
            if len(names) == 1 or t.root_number_of_bits == 0:
                self.emit(ind, f"{out} = {self.const(names[0])}")
            else:
                idx = self.var("i")
                self.read(ind, t.root_number_of_bits, idx)
                if len(names) < 1 << t.root_number_of_bits:
                    self.emit(ind, f"if {idx} >= {len(names)}: raise _F")
                self.emit(ind, f"{out} = {self.const(names)}[{idx}]")
        elif kind == "bitstring":
            lo, hi, lbits = _size_bits(t)
            if lbits:
                # variable SIZE: the width depends on the data
                n = self.var("n")
                self.read(ind, lbits, n)
                self.emit(ind, f"{n} += {lo}")
                self.emit(ind, f"if {n} > {hi}: raise _F")
                self.sync(ind)
                raw = self.var("b")
                self.emit(ind, f"r -= {n}")
                self.emit(ind, f"{raw} = (v >> r) & ((1 << {n}) - 1)")
                self.emit(ind, f"{out} = (({raw} << (-{n} % 8)).to_bytes(({n} + 7) // 8, 'big'), {n})")
            else:
                raw = self.var("b")
                if lo == 0:
                    self.emit(ind, f"{out} = (b'', 0)")
                    return out
                self.read(ind, lo, raw)
                nbytes = (lo + 7) // 8
                self.emit(ind, f"{out} = (({raw} << {nbytes * 8 - lo}).to_bytes({nbytes}, 'big'), {lo})")
        elif kind == "members":
            self.members(t, ind, out)
        elif kind == "array":
            lo, hi, lbits = _size_bits(t)
            count = self.var("c")
            if lbits:
                self.read(ind, lbits, count)
                if hi - lo + 1 < 1 << lbits:
                    self.emit(ind, f"if {count} > {hi - lo}: raise _F")
                if lo:
                    self.emit(ind, f"{count} += {lo}")
            else:
                self.emit(ind, f"{count} = {lo}")
            self.sync(ind)
            self.emit(ind, f"{out} = []")
            self.emit(ind, f"for _ in range({count}):")
            elem = self.node(t.element_type, ind + 1)
            self.sync(ind + 1)
            self.emit(ind + 1, f"{out}.append({elem})")
        elif kind == "choice":
            if getattr(t, "number_of_indefinite_bits", None) is not None:
                raise Unsupported(f"CHOICE {t.name} has over 65536 alternatives")
            if t.additions_index_to_member is not None:
                self.emit(ind, f"if {self.bits(ind, 1)} & 1: raise _F")
            members = [t.root_index_to_member[i] for i in range(len(t.root_index_to_member))]
            if len(members) == 1:
                value = self.node(members[0], ind)
                self.emit(ind, f"{out} = ({members[0].name!r}, {value})")
                return out
            idx = self.var("i")
            self.read(ind, t.root_number_of_bits, idx)
            self.sync(ind)
            for i, member in enumerate(members):
                self.emit(ind, f"{'if' if i == 0 else 'elif'} {idx} == {i}:")
                value = self.node(member, ind + 1)
                self.sync(ind + 1)
                self.emit(ind + 1, f"{out} = ({member.name!r}, {value})")
            self.emit(ind, "else:")
            self.emit(ind + 1, "raise _F")
        return out

    def members(self, t: Any, ind: int, out: str) -> None:
        if t.additions is not None:
            self.emit(ind, f"if {self.bits(ind, 1)} & 1: raise _F")  # extension additions present
        optionals = t.optionals
        bitmap = None
        if optionals:
            bitmap = self.var("m")
            self.read(ind, len(optionals), bitmap)
        opt_bit = {id(m): len(optionals) - 1 - i for i, m in enumerate(optionals)}
        # Leading mandatory members go into one dict literal; after the first
        # OPTIONAL one, members are added in order so key order matches asn1tools.
        literal: list[str] = []
        started = False
        for member in t.root_members:
            bit = opt_bit.get(id(member))
            if bit is None:
                value = self.node(member, ind)
                if started:
                    self.emit(ind, f"{out}[{member.name!r}] = {value}")
                else:
                    literal.append(f"{member.name!r}: {value}")
                continue
            if not started:
                self.emit(ind, f"{out} = {{{', '.join(literal)}}}")
                started = True
            self.sync(ind)
            self.emit(ind, f"if {bitmap} & {1 << bit}:")
            value = self.node(member, ind + 1)
            self.sync(ind + 1)
            self.emit(ind + 1, f"{out}[{member.name!r}] = {value}")
            if member.default is not None:
                self.emit(ind, "else:")
                self.emit(ind + 1, f"{out}[{member.name!r}] = {self.const(member.default)}")
        if not started:
            self.emit(ind, f"{out} = {{{', '.join(literal)}}}")


def build_decoder(compiled_type: Any) -> Callable[[bytes], Any]:
    """A fast decoder for one asn1tools UPER ``CompiledType`` (or raise Unsupported).

    The returned function takes the whole input and returns the value, or
    raises :class:`Fallback`: it accepts only an input that is exactly one
    value, with zero padding bits and no trailing bytes.
    """
    gen = _Dec()
    gen.emit(0, "def _body(v, r):")
    value = gen.node(compiled_type._type, 1)
    gen.sync(1)
    gen.emit(1, f"return {value}, r")
    gen.emit(0, "def _fast(data, _from=int.from_bytes):")
    gen.emit(1, "n = len(data)")
    gen.emit(1, "if not n: raise _F")
    gen.emit(1, "v = _from(data, 'big')")
    gen.emit(1, "try:")
    gen.emit(2, "value, r = _body(v, n * 8)")
    gen.emit(1, "except _F:")
    gen.emit(2, "raise")
    gen.emit(1, "except Exception:")  # read past the end (negative shift) and the like
    gen.emit(2, "raise _F from None")
    # r bits are left: fewer than 8 and all zero, or it is an ENC-003 matter for asn1tools.
    # (A value of zero bits still occupies one octet, X.691 11.1.)
    gen.emit(1, "if r >= 8 or v & ((1 << r) - 1): raise _F")
    gen.emit(1, "return value")
    return gen.compile(compiled_type._type.name)


# ---------------------------------------------------------------------------
# encoder
# ---------------------------------------------------------------------------
#
# Generated code shifts fields into one int ``a`` and counts its bits in
# ``w`` (static widths are folded into constants between data-dependent
# points, like the decoder's offsets).  It accepts only the plain forms
# asn1tools produces when decoding -- exact ``int`` / ``bool`` / ``str`` /
# ``dict`` / ``list`` / ``tuple`` types, known dict keys only, every value in
# range -- and raises Fallback for anything else.


class _Enc(_Gen):
    def __init__(self) -> None:
        super().__init__()
        self.k = 0  # static bits appended since the last sync of w

    def sync(self, ind: int) -> None:
        if self.k:
            self.emit(ind, f"w += {self.k}")
            self.k = 0

    def put(self, ind: int, width: int, expr: str) -> None:
        if width:
            self.emit(ind, f"a = (a << {width}) | {expr}")
            self.k += width

    def node(self, t: Any, src: str, ind: int) -> None:
        kind = _kind(t)
        if kind == "integer":
            lo, hi, bits = _int_bits(t)
            self.emit(ind, f"if {src}.__class__ is not int or not {lo} <= {src} <= {hi}: raise _F")
            self.put(ind, bits, f"({src} - {lo})" if lo else src)
        elif kind == "boolean":
            self.emit(ind, f"if {src}.__class__ is not bool: raise _F")
            self.put(ind, 1, src)
        elif kind == "null":
            self.emit(ind, f"if {src} is not None: raise _F")
        elif kind == "enumerated":
            names = [t.root_index_to_data[i] for i in range(len(t.root_index_to_data))]
            index = {name: i for i, name in enumerate(names)}
            if t.additions_index_to_data is not None:
                self.put(ind, 1, "0")
            idx = self.var("i")
            self.emit(ind, f"{idx} = {self.const(index)}.get({src}) if {src}.__class__ is str else None")
            self.emit(ind, f"if {idx} is None: raise _F")
            self.put(ind, t.root_number_of_bits, idx)
        elif kind == "bitstring":
            lo, hi, lbits = _size_bits(t)
            if lbits or t.has_named_bits:
                # named bits are trailing-zero stripped to the minimum and a
                # variable SIZE carries a length: left to asn1tools
                if lbits or lo != hi:
                    raise Unsupported(f"BIT STRING {t.name} of variable SIZE")
            nbytes = (lo + 7) // 8
            octets, nbits = self.var("o"), self.var("n")
            self.emit(ind, f"if {src}.__class__ is not tuple or len({src}) != 2: raise _F")
            self.emit(ind, f"{octets}, {nbits} = {src}")
            self.emit(ind, f"if {nbits} != {lo} or {octets}.__class__ is not bytes or len({octets}) != {nbytes}: raise _F")
            raw = self.var("b")
            self.emit(ind, f"{raw} = int.from_bytes({octets}, 'big')")
            if nbytes * 8 != lo:
                self.emit(ind, f"if {raw} & {(1 << (nbytes * 8 - lo)) - 1}: raise _F")  # set unused bits
                self.emit(ind, f"{raw} >>= {nbytes * 8 - lo}")
            self.put(ind, lo, raw)
        elif kind == "members":
            self.members(t, src, ind)
        elif kind == "array":
            lo, hi, lbits = _size_bits(t)
            count = self.var("c")
            self.emit(ind, f"if {src}.__class__ is not list: raise _F")
            self.emit(ind, f"{count} = len({src})")
            self.emit(ind, f"if not {lo} <= {count} <= {hi}: raise _F")
            self.put(ind, lbits, f"({count} - {lo})" if lo else count)
            self.sync(ind)
            item = self.var("e")
            self.emit(ind, f"for {item} in {src}:")
            self.node(t.element_type, item, ind + 1)
            self.sync(ind + 1)
        elif kind == "choice":
            if getattr(t, "number_of_indefinite_bits", None) is not None:
                raise Unsupported(f"CHOICE {t.name} has over 65536 alternatives")
            members = [t.root_index_to_member[i] for i in range(len(t.root_index_to_member))]
            name, value = self.var("a"), self.var("v")
            self.emit(ind, f"if {src}.__class__ is not tuple or len({src}) != 2: raise _F")
            self.emit(ind, f"{name}, {value} = {src}")
            if t.additions_index_to_member is not None:
                self.put(ind, 1, "0")
            self.sync(ind)
            for i, member in enumerate(members):
                self.emit(ind, f"{'if' if i == 0 else 'elif'} {name} == {member.name!r}:")
                if len(members) > 1:
                    self.put(ind + 1, t.root_number_of_bits, str(i))
                self.node(member, value, ind + 1)
                self.sync(ind + 1)
            self.emit(ind, "else:")
            self.emit(ind + 1, "raise _F")

    def members(self, t: Any, src: str, ind: int) -> None:
        if t.additions is not None:
            self.put(ind, 1, "0")
        mandatory = [m for m in t.root_members if not (m.optional or m.default is not None)]
        self.emit(ind, f"if {src}.__class__ is not dict: raise _F")
        if any(m.default is not None for m in t.root_members):
            raise Unsupported(f"SEQUENCE {t.name} has DEFAULT members")  # is_default() semantics: asn1tools
        # every key must be a root member (an addition key, an unknown key: asn1tools decides)
        optional = [m for m in t.root_members if m.optional]
        present = {m.name: self.var("p") for m in optional}
        for m in optional:
            self.emit(ind, f"{present[m.name]} = {m.name!r} in {src}")
        count = " + ".join([str(len(mandatory))] + list(present.values()))
        self.emit(ind, f"if len({src}) != {count}: raise _F")
        for m in optional:
            self.put(ind, 1, present[m.name])
        for m in t.root_members:
            value = self.var("s")
            if m.optional:
                self.sync(ind)
                self.emit(ind, f"if {present[m.name]}:")
                self.emit(ind + 1, f"{value} = {src}[{m.name!r}]")
                self.node(m, value, ind + 1)
                self.sync(ind + 1)
            else:
                # a missing mandatory key raises KeyError -> Fallback
                self.emit(ind, f"{value} = {src}[{m.name!r}]")
                self.node(m, value, ind)


def build_encoder(compiled_type: Any) -> Callable[[Any], bytes]:
    """A fast encoder for one asn1tools UPER ``CompiledType`` (or raise Unsupported)."""
    gen = _Enc()
    gen.emit(0, "def _body(x0):")
    gen.emit(1, "a = 0")
    gen.emit(1, "w = 0")
    gen.node(compiled_type._type, "x0", 1)
    gen.sync(1)
    gen.emit(1, "return a, w")
    gen.emit(0, "def _fast(value):")
    gen.emit(1, "try:")
    gen.emit(2, "a, w = _body(value)")
    gen.emit(1, "except _F:")
    gen.emit(2, "raise")
    gen.emit(1, "except Exception:")
    gen.emit(2, "raise _F from None")
    gen.emit(1, "pad = -w % 8")
    gen.emit(1, "if w == 0: return b'\\x00'")  # X.691 11.1: an empty encoding is one zero octet
    gen.emit(1, "return (a << pad).to_bytes((w + pad) // 8, 'big')")
    return gen.compile(compiled_type._type.name)
