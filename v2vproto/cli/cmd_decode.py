"""``v2v decode``: bytes in, the decoded message out."""

from __future__ import annotations

import argparse
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from rich.markup import escape

from ._common import CliError, ExitCode, emit_json, err, out, read_input

HELP = "decode frames (hex or binary) and show the decoded messages"

DESCRIPTION = """\
Decode application messages from their UPER bytes.

The input is detected from its content: text made only of hex digits (an
optional 0x prefix, spaces and colons allowed) is read as hex, one frame per
non-empty line; anything else is one binary frame.  --hex or --binary force
the choice.  A V2vPdu is checked strictly: trailing bytes [ENC-003] and an
unknown protocol version [ENC-005] are errors.

A frame that fails is shown with its error (field path, reason, rule) and
decoding goes on with the next; the exit status is 1 when any frame failed.
"""

EPILOG = """\
examples:
  v2v encode --example beacon | v2v decode -    decode from standard input
  v2v decode frame.hex                          one frame per line of hex
  v2v decode frame.uper --binary                a raw binary frame
  v2v decode frames.hex --json                  one JSON object per frame

JSON output (--json), one object per line:
  {"frame": 0, "length": 124, "ok": true, "type": "V2vPdu",
   "message": "beacon", "value": {...X.697 JER of the V2vPdu...}}
  {"frame": 1, "length": 3, "ok": false,
   "error": {"path": "...", "reason": "...", "rule": "ENC-002"}}
"""

_HEX_TEXT = re.compile(rb"^[\s0-9a-fA-Fx:]*$")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "decode",
        help=HELP,
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("input", help="file with hex lines or binary bytes, or - for standard input")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--hex", dest="format", action="store_const", const="hex", help="read hex lines")
    fmt.add_argument("--binary", dest="format", action="store_const", const="binary", help="read one binary frame")
    p.add_argument("--type", default="V2vPdu", metavar="ASN1TYPE", help="ASN.1 type to decode (default: V2vPdu)")
    p.add_argument("--json", action="store_true", help="one JSON object per frame on standard output")
    p.set_defaults(func=run, format=None)


@dataclass
class Frame:
    index: int
    data: bytes | None
    error: str | None = None  # set when the frame could not even be read


def _hex_frames(data: bytes) -> Iterator[Frame]:
    index = 0
    for line in data.splitlines():
        text = line.strip().replace(b":", b"").replace(b" ", b"").replace(b"\t", b"")
        if not text:
            continue
        if text[:2].lower() == b"0x":
            text = text[2:]
        try:
            yield Frame(index, bytes.fromhex(text.decode("ascii")))
        except ValueError:
            yield Frame(index, None, f"line is not an even number of hex digits: {line.strip()[:40]!r}")
        index += 1


def iter_frames(data: bytes, fmt: str | None) -> Iterator[Frame]:
    """Split the input into frames, detecting hex text versus binary."""
    if fmt is None:
        fmt = "hex" if data.strip() and _HEX_TEXT.match(data) else "binary"
    if fmt == "hex":
        yield from _hex_frames(data)
    else:
        if not data:
            raise CliError("input is empty")
        yield Frame(0, data)


def decode_frame(type_name: str, data: bytes) -> dict[str, Any]:
    """Decode one frame into the JSON-ready record ``--json`` prints."""
    from .. import codec

    if type_name == "V2vPdu" and data[:1] == b"\x03":  # an Ieee1609Dot2Data, not a V2vPdu [SEC-002]
        from .cmd_verify import decode_signed_record

        return decode_signed_record(data)
    record: dict[str, Any] = {"length": len(data)}
    try:
        if type_name == "V2vPdu":
            message = codec.decode_pdu(data)
            value = {"protocolVersion": codec.PROTOCOL_VERSION, "message": message}
            record["message"] = message[0]
        else:
            value = codec.application().decode(type_name, data)
    except codec.DecodeError as exc:
        record["ok"] = False
        record["error"] = {"path": exc.path, "reason": exc.reason, "rule": exc.rule}
        return record
    record["ok"] = True
    record["type"] = type_name
    record["value"] = codec.to_json(type_name, value)
    return record


def run(args: argparse.Namespace) -> int:
    from .. import codec
    from ._render import value_tree

    if args.type not in codec.application().types:
        raise CliError(f"unknown ASN.1 type {args.type!r} (see asn1/V2V-Tactical.asn)")
    data = read_input(args.input)
    failures = 0
    seen = 0
    for frame in iter_frames(data, args.format):
        seen += 1
        if frame.data is None:
            record: dict[str, Any] = {"length": 0, "ok": False, "error": {"path": "", "reason": frame.error, "rule": "ENC-002"}}
        else:
            record = decode_frame(args.type, frame.data)
        record = {"frame": frame.index, **record}
        if not record["ok"]:
            failures += 1
        if args.json:
            emit_json(record)
        elif record["ok"]:
            title = f"[bold]frame {frame.index}[/] {record['length']} bytes: {escape(record.get('message', args.type))}"
            out.print(value_tree(title, record["value"]))
        else:
            e = record["error"]
            where = e["path"] or args.type
            err.print(f"[bold red]frame {frame.index}:[/] decode error at {escape(where)}: {escape(str(e['reason']))} \\[{e['rule']}]")
    if seen == 0:
        raise CliError("input holds no frame")
    return ExitCode.FAILURE if failures else ExitCode.OK
