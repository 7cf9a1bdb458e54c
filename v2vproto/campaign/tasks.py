"""What runs on one cell: the task interface of a campaign.

The interface is one function per task, ``run_cell(cell) -> {column: scalar}``
returning the task's metric columns (:data:`METRIC_COLUMNS`), and one wrapper,
:func:`execute`, which backends call: it runs the cell, times it, and turns
any failure of the task into an ``error`` row instead of an exception, so a
bad cell never stops a campaign and its row says why [CMP-003].

- ``replay``: build the cell's :class:`~v2vproto.traces.TraceConfig` (scenario
  family, density, aircraft, duration, seed; the link profile's
  :class:`~v2vproto.traces.LinkModel` with the cell's impairment class; the
  fault mix), generate the trace into memory and replay it through the
  reference station with authentication on or off.  A worker whose profile
  has other values than the cell's link fingerprint says (another toolkit
  version) makes an error row rather than a mislabelled one [CMP-006].
- ``conformance``: run the selected cases of the conformance suite against
  the cell's IUT command and count the verdicts.

A run is a function of its cell alone: every random draw is seeded from it
[CMP-002].  Both functions are module-level so they pickle to worker
processes and Dask workers.
"""

from __future__ import annotations

import time
from typing import Any

from .spec import Cell

__all__ = [
    "METRIC_COLUMNS",
    "SCENARIO_FAMILIES",
    "check_fault_mix",
    "execute",
    "fault_mixes",
    "metric_columns",
    "replay_metrics",
    "run_cell",
    "scenario_families",
    "trace_config",
]

Scalar = float | int | str | bool | None

#: The metric columns of each task, in table order (spec/campaigns.md).
METRIC_COLUMNS: dict[str, tuple[str, ...]] = {
    "replay": (
        "frames_sent",
        "deliveries",
        "frames_received",
        "prr",
        "latency_mean_ms",
        "latency_p95_ms",
        "deadline_miss_rate",
        "info_age_mean_ms",
        "accepted",
        "degraded",
        "rejected",
        "genuine_rejected",
        "faults_injected",
        "bad_accepts",
        "verdict_match_rate",
    ),
    # context updates, the model alone (spec/traces.md CTX-012)
    "context": (
        "affected",
        "strategic_full",
        "never_strategic_only",
        "never_with_v2v",
        "awareness_strategic_s",
        "awareness_v2v_s",
        "awareness_combined_s",
        "v2v_gain_s",
        "stale_strategic_s",
        "stale_with_v2v_s",
        "relays_sent",
    ),
    "conformance": (
        "cases",
        "passed",
        "failed",
        "inconclusive",
        "errors",
        "unsupported",
        "non_strict",
        "restarts",
    ),
}

#: The congestion task: each figure of spec/congestion.md's ablation for
#: prioritisation off and on over the same seeded scenario, and the paired
#: difference on - off (``d_``) [CNG-060]..[CNG-062].
_CNG_DELTAS = ("prr", "prr_beacon", "prr_coord", "p95_beacon_ms", "p95_coord_ms", "miss_beacon", "miss_coord", "age_mean_ms", "age_p95_ms")


def _congestion_columns() -> tuple[str, ...]:
    from ..traces.congestion import ARM_FIGURES

    return (*(f"{f}_{arm}" for arm in ("off", "on") for f in ARM_FIGURES), *(f"d_{f}" for f in _CNG_DELTAS))


METRIC_COLUMNS["congestion"] = _congestion_columns()

#: Scenario families: one episode kind each, or ``mixed`` (all of them); and
#: the context-update family with its class (``context-C2``, spec/traces.md CTX-002).
SCENARIO_FAMILIES = ("hotspot", "crossing", "contingency", "mixed", "context-C0", "context-C1", "context-C2", "context-C3")


def metric_columns(task: str) -> tuple[str, ...]:
    return METRIC_COLUMNS[task]


def scenario_families() -> tuple[str, ...]:
    return SCENARIO_FAMILIES


def fault_mixes() -> tuple[str, ...]:
    """The single-family fault mixes (``none`` and each family); a grid may
    also give a full fault specification such as ``spoof=0.02,replay``."""
    from ..traces import FAMILIES

    return ("none", *FAMILIES)


