"""Parallel replay (receiver partitions, several traces) merges into exactly the serial result."""

from __future__ import annotations

import pytest

from v2vproto.cli import main
from v2vproto.perf import replay_parallel
from v2vproto.traces.replay import replay_trace


@pytest.fixture(scope="module")
def traces(tmp_path_factory):
    d = tmp_path_factory.mktemp("par")
    paths = []
    for seed, faults in ((1, "mixed"), (2, "spoof,replay")):
        path = d / f"t{seed}.mcap"
        argv = ["trace", "generate", "--aircraft", "12", "--receivers", "4", "--duration", "2", "--faults", faults,
                "--fault-rate", "0.2", "--seed", str(seed), "-o", str(path), "--json"]  # fmt: skip
        assert main(argv) == 0
        paths.append(str(path))
    return paths


def test_receiver_partitions_merge_into_the_serial_replay(traces):
    serial = replay_trace(traces[0]).to_dict()
    assert replay_parallel([traces[0]], workers=2).to_dict() == serial
    assert replay_parallel([traces[0]], workers=3).to_dict() == serial


def test_partitions_split_the_frames(traces):
    parts = [replay_trace(traces[0], partition=(k, 2)) for k in range(2)]
    serial = replay_trace(traces[0])
    assert all(p.frames > 0 for p in parts)
    assert sum(p.frames for p in parts) == serial.frames
    assert [p.traces for p in parts] == [1, 0]


def test_several_traces_merge(traces):
    serial = replay_trace(traces[0]).merge(replay_trace(traces[1])).to_dict()
    assert replay_parallel(traces, workers=2).to_dict() == serial
    assert replay_parallel(traces, workers=1).to_dict() == serial


def test_a_bad_partition_is_refused(traces):
    with pytest.raises(ValueError):
        replay_trace(traces[0], partition=(2, 2))


def test_the_cli_replays_on_several_workers(traces, capsys):
    assert main(["trace", "replay", traces[0], "--json", "--workers", "1"]) == 0
    one = capsys.readouterr().out
    assert main(["trace", "replay", traces[0], "--json", "--workers", "2"]) == 0
    two = capsys.readouterr().out
    assert one == two


def test_the_conformance_runner_on_several_iuts_gives_the_serial_results(tmp_path):
    """Cases dealt to two IUT processes merge back, in case order, into the serial run."""
    import json
    import sys

    reports = {}
    for workers in (1, 2):
        path = tmp_path / f"run{workers}.json"
        argv = ["conformance", "run", "--iut", f"{sys.executable} -m v2vproto iut", "--workers", str(workers),
                "--no-progress", "--json", str(path), "-k", "SEC-*"]  # fmt: skip
        assert main(argv) == 0
        doc = json.loads(path.read_text())
        reports[workers] = [(r.get("id") or r.get("case"), r["verdict"]) for r in doc["results"]]
    assert len(reports[1]) > 2
    assert reports[1] == reports[2]
