"""The receive pipeline against the signature-verify limit (``v2v bench``).

Every valid frame costs one ECDSA P-256 verify, so on one core the bare
verify rate of the ``cryptography`` package bounds any receiver.  This module
measures, in one run and one process (pinned to one core where the OS
allows), that limit and, as frames per second and as a ratio to it:

* the full :meth:`ReferenceStation.receive` pipeline for valid digest-signed
  beacons, certificate-signed beacons and coordination messages;
* the early-reject paths -- replayed, stale, future-dated, unknown-signer
  and malformed frames -- which must cost no verify [RCV-006] (the run
  checks the station's ``verify_count`` and the verdict reasons);
* the UPER codec (generated fast path and the asn1tools reference) and the
  envelope parse;
* optionally (``scaling=True``) the pipeline with 10, 100 and 1000
  neighbours over streamed traces of 10^4..10^6 frames, each point in a
  fresh process so its peak RSS is its own;
* optionally the multi-core speed-up of independent replays.

Frames are signed before a measurement starts; only ``receive`` is timed.
A receive path's ratio is the median over its passes of (a pass of bare
verifies as long as the pass, run right after it) / (the pass), so a machine
that slows down or speeds up during the run (a virtual machine's neighbours)
moves both sides of each ratio alike; the other rows' ratios are against the
limit measured at the start.
Per-frame figures are *process CPU time* (``time.process_time``) of whole
passes, best pass of several: on a shared machine the wall clock also counts
other processes' time slices, CPU time counts only this single-threaded
process's own work, which is what "one core" means here.  The multi-core
speed-up is wall time, since that is what parallelism buys.
The numbers are measurements, not assertions: the tests check that the
bench runs and that its JSON has the documented shape, never speeds.
"""

from __future__ import annotations

import gc
import os
import platform
import resource
import time
from collections import Counter
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from ._pure import compiled_modules
from .perf.machine import load_average, machine_info

__all__ = ["BenchResult", "Row", "SCHEMA", "TARGETS", "run_bench"]

#: JSON schema identifier of :meth:`BenchResult.to_dict`.
SCHEMA = "v2vproto-bench/1"

#: The targets (issue 17), as ratios to the verify limit measured in the same run:
#: valid frames at least 0.8 x, every early reject at least 8 x; ``valid_floor``
#: is the earlier floor (issues 9 and 14) that the valid paths must never fall below.
TARGETS = {"valid": 0.8, "early_reject": 8.0, "valid_floor": 0.6}

VALID_PATHS = ("rx.beacon.digest", "rx.beacon.certificate", "rx.coordination")
EARLY_REJECT_PATHS = ("rx.reject.replayed", "rx.reject.stale", "rx.reject.future", "rx.reject.unknown-signer", "rx.reject.malformed")


@dataclass
class Row:
    """One measured path."""

    name: str
    group: str
    per_second: float
    us_per_op: float
    ops: int
    ratio: float = 0.0
    #: the ratio is the median over passes of (a bare-verify pass as long as
    #: the pass, right after it) / (the pass), not per_second / the run's
    #: limit (the receive paths)
    paired: bool = False
    verifies_per_frame: float | None = None
    verdicts: dict[str, int] = field(default_factory=dict)
    target: float | None = None
    note: str = ""

    @property
    def meets_target(self) -> bool | None:
        return None if self.target is None else self.ratio >= self.target

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "group": self.group,
            "perSecond": round(self.per_second, 1),
            "usPerOp": round(self.us_per_op, 3),
            "ops": self.ops,
            "ratioToVerify": round(self.ratio, 4),
            "ratioPaired": self.paired,
            "verifiesPerFrame": self.verifies_per_frame,
            "verdicts": dict(self.verdicts),
            "target": self.target,
            "meetsTarget": self.meets_target,
            "note": self.note,
        }


@dataclass
class BenchResult:
    rows: list[Row]
    verify_per_second: float
    environment: dict[str, Any]
    scaling: list[dict[str, Any]] | None = None
    multicore: dict[str, Any] | None = None
    seconds: float = 0.0

    def row(self, name: str) -> Row:
        return next(r for r in self.rows if r.name == name)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "environment": self.environment,
            "verifyLimitPerSecond": round(self.verify_per_second, 1),
            "targets": TARGETS,
            "rows": [r.to_dict() for r in self.rows],
            "scaling": self.scaling,
            "multicore": self.multicore,
            "seconds": round(self.seconds, 2),
        }


