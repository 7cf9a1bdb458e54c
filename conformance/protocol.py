"""The IUT adapter protocol, version 1.0 (spec/iut-protocol.md).

Messages are JSON objects, one per line [IUT-001].  This module holds the
schema of every operation as data, validates requests and responses against
it with errors that name the field, and encodes and decodes lines.  It has no
I/O: :mod:`conformance.adapter` moves the lines, :mod:`conformance.iut` and
the vendor's adapter answer them.
"""

from __future__ import annotations

import base64
import binascii
import json
import re
from dataclasses import dataclass
from typing import Any

__all__ = [
    "CAPABILITIES",
    "ERROR_CODES",
    "MAX_DEPTH",
    "MAX_LINE",
    "OPERATIONS",
    "PROTOCOL_VERSION",
    "ProtocolError",
    "b64decode",
    "b64encode",
    "decode_line",
    "encode_line",
    "error_response",
    "major",
    "ok_response",
    "validate_request",
    "validate_response",
]

#: The protocol version this runner and the reference IUT speak.
PROTOCOL_VERSION = "1.0"

#: The longest line either side may send, in octets with its line feed [IUT-040].
MAX_LINE = 4 << 20
#: The deepest nesting of arrays and objects in a message (the message
#: object itself is level 1) [IUT-040].
MAX_DEPTH = 64

#: The PICS items an implementation may declare in ``hello`` [IUT-010].
CAPABILITIES = (
    "rx.beacon",
    "rx.coordination",
    "degrade",
    "timers",
    "query.neighbors",
    "query.transactions",
    "tx.beacon",
    "tx.coordination",
    "rx.wsmp",
    "tx.congestion",
)
#: What an ``rx`` frame is [IUT-013]: the 1609.2 envelope (default) or the
#: WSMP packet carrying it (capability ``rx.wsmp``).
RX_LAYERS = ("spdu", "wsmp")

#: Error codes of a failed response [IUT-003].
ERROR_CODES = ("UNSUPPORTED", "BAD_REQUEST", "NOT_CONFIGURED", "INTERNAL")

VERDICTS = ("ACCEPT", "DEGRADE", "REJECT")
TRIGGER_ACTIONS = ("beacon", "propose", "commit", "abort", "clear", "transmit")
QUERY_WHAT = ("neighbors", "transactions")


class ProtocolError(Exception):
    """A message breaks the protocol; ``rule`` is the IUT rule it breaks."""

    def __init__(self, message: str, rule: str = "IUT-003") -> None:
        super().__init__(f"{message} [{rule}]")
        self.detail = message
        self.rule = rule


@dataclass(frozen=True)
class Field:
    name: str
    kind: str  # int, str, bool, b64, list, object, verdict, any
    required: bool = True
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class Operation:
    name: str
    rule: str
    request: tuple[Field, ...]
    response: tuple[Field, ...]


def _f(name: str, kind: str, required: bool = True, choices: tuple[str, ...] = ()) -> Field:
    return Field(name, kind, required, choices)


#: Every operation: its rule, request fields and successful-response fields.
OPERATIONS: dict[str, Operation] = {
    op.name: op
    for op in (
        Operation(
            "hello",
            "IUT-010",
            (_f("version", "str"),),
            (_f("version", "str"), _f("implementation", "object"), _f("capabilities", "list")),
        ),
        Operation(
            "configure",
            "IUT-012",
            (
                _f("time", "int"),
                _f("trustAnchors", "list"),
                _f("certificates", "list"),
                _f("identity", "object"),
                _f("parameters", "object"),
            ),
            (),
        ),
        Operation(
            "rx",
            "IUT-013",
            (_f("time", "int"), _f("frame", "b64"), _f("layer", "str", False, choices=RX_LAYERS)),
            (
                _f("verdict", "str", choices=VERDICTS),
                _f("reason", "str"),
                _f("rule", "str|null", False),
                _f("authority", "str|null", False),
                _f("events", "list", False),
            ),
        ),
        Operation("tick", "IUT-015", (_f("time", "int"),), (_f("expired", "list"),)),
        Operation(
            "query",
            "IUT-016",
            (_f("what", "str", choices=QUERY_WHAT), _f("time", "int")),
            (_f("neighbors", "list", False), _f("transactions", "list", False)),
        ),
        Operation(
            "trigger",
            "IUT-017",
            (_f("time", "int"), _f("action", "str", choices=TRIGGER_ACTIONS)),
            (_f("frames", "list"),),
        ),
        Operation("reset", "IUT-018", (), ()),
        Operation("shutdown", "IUT-019", (), ()),
    )
}


def major(version: str) -> str:
    return str(version).split(".", 1)[0]


