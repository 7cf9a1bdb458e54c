"""Foxglove's well-known schemas, as the ``foxglove-sdk`` package publishes them.

Each channel of a Foxglove export names one of Foxglove's schemas
(``foxglove.LocationFix`` ...) with the ``protobuf`` schema encoding and
carries, as its schema data, the serialized ``FileDescriptorSet`` that
``foxglove.messages.<Name>.get_schema()`` returns, so Foxglove (and any MCAP
reader) finds the definition in the file itself [TRC-081].  Nothing of the
schemas is copied into this project: they come from the installed SDK.

Messages are built as plain dicts in the schemas' own field names (see
:mod:`.messages`) and encoded here against the SDK's descriptors by
:func:`encode`, which refuses a field the schema does not define, a value of
the wrong kind or an enumeration value it does not list, naming the path:
a typo can never become a silently dropped field.  Times
(``google.protobuf.Timestamp``) and durations (``google.protobuf.Duration``)
are written ``{"sec": S, "nsec": N}`` in the dicts, as Foxglove's other
encodings write them.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import foxglove.messages as _fox
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.descriptor import Descriptor, FieldDescriptor
from google.protobuf.message import DecodeError, Message

__all__ = [
    "MESSAGE_ENCODING",
    "SCHEMA_ENCODING",
    "SCHEMA_NAMES",
    "SchemaError",
    "encode",
    "message_class",
    "schema_data",
    "to_plain",
]

SCHEMA_ENCODING = "protobuf"
MESSAGE_ENCODING = "protobuf"

#: the Foxglove schemas an export uses
SCHEMA_NAMES = ("foxglove.LocationFix", "foxglove.SceneUpdate", "foxglove.FrameTransform", "foxglove.Log")

_TIME_TYPES = ("google.protobuf.Timestamp", "google.protobuf.Duration")


class SchemaError(ValueError):
    """A message does not fit the Foxglove schema it names (``path``: where)."""

    def __init__(self, schema: str, path: str, problem: str) -> None:
        super().__init__(f"{schema}{path}: {problem} [TRC-081]")
        self.schema = schema
        self.path = path


@cache
def schema_data(name: str) -> bytes:
    """The serialized FileDescriptorSet of Foxglove's schema ``name``, from foxglove-sdk."""
    if name not in SCHEMA_NAMES:
        raise KeyError(f"no Foxglove schema {name!r} is used by the export")
    schema = getattr(_fox, name.removeprefix("foxglove.")).get_schema()
    if schema.name != name or schema.encoding != SCHEMA_ENCODING:
        raise RuntimeError(f"foxglove-sdk describes {name} as {schema.name!r} in {schema.encoding!r}")
    return bytes(schema.data)


def message_class(name: str, data: bytes) -> type[Message]:
    """The protobuf message class of ``name`` in the FileDescriptorSet ``data``
    (a schema as an MCAP file carries it; a fresh pool per call)."""
    try:
        fds = descriptor_pb2.FileDescriptorSet.FromString(data)
    except DecodeError as exc:
        raise SchemaError(name, "", f"the schema is not a FileDescriptorSet ({exc})") from None
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    try:
        return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
    except KeyError:
        raise SchemaError(name, "", "the schema does not define this message") from None


@cache
def _class(name: str) -> type[Message]:
    return message_class(name, schema_data(name))


def encode(name: str, value: dict[str, Any]) -> bytes:
    """``value`` (a dict in the schema's field names) as a protobuf message of ``name``."""
    msg = _class(name)()
    _fill(msg, value, name, "")
    return msg.SerializeToString()


def _repeated(field: FieldDescriptor) -> bool:
    # protobuf 6.30 added is_repeated; 7 dropped label
    flag = getattr(field, "is_repeated", None)
    return bool(flag) if flag is not None else field.label == FieldDescriptor.LABEL_REPEATED


