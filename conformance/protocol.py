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
from dataclasses import dataclass
from typing import Any

__all__ = [
    "CAPABILITIES",
    "ERROR_CODES",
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
)
#: What an ``rx`` frame is [IUT-013]: the 1609.2 envelope (default) or the
#: WSMP packet carrying it (capability ``rx.wsmp``).
RX_LAYERS = ("spdu", "wsmp")

#: Error codes of a failed response [IUT-003].
ERROR_CODES = ("UNSUPPORTED", "BAD_REQUEST", "NOT_CONFIGURED", "INTERNAL")

VERDICTS = ("ACCEPT", "DEGRADE", "REJECT")
TRIGGER_ACTIONS = ("beacon", "propose", "commit", "abort", "clear")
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
    """The JSON value of one line; raises :class:`ProtocolError`."""
    if isinstance(line, bytes):
        try:
            line = line.decode("utf-8")
        except UnicodeDecodeError:
            raise ProtocolError("line is not UTF-8", "IUT-001") from None
    text = line.rstrip("\r\n")
    if not text.strip():
        raise ProtocolError("empty line", "IUT-001")
    try:
        return json.loads(text)
    except ValueError as exc:
        raise ProtocolError(f"line is not JSON ({exc.args[0][:80]}): {text[:80]!r}", "IUT-001") from None


def ok_response(request_id: int, **fields: Any) -> dict[str, Any]:
    return {"id": request_id, "ok": True, **fields}


def error_response(request_id: Any, code: str, message: str) -> dict[str, Any]:
    return {"id": request_id, "ok": False, "error": {"code": code, "message": message}}