def check_fault_mix(text: str) -> str | None:
    """Why ``text`` is not a fault mix, or None."""
    from ..traces import parse_fault_spec

    try:
        rates = parse_fault_spec(text)
    except ValueError as exc:
        return str(exc)
    if sum(rates.values()) > 1.0:
        return f"fault rates of {text!r} add up to more than 1"
    return None


def trace_config(cell: Cell) -> Any:
    """The trace a replay cell generates: a pure function of the cell."""
    from ..traces import EPISODE_KINDS, FaultConfig, ScenarioConfig, TraceConfig, parse_fault_spec
    from .calibration import cell_link_model, link_fingerprint

    episodes = EPISODE_KINDS if cell.scenario == "mixed" else (cell.scenario,)
    extra: dict[str, Any] = {}
    if cell.scenario.startswith("context-"):  # CTX-001: no other episode
        episodes, extra = (), {"family": "context-update", "context_class": cell.scenario.split("-", 1)[1]}
    scenario = ScenarioConfig(
        n_aircraft=cell.aircraft,
        density=cell.density,
        duration_s=cell.duration,
        seed=cell.seed,
        episodes=episodes,
        **extra,
    )
    link = cell_link_model(cell.link, cell.impairment)
    here = link_fingerprint(link)
    if cell.link_fp and here != cell.link_fp:
        # The cell was made where the profile has other values (a worker
        # running another toolkit version): its row would be mislabelled.
        raise ValueError(
            f"link profile {cell.link!r} has other values here (fingerprint {here}) than where the "
            f"campaign was started ({cell.link_fp}); run the same toolkit version on every worker"
        )
    faults = FaultConfig(rates=parse_fault_spec(cell.fault))
    return TraceConfig(scenario=scenario, link=link, faults=faults)


def run_cell(cell: Cell) -> dict[str, Scalar]:
    """Run one cell and return its metric columns."""
    if cell.task == "replay":
        return _replay(cell)
    if cell.task == "conformance":
        return _conformance(cell)
    if cell.task == "congestion":
        return _congestion(cell)
    if cell.task == "context":
        return _context(cell)
    raise ValueError(f"unknown task {cell.task!r}")


def execute(cell: Cell) -> dict[str, Scalar]:
    """The row of one run: the cell's coordinates, ``status``, its metrics
    (or the ``error`` that stopped it) and ``elapsed_s``.  Never raises for a
    failure of the task itself."""
    t0 = time.perf_counter()
    row: dict[str, Scalar] = dict(cell.params())
    try:
        metrics = run_cell(cell)
    except Exception as exc:  # a failed run is a row, not a crash [CMP-003]
        row.update(status="error", error=f"{type(exc).__name__}: {exc}")
    else:
        unknown = set(metrics) - set(METRIC_COLUMNS[cell.task])
        if unknown:
            row.update(status="error", error=f"task returned unknown columns {sorted(unknown)}")
        else:
            row.update(metrics)
            row.update(status="ok", error="")
    row["elapsed_s"] = round(time.perf_counter() - t0, 4)
    return row


# -- replay ------------------------------------------------------------------


def _replay(cell: Cell) -> dict[str, Scalar]:
    import tempfile
    from pathlib import Path

    from ..traces import generate_trace
    from ..traces.replay import replay_trace

    config = trace_config(cell)
    # The trace reader wants a file: a private temporary one, gone afterwards.
    with tempfile.TemporaryDirectory(prefix="v2v-cell-") as tmp:
        path = Path(tmp) / "trace.mcap"
        generated = generate_trace(config, path)
        result = replay_trace(path, authenticate=cell.auth)
    return replay_metrics(result, transmitted=generated.transmitted)


