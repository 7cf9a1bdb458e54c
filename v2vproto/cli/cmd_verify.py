"""``v2v verify``: signed frames in, a verdict with its reason code per frame."""

from __future__ import annotations

import argparse
from typing import Any

from rich.markup import escape

from ._common import CliError, ExitCode, emit_json, err, out, read_input

HELP = "verify signed frames against a PKI: verdict and reason code per frame"

DESCRIPTION = """\
Verify IEEE 1609.2 signed frames (hex lines or one binary frame, detected as
for 'v2v decode') against the trust anchor and certificates of a
'v2v pki init' directory [SEC-030]: envelope profile, signer certificate,
chain at the generation time, PSID permission, signature.

Each frame gets ACCEPT or REJECT with the reason code of v2vproto/reasons.py
and the spec rule; the exit status is 1 when any frame is rejected.
Certificates carried by certificate-signed frames are remembered for the
digest-signed frames that follow [SEC-031].
"""

EPILOG = """\
examples:
  v2v sign --example beacon --pki ./pki --station 1001 | v2v verify - --pki ./pki
  v2v verify frames.hex --pki ./pki --json

JSON output (--json), one object per frame:
  {"frame": 0, "verdict": "ACCEPT", "reason": "OK", "code": 0, "rule": "SEC-030",
   "detail": "", "signer": "77a3b63798925c00", "stationId": 1001}
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("verify", help=HELP, description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input", help="file with hex lines or binary bytes, or - for standard input")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--hex", dest="format", action="store_const", const="hex", help="read hex lines")
    fmt.add_argument("--binary", dest="format", action="store_const", const="binary", help="read one binary frame")
    p.add_argument("--pki", required=True, metavar="DIR", help="test PKI directory whose root is trusted")
    p.add_argument("--max-chain-length", type=int, default=None, metavar="N", help="certificates in a chain (default 3) [PKI-025]")
    p.add_argument("--json", action="store_true", help="one JSON object per frame")
    p.set_defaults(func=run, format=None)


def run(args: argparse.Namespace) -> int:
    from ..reasons import Reason
    from ..security import TrustStore
    from ..security.errors import SecurityError
    from .cmd_decode import iter_frames

    kwargs = {} if args.max_chain_length is None else {"max_chain_length": args.max_chain_length}
    try:
        store = TrustStore.from_pki_dir(args.pki, **kwargs)
    except SecurityError as exc:
        raise CliError(f"{exc.detail} [{exc.rule}]") from None
    except (OSError, KeyError, ValueError) as exc:
        raise CliError(f"{args.pki}: not a usable PKI directory ({exc})") from None
    data = read_input(args.input)
    rejected = seen = 0
    for frame in iter_frames(data, args.format):
        seen += 1
        record: dict[str, Any] = {"frame": frame.index}
        if frame.data is None:
            bad = Reason.INVALID_INPUT
            record.update(verdict="REJECT", reason=bad.name, code=int(bad), rule="SEC-002", detail=frame.error, signer=None, stationId=None)
        else:
            v = store.verify_frame(frame.data)
            record.update(
                verdict="ACCEPT" if v.ok else "REJECT",
                reason=v.reason.name,
                code=int(v.reason),
                rule=v.rule,
                detail=v.detail,
                signer=None if v.frame is None or v.frame.signer_digest is None else v.frame.signer_digest.hex(),
                stationId=None if v.certificate is None else v.certificate.station_id,
            )
        if record["verdict"] != "ACCEPT":
            rejected += 1
        if args.json:
            emit_json(record)
        elif record["verdict"] == "ACCEPT":
            out.print(f"frame {frame.index}: [bold green]ACCEPT[/] signer {record['signer']} station {record['stationId']} \\[{record['rule']}]")
        else:
            detail = f": {escape(str(record['detail']))}" if record["detail"] else ""
            out.print(f"frame {frame.index}: [bold red]REJECT[/] {record['reason']} ({record['code']}){detail} \\[{record['rule']}]")
    if seen == 0:
        raise CliError("input holds no frame")
    return ExitCode.FAILURE if rejected else ExitCode.OK


def decode_signed_record(data: bytes) -> dict[str, Any]:
    """The ``v2v decode`` record of a signed frame: the envelope (header,
    signer, signature) and the decoded application payload."""
    from .. import codec
    from ..security import parse_envelope
    from ..security.errors import EnvelopeError

    record: dict[str, Any] = {"length": len(data)}
    try:
        env = parse_envelope(data)
    except EnvelopeError as exc:
        record["ok"] = False
        record["error"] = {"path": "Ieee1609Dot2Data", "reason": f"{exc.reason.name}: {exc.detail}", "rule": exc.rule}
        return record
    try:
        message = codec.decode_pdu(env.payload)
    except codec.DecodeError as exc:
        record["ok"] = False
        record["error"] = {"path": f"Ieee1609Dot2Data.payload.{exc.path}", "reason": exc.reason, "rule": exc.rule}
        return record
    value = {"protocolVersion": codec.PROTOCOL_VERSION, "message": message}
    record.update(ok=True, type="Ieee1609Dot2Data", message=message[0], envelope=env.describe())
    record["value"] = {"envelope": env.describe(), "payload": codec.to_json("V2vPdu", value)}
    return record
