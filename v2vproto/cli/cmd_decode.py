"""``v2v decode``: what the radio logged, frame by frame and in aggregate.

A thin layer over :mod:`v2vproto.decoding` (sources -> records -> summary,
annotation); this module parses options, renders and sets the exit status.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import time
from dataclasses import dataclass
from collections.abc import Callable, Iterator
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from rich.markup import escape

from ._common import CliError, ExitCode, emit_json, err, out, progress_bar

HELP = "decode captures, traces or frames: a table, the decoded tree, JSON, a summary"

DESCRIPTION = """\
Decode what the radio logged: pcap and pcapng captures (WSMP over Ethernet
ethertype 0x88DC, 802.11 with or without radiotap through LLC/SNAP, or the
UDP encapsulation), MCAP traces (v2v trace generate), hex lines (one frame
per line) or raw bytes (one frame), from a file or - for standard input.

The format is detected from the content (pcap a1b2c3d4/d4c3b2a1 and their
nanosecond variants, pcapng 0a0d0d0a, MCAP 89 4d 43 41 50; text of hex
digits; else raw) or forced with --format.  A frame starting 0x03 is an IEEE
1609.2 envelope (header, signer, signature, then the payload); otherwise a
bare V2vPdu, checked strictly (trailing bytes [ENC-003], unknown protocol
version [ENC-005]).

Without --trust, frames are decoded and marked UNVERIFIED.  With --trust the
reference station runs over every frame at its receive time (one station per
receiver), so the verdict and reason are the protocol's own; hex and raw
frames have no receive time and are judged at --now (default: the clock).

A frame that fails never stops the run: it is shown with its error and
decoding goes on.  A capture or trace cut short decodes up to the cut and
says so.  Another application's 1609.2 frame (a PSID not this protocol's:
a BSM, a SPaT) is FOREIGN: shown with its envelope and counted apart,
never an error.  Hostile files cost bounded memory (256 MiB) and time
linear in their size; an MCAP chunk that fails its size or CRC check is
skipped with a warning [DEC-040..DEC-044].
The exit status is 0 when every shown frame decoded and none was rejected,
1 when any failed (or the input was cut, corrupt, partly skipped or held no
WSMP record), 2 for bad usage.
"""

EPILOG = """\
examples:
  v2v decode drive.pcapng                        the table: one row per frame
  v2v decode drive.pcapng --trust ./pki          verdicts from the reference station
  v2v decode t.pcapng --trust embedded --summary a 'v2v trace export' file, its own PKI
  v2v decode t.mcap --trust t.mcap --json        one JSON object per frame
  v2v decode drive.pcap --sender 1001 --verdict reject --verbose
  v2v decode drive.pcapng --since +10 --until +20 seconds 10..20 of the capture
  v2v decode drive.pcapng --trust ./pki --annotate drive-v2v.pcapng
  v2v encode --example beacon | v2v decode - --verbose

--trust takes a 'v2v pki init' directory, a directory of trust anchors and
certificates (*.oer; the self-signed ones are the anchors), an MCAP trace
(its PKI is rebuilt from the trace's seed and checked against its root), or
'embedded': the trace metadata the input itself carries (an MCAP trace, or
the first comment of a 'v2v trace export' pcapng) -- test traces only.

JSON output (--json): one object per frame, keys always present (null when
unknown), spec/decoding.md [DEC-014]:
  frame         0-based record number (Wireshark's frame number - 1)
  ok            the frame decoded (envelope and payload)
  rxTime        receive time, ISO 8601 UTC; rxTimeNs the same in Unix ns
  txTimeNs      transmit time where the input records it (MCAP, export labels)
  receiver      receiving station, where the input records it
  link          {encapsulation, src, dst, psid, radio?} of a capture record
  length        octets of the frame (1609.2 Data or V2vPdu)
  type          "Ieee1609Dot2Data" or "V2vPdu" (or the --type decoded)
  message       "beacon" | "coordination"
  station       the station ID the payload claims (or the station resolved)
  signer        {kind: digest|certificate|self, digest: HashedId8 hex}
  psid          the envelope's PSID
  lifecycle, function, transaction   coordination only: [initiator, id]
  sequence      sequenceNumber
  generationTime, generationTime64   ISO 8601 and Time64 (µs, TAI since 2004)
  ageMs         receive time - generation time, ms
  latencyMs     receive time - transmit time, ms
  verified      true when the station judged the frame
  verdict       {outcome, reason, rule, detail, authority, degradeCauses} or null
  error         {stage: input|link|envelope|payload, path, reason, rule} or null
  foreign       another application's frame: {reason, rule, envelope: {psid,
                generationTime, signer, payloadLength, payloadHex, ...}} or null
  label         the ground-truth label a trace or its export carries, or null
  envelope      the envelope's header, signer and signature (signed frames)
  value         the decoded tree (X.697 JER)

