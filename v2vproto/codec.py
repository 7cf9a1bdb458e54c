"""ASN.1 codec: values <-> bytes, compiled from ``asn1/`` once per process.

Two codecs exist, one per ASN.1 encoding the protocol uses [ENC-001]:

* :func:`application` -- UPER, for the application messages (``V2V-Tactical``);
* :func:`security` -- canonical OER, for the IEEE 1609.2 envelope and
  certificates (``IEEE1609dot2*`` modules).

Compilation is lazy (nothing is compiled at import) and cached on disk with
asn1tools' compile cache, keyed by the module text, so a changed schema is
recompiled automatically.

The UPER codec has a fast path: :mod:`v2vproto._fastuper` generates, once per
process and type, a decoder and an encoder of plain integer bit arithmetic
from the compiled type tree.  It returns exactly what asn1tools returns, and
on any irregularity (extension additions, out-of-range values, short input,
trailing bytes, non-zero padding, a value not in plain form) it steps aside
and asn1tools runs as before, so every error keeps its field path and rule.
``V2V_FAST_CODEC=0`` in the environment (or ``codec.fast = False``) turns
the fast path off.

Every failure is one of two typed errors carrying the type, the field path and
the spec rule: :class:`EncodeError` and :class:`DecodeError`.  Decoding is
strict: trailing bytes after the PDU are an error [ENC-003], and the top-level
PDU must carry a known protocol version [ENC-005].
"""

from __future__ import annotations

import difflib
import json
import os
from functools import cache, partial
from pathlib import Path
from typing import Any

import asn1tools
from asn1tools.codecs import oer as _oer
from asn1tools.codecs import per as _per
from asn1tools.codecs import uper as _uper

from . import _fastuper
from ._resources import resource_path
from .errors import RuleError
from .reasons import Reason

__all__ = [
    "PROTOCOL_VERSION",
    "Codec",
    "CodecError",
    "DecodeError",
    "EncodeError",
    "application",
    "decode_pdu",
    "encode_pdu",
    "from_json",
    "security",
    "to_json",
]

#: The protocol version this implementation speaks [ENC-005].
PROTOCOL_VERSION = 1

APPLICATION_MODULES = ("V2V-Tactical.asn",)
SECURITY_MODULES = (
    "IEEE1609dot2BaseTypes.asn",
    "IEEE1609dot2.asn",
)


class CodecError(RuleError):
    """A value could not be encoded or bytes could not be decoded: a
    :class:`~v2vproto.errors.RuleError` ``(reason, rule, detail)``.

    ``reason`` is the verdict's code (INVALID_PAYLOAD for the application
    codec, INVALID_INPUT for the security codec, UNSUPPORTED_PROTOCOL_VERSION
    for an unknown ``V2vPdu`` version [ENC-005]), ``rule`` the spec rule ID
    broken and ``detail`` what is wrong; ``type_name`` is the ASN.1 type
    being processed and ``path`` the dotted field path where it failed (empty
    at the top).  ``str()`` names the path and the rule, for people; callers
    read the fields.
    """

    direction = "codec"

    def __init__(self, reason: Reason, rule: str, detail: str = "", *, type_name: str, path: str = "") -> None:
        super().__init__(reason, rule, detail)
        self.type_name = type_name
        self.path = path

    def __str__(self) -> str:
        where = self.path or self.type_name
        return f"{self.direction} error at {where}: {self.detail} [{self.rule}]"

    def __reduce__(self) -> tuple[object, ...]:
        # the keywords too, so process pools round-trip the error whole
        return (partial(type(self), type_name=self.type_name, path=self.path), (self.reason, self.rule, self.detail))


class EncodeError(CodecError):
    """A value does not conform to its ASN.1 type."""

    direction = "encode"


class DecodeError(CodecError):
    """Bytes are not a valid encoding of the expected ASN.1 type."""

    direction = "decode"


def _cache_dir() -> str | None:
    """asn1tools' compile cache folder, or None when no writable place exists."""
    base = os.environ.get("V2V_CACHE_DIR") or os.environ.get("XDG_CACHE_HOME")
    root = Path(base) if base else Path.home() / ".cache"
    path = root / "v2vproto" / "asn1"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return str(path) if os.access(path, os.W_OK) else None


