"""The runner survives any adapter output [IUT-006], [IUT-040], [IUT-041]:
a malformed answer (nested past any sane depth, lists where the runner
expects scalars, a line past the length limit, bytes that are not UTF-8, a
lone surrogate) is an ERROR for the case in progress, the adapter is
restarted and the run goes on, with whole JSON and JUnit reports and no
traceback.  An adapter that cannot start at all is one line and exit 2, with
its own standard error [IUT-042]."""

from __future__ import annotations

import json
import sys
import textwrap
import xml.etree.ElementTree as ET

import pytest

from conformance.protocol import MAX_DEPTH, MAX_LINE, ProtocolError, decode_line

from .conformance_helpers import v2v

#: A reference adapter whose k-th start misbehaves with MODES[k], once, on
#: the first request of that mode's operation (later starts behave).
HOSTILE = textwrap.dedent(
    """
    import json, os, sys
    from conformance.iut import ReferenceIut

    modes, state = sys.argv[1].split(","), sys.argv[2]
    starts = int(open(state).read()) if os.path.exists(state) else 0
    open(state, "w").write(str(starts + 1))
    mode = modes[starts] if starts < len(modes) else None
    target = {"tick-list": "tick", "query-list": "query"}.get(mode, "rx")
    iut = ReferenceIut()
    out = sys.stdout.buffer
    for line in sys.stdin:
        req = json.loads(line)
        if mode is not None and req["op"] == target:
            rid = req["id"]
            if mode == "deep":  # past the interpreter's recursion limit
                out.write(b'{"id": %d, "ok": true, "verdict": ' % rid + b"[" * 200000 + b"]" * 200000 + b"}\\n")
            elif mode == "deep100":  # within the interpreter's recursion limit, past the protocol's
                out.write(b'{"id": %d, "ok": true, "verdict": "ACCEPT", "reason": "ACCEPTED", "events": ' % rid
                          + b"[" * 100 + b"]" * 100 + b"}\\n")
            elif mode == "huge":
                out.write(b'{"id": %d, "ok": true, "verdict": "ACCEPT", "reason": "' % rid + b"x" * (40 << 20) + b'"}\\n')
            elif mode == "bytes":
                out.write(b'{"id": %d, "ok": true, "verdict": "ACCEPT", "reason": "\\xff\\xfe"}\\n' % rid)
            elif mode == "surrogate":
                out.write(b'{"id": %d, "ok": true, "verdict": "ACCEPT", "reason": "\\\\ud800"}\\n' % rid)
            elif mode == "rx-list":
                out.write(json.dumps({"id": rid, "ok": True, "verdict": "DEGRADE", "reason": "ACCEPTED", "authority": ["FULL"]}).encode() + b"\\n")
            elif mode == "tick-list":
                out.write(json.dumps({"id": rid, "ok": True, "expired": [{"kind": "transaction", "initiator": [1, 2], "transactionId": {"x": 1}}]}).encode() + b"\\n")
            elif mode == "query-list":
                out.write(json.dumps({"id": rid, "ok": True, req["what"]: [{"initiator": [1], "transactionId": {"a": 1}, "state": ["committed"],
                                                                          "stationId": [7], "sequence": {}, "authority": []}]}).encode() + b"\\n")
            out.flush()
            mode = None
            continue
        out.write(json.dumps(iut.handle(req)).encode() + b"\\n"); out.flush()
    """
)

#: each mode, and what the ERROR's message says
MODES = {
    "deep": "nested deeper than", "deep100": "nested deeper than", "huge": "longer than",
    "bytes": "not UTF-8", "surrogate": "not UTF-8", "rx-list": "rx response.authority",
    "tick-list": "tick response.expired[0].initiator: expected an integer",
    "query-list": "query response.transactions[0].initiator: expected an integer",
}
#: six cases with an rx (one rx mode each), then four with rx, tick and
#: query: the tick mode hits SEQ-004-a, the query mode LIF-005-a, and the
#: last two run on an adapter that behaves
CASES = ("SEC-002-b", "SEC-003-a", "SEC-003-b", "SEC-004-a", "SEC-004-b", "ENC-005-a", "SEQ-004-a", "LIF-005-a", "LIF-006-a", "BEL-002-a")