--summary --json prints one object: frames, failed, verified, messages,
foreign, verdicts {ACCEPT, DEGRADE, REJECT, UNVERIFIED, ERROR, FOREIGN},
reasons, first/last
rxTime, link {prrSequence, meanSenderPrr, latencyFrames, latencyMeanMs,
latencyP50Ms, latencyP95Ms, latencyP99Ms, deadlineMs, deadlineMisses,
deadlineMissRate, informationAgeMs} (the figures of 'v2v trace replay'), and
senders [{station, frames, verdicts, reasons, firstRxTime, lastRxTime,
prrSequence, latencyFrames, latencyP95Ms, deadlineMisses, informationAgeMs}],
plus input {name, format, records, skipped, complete, problem, warnings}.
"""

_STATUSES = ("accept", "degrade", "reject", "unverified", "error", "foreign")
_TABLE_BATCH = 200


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("decode", help=HELP, description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input", help="capture, trace, hex lines or raw bytes; - for standard input")
    g = p.add_argument_group("input")
    g.add_argument("--format", choices=("pcap", "pcapng", "mcap", "hex", "raw"), help="force the input format (default: detected)")
    g.add_argument("--hex", dest="format", action="store_const", const="hex", help="same as --format hex")
    g.add_argument("--binary", dest="format", action="store_const", const="raw", help="same as --format raw")
    g.add_argument("--type", default="V2vPdu", metavar="ASN1TYPE", help="ASN.1 type of hex/raw frames (default: V2vPdu)")
    o = p.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="one JSON object per frame on standard output (keys below)")
    o.add_argument("-v", "--verbose", action="store_true", help="the full decoded tree of every frame")
    o.add_argument("--summary", action="store_true", help="per sender and overall figures instead of the frames")
    o.add_argument("--annotate", metavar="OUT.pcapng", help="write the capture with a comment per packet (summary and verdict)")
    o.add_argument("--force", action="store_true", help="let --annotate overwrite an existing OUT")
    v = p.add_argument_group("verification")
    v.add_argument("--trust", metavar="DIR|TRACE|embedded", help="run the reference station with this trust (see below)")
    v.add_argument("--now", metavar="TIME", help="receive time of hex/raw frames: ISO 8601 UTC (default: the clock)")
    v.add_argument("--deadline-ms", type=int, default=250, help="deadline for the deadline misses (default 250)")
    f = p.add_argument_group("filters (frames shown, summarised and counted for the exit status)")
    f.add_argument("--sender", metavar="IDS", help="station IDs, comma-separated")
    f.add_argument("--message", metavar="TYPES", help="beacon, coordination")
    f.add_argument("--function", metavar="NAMES", help="coordination functions, e.g. yieldPass,priority")
    f.add_argument("--verdict", metavar="LIST", help="accept, degrade, reject, unverified, error, foreign")
    f.add_argument("--since", metavar="TIME", help="receive time from: ISO 8601, Unix seconds, or +S after the first frame")
    f.add_argument("--until", metavar="TIME", help="receive time up to (inclusive), same forms")
    p.set_defaults(func=run, format=None)


# -- in-memory frames (what ``v2v verify`` reads; kept for it) ------------------------


@dataclass
class Frame:
    index: int
    data: bytes | None
    error: str | None = None  # set when the frame could not even be read


def iter_frames(data: bytes, fmt: str | None) -> Iterator[Frame]:
    """Split bytes already in memory into frames: hex lines or one binary
    frame (``fmt`` "hex", "binary"/"raw" or None to detect) [DEC-001]."""
    from ..decoding.sources import detect_format, hex_line

    if fmt is None:
        fmt = detect_format(data[: 1 << 16]) if data.strip() else "raw"
    if fmt != "hex":
        if not data:
            raise CliError("input is empty")
        yield Frame(0, data)
        return
    index = 0
    for line in data.splitlines():
        try:
            frame = hex_line(line)
        except ValueError as exc:
            yield Frame(index, None, str(exc))
        else:
            if frame is None:
                continue
            yield Frame(index, frame)
        index += 1


# -- options ------------------------------------------------------------------------


def _ids(text: str | None, what: str) -> set[int] | None:
    if text is None:
        return None
    try:
        return {int(x, 0) for x in text.split(",") if x.strip()}
    except ValueError:
        raise CliError(f"{what}: not a list of station IDs: {text!r}") from None


def _names(text: str | None, what: str, allowed: tuple[str, ...] | None = None) -> set[str] | None:
    if text is None:
        return None
    names = {x.strip().lower() for x in text.split(",") if x.strip()}
    if allowed is not None:
        bad = sorted(names - set(allowed))
        if bad:
            raise CliError(f"{what}: unknown {', '.join(bad)} (one of {', '.join(allowed)})")
    return names


def _time_bound(text: str | None, what: str) -> tuple[str, int] | None:
    """('abs', unix ns) or ('rel', ns after the first frame)."""
    if text is None:
        return None
    t = text.strip()
    try:
        if t.startswith("+"):
            return ("rel", int(float(t[1:]) * 1e9))
        return ("abs", int(float(t) * 1e9))
    except ValueError:
        pass
    try:
        moment = datetime.fromisoformat(t.replace("Z", "+00:00"))
    except ValueError:
        raise CliError(f"{what}: not a time (ISO 8601, Unix seconds or +seconds): {text!r}") from None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=timezone.utc)
    return ("abs", int(moment.timestamp()) * 1_000_000_000 + moment.microsecond * 1000)


class _Filter:
    def __init__(self, args: argparse.Namespace) -> None:
        self.senders = _ids(args.sender, "--sender")
        self.messages = _names(args.message, "--message", ("beacon", "coordination"))
        self.functions = _names(args.function, "--function")
        self.verdicts = _names(args.verdict, "--verdict", _STATUSES)
        self.since = _time_bound(args.since, "--since")
        self.until = _time_bound(args.until, "--until")
        self.active = any(x is not None for x in (self.senders, self.messages, self.functions, self.verdicts, self.since, self.until))
        self.first_ns: int | None = None

    def _bound(self, b: tuple[str, int]) -> int | None:
        kind, v = b
        if kind == "abs":
            return v
        return None if self.first_ns is None else self.first_ns + v

    def __call__(self, d: Any) -> bool:
        rx = d.source.rx_ns
        if rx is not None and self.first_ns is None:
            self.first_ns = rx
        if not self.active:
            return True
        if self.senders is not None and d.station not in self.senders:
            return False
        if self.messages is not None and d.kind not in self.messages:
            return False
        if self.functions is not None and (d.function or "").lower() not in self.functions:
            return False
        if self.verdicts is not None and d.status.lower() not in self.verdicts:
            return False
        for bound, ok in ((self.since, lambda lo: rx >= lo), (self.until, lambda hi: rx <= hi)):
            if bound is not None:
                limit = self._bound(bound)
                if rx is None or limit is None or not ok(limit):
                    return False
        return True


def _load_trust(spec: str) -> Any:
    """A TrustStore, or a callable building one from the input's metadata."""
    from ..security import SecurityError, TrustStore
    from ..security.certificates import Certificate

    if spec == "embedded":

        def from_metadata(meta: dict[str, Any] | None) -> Any:
            if meta is None:
                raise CliError("--trust embedded: the input carries no v2v trace metadata (an MCAP trace or a 'v2v trace export' pcapng)")
            return _trace_store(meta, "the input")

        return from_metadata
    p = Path(spec)
    if not p.exists():
        raise CliError(f"--trust {spec}: no such file or directory")
    if p.is_file():
        from ..traces import TraceError, read_metadata

        try:
            meta = read_metadata(p)[0]
        except TraceError as exc:
            raise CliError(f"--trust {spec}: not a PKI directory or a v2vproto trace ({exc})") from None
        return _trace_store(meta, spec)
    try:
        if (p / "pki.json").is_file():
            return TrustStore.from_pki_dir(p)
        store = TrustStore()
        anchors = 0
        certs = sorted(p.glob("*.oer"))
        for f in certs:
            cert = Certificate.from_bytes(f.read_bytes())
            if cert.is_self_signed:
                store.add_anchor(cert)
                anchors += 1
        for f in certs:
            cert = Certificate.from_bytes(f.read_bytes())
            if not cert.is_self_signed:
                store.add_certificate(cert)
    except SecurityError as exc:
        raise CliError(f"--trust {spec}: {exc}") from None
    except (OSError, ValueError, KeyError) as exc:
        raise CliError(f"--trust {spec}: unreadable ({exc})") from None
    if anchors == 0:
        raise CliError(f"--trust {spec}: no pki.json and no self-signed certificate (*.oer) to anchor trust")
    return store