# -- timing ---------------------------------------------------------------------


def _pin_one_core() -> tuple[int | None, set[int] | None]:
    """Run this process on one core (the lowest it may use): (the core, the
    previous affinity to restore), or (None, None)."""
    if not hasattr(os, "sched_setaffinity"):
        return None, None
    try:
        before = set(os.sched_getaffinity(0))
        core = min(before)
        os.sched_setaffinity(0, {core})
        return core, before
    except OSError:
        return None, None


def _unpin(before: set[int] | None) -> None:
    if before and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, before)
        except OSError:
            pass


_clock = time.process_time


def _time(fn: Callable[[int], Any], n: int, min_seconds: float) -> tuple[float, int]:
    """Seconds per call of ``fn(i)`` for i in 0..n-1, over at least ``min_seconds``
    (whole passes; the best pass wins, which discards scheduler noise)."""
    best = float("inf")
    ops = 0
    spent = 0.0
    gc_was = gc.isenabled()
    gc.disable()
    try:
        while True:
            t0 = _clock()
            for i in range(n):
                fn(i)
            dt = _clock() - t0
            best = min(best, dt / n)
            ops += n
            spent += dt
            if spent >= min_seconds:
                break
    finally:
        if gc_was:
            gc.enable()
    return best, ops


# -- fixtures: a PKI, stations and pre-signed frames --------------------------------


