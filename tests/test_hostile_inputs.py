"""The hostile-input budget, one test per input kind (spec/decoding.md
DEC-040..DEC-044): small generated files that declare huge sizes are read in
bounded memory; MCAP chunks are decompressed only up to what they declare,
their CRCs are checked, a cut trace decodes up to the cut; hex lines are
streamed; pcap/pcapng records and blocks are never read whole past the bound.

Memory is measured in a subprocess (peak RSS, ``resource``) or with
tracemalloc, against bounds the unbounded readers exceed several times over.
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import textwrap
import tracemalloc
import zlib
from pathlib import Path

import pytest

from v2vproto.frameio import FrameSource, SourceEnd
from v2vproto.frameio.formats import MCAP_MAGIC
from v2vproto.frameio.pcap import MAX_BLOCK, CaptureWriter, read_records
from v2vproto.frameio.source import MEMORY_BUDGET
from v2vproto.frameio.errors import CaptureTruncated, FrameError
from v2vproto.traces import FaultConfig, ScenarioConfig, TraceConfig, generate_trace, iter_trace
from v2vproto.traces.mcap_io import TraceError, TraceWriter, read_metadata

T0 = 1_780_315_200_000_000_000
BOMB = 512 << 20  # what the bombs below decompress to without a bound: twice the budget


# -- helpers: MCAP records by hand ---------------------------------------------------


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def _s(text: str) -> bytes:
    b = text.encode()
    return struct.pack("<I", len(b)) + b


def _map(d: dict[str, str]) -> bytes:
    body = b"".join(_s(k) + _s(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


def _chunk(records: bytes, compression: str, data: bytes, usize: int | None = None, crc: int | None = None) -> bytes:
    usize = len(records) if usize is None else usize
    crc = zlib.crc32(records) if crc is None else crc
    body = struct.pack("<QQQI", T0, T0, usize, crc) + _s(compression) + struct.pack("<Q", len(data)) + data
    return _record(0x06, body)


def _hostile_trace(path: Path, chunk: bytes, meta: dict) -> None:
    """A v2vproto trace whose only chunk is ``chunk``, after the metadata."""
    header = _record(0x01, _s("v2vproto") + _s("hostile"))
    metadata = _record(0x0C, _s("v2v.trace") + _map({k: json.dumps(v) for k, v in meta.items()}))
    footer = _record(0x02, struct.pack("<QQI", 0, 0, 0))
    path.write_bytes(MCAP_MAGIC + header + metadata + chunk + _record(0x0F, struct.pack("<I", 0)) + footer + MCAP_MAGIC)


def _channel(cid: int = 1, topic: str = "/v2v/rx/7/frames", encoding: str = "cdr") -> bytes:
    return _record(0x04, struct.pack("<HH", cid, 0) + _s(topic) + _s(encoding) + _map({}))


def _peak_rss_mib(*argv: str) -> tuple[int, float, str]:
    """Run ``v2v ARGV`` in a fresh interpreter under a 2 GiB address-space
    limit: (exit status, peak RSS in MiB, stderr)."""
    code = textwrap.dedent(
        f"""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
        from v2vproto.cli import main
        try:
            rc = main({list(argv)!r})
        except SystemExit as exc:
            rc = exc.code
        except MemoryError:
            rc = 99
        print("PEAK", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)
        sys.exit(rc)
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    peak = [line for line in proc.stderr.splitlines() if line.startswith("PEAK")]
    assert peak, proc.stderr
    return proc.returncode, int(peak[-1].split()[1]) / 1024, proc.stderr


@pytest.fixture(scope="module")
def small_trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("hostile") / "t.mcap"
    generate_trace(TraceConfig(scenario=ScenarioConfig(n_aircraft=4, duration_s=1, seed=2), receivers=1), path)
    return path


@pytest.fixture(scope="module")
def meta(small_trace: Path) -> dict:
    return read_metadata(small_trace)[0]


# -- MCAP [DEC-041] -----------------------------------------------------------------