def _trace_store(meta: dict[str, Any], where: str) -> Any:
    from ..security import SecurityError
    from ..traces import TraceError
    from ..traces.replay import trust_store_for

    try:
        return trust_store_for(meta)
    except (TraceError, SecurityError, ValueError, TypeError, KeyError) as exc:
        raise CliError(f"--trust: cannot rebuild the PKI of {where} ({exc})") from None


# -- rendering ----------------------------------------------------------------------


def _clock(ns: int | None) -> str:
    if ns is None:
        return "-"
    sec, rem = divmod(ns, 1_000_000_000)
    return datetime.fromtimestamp(sec, tz=timezone.utc).strftime("%H:%M:%S") + f".{rem // 1_000_000:03d}"


_COLUMNS = (
    ("#", 6, "right"),
    ("rx time", 13, "left"),
    ("sender", 7, "right"),
    ("signer", 16, "left"),
    ("message", 13, "left"),
    ("lifecycle/fn", 22, "left"),
    ("seq", 5, "right"),
    ("generated", 13, "left"),
    ("age ms", 8, "right"),
    ("verdict", 10, "left"),
    ("reason", 40, "left"),
)
_STYLE = {"ACCEPT": "green", "DEGRADE": "yellow", "REJECT": "red", "ERROR": "bold red", "UNVERIFIED": "dim", "FOREIGN": "cyan"}