@pytest.mark.rule("IUT-006", "IUT-040", "IUT-041")
def test_every_malformed_answer_is_one_error_and_the_run_goes_on(tmp_path):
    script = tmp_path / "hostile.py"
    script.write_text(HOSTILE)
    iut = f"{sys.executable} {script} {','.join(MODES)} {tmp_path / 'starts'}"
    sel = [a for c in CASES for a in ("-k", c)]
    rj, rx = tmp_path / "r.json", tmp_path / "r.xml"
    proc = v2v("conformance", "run", "--iut", iut, *sel, "--workers", "1", "--json", str(rj), "--junit", str(rx), "--no-progress")
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr[-3000:]
    assert proc.returncode == 1, proc.stderr[-3000:]
    report = json.loads(rj.read_text())
    results = report["results"]
    assert [r["id"] for r in results] == list(CASES)
    assert [r["verdict"] for r in results] == ["ERROR"] * len(MODES) + ["PASS", "PASS"], [(r["id"], r["verdict"], r["message"]) for r in results]
    for r, (mode, says) in zip(results, MODES.items()):
        assert says in r["message"], (mode, r["message"])
    assert report["restarts"] == len(MODES)
    assert int(ET.parse(rx).getroot().get("errors")) == len(MODES)  # whole, valid XML


def test_decode_line_bounds_depth_length_and_text():
    assert decode_line(b'{"a": [[1]]}') == {"a": [[1]]}
    for bad, what in (
        (b"[" * (MAX_DEPTH + 1) + b"]" * (MAX_DEPTH + 1), "nested"),
        (b"[" * 100000 + b"]" * 100000, "nested"),
        (b'{"x": "' + b"a" * MAX_LINE + b'"}', "longer than"),
        (b'"\\udc80"', "not UTF-8"),
        (b"\xc3\x28", "not UTF-8"),
    ):
        with pytest.raises(ProtocolError, match=what):
            decode_line(bad)


@pytest.mark.rule("IUT-042")
@pytest.mark.parametrize("command", ["fuzz", "run"])
def test_an_iut_that_cannot_start_is_one_line_and_exit_2_with_its_stderr(tmp_path, command):
    script = tmp_path / "broken.py"
    script.write_text("import sys\nsys.stderr.write('vendor-stack: licence file not found\\n')\nsys.exit(3)\n")
    extra = ["--out", str(tmp_path / "f")] if command == "fuzz" else ["--json", str(tmp_path / "r.json")]
    proc = v2v("conformance", command, "--iut", f"{sys.executable} {script}", *extra)
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "vendor-stack: licence file not found" in proc.stderr
    assert "ERROR" not in proc.stdout  # no row per case
    assert "Traceback" not in proc.stderr and "PyMemoryView" not in proc.stderr
    assert len([line for line in proc.stderr.splitlines() if line.startswith("error:")]) == 1
    assert not (tmp_path / "r.json").exists()  # no report of a run that never ran


def test_a_command_that_does_not_exist_is_one_line_and_exit_2():
    proc = v2v("conformance", "run", "--iut", "/nonexistent/iut-binary", "-k", "SEC-030-a")
    assert proc.returncode == 2 and "command not found" in proc.stderr and "Traceback" not in proc.stderr
    assert "ERROR" not in proc.stdout


def test_an_adapter_that_exits_at_once_leaves_no_thread_traceback(tmp_path):
    # it used to race the stderr reader against the stream being closed
    script = tmp_path / "gone.py"
    script.write_text("import sys\nsys.stderr.write('x' * 100000 + '\\n' + 'bye\\n')\n")
    for _ in range(5):
        proc = v2v("conformance", "run", "--iut", f"{sys.executable} {script}", "-k", "SEC-030-a")
        assert proc.returncode == 2 and "bye" in proc.stderr
        assert "Exception in thread" not in proc.stderr and "PyMemoryView" not in proc.stderr, proc.stderr[-2000:]


@pytest.mark.rule("IUT-040")
def test_a_tcp_adapter_sending_an_endless_line_is_bounded():
    import socket
    import threading

    from conformance.adapter import IutFailure, TcpIut

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]

    def serve() -> None:
        conn, _ = server.accept()
        conn.recv(65536)
        try:
            chunk = b"x" * (1 << 20)
            for _ in range(MAX_LINE // len(chunk) + 8):  # a line with no end, past the limit
                conn.sendall(chunk)
        except OSError:
            pass
        finally:
            conn.close()

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    iut = TcpIut("127.0.0.1", port, request_timeout=60)
    try:
        with pytest.raises(IutFailure, match="longer than"):
            iut.start()
    finally:
        iut.close()
        server.close()
        t.join(timeout=10)
