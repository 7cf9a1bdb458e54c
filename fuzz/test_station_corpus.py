"""Replay every case in ``fuzz/corpus/station/`` through a fresh reference
station (see fuzz/corpus/station/README.md).

A case is a JSON object: ``description``, ``config`` (StationConfig
overrides) and ``steps``, each ``{"time": Time64, "frame": hex, "expect":
class}`` with class ``ACCEPT``, ``DEGRADE``, ``REJECT``, ``accepted``
(ACCEPT or DEGRADE) or ``any``.  The file name's prefix (``accept-``,
``degrade-``, ``reject-``, ``any-``) is the class of its last step.  Every
verdict must be well formed and come from the pipeline, not from
``receive``'s safety net (fuzz/test_station_verdicts.py::check_verdict);
no step may hang.  Frames are signed with fuzz/station_env.py's PKI, which is
built from fixed seeds.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fuzz.profiles import hard_timeout
from fuzz.station_env import make_station
from fuzz.targets import CORPUS
from fuzz.test_station_verdicts import check_verdict
from v2vproto.reasons import Outcome

STATION_CORPUS = CORPUS / "station"
PREFIXES = {"accept": "ACCEPT", "degrade": "DEGRADE", "reject": "REJECT", "any": "any"}


def _cases() -> list:
    paths = sorted(STATION_CORPUS.glob("*.json"))
    assert paths, "fuzz/corpus/station holds no case"
    return [pytest.param(p, id=p.name) for p in paths]


def replay(case: dict) -> list:
    """The verdicts of a case's steps, in order (one fresh station)."""
    station = make_station(**case.get("config", {}))
    verdicts = []
    for i, step in enumerate(case["steps"]):
        with hard_timeout(what=f"step {i}"):
            verdicts.append(check_verdict(station.receive(bytes.fromhex(step["frame"]), step["time"]), authenticate=station.config.authenticate))
    return verdicts


def matches(expect: str, outcome: Outcome) -> bool:
    if expect == "any":
        return True
    if expect == "accepted":
        return outcome is not Outcome.REJECT
    return outcome.value == expect


@pytest.mark.rule("RCV-002", "GEN-002")
@pytest.mark.parametrize("path", _cases())
def test_station_corpus_case(path: Path) -> None:
    prefix = path.name.split("-", 1)[0]
    assert prefix in PREFIXES, f"{path.name}: name must start with {', '.join(p + '-' for p in PREFIXES)}"
    case = json.loads(path.read_text(encoding="utf-8"))
    assert case.get("description") and case["steps"], path.name
    assert case["steps"][-1]["expect"] == PREFIXES[prefix], f"{path.name}: the last step must expect {PREFIXES[prefix]}"
    for i, (step, v) in enumerate(zip(case["steps"], replay(case))):
        assert matches(step["expect"], v.outcome), f"step {i}: expected {step['expect']}, got {v.outcome.value} {v.reason.name} [{v.rule}] {v.detail}"


def test_the_atheris_station_harness_runs_its_seeds_without_atheris(tmp_path: Path) -> None:
    """fuzz/atheris_station.py's input format and invariant, on its own seeds
    (atheris itself is not needed: ``test_one_input`` is plain Python)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("atheris_station", Path(__file__).with_name("atheris_station.py"))
    harness = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(harness)  # type: ignore[union-attr]
    harness._write_seeds(tmp_path)
    seeds = sorted(tmp_path.iterdir())
    assert len(seeds) >= 12
    for path in seeds[:24]:
        harness.test_one_input(path.read_bytes())
    assert harness.session(harness.encode_session(b"\x03", authenticate=False, primed=True, offset_ms=-5)) == (False, True, -5000, b"\x03")