#: columns a narrow terminal drops first
_DROP_ORDER = ("signer", "generated", "lifecycle/fn", "age ms")


@functools.cache
def _console(width: int) -> Any:
    """``out`` on a terminal; for a file or a pipe, a console ``width`` wide,
    so no column is squeezed out (rich assumes 80 columns there)."""
    if out.is_terminal:
        return out
    from rich.console import Console

    return Console(highlight=False, width=max(width, out.width), no_color=out.no_color)


def _table_width(cols: list[int]) -> int:
    return sum(_COLUMNS[i][1] for i in cols) + 2 * len(cols)


def _fit_columns() -> list[int]:
    """All columns when writing to a file or a pipe (nothing is cut); on a
    terminal, as many as fit its width."""
    cols = list(range(len(_COLUMNS)))
    if not out.is_terminal:
        return cols
    for name in _DROP_ORDER:
        if _table_width(cols) <= out.width:
            break
        cols = [i for i in cols if _COLUMNS[i][0] != name]
    return cols


class _TableWriter:
    """Rows printed in batches with fixed column widths: the table streams."""

    def __init__(self) -> None:
        self.rows: list[tuple[str, ...]] = []
        self.header = True

    def add(self, d: Any) -> None:
        rec = d.record
        signer = (rec.get("signer") or {}).get("digest") or "-"
        lf = "-"
        if rec.get("lifecycle"):
            lf = f"{rec['lifecycle']}/{rec.get('function')}"
        gen = d.generation_time
        gen_ns = None
        if gen is not None:
            from ..security.time import time64_to_unix

            with contextlib.suppress(ValueError, OverflowError, OSError):
                gen_ns = int(round(time64_to_unix(gen) * 1e9))
        verdict = rec.get("verdict")
        if rec.get("foreign"):  # someone else's traffic [DEC-016]
            reason = f"{rec['foreign']['reason']} [{rec['foreign']['rule']}]"
        elif verdict:
            reason = verdict["reason"] + (f" [{verdict['rule']}]" if verdict["outcome"] != "ACCEPT" else "")
        elif rec.get("error"):
            e = rec["error"]
            reason = f"{e.get('reason')} [{e.get('rule')}]"
        else:
            reason = ""
        self.rows.append(
            (
                str(rec["frame"]),
                _clock(d.source.rx_ns),
                "-" if d.station is None else str(d.station),
                signer,
                d.kind or ("foreign" if rec.get("foreign") else rec.get("type")) or "-",
                lf,
                "-" if d.sequence is None else str(d.sequence),
                _clock(gen_ns),
                "-" if rec.get("ageMs") is None else f"{rec['ageMs']:.1f}",
                d.status,
                reason,
            )
        )
        if len(self.rows) >= _TABLE_BATCH:
            self.flush()

    def flush(self) -> None:
        """Fixed-width lines (a rich Table per batch costs ~2 ms a row; this
        is ~20x cheaper and streams the same)."""
        import sys

        if not self.rows:
            return
        cols = _fit_columns()
        lines: list[str] = []
        if self.header:
            lines.append("  ".join(_cell(_COLUMNS[i][0], i) for i in cols).rstrip())
            lines.append("-" * _table_width(cols))
            self.header = False
        for row in self.rows:
            lines.append("  ".join(_cell(row[i], i) for i in cols).rstrip())
        self.rows.clear()
        if out.is_terminal:
            for line in lines:
                out.print(_colour(line), highlight=False, markup=True)
        else:
            sys.stdout.write("\n".join(lines) + "\n")
            sys.stdout.flush()


