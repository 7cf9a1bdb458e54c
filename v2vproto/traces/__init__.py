"""Scenario traces: seeded scenarios, the link model, fault injection, MCAP
trace files, pcap export and the reference station's replay (spec/traces.md).

* :mod:`.scenario` -- aircraft, kinematics, coordination episodes;
* :mod:`.link` -- impairment classes and the :class:`LinkModel`;
* :mod:`.faults` -- fault families, rates and the attacker model;
* :mod:`.labels` -- ground-truth labels of received frames;
* :mod:`.frames` -- the send side (message values, signed frames);
* :mod:`.generate` -- the deterministic, streaming generation pipeline;
* :mod:`.mcap_io` -- the MCAP topic layout, writer and streaming reader;
* :mod:`.pcap` -- export to and import from pcap / pcapng (WSMP framing);
* :mod:`.replay` -- the reference station over a trace: counts and link figures.
"""

from __future__ import annotations

from .faults import FAMILIES, FaultConfig, FaultInjector, expected_reason, parse_fault_spec
from .generate import GenerateResult, TraceConfig, build_trace_pki, generate_trace, iter_received
from .labels import Label
from .link import IMPAIRMENT_CLASSES, ImpairmentClass, LinkModel, impairment_class
from .mcap_io import RxFrame, TraceError, TraceWriter, frames_topic, iter_trace, labels_topic, read_metadata
from .scenario import EPISODE_KINDS, Scenario, ScenarioConfig

__all__ = [
    "EPISODE_KINDS",
    "FAMILIES",
    "IMPAIRMENT_CLASSES",
    "FaultConfig",
    "FaultInjector",
    "GenerateResult",
    "ImpairmentClass",
    "Label",
    "LinkModel",
    "RxFrame",
    "Scenario",
    "ScenarioConfig",
    "TraceConfig",
    "TraceError",
    "TraceWriter",
    "build_trace_pki",
    "expected_reason",
    "frames_topic",
    "generate_trace",
    "impairment_class",
    "iter_received",
    "iter_trace",
    "labels_topic",
    "parse_fault_spec",
    "read_metadata",
]
