"""Trace format version 2 still reads version 1 traces (spec/traces.md
TRC-007): a v1 trace written by the last code that wrote v1 (tests/data,
see its README) replays to the figures that code gave, decodes, exports and
imports back as a v2 trace that replays the same."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from v2vproto.traces import iter_trace, read_metadata
from v2vproto.traces.pcap import export_capture, import_capture
from v2vproto.traces.replay import replay_trace

DATA = Path(__file__).parent / "data"
V1 = DATA / "trace-v1.mcap"


@pytest.mark.rule("TRC-007", "TRC-061")
def test_a_version_1_trace_replays_to_the_figures_its_writer_gave() -> None:
    meta = read_metadata(V1)[0]
    assert meta["format"] == "v2v-trace/1"
    want = json.loads((DATA / "trace-v1.replay.json").read_text())
    # every figure its writer gave (later versions may add keys, never change these)
    got = replay_trace(V1).to_dict()
    assert {k: got[k] for k in want} == want
    proc = subprocess.run(["v2v", "trace", "replay", str(V1), "--json"], capture_output=True, text=True)
    got = json.loads(proc.stdout)
    assert proc.returncode == 0 and {k: got[k] for k in want} == want


@pytest.mark.rule("TRC-007", "TRC-072", "DEC-023")
def test_a_version_1_trace_converts_to_version_2_with_the_same_frames(tmp_path: Path) -> None:
    cap, v2 = tmp_path / "t.pcapng", tmp_path / "t2.mcap"
    n = export_capture(V1, cap)
    assert import_capture(cap, v2) == n == 24
    assert read_metadata(v2)[0]["format"] == "v2v-trace/2"
    a, b = list(iter_trace(V1)), list(iter_trace(v2))
    assert [(x.receiver, x.rx_ns, x.tx_ns, x.frame, x.label) for x in a] == [(y.receiver, y.rx_ns, y.tx_ns, y.frame, y.label) for y in b]
    one, two = replay_trace(V1).to_dict(), replay_trace(v2).to_dict()
    one["link"].pop("prr"), two["link"].pop("prr")  # the import carries no ground-truth summary
    assert one == two
    # v2v decode reads both the same way, frame by frame
    outs = [subprocess.run(["v2v", "decode", str(p), "--trust", "embedded", "--json"], capture_output=True, text=True).stdout for p in (V1, v2)]
    rows = [[json.loads(line) for line in o.splitlines()] for o in outs]
    assert len(rows[0]) == 24 and rows[0] == rows[1]