def _cell(text: str, i: int) -> str:
    _name, width, justify = _COLUMNS[i]
    if len(text) > width and _name != "reason":
        text = text[: width - 1] + "…"
    return text.rjust(width) if justify == "right" else text.ljust(width)


def _colour(line: str) -> str:
    line = escape(line)
    for status, style in _STYLE.items():
        if f"  {status} " in line or line.endswith(f"  {status}"):
            return line.replace(f"  {status}", f"  [{style}]{status}[/]", 1)
    return line


def _error_line(d: Any) -> str:
    e = d.record["error"] or {}
    where = e.get("path") or d.record.get("type") or "frame"
    if e.get("stage") in ("link", "input"):
        return f"[bold red]frame {d.record['frame']}:[/] {escape(str(e.get('reason')))} \\[{e.get('rule')}]"
    return f"[bold red]frame {d.record['frame']}:[/] decode error at {escape(str(where))}: {escape(str(e.get('reason')))} \\[{e.get('rule')}]"


def _verbose(d: Any) -> None:
    from ._render import value_tree

    rec = d.record
    bits = [f"[bold]frame {rec['frame']}[/]", f"{rec['length']} bytes"]
    if rec.get("rxTime"):
        bits.append(rec["rxTime"])
    bits.append(escape(d.kind or rec.get("type") or ""))
    verdict = rec.get("verdict")
    if verdict:
        bits.append(f"[{_STYLE.get(d.status, '')}]{verdict['outcome']}[/] {verdict['reason']} \\[{verdict['rule']}]")
    title = " ".join(b for b in bits if b)
    tree_value: dict[str, Any] = {}
    if rec.get("foreign"):
        bits.append(f"[cyan]FOREIGN[/] {escape(rec['foreign']['reason'])} \\[{rec['foreign']['rule']}]")
        title = " ".join(b for b in bits if b)
    if rec.get("link"):
        tree_value["link"] = rec["link"]
    if rec.get("label"):
        tree_value["label"] = rec["label"]
    if verdict:
        tree_value["verdict"] = verdict
    if isinstance(d.value, dict):
        tree_value.update(d.value)
    elif d.value is not None:
        tree_value["value"] = d.value
    _console(10_000).print(value_tree(title, tree_value))  # a file or a pipe gets whole lines


