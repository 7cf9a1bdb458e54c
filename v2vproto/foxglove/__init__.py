"""Traces as Foxglove shows them: an MCAP with Foxglove's well-known schemas
(spec/traces.md [TRC-080]..[TRC-084]; ``v2v trace export --format foxglove``).

* :mod:`.schemas` -- Foxglove's schemas from the foxglove-sdk package, and
  the strict protobuf encoding of messages against them;
* :mod:`.messages` -- LocationFix, SceneUpdate, FrameTransform and Log
  messages of decoded beacons, coordination messages and verdicts;
* :mod:`.export` -- the atomic MCAP writer and the trace export.
"""

from __future__ import annotations

from .export import TOPICS, FoxgloveError, FoxgloveExporter, FoxgloveWriter, export_trace
from .messages import Origin
from .schemas import SCHEMA_NAMES, SchemaError, encode, message_class, schema_data, to_plain

__all__ = [
    "SCHEMA_NAMES",
    "TOPICS",
    "FoxgloveError",
    "FoxgloveExporter",
    "FoxgloveWriter",
    "Origin",
    "export_trace",
    "SchemaError",
    "encode",
    "message_class",
    "schema_data",
    "to_plain",
]