def _split_asn1tools_error(exc: Exception, type_name: str) -> tuple[str, str]:
    """Turn an asn1tools error into (field path, reason)."""
    location = getattr(exc, "location_str", "") or ""
    message = getattr(exc, "message", None) or str(exc) or type(exc).__name__
    if location and not location.startswith(type_name):
        location = f"{type_name}.{location}"
    return location or type_name, message


class Codec:
    """One ASN.1 encoding over a set of modules; compiled on first use."""

    def __init__(self, files: tuple[str, ...], codec: str) -> None:
        self._files = tuple(str(resource_path("asn1", name)) for name in files)
        self._codec = codec
        #: The verdict reason of this codec's errors: an application payload or an envelope [RCV-007]
        self.reason = Reason.INVALID_PAYLOAD if codec == "uper" else Reason.INVALID_INPUT
        #: Use the generated fast path (UPER only); asn1tools stays the reference.
        self.fast = codec == "uper" and os.environ.get("V2V_FAST_CODEC", "1") != "0"
        self._fast_dec: dict[str, Any] = {}
        self._fast_enc: dict[str, Any] = {}

    def _fast_path(self, table: dict[str, Any], type_name: str, build: Any) -> Any:
        """Generate and remember in ``table`` the fast function for
        ``type_name`` (None: not available); callers look in ``table`` first."""
        fn = None
        compiled = self.spec._types.get(type_name)
        if compiled is not None:
            try:
                fn = build(compiled)
            except _fastuper.Unsupported:
                fn = None
        table[type_name] = fn
        return fn

    @property
    def encoding(self) -> str:
        return self._codec

    @property
    def spec(self) -> Any:
        return _compile(self._files, self._codec)

    @property
    def jer(self) -> Any:
        return _compile(self._files, "jer")

    @property
    def types(self) -> dict[str, Any]:
        """Compiled types by name (asn1tools ``CompiledType`` objects)."""
        return self.spec.types

    def _check_type(self, type_name: str, cls: type[CodecError]) -> None:
        if type_name not in self.spec.types:
            raise cls(self.reason, "ENC-001", "unknown ASN.1 type", type_name=type_name)

    def encode(self, type_name: str, value: Any) -> bytes:
        """Encode ``value`` as ``type_name``, checking every constraint [ENC-004]."""
        if self.fast:
            fast = self._fast_enc.get(type_name, False)
            if fast is False:
                fast = self._fast_path(self._fast_enc, type_name, _fastuper.build_encoder)
            if fast is not None:
                try:
                    return fast(value)
                except _fastuper.Fallback:
                    pass
        self._check_type(type_name, EncodeError)
        try:
            data = bytes(self.spec.encode(type_name, value, check_types=True, check_constraints=True))
            # X.691 11.1: a PDU of no bits is one zero octet (asn1tools gives none)
            return data if data or self._codec != "uper" else b"\x00"
        except Exception as exc:  # asn1tools raises a zoo; all become one type
            path, reason = _split_asn1tools_error(exc, type_name)
            if path == type_name:
                # Some PER errors (an unknown enumeration, say) carry no field
                # location; the JER encoder names it, so ask it on this error path.
                try:
                    self.jer.encode(type_name, value)
                except Exception as located:
                    path, reason = _split_asn1tools_error(located, type_name)
            rule = "ENC-004"
            if _unencodable_extension(self.spec._types[type_name]._type, value, path, type_name):
                # asn1tools' decoders (the security codec's) give an unknown
                # extension value as None or (None, None): it cannot be encoded [ENC-007]
                rule, reason = "ENC-007", f"an unknown extension value cannot be encoded ({reason})"
            raise EncodeError(self.reason, rule, reason, type_name=type_name, path=path) from None

    def decode(self, type_name: str, data: bytes) -> Any:
        """Decode exactly one ``type_name`` from ``data``; trailing bytes are an error."""
        if self.fast and data.__class__ is bytes:
            fast = self._fast_dec.get(type_name, False)
            if fast is False:
                fast = self._fast_path(self._fast_dec, type_name, _fastuper.build_decoder)
            if fast is not None:
                try:
                    return fast(data)
                except _fastuper.Fallback:
                    pass
        value, length = self.decode_prefix(type_name, data)
        if length != len(data):
            raise DecodeError(
                self.reason,
                "ENC-003",
                f"{len(data) - length} trailing byte(s) after the PDU (it ends at byte {length})",
                type_name=type_name,
            )
        return value

    def decode_prefix(self, type_name: str, data: bytes) -> tuple[Any, int]:
        """Decode one ``type_name`` from the start of ``data``: (value, bytes used)."""
        self._check_type(type_name, DecodeError)
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise DecodeError(self.reason, "ENC-002", "input is not bytes", type_name=type_name)
        data = bytes(data)
        if not data:
            raise DecodeError(self.reason, "ENC-002", "empty input", type_name=type_name)
        try:
            value, length = _decode_with_length(self.spec, self._codec, type_name, data)
        except CodecError:
            raise
        except Exception as exc:
            path, reason = _split_asn1tools_error(exc, type_name)
            raise DecodeError(self.reason, "ENC-002", reason, type_name=type_name, path=path) from None
        unknown = _unknown_extension(value, type_name, enumerations=not _has_null(self._files))
        if unknown is not None:
            raise DecodeError(
                self.reason,
                "ENC-007",
                "an extension value this implementation does not know (a CHOICE alternative or "
                "ENUMERATED value added after version 1) cannot be represented",
                type_name=type_name,
                path=unknown,
            )
        return value, length

    # -- JSON (X.697 JER) ------------------------------------------------------

    def from_json(self, type_name: str, text: str | bytes) -> Any:
        """Parse JER JSON into a value of ``type_name`` (raises EncodeError)."""
        self._check_type(type_name, EncodeError)
        try:
            parsed = json.loads(text)
        except ValueError as exc:
            raise EncodeError(self.reason, "ENC-006", f"not JSON: {exc}", type_name=type_name) from None
        # asn1tools' JER decoder drops members it does not know and fails on
        # wrong JSON kinds with Python's own messages: check the shape first,
        # naming the field path [ENC-006], [ENC-020].
        shape = self.jer._types[type_name]._type
        _check_jer_shape(shape, parsed, type_name, type_name, self.reason)
        try:
            value = self.jer.decode(type_name, json.dumps(parsed).encode())
        except Exception as exc:
            path, reason = _split_asn1tools_error(exc, type_name)
            raise EncodeError(self.reason, "ENC-006", reason, type_name=type_name, path=path) from None
        # asn1tools' JER decoder is lenient (missing members, wrong types pass),
        # so the value is validated by encoding it once.
        try:
            self.encode(type_name, value)
        except EncodeError as exc:
            raise EncodeError(exc.reason, "ENC-006", exc.detail, type_name=type_name, path=exc.path) from None
        return value

    def to_json_obj(self, type_name: str, value: Any) -> Any:
        """A value as a JSON-ready object in JER form."""
        try:
            return json.loads(self.jer.encode(type_name, value))
        except Exception as exc:
            path, reason = _split_asn1tools_error(exc, type_name)
            raise EncodeError(self.reason, "ENC-006", reason, type_name=type_name, path=path) from None


