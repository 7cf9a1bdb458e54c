"""Scenario-family cases: one short trace of each family of spec/traces.md
("Context updates", "Scenario families"), as one receiver (the scenario's
ego aircraft, played by the IUT) gets it.

Like :func:`.families.scenario_family`, each case is the frames of a seeded
trace and its expected answers come from the reference oracle; what makes
them tests of the family is what the traces contain: beacons whose
integrity, confidence or tracks the family changed (the IUT must degrade
exactly the ones the spec says), competing admissions, wave-offs and
rejoins, and relayed hazards.
"""

from __future__ import annotations

from collections.abc import Iterator
from functools import cache
from typing import Any

from ..model import Case
from .env import Environment
from .families import RX_ALL, receiver_environment, rx

__all__ = ["family_cases", "family_traces"]

#: (case ID, family, aircraft, density, seconds, beacon Hz, up to s, rules)
FAMILY_CASES = (
    ("FAM-003-a", "nav-integrity", 16, 80.0, 4.0, 2.0, 4.0, ("FAM-003", "DEG-002", "DEG-003", "DEG-006")),
    ("FAM-004-a", "degraded-observability", 8, 80.0, 4.0, 2.0, 4.0, ("FAM-004", "DEG-004", "MSG-014")),
    ("FAM-005-a", "mixed-equipage", 8, 80.0, 3.0, 2.0, 3.0, ("FAM-005", "MSG-014")),
    ("FAM-006-a", "intruder-burst", 10, 80.0, 11.0, 1.0, 6.0, ("FAM-006", "LIF-009", "LIF-001")),
    ("FAM-007-a", "pad-jitter", 8, 80.0, 11.0, 1.0, 9.0, ("FAM-007", "LIF-004", "LIF-001")),
    ("CTX-004-a", "context-update", 10, 80.0, 6.0, 1.0, 6.0, ("CTX-004", "HAZ-011", "HAZ-009")),
)


@cache
def family_traces() -> list[tuple[str, str, int, list[tuple[int, bytes, Any]], dict[str, Any], tuple[str, ...]]]:
    """(case ID, family, aircraft, [(rx time, frame, label)], configure
    environment, rules) of every family case."""
    from v2vproto.traces import ScenarioConfig, TraceConfig, build_trace_pki, iter_received
    from v2vproto.traces.scenario import FAMILY_EPISODES, Scenario

    out = []
    for i, (cid, family, n, density, duration, hz, upto, rules) in enumerate(FAMILY_CASES):
        extra = {"context_class": "C0"} if family == "context-update" else {}
        cfg = TraceConfig(
            scenario=ScenarioConfig(n_aircraft=n, density=density, duration_s=duration, seed=300 + i, beacon_hz=hz, episodes=FAMILY_EPISODES[family], family=family, **extra),
            pki_seed=f"v2vproto-conformance-family-{i}",
            receivers=n,
        )
        start = cfg.scenario.start_time64
        frames = [(rid, rx64, frame, label) for rid, rx64, _tx, frame, label in iter_received(cfg) if rx64 - start <= upto * 1_000_000]
        # the receiver that heard the most stressed frames (a participant does not hear its own messages)
        tagged: dict[int, int] = {}
        for rid, _t, _f, label in frames:
            tagged[rid] = tagged.get(rid, 0) + (label.variant is not None)
        operators = set(Scenario(cfg.scenario).operators)  # (the operator originates the hazard)
        receiver = max(sorted(set(tagged) - operators), key=lambda r: tagged[r])
        pki, _rogue = build_trace_pki(cfg, Scenario(cfg.scenario).operators)
        env = receiver_environment(pki, receiver, min(t for rid, t, _f, _l in frames if rid == receiver))
        out.append((cid, family, n, [(rx64, frame, label) for rid, rx64, frame, label in frames if rid == receiver], env, rules))
    return out


def family_cases(env: Environment) -> Iterator[Case]:
    for cid, family, n, frames, environment, rules in family_traces():
        steps = tuple(rx(frame, t_, f"{label.key} {label.message} of {label.sender}") for t_, frame, label in frames)
        yield Case(
            cid,
            "scenario-families",
            rules,
            f"scenario family {family}: {n} aircraft, {len(frames)} frames at one receiver",
            steps,
            RX_ALL,
            environment=environment,
        )