def _time_ns(value: Any, schema: str, path: str) -> int:
    if not isinstance(value, dict) or set(value) != {"sec", "nsec"}:
        raise SchemaError(schema, path, 'expected {"sec": ..., "nsec": ...}')
    sec, nsec = value["sec"], value["nsec"]
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (sec, nsec)) or not 0 <= nsec < 1_000_000_000:
        raise SchemaError(schema, path, "sec and nsec must be integers, 0 <= nsec < 10^9")
    return sec * 1_000_000_000 + nsec


def _scalar(field: FieldDescriptor, value: Any, schema: str, path: str) -> Any:
    t = field.type
    if t == FieldDescriptor.TYPE_ENUM:
        if not isinstance(value, int) or isinstance(value, bool) or field.enum_type.values_by_number.get(value) is None:
            names = ", ".join(f"{v.number} ({v.name})" for v in field.enum_type.values)
            raise SchemaError(schema, path, f"{value!r} is not a value of {field.enum_type.full_name}: {names}")
        return value
    if t == FieldDescriptor.TYPE_BOOL:
        if not isinstance(value, bool):
            raise SchemaError(schema, path, f"expected a boolean, got {type(value).__name__}")
        return value
    if t == FieldDescriptor.TYPE_STRING:
        if not isinstance(value, str):
            raise SchemaError(schema, path, f"expected a string, got {type(value).__name__}")
        return value
    if t in (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT):
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise SchemaError(schema, path, f"expected a number, got {type(value).__name__}")
        return float(value)
    if t == FieldDescriptor.TYPE_BYTES:
        if not isinstance(value, (bytes, bytearray)):
            raise SchemaError(schema, path, f"expected bytes, got {type(value).__name__}")
        return bytes(value)
    if not isinstance(value, int) or isinstance(value, bool):  # the integer types
        raise SchemaError(schema, path, f"expected an integer, got {type(value).__name__}")
    return value


def _fill(msg: Message, value: Any, schema: str, path: str) -> None:
    desc: Descriptor = msg.DESCRIPTOR
    if not isinstance(value, dict):
        raise SchemaError(schema, path, f"expected an object ({desc.full_name}), got {type(value).__name__}")
    for key, item in value.items():
        field = desc.fields_by_name.get(key)
        where = f"{path}.{key}"
        if field is None:
            raise SchemaError(schema, where, f"{desc.full_name} has no field {key!r}")
        is_message = field.type == FieldDescriptor.TYPE_MESSAGE
        if _repeated(field):
            if not isinstance(item, list):
                raise SchemaError(schema, where, f"expected a list, got {type(item).__name__}")
            target = getattr(msg, key)
            for i, element in enumerate(item):
                if is_message:
                    _fill_message(target.add(), field, element, schema, f"{where}[{i}]")
                else:
                    target.append(_scalar(field, element, schema, f"{where}[{i}]"))
        elif is_message:
            _fill_message(getattr(msg, key), field, item, schema, where)
        else:
            try:
                setattr(msg, key, _scalar(field, item, schema, where))
            except ValueError as exc:  # out of the integer type's range
                raise SchemaError(schema, where, str(exc)) from None


def _fill_message(sub: Message, field: FieldDescriptor, value: Any, schema: str, path: str) -> None:
    if field.message_type.full_name in _TIME_TYPES:
        sub.FromNanoseconds(_time_ns(value, schema, path))  # type: ignore[attr-defined]
        sub.SetInParent()
    else:
        _fill(sub, value, schema, path)
        sub.SetInParent()


def to_plain(msg: Message) -> dict[str, Any]:
    """A decoded message as a dict in the form :func:`encode` takes (every field
    present, times as ``{"sec", "nsec"}``): the reading side of the export."""
    out: dict[str, Any] = {}
    for field in msg.DESCRIPTOR.fields:
        value = getattr(msg, field.name)
        if field.type == FieldDescriptor.TYPE_MESSAGE:
            conv = _plain_time if field.message_type.full_name in _TIME_TYPES else to_plain
            out[field.name] = [conv(v) for v in value] if _repeated(field) else conv(value)
        else:
            out[field.name] = list(value) if _repeated(field) else value
    return out


def _plain_time(msg: Message) -> dict[str, int]:
    return {"sec": msg.seconds, "nsec": msg.nanos}  # type: ignore[attr-defined]