def _zstd_bomb(declare_size: bool) -> bytes:
    import zstandard

    c = zstandard.ZstdCompressor(level=1).compressobj(size=BOMB if declare_size else -1)
    zeros = bytes(1 << 20)
    return b"".join(c.compress(zeros) for _ in range(BOMB >> 20)) + c.flush()


def _lz4_bomb() -> bytes:
    import lz4.frame

    c = lz4.frame.LZ4FrameCompressor()
    zeros = bytes(1 << 20)
    return c.begin() + b"".join(c.compress(zeros) for _ in range(BOMB >> 20)) + c.flush()


@pytest.mark.slow
@pytest.mark.rule("DEC-040", "DEC-041")
@pytest.mark.parametrize("bomb", ["zstd-declared", "zstd-undeclared", "lz4"])
def test_a_decompression_bomb_costs_bounded_memory(tmp_path: Path, small_trace: Path, meta: dict, bomb: str) -> None:
    data = _lz4_bomb() if bomb == "lz4" else _zstd_bomb(bomb == "zstd-declared")
    assert len(data) < 4 << 20  # a small file ...
    path = tmp_path / f"{bomb}.mcap"
    # ... whose chunk declares 64 KiB, and whose data says (or would give) 512 MiB
    _hostile_trace(path, _chunk(b"", bomb.split("-")[0], data, usize=64 << 10, crc=0), meta)
    for command in (["decode", "--json"], ["trace", "replay", "--json"]):
        _, base, _ = _peak_rss_mib(*command[:-1], str(small_trace), command[-1])  # the tool's own
        rc, peak, err = _peak_rss_mib(*command[:-1], str(path), command[-1])
        assert rc == 1, err  # read, the chunk skipped with a warning, and the run fails
        assert "its records are skipped" in err
        # the budget over the tool's own; unbounded, the bomb alone is 512 MiB
        assert peak - base < MEMORY_BUDGET / (1 << 20) / 2, f"{command[0]}: peak {peak:.0f} MiB, {base:.0f} MiB on a small trace"


@pytest.mark.rule("DEC-041")
def test_a_chunk_over_the_cap_is_not_decompressed(tmp_path: Path, meta: dict) -> None:
    path = tmp_path / "huge.mcap"
    _hostile_trace(path, _chunk(b"", "zstd", b"\x28\xb5\x2f\xfd" + bytes(12), usize=5 << 30, crc=0), meta)
    warnings: list[str] = []
    tracemalloc.start()
    try:
        with FrameSource(str(path)) as src:
            items = list(src)
            warnings = src.warnings
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert items == [] and len(warnings) == 1 and "over the" in warnings[0] and "cap" in warnings[0]
    assert peak < 1 << 20