def replay_metrics(result: Any, *, transmitted: int) -> dict[str, Scalar]:
    """The replay task's columns from a :class:`~v2vproto.traces.replay.ReplayResult`."""
    outcomes = {"ACCEPT": 0, "DEGRADE": 0, "REJECT": 0}
    faults = 0
    for (label, outcome), n in result.by_outcome.items():
        outcomes[outcome] = outcomes.get(outcome, 0) + n
        if label != "genuine":
            faults += n
    expected_total = sum(result.expected_total.values())
    return {
        "frames_sent": transmitted,
        "deliveries": result.truth_in_range,
        "frames_received": result.frames,
        "prr": result.prr,
        "latency_mean_ms": result.mean_latency_ms,
        "latency_p95_ms": result.latency_quantile_ms(0.95),
        "deadline_miss_rate": result.deadline_miss_rate,
        "info_age_mean_ms": result.information_age_ms,
        "accepted": outcomes["ACCEPT"],
        "degraded": outcomes["DEGRADE"],
        "rejected": outcomes["REJECT"],
        "genuine_rejected": result.genuine_rejected,
        "faults_injected": faults,
        "bad_accepts": result.bad_accepts,
        "verdict_match_rate": sum(result.expected_match.values()) / expected_total if expected_total else None,
    }


# -- congestion ----------------------------------------------------------------

#: receivers per congestion run (the nearest to the centre): more coordination samples
CONGESTION_RECEIVERS = 8


def _congestion(cell: Cell) -> dict[str, Scalar]:
    """Prioritisation off and on over the same cell (same scenario, seed and
    link streams): the paired arms of spec/congestion.md's ablation."""
    from dataclasses import replace

    from ..traces.congestion import ARM_FIGURES, OfferedLoad, measure_trace

    base = trace_config(cell)
    # episodes every 12 s (the shortest period) for more coordination traffic
    scenario = replace(base.scenario, episode_period_s=12.0)
    out: dict[str, Scalar] = {}
    arms = {}
    for arm, on in (("off", False), ("on", True)):
        load = OfferedLoad(priority_queueing=on, beacon_adaptation=on)
        config = replace(base, scenario=scenario, congestion=load, receivers=min(CONGESTION_RECEIVERS, cell.aircraft))
        arms[arm] = measure_trace(config)
        for f in ARM_FIGURES:
            out[f"{f}_{arm}"] = arms[arm][f]
    for f in _CNG_DELTAS:
        a, b = arms["off"][f], arms["on"][f]
        out[f"d_{f}"] = None if a is None or b is None else b - a
    return out


# -- context -----------------------------------------------------------------


def _context(cell: Cell) -> dict[str, Scalar]:
    """The context model of a ``context-Cn`` cell, without frames [CTX-012]."""
    from ..traces.context import context_stats_from_truth, simulate_context

    if not cell.scenario.startswith("context-"):
        raise ValueError(f"task 'context' needs a context-C0..C3 scenario, got {cell.scenario!r}")
    config = trace_config(cell)
    truth = simulate_context(config.scenario, config.link)
    f = context_stats_from_truth(truth).figures()
    return {
        "affected": f["affected"],
        "strategic_full": f["strategicFull"],
        "never_strategic_only": f["neverInformedStrategicOnly"],
        "never_with_v2v": f["neverInformedWithV2v"],
        "awareness_strategic_s": f["awarenessStrategicMeanS"],
        "awareness_v2v_s": f["awarenessV2vMeanS"],
        "awareness_combined_s": f["awarenessCombinedMeanS"],
        "v2v_gain_s": f["v2vGainMeanS"],
        "stale_strategic_s": f["staleWindowStrategicMeanS"],
        "stale_with_v2v_s": f["staleWindowWithV2vMeanS"],
        "relays_sent": truth["relaysSent"],
    }


# -- conformance -------------------------------------------------------------


def _conformance(cell: Cell) -> dict[str, Scalar]:
    from conformance.adapter import ProcessIut
    from conformance.cases import catalog, configure_for, tx_checker
    from conformance.runner import run_cases, select_cases

    cases = select_cases(catalog(), list(cell.cases))  # the catalog is built once per process
    if not cases:
        raise ValueError(f"no conformance case matches {', '.join(cell.cases)}")
    iut = ProcessIut(list(cell.iut))
    run = run_cases(cases, iut, configure=configure_for, tx_checker=tx_checker, case_timeout=cell.timeout)
    counts = run.counts()
    return {
        "cases": len(run.results),
        "passed": counts.get("PASS", 0),
        "failed": counts.get("FAIL", 0),
        "inconclusive": counts.get("INCONCLUSIVE", 0),
        "errors": counts.get("ERROR", 0),
        "unsupported": counts.get("UNSUPPORTED", 0),
        "non_strict": counts.get("NON-STRICT", 0),
        "restarts": run.restarts,
    }