def b64encode(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def b64decode(text: str, what: str = "value") -> bytes:
    """Strict base64 [IUT-004]; raises :class:`ProtocolError`."""
    if not isinstance(text, str):
        raise ProtocolError(f"{what}: expected a base64 string, got {type(text).__name__}", "IUT-004")
    try:
        return base64.b64decode(text.encode("ascii"), validate=True)
    except (binascii.Error, UnicodeEncodeError, ValueError) as exc:
        raise ProtocolError(f"{what}: not base64 ({exc})", "IUT-004") from None


def _check_field(where: str, field: Field, value: Any) -> None:
    kinds = field.kind.split("|")
    if value is None and "null" in kinds:
        return
    kind = kinds[0]
    ok = {
        "int": isinstance(value, int) and not isinstance(value, bool),
        "str": isinstance(value, str),
        "bool": isinstance(value, bool),
        "b64": isinstance(value, str),
        "list": isinstance(value, list),
        "object": isinstance(value, dict),
        "any": True,
    }[kind]
    if not ok:
        expected = {"b64": "a base64 string", "int": "an integer", "str": "a string", "list": "a list", "object": "an object", "bool": "a boolean"}.get(kind, kind)
        raise ProtocolError(f"{where}.{field.name}: expected {expected}, got {json.dumps(value)[:60]}")
    if kind == "b64":
        b64decode(value, f"{where}.{field.name}")
    if field.choices and value not in field.choices:
        raise ProtocolError(f"{where}.{field.name}: {value!r} is not one of {', '.join(field.choices)}")
    if kind == "int" and field.name == "time" and value < 0:
        raise ProtocolError(f"{where}.time: negative time {value}", "IUT-004")


def validate_request(msg: Any) -> Operation:
    """Check a request; returns its operation or raises :class:`ProtocolError`."""
    if not isinstance(msg, dict):
        raise ProtocolError("a request must be a JSON object", "IUT-001")
    rid = msg.get("id")
    if not isinstance(rid, int) or isinstance(rid, bool):
        raise ProtocolError("request.id: expected an integer")
    op = msg.get("op")
    if op not in OPERATIONS:
        raise ProtocolError(f"request.op: unknown operation {op!r}; expected one of {', '.join(OPERATIONS)}")
    operation = OPERATIONS[op]
    for field in operation.request:
        if field.name not in msg:
            if field.required:
                raise ProtocolError(f"{op}: missing field {field.name!r}", operation.rule)
            continue
        _check_field(op, field, msg[field.name])
    return operation


#: The fields of a table entry the runner compares, and their kinds
#: (IUT-015, IUT-016); other fields an entry carries are not looked at.
_ENTRY_FIELDS: dict[str, tuple[tuple[str, str], ...]] = {
    "neighbors": (("stationId", "int"), ("sequence", "int"), ("authority", "str")),
    "transactions": (("initiator", "int"), ("transactionId", "int"), ("state", "str")),
}
_ENTRY_FIELDS["neighbor"] = _ENTRY_FIELDS["neighbors"]
_ENTRY_FIELDS["transaction"] = _ENTRY_FIELDS["transactions"]


def _check_entry(where: str, entry: Any, fields: tuple[tuple[str, str], ...], rule: str) -> None:
    """An entry the runner compares must be an object whose compared fields
    are scalars of their kind: a list or object there is a protocol error,
    never a crash of the comparison [IUT-041]."""
    if not isinstance(entry, dict):
        raise ProtocolError(f"{where}: expected an object, got {json.dumps(entry)[:60]}", rule)
    for name, kind in fields:
        value = entry.get(name)
        if kind == "int" and not (isinstance(value, int) and not isinstance(value, bool)):
            raise ProtocolError(f"{where}.{name}: expected an integer, got {json.dumps(value)[:60]}", "IUT-041")
        if kind == "str" and not isinstance(value, str):
            raise ProtocolError(f"{where}.{name}: expected a string, got {json.dumps(value)[:60]}", "IUT-041")


def validate_response(msg: Any, request: dict[str, Any]) -> dict[str, Any]:
    """Check that ``msg`` is a valid response to ``request`` (already valid);
    returns it or raises :class:`ProtocolError`."""
    if not isinstance(msg, dict):
        raise ProtocolError("a response must be a JSON object", "IUT-001")
    if msg.get("id") != request["id"]:
        raise ProtocolError(f"response.id: {msg.get('id')!r} does not answer request {request['id']}", "IUT-001")
    ok = msg.get("ok")
    if not isinstance(ok, bool):
        raise ProtocolError("response.ok: expected a boolean")
    op = request["op"]
    if not ok:
        error = msg.get("error")
        if not isinstance(error, dict) or error.get("code") not in ERROR_CODES:
            raise ProtocolError(f"{op} response.error: expected an object with code in {', '.join(ERROR_CODES)}")
        if not isinstance(error.get("message", ""), str):
            raise ProtocolError(f"{op} response.error.message: expected a string")
        return msg
    operation = OPERATIONS[op]
    for field in operation.response:
        if field.name not in msg:
            if field.required:
                raise ProtocolError(f"{op} response: missing field {field.name!r}", operation.rule)
            continue
        _check_field(f"{op} response", field, msg[field.name])
    if op == "query":
        what = request["what"]
        if not isinstance(msg.get(what), list):
            raise ProtocolError(f"query response: missing list {what!r}", "IUT-016")
        for i, entry in enumerate(msg[what]):
            _check_entry(f"query response.{what}[{i}]", entry, _ENTRY_FIELDS[what], "IUT-016")
    if op == "tick":
        for i, entry in enumerate(msg["expired"]):
            where = f"tick response.expired[{i}]"
            if not isinstance(entry, dict):
                raise ProtocolError(f"{where}: expected an object, got {json.dumps(entry)[:60]}", "IUT-015")
            kind = entry.get("kind")
            if kind not in _ENTRY_FIELDS:
                raise ProtocolError(f"{where}.kind: expected one of {', '.join(_ENTRY_FIELDS)}, got {json.dumps(kind)[:60]}", "IUT-015")
            _check_entry(where, entry, _ENTRY_FIELDS[kind][:-1] if kind == "transaction" else _ENTRY_FIELDS[kind][:1], "IUT-015")
    if op == "trigger":
        for i, frame in enumerate(msg["frames"]):
            b64decode(frame, f"trigger response.frames[{i}]")
    if op == "hello":
        caps = msg["capabilities"]
        if not all(isinstance(c, str) for c in caps):
            raise ProtocolError("hello response.capabilities: expected a list of strings", "IUT-010")
    return msg


def encode_line(msg: dict[str, Any]) -> bytes:
    """One NDJSON line [IUT-001]."""
    return json.dumps(msg, separators=(",", ":"), ensure_ascii=False).encode("utf-8") + b"\n"


def decode_line(line: bytes | str) -> Any:
    """The JSON value of one line; raises :class:`ProtocolError` for anything
    else: not UTF-8 (a lone surrogate escape included), not JSON, longer than
    :data:`MAX_LINE` or nested deeper than :data:`MAX_DEPTH` [IUT-001],
    [IUT-040].  Nothing but :class:`ProtocolError` comes out of it."""
    if len(line) > MAX_LINE:
        raise ProtocolError(f"line longer than {MAX_LINE} octets", "IUT-040")
    if isinstance(line, bytes):
        try:
            line = line.decode("utf-8")
        except UnicodeDecodeError:
            raise ProtocolError("line is not UTF-8", "IUT-001") from None
    text = line.rstrip("\r\n")
    if not text.strip():
        raise ProtocolError("empty line", "IUT-001")
    _check_depth(text)
    try:
        value = json.loads(text)
    except RecursionError:  # pragma: no cover - _check_depth stops it first
        raise ProtocolError(f"nested deeper than {MAX_DEPTH} levels", "IUT-040") from None
    except ValueError as exc:
        raise ProtocolError(f"line is not JSON ({exc.args[0][:80]}): {text[:80]!r}", "IUT-001") from None
    _check_strings(value)
    return value


def _check_depth(text: str) -> None:
    """Refuse nesting past :data:`MAX_DEPTH` before parsing (the parser
    recurses once per level).  Brackets inside strings are skipped; the scan
    is one pass of ``str.find``/regex work over the line."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return
    depth = 0
    for m in _STRUCTURE.finditer(text):
        tok = m.group()
        if tok in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise ProtocolError(f"nested deeper than {MAX_DEPTH} levels", "IUT-040")
        elif tok in "]}":
            depth -= 1


#: a JSON string (skipped whole) or one bracket
_STRUCTURE = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def _check_strings(value: Any) -> None:
    """Every string (keys too) must be encodable as UTF-8: a lone surrogate
    escape (``"\\ud800"``) is not a character [IUT-001]."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, str):
            if not v.isascii():
                try:
                    v.encode("utf-8")
                except UnicodeEncodeError:
                    raise ProtocolError("line is not UTF-8 (a lone surrogate escape)", "IUT-001") from None
        elif isinstance(v, dict):
            stack.extend(v.keys())
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)


def ok_response(request_id: int, **fields: Any) -> dict[str, Any]:
    return {"id": request_id, "ok": True, **fields}


def error_response(request_id: Any, code: str, message: str) -> dict[str, Any]:
    return {"id": request_id, "ok": False, "error": {"code": code, "message": message}}