class _Fixture:
    """A PKI of ``neighbors`` aircraft, a receiving station and frame makers."""

    def __init__(self, neighbors: int = 10) -> None:
        from .messages import EXAMPLE_TIME_MS
        from .security.pki import build_pki
        from .security.time import iso_to_time64
        from .security.trust import TrustStore

        start = iso_to_time64("2026-01-01T00:00:00Z") // 1_000_000
        ids = [1001 + i for i in range(neighbors + 1)]
        self.pki = build_pki(station_ids=ids, operators=ids, start=start, seed="v2v-bench")
        self.receiver_id = ids[0]
        self.senders = ids[1:]
        self.t0 = EXAMPLE_TIME_MS * 1000
        store = TrustStore(cache_size=max(4096, 2 * len(ids)))
        store.add_anchor(self.pki.root.certificate)
        store.add_certificate(self.pki.aa.certificate)
        for cred in self.pki.aircraft.values():
            store.add_certificate(cred.certificate)
        self.store = store
        other = build_pki(station_ids=[1001], start=start, seed="v2v-bench-unknown")
        self.stranger = other.aircraft[1001]
        self._templates: dict[tuple[str, int], bytes] = {}

    def station(self, **config: Any) -> Any:
        from .station import ReferenceStation, StationConfig

        return ReferenceStation(StationConfig(**config), self.store, self.pki.aircraft[self.receiver_id])

    def _template(self, kind: str, gen_ms: int) -> bytes:
        """An encoded example message of ``kind`` for generation times near
        ``gen_ms`` (one template per 500 ms, so authority and validity windows
        stay consistent with the rewritten generation time)."""
        from .codec import encode_pdu
        from .messages import example_beacon, example_coordination

        epoch = gen_ms - gen_ms % 500
        key = (kind, epoch)
        tpl = self._templates.get(key)
        if tpl is None:
            if kind == "beacon":
                msg = example_beacon(generationTime=epoch)
            else:
                msg = example_coordination("propose", "yieldPass", generationTime=epoch, participants=[1001, 1002])
            tpl = self._templates[key] = encode_pdu(msg)
            if len(self._templates) > 64:
                self._templates.pop(next(iter(self._templates)))
        return tpl

    def frame(self, i: int, *, kind: str = "beacon", signer: str = "digest", at_us: int | None = None, stranger: bool = False) -> tuple[bytes, int]:
        """Frame ``i`` of a stream: sender round-robin, 10 ms apart, unique (sender, seq).

        Returns (frame, generation Time64)."""
        from .codec import decode_pdu, encode_pdu
        from .security.envelope import sign_data
        from .station import rewrite_header

        sender = self.senders[i % len(self.senders)]
        gen = self.t0 + i * 10_000 if at_us is None else at_us
        seq = (i // len(self.senders)) % 65536
        payload = rewrite_header(self._template(kind, gen // 1000), sender=sender, generation_time_ms=gen // 1000, sequence=seq)
        if kind == "coordination":
            # a fresh transaction each time: initiator = sender, its own txid
            _, body = decode_pdu(payload)
            body.update(initiator=sender, transactionId=i, participants=[sender, self.receiver_id])
            body["validity"] = {"notBefore": gen // 1000, "notAfter": gen // 1000 + 5_000}
            payload = encode_pdu(("coordination", body))
        cred = self.stranger if stranger else self.pki.aircraft[sender]
        if stranger:
            payload = rewrite_header(payload, sender=1001, generation_time_ms=gen // 1000, sequence=seq)
        return sign_data(payload, credential=cred, generation_time=gen, signer=signer), gen


# -- the measurements ------------------------------------------------------------------


def _verifier() -> Callable[[int], None]:
    """One bare ``cryptography`` ECDSA P-256 verify of a 64-octet message
    (1609.2's input) per call, over 64 fixed messages."""
    from cryptography.hazmat.primitives import hashes
    from cryptography.hazmat.primitives.asymmetric import ec

    key = ec.generate_private_key(ec.SECP256R1())
    pub = key.public_key()
    msgs = [os.urandom(64) for _ in range(64)]
    alg = ec.ECDSA(hashes.SHA256())
    sigs = [key.sign(m, alg) for m in msgs]
    verify = pub.verify

    def one(i: int) -> None:
        verify(sigs[i & 63], msgs[i & 63], alg)

    return one


def _verify_limit(min_seconds: float) -> tuple[float, int]:
    """Seconds per bare verify (best pass) and the verifies made."""
    return _time(_verifier(), 64, min_seconds)


def _verify_pass(one: Callable[[int], None], seconds: float) -> float:
    """Process CPU seconds per verify over one pass of bare verifies lasting
    about ``seconds`` (at least 32 verifies)."""
    n = 0
    t0 = _clock()
    while True:
        for i in range(n, n + 16):
            one(i)
        n += 16
        dt = _clock() - t0
        if n >= 32 and dt >= seconds:
            return dt / n


def _rx_rows(fx: _Fixture, n: int, min_seconds: float) -> list[Row]:
    """Station receive paths; each pass runs over a fresh station."""
    from .messages import EXAMPLE_TIME_MS  # noqa: F401  (documented time base)

    rows: list[Row] = []
    lag = 5_000  # µs from generation to receipt
    one_verify = _verifier()

    def run_stream(name: str, frames: list[tuple[bytes, int]], *, now_of: Callable[[int], int], prime: list[tuple[bytes, int]] | None = None, note: str = "", target: float | None = None, group: str = "receive") -> None:
        best = float("inf")
        ops = 0
        spent = 0.0
        verdicts: Counter[str] = Counter()
        verifies = 0
        ratios: list[float] = []
        gc.disable()
        try:
            while True:
                st = fx.station()
                if prime:
                    for f, g in prime:
                        st.receive(f, g + lag)
                base = st.verify_count
                receive = st.receive
                out = []
                t0 = _clock()
                for i, (f, _g) in enumerate(frames):
                    out.append(receive(f, now_of(i)))
                dt = _clock() - t0
                # the limit, right after the pass: a verify pass as long as the
                # pass, so the pass's ratio sees the machine as the pass saw it
                ratios.append(_verify_pass(one_verify, dt) / (dt / len(frames)))
                verifies = st.verify_count - base
                verdicts = Counter(f"{v.outcome.value}:{v.reason.name}" for v in out)
                best = min(best, dt / len(frames))
                ops += len(frames)
                spent += dt
                if spent >= min_seconds:
                    break
        finally:
            gc.enable()
        ratios.sort()
        median = ratios[len(ratios) // 2]
        rows.append(Row(name, group, 1 / best, best * 1e6, ops, ratio=median, paired=True, verifies_per_frame=verifies / len(frames), verdicts=dict(verdicts), target=target, note=note))

    beacons = [fx.frame(i) for i in range(n)]
    at = lambda frames: (lambda i: frames[i][1] + lag)  # noqa: E731
    run_stream("rx.beacon.digest", beacons, now_of=at(beacons), target=TARGETS["valid"], note="valid beacon, signer digest")
    certs = [fx.frame(i, signer="certificate") for i in range(n)]
    run_stream("rx.beacon.certificate", certs, now_of=at(certs), target=TARGETS["valid"], note="valid beacon, signer certificate")
    coords = [fx.frame(i, kind="coordination") for i in range(n)]
    run_stream("rx.coordination", coords, now_of=at(coords), target=TARGETS["valid"], note="valid PROPOSE, new transaction each")
    # early rejects
    # replays: frames 0.5 ms apart (the whole set within the max age), each
    # received once before the timed pass, then again at the last one's time
    dense = [fx.frame(i, at_us=fx.t0 + i * 500) for i in range(n)]
    end = dense[-1][1] + lag
    run_stream("rx.reject.replayed", dense, now_of=lambda i: end, prime=dense, target=TARGETS["early_reject"], group="early-reject", note="every frame seen before")
    last = beacons[-1][1] + lag
    run_stream("rx.reject.stale", beacons, now_of=lambda i: last + 2_000_000, target=TARGETS["early_reject"], group="early-reject", note="older than max age")
    run_stream("rx.reject.future", beacons, now_of=lambda i: beacons[0][1] - 1_000_000, target=TARGETS["early_reject"], group="early-reject", note="generation time 1 s ahead")
    strangers = [fx.frame(i, stranger=True) for i in range(n)]
    run_stream("rx.reject.unknown-signer", strangers, now_of=at(strangers), target=TARGETS["early_reject"], group="early-reject", note="digest of a certificate not in the store")
    malformed = []
    for i, (f, g) in enumerate(beacons):
        cut = f[: 3 + (i % 40)] if i % 2 else b"\x03\x81\x00" + bytes(f[3:])[::-1][:60]
        malformed.append((cut, g))
    run_stream("rx.reject.malformed", malformed, now_of=at(beacons), target=TARGETS["early_reject"], group="early-reject", note="truncated or garbled envelope")
    return rows


def _codec_rows(min_seconds: float) -> list[Row]:
    from . import codec
    from .messages import example_beacon, example_coordination
    from .security.envelope import parse_envelope

    app = codec.application()
    rows: list[Row] = []
    beacon = {"protocolVersion": 1, "message": example_beacon()}
    coord = {"protocolVersion": 1, "message": example_coordination("propose", "yieldPass")}
    for label, value in (("beacon", beacon), ("coordination", coord)):
        data = app.encode("V2vPdu", value)
        for fast in (True, False):
            app.fast = fast
            try:
                which = "fast" if fast else "asn1tools"
                per, ops = _time(lambda i: app.decode("V2vPdu", data), 50 if fast else 10, min_seconds / 4)
                rows.append(Row(f"codec.decode.{label}.{which}", "codec", 1 / per, per * 1e6, ops, note=f"{len(data)} octets UPER"))
                per, ops = _time(lambda i: app.encode("V2vPdu", value), 50 if fast else 10, min_seconds / 4)
                rows.append(Row(f"codec.encode.{label}.{which}", "codec", 1 / per, per * 1e6, ops, note=f"{len(data)} octets UPER"))
            finally:
                app.fast = True
    return rows


def _envelope_rows(fx: _Fixture, min_seconds: float) -> list[Row]:
    from .security.envelope import CertificateMemo, parse_envelope
    from .station import peek_payload

    rows = []
    digest = [fx.frame(i)[0] for i in range(32)]
    cert = [fx.frame(i, signer="certificate")[0] for i in range(32)]
    memo = CertificateMemo()  # as a station parses: a sender's certificate is read once [SEC-007]
    for name, frames in (("envelope.parse.digest", digest), ("envelope.parse.certificate", cert)):
        per, ops = _time(lambda i: parse_envelope(frames[i], memo), len(frames), min_seconds / 4)
        rows.append(Row(name, "envelope", 1 / per, per * 1e6, ops))
    payloads = [parse_envelope(f).payload for f in digest]
    per, ops = _time(lambda i: peek_payload(payloads[i]), len(payloads), min_seconds / 4)
    rows.append(Row("payload.peek", "envelope", 1 / per, per * 1e6, ops))
    return rows


# -- scaling -------------------------------------------------------------------------


def _scaling_point(neighbors: int, frames: int, pool: int) -> dict[str, Any]:
    """One scaling point in its own process: a station with ``neighbors`` senders
    receives a stream of ``frames`` valid beacons, every sender at 10 Hz.
    Frames are made (rewritten from a template and signed) in blocks of
    ``pool``, outside the timed part, so the stream is never held whole and
    the process's peak RSS is the station's and the block's, not the
    trace's."""
    _pin_one_core()
    fx = _Fixture(neighbors)
    st = fx.station()
    period = 100_000 // neighbors or 1  # µs between frames: each sender at 10 Hz
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # pre-sign the stream lazily in blocks; only receive is timed
    block = max(pool, neighbors)
    timed = 0.0
    verdicts: Counter[str] = Counter()
    done = 0
    checkpoints = []
    while done < frames:
        m = min(block, frames - done)
        batch = [fx.frame(done + j, at_us=fx.t0 + (done + j) * period) for j in range(m)]
        receive = st.receive
        t0 = _clock()
        for f, g in batch:
            v = receive(f, g + 2_000)
            verdicts[v.outcome.value] += 1
        timed += _clock() - t0
        done += m
        checkpoints.append((done, timed))
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # time per frame over the first and last tenth: flat means equal
    tenth = max(1, len(checkpoints) // 10)
    first = checkpoints[tenth - 1]
    last_a, last_b = checkpoints[-tenth - 1] if len(checkpoints) > tenth else (0, 0.0), checkpoints[-1]
    return {
        "neighbors": neighbors,
        "frames": frames,
        "usPerFrame": round(timed / frames * 1e6, 2),
        "usPerFrameFirstTenth": round(first[1] / first[0] * 1e6, 2),
        "usPerFrameLastTenth": round((last_b[1] - last_a[1]) / max(1, last_b[0] - last_a[0]) * 1e6, 2),
        "peakRssMiB": round(rss1 / 1024, 1),
        "rssGrowthMiB": round((rss1 - rss0) / 1024, 1),
        "stationMemory": st.memory(),
        "verdicts": dict(verdicts),
    }


def _scaling(points: list[tuple[int, int]], pool: int) -> list[dict[str, Any]]:
    out = []
    for neighbors, frames in points:
        # a fresh process per point: its peak RSS is its own
        with ProcessPoolExecutor(max_workers=1) as ex:
            out.append(ex.submit(_scaling_point, neighbors, frames, pool).result())
    return out


# -- multi-core -----------------------------------------------------------------------


def _multicore(quick: bool) -> dict[str, Any]:
    """Speed-up of ``v2v trace replay`` on all cores: one generated trace with
    several receivers, replayed serially and by
    :func:`v2vproto.perf.replay_parallel` over every core (receiver
    partitions), wall time including process start-up; the two results must
    be identical."""
    import tempfile

    from .cli import main as cli_main
    from .perf import default_workers, replay_parallel

    n = default_workers()
    with tempfile.TemporaryDirectory(prefix="v2v-bench-") as tmp:
        path = os.path.join(tmp, "mc.mcap")
        argv = ["trace", "generate", "--aircraft", "16" if quick else "30", "--receivers", "8" if quick else "16", "--density", "150",
                "--duration", "2" if quick else "8", "--faults", "mixed", "--fault-rate", "0.3", "-o", path, "--json"]  # fmt: skip
        import contextlib
        import io

        with contextlib.redirect_stdout(io.StringIO()):
            if cli_main(argv) != 0:
                raise RuntimeError("trace generation failed")
        cpu1: list[float] = []
        cpu_n: list[float] = []
        t0 = time.perf_counter()
        one = replay_parallel([path], workers=1, cpu_seconds=cpu1)
        wall1 = time.perf_counter() - t0
        t0 = time.perf_counter()
        many = replay_parallel([path], workers=n, cpu_seconds=cpu_n)
        wall_n = time.perf_counter() - t0
    return {
        "cores": n,
        "what": "v2v trace replay, receiver partitions",
        "frames": one.frames,
        "wallSeconds1": round(wall1, 3),
        f"wallSeconds{n}": round(wall_n, 3),
        "framesPerSecond1": round(one.frames / wall1, 1),
        f"framesPerSecond{n}": round(one.frames / wall_n, 1),
        "speedup": round(wall1 / wall_n, 3),
        # what the partitioning allows when every worker has a core of its own
        # (serial CPU time / the busiest worker's): wall time on a loaded
        # machine cannot show it
        "cpuSeconds1": round(sum(cpu1), 3),
        f"cpuSecondsPerWorker{n}": [round(c, 3) for c in cpu_n],
        "speedupCpuBound": round(sum(cpu1) / max(cpu_n), 3) if cpu_n and max(cpu_n) > 0 else None,
        "identical": one.to_dict() == many.to_dict(),
        "loadAverage": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


# -- the run --------------------------------------------------------------------------


def run_bench(
    *,
    quick: bool = False,
    scaling: bool = False,
    scaling_frames: tuple[int, ...] = (10_000, 100_000, 1_000_000),
    scaling_neighbors: tuple[int, ...] = (10, 100, 1000),
    multicore: bool = True,
    progress: Callable[[str], None] | None = None,
) -> BenchResult:
    """Measure everything once (see the module docstring)."""
    from cryptography import __version__ as crypto_version

    t_start = time.perf_counter()
    say = progress or (lambda s: None)
    machine = machine_info()  # before pinning: the cores this process may use
    core, affinity = _pin_one_core()
    min_s = 0.3 if quick else 2.0
    n = 200 if quick else 1000
    # the machine the ratios were measured on (#17 item 3): CPU model, cores,
    # Python / cryptography / OpenSSL versions, load average at the start
    # and at the end, and the OpenSSL verify rate every ratio is taken against
    env = {
        **machine,
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "machine": platform.machine(),
        "cpuCount": os.cpu_count(),
        "pinnedCore": core,
        "cryptography": crypto_version,
        "quick": quick,
        "clock": "process CPU time (time.process_time), best pass",
        "ratios": "receive paths: the median over passes of (a bare-verify pass as long as the pass, right after it) "
        "/ (the pass); the other rows: operations per second / the limit measured at the start",
    }
    say("verify limit")
    per, ops = _verify_limit(min_s)
    limit = 1 / per
    env["opensslVerifyPerSecond"] = round(limit, 1)
    rows = [Row("crypto.verify", "limit", limit, per * 1e6, ops, ratio=1.0, note="bare ECDSA P-256 verify (cryptography)")]
    say("preparing frames")
    fx = _Fixture(10)
    say("receive paths")
    rows += _rx_rows(fx, n, min_s)
    say("envelope and codec")
    rows += _envelope_rows(fx, min_s)
    rows += _codec_rows(min_s)
    for r in rows:
        if not r.paired:
            r.ratio = r.per_second / limit
    result = BenchResult(rows, limit, env)
    _unpin(affinity)  # the multi-core and scaling parts start processes of their own
    if multicore:
        say("multi-core speed-up")
        result.multicore = _multicore(quick)
    if scaling:
        pts = [(k, scaling_frames[0]) for k in scaling_neighbors] + [(scaling_neighbors[0], f) for f in scaling_frames[1:]]
        say(f"scaling ({len(pts)} points)")
        result.scaling = _scaling(pts, pool=512)
    result.seconds = time.perf_counter() - t_start
    env["loadAverageEnd"] = load_average()
    # the v2vproto modules that ran compiled (hatch_build.py; empty: pure Python)
    env["compiledModules"] = compiled_modules()
    return result


def iter_rows(result: BenchResult) -> Iterator[Row]:
    yield from result.rows