def _print_summary(doc: dict[str, Any]) -> None:
    from rich.table import Table

    def fmt(v: Any, unit: str = "") -> str:
        return "n/a" if v is None else f"{v}{unit}"

    inp = doc["input"]
    out.print(f"[bold]{escape(inp['name'])}[/] ({inp['format']}): {doc['frames']} frames" + ("" if doc["verified"] else " [dim](unverified: give --trust for verdicts)[/]"))
    # Readable at 80 columns: a verdict column only when some sender has
    # that verdict (ACCEPT and REJECT always), units in the headers, headers
    # on two lines, a long reason folded onto the next line, never cut.
    kinds = [
        k for k in ("ACCEPT", "DEGRADE", "REJECT", "UNVERIFIED", "ERROR")
        if (doc["verified"] and k in ("ACCEPT", "REJECT")) or any(x["verdicts"][k] for x in doc["senders"])
    ]
    reasons = any(k for x in doc["senders"] for k in x["reasons"])
    from rich import box

    table = Table(title="per sender", box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False, padding=(0, 1), collapse_padding=True)
    for col in ("sender", "frames", *kinds, "PRR\n(seq)", "latency\np95 ms", "deadline\nmisses", "info\nage ms", *(["main reason"] if reasons else [])):
        if col == "main reason":
            table.add_column(col, overflow="fold", min_width=10)
        else:
            table.add_column(col, justify="left" if col == "sender" else "right", no_wrap=True)
    for s in doc["senders"]:
        v = s["verdicts"]
        main = next(iter(s["reasons"].items()), ("", 0))
        table.add_row(
            "-" if s["station"] is None else str(s["station"]),
            str(s["frames"]),
            *(str(v[k]) for k in kinds),
            fmt(s["prrSequence"]),
            fmt(s["latencyP95Ms"]),
            str(s["deadlineMisses"]),
            fmt(s["informationAgeMs"]),
            *([f"{main[0]} ({main[1]})" if main[0] else ""] if reasons else []),
        )
    _console(150).print(table)
    link = doc["link"]
    v = doc["verdicts"]
    out.print("verdicts                   " + ", ".join(f"{k} {n}" for k, n in v.items() if n or k in ("ACCEPT", "REJECT")))
    if doc.get("foreign"):
        out.print(f"foreign traffic            {doc['foreign']} (other applications, not errors) \\[DEC-016]")
    if doc["reasons"]:
        out.print("reasons                    " + ", ".join(f"{k} {n}" for k, n in list(doc["reasons"].items())[:8]))
    out.print(f"PRR                        {fmt(link['prrSequence'])} (from sequence gaps)")
    out.print(f"latency                    mean {fmt(link['latencyMeanMs'], ' ms')}, p95 {fmt(link['latencyP95Ms'], ' ms')} ({link['latencyFrames']} frames with a known transmit time)")
    out.print(f"deadline misses            {link['deadlineMisses']} (rate {fmt(link['deadlineMissRate'])}, > {link['deadlineMs']} ms)")
    out.print(f"information age            {fmt(link['informationAgeMs'], ' ms')} (time average)")
    if not inp["complete"]:
        out.print(f"[bold red]input incomplete:[/] {escape(str(inp['problem']))}")


@contextlib.contextmanager
def _progress(source: Any) -> Iterator[Callable[[], None]]:
    """A rich progress bar on stderr, only when stderr is a terminal."""
    if not err.is_terminal:
        yield lambda: None
        return
    from rich.progress import BarColumn, DownloadColumn, TextColumn, TimeRemainingColumn

    with progress_bar(TextColumn("decoding"), BarColumn(), DownloadColumn(), TimeRemainingColumn(), console=err) as prog:
        task = prog.add_task("decoding", total=source.size)
        last = [0.0]

        def tick() -> None:
            now = time.monotonic()
            if now - last[0] >= 0.1:
                last[0] = now
                done, total = source.progress()
                prog.update(task, completed=done, total=total)

        yield tick


# -- run ------------------------------------------------------------------------------


def run(args: argparse.Namespace) -> int:
    from .. import codec
    from ..decoding import Annotator, FrameSource, SourceError

    if args.type not in codec.application().types:
        raise CliError(f"unknown ASN.1 type {args.type!r} (see asn1/V2V-Tactical.asn)")
    if args.deadline_ms <= 0:
        raise CliError("--deadline-ms must be positive")
    keep = _Filter(args)
    trust = _load_trust(args.trust) if args.trust else None
    if trust is not None and args.type != "V2vPdu":
        raise CliError("--trust judges V2V frames; it cannot be combined with --type")
    now = None
    if args.now is not None:
        from ..security.time import iso_to_time64

        try:
            now = iso_to_time64(args.now)
        except ValueError as exc:
            raise CliError(f"--now: {exc}") from None
    elif trust is not None:
        from ..security.time import now_time64

        now = now_time64()
    try:
        source = FrameSource(args.input, args.format, keep_raw=bool(args.annotate))
    except SourceError as exc:
        raise CliError(str(exc)) from None
    annotator = None
    with source:
        if args.annotate:
            if source.format not in ("pcap", "pcapng"):
                raise CliError(f"--annotate writes a capture back: the input is {source.format}, not pcap or pcapng (see v2v trace export)")
            if source.same_file(args.annotate):
                raise CliError(f"--annotate {args.annotate}: that is the input; the input is never modified")
            target = Path(args.annotate)
            if target.is_dir():
                raise CliError(f"--annotate {args.annotate}: is a directory")
            if target.exists() and not args.force:
                raise CliError(f"--annotate {args.annotate}: already exists (use --force to overwrite)")
            try:
                annotator = Annotator(args.annotate)
            except OSError as exc:
                raise CliError(f"--annotate {args.annotate}: cannot write ({exc.strerror})") from None
        try:
            code = _decode_all(args, source, keep, trust, now, annotator)
        except BaseException:
            if annotator is not None:
                annotator.abort()
            raise
    return code


