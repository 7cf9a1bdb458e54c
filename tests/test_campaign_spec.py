"""Campaign files [CMP-001] and cell keys [CMP-002]."""

from __future__ import annotations

import pytest

from v2vproto.campaign import examples
from v2vproto.campaign.spec import CampaignSpecError, parse_spec

BASE = """
[campaign]
name = "t"
duration = 2
[grid]
scenario = ["crossing"]
density = [50, 100]
impairment = ["N0", "N3"]
seeds = 2
"""


@pytest.mark.rule("CMP-001")
@pytest.mark.parametrize(
    "text, key, problem",
    [
        (BASE.replace("density = [50, 100]", "density = [50, -5]"), "grid.density[1]", "positive number"),
        (BASE.replace("density = [50, 100]", "densty = [50]"), "grid.densty", "unknown key"),
        (BASE.replace('impairment = ["N0", "N3"]', 'impairment = ["N4"]'), "grid.impairment[0]", "N0, N1, N2, N3"),
        (BASE.replace("seeds = 2", "seeds = [1, 1]"), "grid.seeds", "twice"),
        (BASE.replace("seeds = 2", "seeds = 0"), "grid.seeds", "at least 1"),
        (BASE.replace('scenario = ["crossing"]', 'scenario = ["motorway"]'), "grid.scenario[0]", "unknown scenario family"),
        (BASE + 'fault = ["spoof", "bogus"]\n', "grid.fault[1]", "unknown fault family"),
        (BASE.replace("duration = 2", ""), "campaign.duration", "missing"),
        (BASE.replace('name = "t"', 'name = "t"\ntask = "fly"'), "campaign.task", "replay, conformance"),
        (BASE.replace('name = "t"', 'name = "t"\ntask = "conformance"'), "conformance", "needs a [conformance] table"),
        (BASE + "[conformance]\niut = ['x']\n", "conformance", "only allowed"),
        (BASE.replace('name = "t"', 'name = "t"\naircraft = 1'), "campaign.aircraft", "2..2000"),
        ("[campaign\n", "", "not valid TOML"),
    ],
)
def test_invalid_files_are_refused_naming_the_key(text, key, problem):
    with pytest.raises(CampaignSpecError) as info:
        parse_spec(text, source="c.toml")
    assert info.value.key == key
    assert problem in str(info.value)
    assert str(info.value).startswith("c.toml: ")


@pytest.mark.rule("CMP-002")
def test_the_grid_expands_in_file_order_with_readable_stable_keys():
    spec = parse_spec(BASE)
    cells = spec.cells()
    assert len(cells) == len(spec) == 2 * 2 * 2
    assert [c.run_key for c in cells[:3]] == [
        "replay/crossing/d50/N0/none/auth/s0/t2/a40/calibrated",
        "replay/crossing/d50/N0/none/auth/s1/t2/a40/calibrated",
        "replay/crossing/d50/N3/none/auth/s0/t2/a40/calibrated",
    ]
    # ... and the fingerprint of the link model's values [CMP-006]
    assert [c.key for c in cells[:3]] == [f"{c.run_key}/link{c.link_fp}" for c in cells[:3]]
    assert cells[0].link_fp == cells[1].link_fp != cells[2].link_fp  # N0 and N3 differ
    assert len({c.key for c in cells}) == len(cells)


@pytest.mark.rule("CMP-004")
def test_the_fingerprint_follows_what_the_runs_compute_not_the_name():
    a = parse_spec(BASE)
    renamed = parse_spec(BASE.replace('name = "t"', 'name = "other"\ndescription = "x"'))
    longer = parse_spec(BASE.replace("duration = 2", "duration = 3"))
    more_seeds = parse_spec(BASE.replace("seeds = 2", "seeds = 3"))
    assert a.fingerprint() == renamed.fingerprint()
    assert len({a.fingerprint(), longer.fingerprint(), more_seeds.fingerprint()}) == 3


def test_fault_specifications_and_auth_lists_are_accepted():
    spec = parse_spec(BASE + 'fault = ["none", "spoof=0.02,replay"]\nauth = [true, false]\n')
    assert spec.fault == ("none", "spoof=0.02,replay") and spec.auth == (True, False)
    assert "noauth" in spec.cells()[-1].key


def test_conformance_cells_carry_the_iut_in_their_key():
    text = BASE.replace('name = "t"', 'name = "t"\ntask = "conformance"') + '[conformance]\niut = "python -m some.iut"\n'
    spec = parse_spec(text)
    assert spec.iut == ("python", "-m", "some.iut")
    other = parse_spec(text.replace("some.iut", "other.iut"))
    assert spec.cells()[0].key != other.cells()[0].key


def test_every_built_in_example_is_valid():
    names = examples.available()
    assert {"smoke", "paper-envelope"} <= set(names)
    for name in names:
        assert len(parse_spec(examples.text(name), source=name)) > 0
    with pytest.raises(KeyError, match="unknown example"):
        examples.text("nope")
