"""Traces as Foxglove shows them: an MCAP with Foxglove's well-known schemas
(spec/traces.md [TRC-080]..[TRC-084]; ``v2v trace export --format foxglove``).

* :mod:`.schemas` -- Foxglove's published JSON schemas, shipped verbatim;
* :mod:`.messages` -- LocationFix, SceneUpdate, FrameTransform and Log
  messages of decoded beacons, coordination messages and verdicts;
* :mod:`.export` -- the atomic MCAP writer and the trace export.
"""

from __future__ import annotations

from .export import TOPICS, FoxgloveError, FoxgloveExporter, FoxgloveWriter, export_trace
from .messages import Origin
from .schemas import SCHEMA_FILES, schema_data, schema_dict

__all__ = [
    "SCHEMA_FILES",
    "TOPICS",
    "FoxgloveError",
    "FoxgloveExporter",
    "FoxgloveWriter",
    "Origin",
    "export_trace",
    "schema_data",
    "schema_dict",
]