def _decode_all(args: argparse.Namespace, source: Any, keep: _Filter, trust: Any, now: int | None, annotator: Any) -> int:
    from ..decoding import FrameDecoder, SourceEnd, SourceError, Summary

    decoder = FrameDecoder(trust=trust, type_name=args.type, deadline_ms=args.deadline_ms, now=now, want_value=not args.summary and (args.json or args.verbose or source.format in ("hex", "raw")))
    summary = Summary(deadline_ms=args.deadline_ms, verifying=trust is not None)
    table = _TableWriter() if not (args.json or args.verbose or args.summary) else None
    records = skipped = failures = 0
    end: SourceEnd | None = None
    # A hex or raw input of one frame is shown as its tree, not a one-row table.
    single: list[Any] | None = [] if table is not None and source.format in ("hex", "raw") else None
    with _progress(source) as tick:
        try:
            for item in source:
                if isinstance(item, SourceEnd):
                    end = item
                    break
                records += 1
                tick()
                if item.not_wsmp:  # ARP, another UDP port...: not ours, passed through
                    skipped += 1
                    if annotator is not None:
                        annotator.write(item, None)
                    continue
                d = decoder.decode(item, source.metadata)
                if annotator is not None:
                    annotator.write(item, d)
                if not keep(d):
                    continue
                summary.add(d)
                if d.failed:
                    failures += 1
                if args.summary:
                    continue
                if args.json:
                    emit_json(d.record)
                    continue
                if d.status == "ERROR":
                    err.print(_error_line(d))
                if table is not None:
                    if single is not None:  # hex/raw: hold the first frame back
                        if single == []:
                            single.append(d)
                            continue
                        table.add(single.pop()) if single else None
                        single = None
                    table.add(d)
                elif args.verbose and d.status != "ERROR":
                    _verbose(d)
        except SourceError as exc:
            raise CliError(str(exc)) from None
    if single:
        table = None
        if single[0].status != "ERROR":
            _verbose(single[0])
    if table is not None:
        table.flush()
    if records == 0 and end is None and not source.warnings:
        raise CliError("input holds no frame")
    no_wsmp = records > 0 and skipped == records and end is None
    if no_wsmp:  # a capture of something else entirely: say so, and fail [DEC-015]
        err.print(f"[bold red]no WSMP frame:[/] none of the {records} record(s) of {escape(source.name)} is a WSMP packet (ethertype 0x88DC, or UDP port 51609) \\[DEC-002]")
    if annotator is not None:
        annotator.commit()
    problem = None
    if end is not None:
        problem = end.message + f" [{end.rule}]"
        what = "cut short" if end.kind == "truncated" else "corrupt"
        err.print(f"[bold red]input {what}:[/] {escape(end.message)} \\[{end.rule}]; decoded {records} record(s) up to there")
    if skipped and not args.json:
        err.print(f"[dim]{skipped} record(s) are not WSMP (skipped)[/]")
    if annotator is not None and not args.json:
        err.print(f"wrote {escape(str(annotator.path))}: {annotator.count} records, annotated")
    if args.summary:
        doc = summary.to_dict()
        doc["input"] = {
            "name": source.name, "format": source.format, "records": records, "skipped": skipped,
            "complete": end is None and not source.warnings, "problem": problem, "warnings": list(source.warnings),
        }  # fmt: skip
        if source.truth:
            in_range = sum(int(v) for v in source.truth.get("inRange", {}).values())
            delivered = sum(int(v) for v in source.truth.get("deliveredInRange", {}).values())
            doc["link"]["prr"] = round(delivered / in_range, 4) if in_range else None
        if args.json:
            emit_json(doc)
        else:
            _print_summary(doc)
    for warning in source.warnings:  # chunks that failed their checks, skipped [DEC-041]
        err.print(f"[bold red]warning:[/] {escape(warning)}")
    return int(ExitCode.FAILURE if failures or end is not None or no_wsmp or source.warnings else ExitCode.OK)