def _show(value: Any) -> str:
    """A JSON value for an error line: its kind and a short text."""
    kind = {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}.get(type(value))
    if kind is None:
        kind = "a number"
    text = json.dumps(value, ensure_ascii=False)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{kind} {text}" if not isinstance(value, (dict, list)) or len(text) <= 40 else kind


def _jer_error(code: Reason, path: str, type_name: str, detail: str, rule: str = "ENC-006") -> EncodeError:
    return EncodeError(code, rule, detail, type_name=type_name, path=path)


def _check_jer_shape(t: Any, value: Any, path: str, type_name: str, code: Reason) -> None:
    """Check a parsed JSON value against a compiled JER type of asn1tools,
    iteratively: an unknown member of a SEQUENCE (a misspelled field,
    silently dropped by the JER decoder) is an error [ENC-020]; a missing
    required member or a JSON value of the wrong kind is an error naming the
    field [ENC-006].  Values (ranges, sizes, enumeration names) are checked
    afterwards by the encoder."""
    stack = [(t, value, path)]
    while stack:
        t, v, where = stack.pop()
        kind = type(t).__name__
        if kind in ("Sequence", "Set"):
            if not isinstance(v, dict):
                raise _jer_error(code, where, type_name, f"expected an object (a SEQUENCE), got {_show(v)}")
            members = {m.name: m for m in t.members}
            for key in v:
                if key not in members:
                    hint = _suggest(key, list(members))
                    known = ", ".join(members)
                    raise _jer_error(code, f"{where}.{key}", type_name, f"unknown field{hint}; the fields here are {known}", "ENC-020")
            for m in reversed(t.members):
                if m.name in v:
                    stack.append((m, v[m.name], f"{where}.{m.name}"))
                elif not (m.optional or m.has_default()):
                    raise _jer_error(code, f"{where}.{m.name}", type_name, "missing (a required field)")
        elif kind == "Choice":
            names = [m.name for m in t.members]
            if not isinstance(v, dict) or len(v) != 1:
                raise _jer_error(code, where, type_name, f"expected an object with one of {', '.join(names)}, got {_show(v)}")
            (key, inner), = v.items()
            if key not in t.name_to_member:
                hint = _suggest(key, names)
                raise _jer_error(code, f"{where}.{key}", type_name, f"unknown alternative{hint}; the alternatives are {', '.join(names)}", "ENC-020")
            stack.append((t.name_to_member[key], inner, f"{where}.{key}"))
        elif kind in ("SequenceOf", "SetOf"):
            if not isinstance(v, list):
                raise _jer_error(code, where, type_name, f"expected a list, got {_show(v)}")
            for i in range(len(v) - 1, -1, -1):
                stack.append((t.element_type, v[i], f"{where}[{i}]"))
        elif kind == "Integer":
            if not isinstance(v, int) or isinstance(v, bool):
                raise _jer_error(code, where, type_name, f"expected an integer, got {_show(v)}")
        elif kind == "Boolean":
            if not isinstance(v, bool):
                raise _jer_error(code, where, type_name, f"expected true or false, got {_show(v)}")
        elif kind == "Null":
            if v is not None:
                raise _jer_error(code, where, type_name, f"expected null, got {_show(v)}")
        elif kind == "Real":
            if not (isinstance(v, (int, float)) and not isinstance(v, bool)) and v not in ("INF", "-INF", "NaN", "-0"):
                raise _jer_error(code, where, type_name, f"expected a number, got {_show(v)}")
        elif kind == "Enumerated":
            if not isinstance(v, str):
                raise _jer_error(code, where, type_name, f"expected an enumeration name (a string), got {_show(v)}")
        elif kind == "BitString" and getattr(t, "size", None) is None:
            if not (isinstance(v, dict) and set(v) == {"value", "length"} and _is_hex(v["value"]) and isinstance(v["length"], int) and not isinstance(v["length"], bool)):
                raise _jer_error(code, where, type_name, f'expected {{"value": "hex", "length": bits}}, got {_show(v)}')
        elif kind in ("BitString", "OctetString"):
            if not _is_hex(v):
                raise _jer_error(code, where, type_name, f"expected a hex string, got {_show(v)}")
        elif hasattr(t, "members") or hasattr(t, "element_type"):  # pragma: no cover - no such type in the modules
            continue
        elif kind.endswith("String") or kind in ("UTCTime", "GeneralizedTime", "ObjectIdentifier", "Date", "TimeOfDay", "DateTime"):
            if not isinstance(v, str):
                raise _jer_error(code, where, type_name, f"expected a string, got {_show(v)}")


