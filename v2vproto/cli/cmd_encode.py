"""``v2v encode``: a message as JSON in, UPER bytes out."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ._common import CliError, ExitCode, out, read_input, write_output

HELP = "encode a message from JSON (X.697 JER) to UPER bytes"

DESCRIPTION = """\
Encode an application message to its UPER bytes [ENC-001].

The input is the message in JSON, in the X.697 JSON Encoding Rules (JER) form
of asn1/V2V-Tactical.asn: SEQUENCE = object, CHOICE = {"alternative": value},
ENUMERATED = "name", BIT STRING = "hex".  Either a whole V2vPdu
({"protocolVersion": 1, "message": {"beacon": {...}}}) or just the message
({"beacon": {...}}, wrapped in a V2vPdu of the current version) is accepted.
With --type another ASN.1 type of the module is encoded instead.

Every constraint is checked [ENC-004]; a violation is reported as one line
naming the field path and the rule, with exit status 1.  A field the type
does not have (a misspelling, say) is an error too, never dropped
[ENC-020], and so is a missing required field or a JSON value of the
wrong kind (a string where an integer belongs) [ENC-006].
"""

EPILOG = """\
examples:
  v2v encode --example beacon                 hex of the built-in example beacon
  v2v encode --example beacon --emit-json > b.json
                                              its JSON, to edit and encode again
  v2v encode b.json                           hex of the message in b.json
  v2v encode b.json --binary -o b.uper        raw bytes to a file
  v2v encode --list-examples                  the names --example knows
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "encode",
        help=HELP,
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("input", nargs="?", default=None, help="JSON file, or - for standard input")
    p.add_argument("--example", metavar="NAME", help="encode a built-in example instead of INPUT")
    p.add_argument("--list-examples", action="store_true", help="list the built-in examples and exit")
    p.add_argument("--emit-json", action="store_true", help="print the input message as JER JSON instead of encoding it")
    p.add_argument("--type", default="V2vPdu", metavar="ASN1TYPE", help="ASN.1 type to encode (default: V2vPdu)")
    p.add_argument("--binary", action="store_true", help="write raw bytes instead of hex")
    p.add_argument("-o", "--output", default="-", metavar="FILE", help="output file (default: standard output)")
    p.add_argument("--force", action="store_true", help="overwrite OUTPUT if it exists")
    p.set_defaults(func=run)


def _load_value(args: argparse.Namespace) -> Any:
    from .. import codec, messages

    if args.example is not None:
        named = messages.examples()
        if args.example not in named:
            raise CliError(f"unknown example {args.example!r}; try one of: {', '.join(named)}")
        if args.type != "V2vPdu":
            raise CliError("--example builds a V2vPdu; it cannot be combined with --type")
        return {"protocolVersion": codec.PROTOCOL_VERSION, "message": named[args.example]}
    if args.input is None:
        raise CliError("give a JSON file (or - for standard input), or --example NAME")
    text = read_input(args.input)
    try:
        parsed = json.loads(text)
    except ValueError as exc:
        raise CliError(f"{args.input}: not JSON ({exc})") from None
    type_name = args.type
    # {"beacon": {...}} is the message alone; an object with "message" is a
    # whole V2vPdu (whose misspelled "protocolVersion" is then named)
    if type_name == "V2vPdu" and isinstance(parsed, dict) and "protocolVersion" not in parsed and "message" not in parsed:
        message = codec.from_json("V2vMessage", json.dumps(parsed))
        return {"protocolVersion": codec.PROTOCOL_VERSION, "message": message}
    return codec.from_json(type_name, json.dumps(parsed))


def run(args: argparse.Namespace) -> int:
    from .. import codec, messages

    if args.list_examples:
        for name, (kind, value) in messages.examples().items():
            detail = kind if kind == "beacon" else f"{value['lifecycle']} {value['function']}"
            out.print(f"{name:24} {detail}")
        return ExitCode.OK
    value = _load_value(args)
    if args.emit_json:
        obj = codec.to_json(args.type, value)
        write_output(args.output, (json.dumps(obj, indent=2) + "\n").encode(), force=args.force)
        return ExitCode.OK
    write_encoded(args, codec.application().encode(args.type, value))
    return ExitCode.OK


def write_encoded(args: argparse.Namespace, data: bytes) -> None:
    """Write ``data`` to ``args.output``: raw bytes with ``--binary`` (never to
    a terminal), otherwise one line of hex."""
    if args.binary:
        if args.output == "-" and sys.stdout.isatty():
            raise CliError("refusing to write binary to a terminal; use -o FILE or drop --binary")
        write_output(args.output, data, force=args.force)
    else:
        write_output(args.output, (data.hex() + "\n").encode(), force=args.force)
