"""``v2v trace generate --link PROFILE``: a single trace through the link
profile a campaign names (spec/link-model.md), and without the flag exactly
the trace it always was [TRC-024]."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from v2vproto.campaign.calibration import CALIBRATED, cell_link_model
from v2vproto.cli import main
from v2vproto.traces import FaultConfig, LinkModel, ScenarioConfig, TraceConfig, generate_trace, impairment_class
from v2vproto.traces.link import STRUCTURE_DEFAULTS
from v2vproto.traces.scenario import EPISODE_KINDS

SHORT = ["--aircraft", "6", "--duration", "2", "--seed", "3", "--faults", "spoof"]


def _link_metadata(capsys: pytest.CaptureFixture[str], path: Path) -> dict:
    capsys.readouterr()
    assert main(["trace", "info", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)["metadata"]["link"]


@pytest.mark.rule("TRC-024")
def test_link_calibrated_records_the_calibrated_values(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "c.mcap"
    assert main(["trace", "generate", "-o", str(path), *SHORT, "--impairment", "N1", "--link", "calibrated", "--json"]) == 0
    link = _link_metadata(capsys, path)
    assert {k: link[k] for k in CALIBRATED} == CALIBRATED
    assert link["impairment"]["name"] == "N1" and link["range_m"] == 1000.0
    # the very model a campaign cell of this profile and class runs
    assert LinkModel.from_dict(link) == cell_link_model("calibrated", "N1")

    ranged = tmp_path / "r.mcap"
    assert main(["trace", "generate", "-o", str(ranged), *SHORT, "--link", "calibrated", "--range", "600"]) == 0
    link = _link_metadata(capsys, ranged)
    assert link["range_m"] == 600.0 and link["floor_loss"] == CALIBRATED["floor_loss"]


@pytest.mark.rule("TRC-024")
def test_without_link_the_trace_is_unchanged(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plain, default = tmp_path / "a.mcap", tmp_path / "b.mcap"
    assert main(["trace", "generate", "-o", str(plain), *SHORT]) == 0
    assert main(["trace", "generate", "-o", str(default), *SHORT, "--link", "default"]) == 0
    # the model the command built before --link existed
    before = tmp_path / "before.mcap"
    generate_trace(
        TraceConfig(
            scenario=ScenarioConfig(n_aircraft=6, density=50.0, duration_s=2.0, seed=3, episodes=EPISODE_KINDS),
            link=LinkModel(impairment=impairment_class("N0"), range_m=1000.0),
            faults=FaultConfig(rates={"spoof": 0.05}),
        ),
        before,
    )
    assert plain.read_bytes() == default.read_bytes() == before.read_bytes()
    assert not set(STRUCTURE_DEFAULTS) & set(_link_metadata(capsys, plain))


def test_link_help_and_a_bad_profile(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        main(["trace", "generate", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "--link PROFILE" in out and "'calibrated'" in out and "'default'" in out
    with pytest.raises(SystemExit) as exc:
        main(["trace", "generate", "-o", str(tmp_path / "x.mcap"), "--link", "bogus"])
    assert exc.value.code == 2 and "invalid choice: 'bogus'" in capsys.readouterr().err
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.rule("TRC-023", "TRC-024")
def test_trace_info_shows_the_parameters_that_differ_from_the_defaults(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plain, calibrated = tmp_path / "p.mcap", tmp_path / "c.mcap"
    assert main(["trace", "generate", "-o", str(plain), *SHORT]) == 0
    assert main(["trace", "generate", "-o", str(calibrated), *SHORT, "--link", "calibrated"]) == 0
    capsys.readouterr()
    assert main(["trace", "info", str(plain)]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if line.startswith("  ")}
    assert lines["model"].split(None, 1)[1] == "defaults"
    assert main(["trace", "info", str(calibrated)]) == 0
    shown = {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if line.startswith("  ")}["model"]
    for name, value in CALIBRATED.items():
        if name != "range_m" and value != STRUCTURE_DEFAULTS.get(name, LinkModel().to_dict().get(name)):
            assert f"{name}={value:g}" in shown if isinstance(value, float) else f"{name}={value}" in shown, (name, shown)