def _suggest(key: str, names: list[str]) -> str:
    """`` (did you mean 'x'?)`` for the name ``key`` probably meant, or ``''``."""
    low = key.lower()
    close = [n for n in names if n.lower() == low] or [n for n in names if len(low) >= 3 and n.lower().startswith(low)]
    close = close or difflib.get_close_matches(key, names, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _is_hex(v: Any) -> bool:
    return isinstance(v, str) and len(v) % 2 == 0 and all(c in "0123456789abcdefABCDEF" for c in v)


def _decode_with_length(spec: Any, codec: str, type_name: str, data: bytes) -> tuple[Any, int]:
    """Decode one value and report how many whole octets it used.

    asn1tools has ``decode_with_length`` for neither UPER nor OER; its bit
    decoders count what they read, so we drive the compiled type with our own
    decoder instance.  A UPER PDU fills whole octets, padding its last one
    with zero bits (X.691 11.1); a set padding bit is an error [ENC-003].
    """
    compiled = spec._types[type_name]
    decoder = (_uper.Decoder if codec == "uper" else _oer.Decoder)(bytearray(data))
    try:
        value = compiled._type.decode(decoder)
    except _per.ErrorWithLocation as exc:
        exc.add_location(compiled._type)
        raise
    compiled.check_constraints(value)
    bits = decoder.number_of_read_bits()
    if codec != "uper":
        return value, bits // 8
    length = max(1, (bits + 7) // 8)
    pad = length * 8 - bits
    if pad and int.from_bytes(data[length - 1 : length], "big") & ((1 << pad) - 1):
        raise DecodeError(Reason.INVALID_PAYLOAD, "ENC-003", "non-zero padding bits after the PDU", type_name=type_name)
    return value, length


def _members(t: Any) -> list[Any]:
    """The members of a compiled SEQUENCE, SET or CHOICE (OER or PER form)."""
    found = list(getattr(t, "root_members", None) or ()) + list(getattr(t, "additions", None) or ())
    for table in ("root_index_to_member", "additions_index_to_member"):
        found += list((getattr(t, table, None) or {}).values())
    return found


def _unencodable_extension(compiled: Any, value: Any, path: str, type_name: str) -> bool:
    """Is the member at an encode error's field ``path`` (``Type.a.b[2]``) the
    form asn1tools' decoders give an extension value they do not know, None
    for an ENUMERATED or (None, None) for a CHOICE [ENC-007]?  The compiled
    type is walked beside the value, so a None given for another type is not
    taken for one."""
    if not path.startswith(type_name):
        return False
    t = compiled
    for part in path[len(type_name) :].replace("[", ".[").split(".")[1:]:
        kind = type(t).__name__
        if kind in ("Sequence", "Set", "Choice"):
            member = next((m for m in _members(t) if getattr(m, "name", None) == part), None)
            if member is None:
                return False
            if kind == "Choice":
                if not (isinstance(value, tuple) and len(value) == 2 and value[0] == part):
                    return False
                value = value[1]
            elif isinstance(value, dict) and part in value:
                value = value[part]
            else:
                return False
            t = member
        elif kind in ("SequenceOf", "SetOf") and part[:1] == "[" and part[1:-1].isdigit():
            i = int(part[1:-1])
            if not (isinstance(value, list) and i < len(value)):
                return False
            t, value = t.element_type, value[i]
        else:
            return False
    kind = type(t).__name__
    return (kind == "Enumerated" and value is None) or (kind == "Choice" and value == (None, None))


def _unknown_extension(value: Any, path: str, *, enumerations: bool) -> str | None:
    """The path of the first unknown extension value in ``value``, or None.

    asn1tools decodes a CHOICE alternative or an ENUMERATED value from beyond
    the extension marker that the module does not define to ``(None, None)``
    or ``None`` [ENC-007].  ``None`` is also NULL's value, so bare ``None`` is
    flagged only for module sets without a NULL type (``enumerations=True``,
    as for the application module).  Only the asn1tools
    path needs this walk: the fast path falls back on any extension bit.
    """
    if value is None:
        return path if enumerations else None
    if isinstance(value, tuple):
        if len(value) == 2 and value[0] is None:
            return path
        if len(value) == 2 and isinstance(value[0], str):
            return _unknown_extension(value[1], f"{path}.{value[0]}", enumerations=enumerations)
        return None
    if isinstance(value, dict):
        for key, member in value.items():
            found = _unknown_extension(member, f"{path}.{key}", enumerations=enumerations)
            if found is not None:
                return found
    elif isinstance(value, list):
        for i, member in enumerate(value):
            found = _unknown_extension(member, f"{path}[{i}]", enumerations=enumerations)
            if found is not None:
                return found
    return None


def _fix_named_bit_defaults(compiled_spec: Any) -> None:
    """Work around an asn1tools bug: a DEFAULT given as named bits of a
    fixed-size BIT STRING (1609.2's ``eeType EndEntityType DEFAULT {app}``,
    SIZE (8)) is compiled to a value only as long as its highest named bit,
    so a decoded default then fails the type's own SIZE constraint.  Pad such
    defaults to the type's fixed size."""
    seen: set[int] = set()
    stack = [t._type for t in compiled_spec._types.values()]
    while stack:
        obj = stack.pop()
        if id(obj) in seen or not hasattr(obj, "__dict__"):
            continue
        seen.add(id(obj))
        default = getattr(obj, "default", None)
        size = getattr(obj, "number_of_bits", None)  # OER: fixed SIZE
        if size is None and getattr(obj, "minimum", None) == getattr(obj, "maximum", None):
            size = getattr(obj, "minimum", None)  # PER: SIZE (n..n)
        if (
            isinstance(default, tuple)
            and len(default) == 2
            and isinstance(default[0], bytes)
            and isinstance(size, int)
            and default[1] < size
            and "BitString" in type(obj).__name__
        ):
            obj.default = (default[0].ljust((size + 7) // 8, b"\0"), size)
        for attr in vars(obj).values():
            if isinstance(attr, (list, tuple)):
                stack.extend(attr)
            elif isinstance(attr, dict):
                stack.extend(attr.values())
            elif hasattr(attr, "__dict__") and type(attr).__module__.startswith("asn1tools"):
                stack.append(attr)


@cache
def _has_null(files: tuple[str, ...]) -> bool:
    """Does any type of these modules use NULL (whose value is None)?"""
    text = json.dumps(asn1tools.parse_files(list(files)), default=str)
    return '"type": "NULL"' in text


@cache
def _compile(files: tuple[str, ...], codec: str) -> Any:
    compiled = asn1tools.compile_files(list(files), codec, cache_dir=_cache_dir())
    _fix_named_bit_defaults(compiled)
    _has_null(files)  # parsed here, with the compile, not on the first slow decode
    return compiled


@cache
def application() -> Codec:
    """The UPER codec for the application messages (V2V-Tactical)."""
    return Codec(APPLICATION_MODULES, "uper")


@cache
def security() -> Codec:
    """The canonical OER codec for the IEEE 1609.2 envelope and certificates."""
    return Codec(SECURITY_MODULES, "oer")


# -- The top-level PDU --------------------------------------------------------


def encode_pdu(message: tuple[str, dict[str, Any]], version: int = PROTOCOL_VERSION) -> bytes:
    """Encode a ``V2vMessage`` choice, e.g. ``("beacon", {...})``, as a V2vPdu."""
    return application().encode("V2vPdu", {"protocolVersion": version, "message": message})


def decode_pdu(data: bytes) -> tuple[str, dict[str, Any]]:
    """Decode a V2vPdu and return its message choice; unknown versions are errors.

    The version is the PDU's first octet (UPER of INTEGER (0..255)), so it is
    checked before anything else is decoded [ENC-005].
    """
    if data[:1] and data[0] != PROTOCOL_VERSION:
        raise DecodeError(
            Reason.UNSUPPORTED_PROTOCOL_VERSION,
            "ENC-005",
            f"unknown protocol version {data[0]} (this implementation speaks {PROTOCOL_VERSION})",
            type_name="V2vPdu",
            path="V2vPdu.protocolVersion",
        )
    return application().decode("V2vPdu", data)["message"]


def to_json(type_name: str, value: Any, codec: Codec | None = None) -> Any:
    """JSON-ready JER form of an application (or given codec's) value."""
    return (codec or application()).to_json_obj(type_name, value)


def from_json(type_name: str, text: str | bytes, codec: Codec | None = None) -> Any:
    """Parse JER JSON for an application (or given codec's) type."""
    return (codec or application()).from_json(type_name, text)
