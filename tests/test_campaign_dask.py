"""The Dask backend on a LocalCluster on this machine (loopback only), one
cluster for the module [CMP-002], [CMP-003]."""

from __future__ import annotations

import pytest

distributed = pytest.importorskip("distributed")

from v2vproto.campaign.backends import BackendError, DaskBackend, LocalBackend  # noqa: E402
from v2vproto.campaign.results import read_results  # noqa: E402
from v2vproto.campaign.runner import run_campaign  # noqa: E402
from v2vproto.campaign.spec import parse_spec  # noqa: E402

SPEC = parse_spec(
    """
[campaign]
name = "dask"
duration = 1.0
aircraft = 4
[grid]
scenario = ["crossing"]
density = [100]
impairment = ["N0", "N2"]
fault = ["replay"]
auth = [true, false]
seeds = 2
"""
)


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, protocol="tcp", host="127.0.0.1",
        dashboard_address=None,
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def strip(rows):
    return {r["cell"]: {k: v for k, v in r.items() if k != "elapsed_s"} for r in rows}


@pytest.mark.rule("CMP-002")
def test_dask_runs_every_cell_and_matches_the_local_pool(tmp_path, client):
    dask_csv, local_csv = tmp_path / "d.csv", tmp_path / "l.csv"
    backend = DaskBackend(client)
    assert "2 workers" in backend.describe()
    summary = run_campaign(SPEC, dask_csv, backend)
    assert summary.ran == len(SPEC) and summary.errors == 0
    run_campaign(SPEC, local_csv, LocalBackend(2))
    assert strip(read_results(dask_csv)[1]) == strip(read_results(local_csv)[1])


@pytest.mark.rule("CMP-003")
def test_dask_resume_runs_only_the_missing_cells(tmp_path, client):
    path = tmp_path / "r.csv"
    seen = []

    def stop(cell, row):
        seen.append(cell.key)
        if len(seen) == 3:
            raise KeyboardInterrupt

    first = run_campaign(SPEC, path, DaskBackend(client), on_row=stop)
    assert first.interrupted and first.ran == 3
    second = run_campaign(SPEC, path, DaskBackend(client))
    assert second.skipped == 3 and second.ran == len(SPEC) - 3
    assert sorted(r["cell"] for r in read_results(path, dedupe=False)[1]) == sorted(c.key for c in SPEC.cells())


def test_an_address_where_no_scheduler_listens_is_a_backend_error():
    with pytest.raises(BackendError, match="cannot reach the Dask scheduler"):
        DaskBackend("tcp://127.0.0.1:9", timeout=1)


def test_cli_runs_on_a_scheduler_address(tmp_path, client, capsys):
    import json

    from v2vproto.cli import main

    spec = tmp_path / "c.toml"
    spec.write_text(
        '[campaign]\nname = "cli"\nduration = 1.0\naircraft = 4\n'
        '[grid]\nscenario = ["hotspot"]\ndensity = [150]\nimpairment = ["N1"]\nseeds = 2\n'
    )
    address = client.scheduler.address
    assert address.startswith("tcp://127.0.0.1:")
    out = tmp_path / "r.csv"
    assert main(["campaign", "run", str(spec), "-o", str(out), "--scheduler", address, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["ran"] == 2 and summary["backend"].startswith("dask scheduler tcp://127.0.0.1:")
    assert main(["campaign", "run", str(spec), "--scheduler", address, "--workers", "2"]) == 2