@pytest.fixture(scope="module")
def plain_trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A trace of uncompressed chunks (a byte flip there is not a zstd error but a CRC mismatch)."""
    src = tmp_path_factory.mktemp("plain") / "z.mcap"
    generate_trace(TraceConfig(scenario=ScenarioConfig(n_aircraft=6, duration_s=4, seed=5), faults=FaultConfig(rates={"mixed": 0.2}), receivers=1), src)
    meta = read_metadata(src)[0]
    leaps = int(meta["timeBase"]["leapSeconds"])
    out = src.with_name("plain.mcap")
    from v2vproto.traces.mcap_io import unix_ns_to_time64

    with TraceWriter(out, meta, list(meta["receivers"]), chunk_size=16 * 1024, compression="") as w:
        for f in iter_trace(src):
            w.write(f.receiver, unix_ns_to_time64(f.rx_ns, leaps), unix_ns_to_time64(f.tx_ns, leaps), f.frame, f.label)
    return out


@pytest.mark.rule("DEC-041")
def test_a_chunk_whose_crc_fails_is_skipped_with_a_warning(plain_trace: Path, tmp_path: Path) -> None:
    data = bytearray(plain_trace.read_bytes())
    whole = list(iter_trace(plain_trace))
    # flip one octet inside the envelope of a frame in the second chunk
    frame = whole[len(whole) // 2].frame
    at = data.find(frame, len(data) // 3)
    assert at > 0
    data[at + len(frame) // 2] ^= 0x01
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(TraceError, match="CRC mismatch"):
        list(iter_trace(bad))  # a library caller who gives no warn gets an error, never wrong frames
    warnings: list[str] = []
    got = list(iter_trace(bad, warn=warnings.append))
    assert "CRC mismatch" in warnings[0] and "skipped" in warnings[0]
    # labels first defined in the skipped chunk are missing: each such frame says so
    assert all("has not defined" in w for w in warnings[1:])
    assert 0 < len(got) < len(whole)
    seen = {(f.receiver, f.rx_ns, f.frame) for f in whole}
    assert all((g.receiver, g.rx_ns, g.frame) in seen for g in got)  # nothing altered got through
    # the command line: decode and replay say so and fail
    proc = subprocess.run(["v2v", "decode", str(bad), "--summary", "--json"], capture_output=True, text=True)
    assert proc.returncode == 1 and "CRC mismatch" in proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["frames"] == len(got) and doc["input"]["complete"] is False and doc["input"]["warnings"]
    proc = subprocess.run(["v2v", "trace", "replay", str(bad), "--json"], capture_output=True, text=True)
    assert proc.returncode == 1 and "CRC mismatch" in proc.stderr and json.loads(proc.stdout)["frames"] == len(got)


@pytest.mark.rule("DEC-042", "DEC-013")
def test_an_mcap_cut_short_decodes_up_to_the_cut(plain_trace: Path, tmp_path: Path) -> None:
    data = plain_trace.read_bytes()
    whole = list(iter_trace(plain_trace))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    proc = subprocess.run(["v2v", "decode", str(cut), "--json"], capture_output=True, text=True)
    recs = [json.loads(line) for line in proc.stdout.splitlines()]
    assert proc.returncode == 1 and "cut short" in proc.stderr and "[DEC-042]" in proc.stderr
    assert 0 < len(recs) < len(whole)
    assert [r["rxTimeNs"] for r in recs] == [f.rx_ns for f in whole[: len(recs)]]
    # losing only the footer loses no frame, and is still reported
    cut.write_bytes(data[:-20])
    proc = subprocess.run(["v2v", "decode", str(cut), "--summary", "--json"], capture_output=True, text=True)
    assert proc.returncode == 1 and json.loads(proc.stdout)["frames"] == len(whole)


# -- hex [DEC-043] ------------------------------------------------------------------


@pytest.mark.rule("DEC-040", "DEC-043")
def test_a_one_line_hex_file_is_streamed(tmp_path: Path) -> None:
    path = tmp_path / "one-line.hex"
    with path.open("wb") as fh:  # 64 MB of hex digits on one line, then a good frame
        block = b"00" * (1 << 20)
        for _ in range(32):
            fh.write(block)
        fh.write(b"\n0102\n")
    tracemalloc.start()
    try:
        with FrameSource(str(path)) as src:
            assert src.format == "hex"
            items = list(src)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert [i.data for i in items] == [None, b"\x01\x02"]
    assert items[0].error["rule"] == "DEC-043" and "line 1" in items[0].error["reason"]
    assert peak < 12 << 20, f"peak {peak} bytes for a {path.stat().st_size}-byte line"


@pytest.mark.rule("DEC-001")
def test_a_hex_typo_is_an_error_naming_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "typo.hex"
    path.write_text("# a comment\n0102zz\n")
    proc = subprocess.run(["v2v", "decode", str(path), "--json"], capture_output=True, text=True)
    (rec,) = [json.loads(line) for line in proc.stdout.splitlines()]
    assert proc.returncode == 1 and rec["ok"] is False and rec["error"]["stage"] == "input"
    assert "line 2, column 5: 'z' is not a hex digit" in rec["error"]["reason"]


# -- pcap / pcapng [DEC-044] -----------------------------------------------------------


@pytest.mark.rule("DEC-040", "DEC-044")
def test_a_large_pcapng_block_is_not_read_whole(tmp_path: Path) -> None:
    path = tmp_path / "big.pcapng"
    with CaptureWriter(path) as w:
        w.write(bytes(60), T0)
    small = path.read_bytes()
    epb = small[-struct.unpack("<I", small[-4:])[0] :]  # the last block: one EPB
    big_len = 24 << 20  # a 24 MiB packet block, far over MAX_BLOCK
    huge = struct.pack("<IIIIIII", 6, big_len, 0, 0, 0, big_len - 32, big_len - 32)
    with path.open("r+b") as fh:
        fh.seek(0, 2)
        fh.write(huge)
        fh.seek(big_len - len(huge) - 4, 1)  # a sparse file: the block's body is a hole
        fh.write(struct.pack("<I", big_len))
        fh.write(epb)
    tracemalloc.start()
    try:
        items = list(read_records(path))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert [type(i).__name__ for i in items] == ["RawRecord", "FrameError", "RawRecord"]
    assert items[1].rule == "DEC-044" and "exceeds" in items[1].message
    assert peak < MAX_BLOCK, f"peak {peak} bytes"


@pytest.mark.rule("DEC-044")
def test_an_epb_whose_captured_length_exceeds_its_block_is_flagged(tmp_path: Path) -> None:
    path = tmp_path / "lie.pcapng"
    with CaptureWriter(path) as w:
        w.write(bytes(60), T0)
        w.write(bytes(60), T0 + 1)
    data = bytearray(path.read_bytes())
    first = data.index(struct.pack("<II", 6, 12 + 20 + 60))
    struct.pack_into("<I", data, first + 8 + 12, 5000)  # captured length 5000 in an 92-octet block
    path.write_bytes(bytes(data))
    items = list(read_records(path))
    assert isinstance(items[0], FrameError) and items[0].rule == "DEC-044" and "captured length 5000" in items[0].message
    assert type(items[1]).__name__ == "RawRecord" and len(items) == 2


@pytest.mark.rule("DEC-044")
def test_pcap_records_that_declare_huge_lengths_are_not_read(tmp_path: Path) -> None:
    path = tmp_path / "lie.pcap"
    with CaptureWriter(path) as w:
        w.write(bytes(60), T0)
    good = path.read_bytes()[24:]
    with path.open("ab") as fh:
        fh.write(struct.pack("<IIII", 1, 0, 100_000, 100_000) + bytes(100_000) + good)  # too large: flagged, skipped
        fh.write(struct.pack("<IIII", 1, 0, 0xFFFFFFF0, 0xFFFFFFF0) + bytes(10))  # declares 4 GiB: the file is cut
    tracemalloc.start()
    try:
        items = list(read_records(path))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert [type(i).__name__ for i in items] == ["RawRecord", "FrameError", "RawRecord", "CaptureTruncated"]
    assert items[1].rule == "DEC-044" and isinstance(items[3], CaptureTruncated)
    assert peak < 64 << 10


@pytest.mark.rule("DEC-002", "DEC-015")
def test_a_capture_without_wsmp_says_so_and_fails(tmp_path: Path) -> None:
    path = tmp_path / "arp.pcapng"
    with CaptureWriter(path) as w:
        for i in range(3):
            w.write(bytes(12) + b"\x08\x06" + bytes(28), T0 + i)  # ARP
    proc = subprocess.run(["v2v", "decode", str(path)], capture_output=True, text=True)
    assert proc.returncode == 1 and "no WSMP frame" in proc.stderr and "3 record(s)" in proc.stderr


@pytest.mark.rule("DEC-031")
def test_the_annotated_capture_has_the_mode_of_every_other_output(tmp_path: Path) -> None:
    import os

    cap = tmp_path / "in.pcapng"
    with CaptureWriter(cap) as w:
        w.write_wsm(bytes.fromhex("0320"), T0)
    out = tmp_path / "out.pcapng"
    old = os.umask(0o022)
    try:
        subprocess.run(["v2v", "decode", str(cap), "--annotate", str(out)], capture_output=True, text=True)
        plain = tmp_path / "plain.bin"
        plain.write_bytes(b"")
    finally:
        os.umask(old)
    assert out.exists() and (out.stat().st_mode & 0o777) == (plain.stat().st_mode & 0o777) == 0o644
    assert not isinstance(next(iter(FrameSource(str(out)))), SourceEnd)
