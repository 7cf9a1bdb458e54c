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
'v2v pki init' directory [SEC-030], with the reference station's own receive
checks (spec/station.md [RCV-001]), in its order and with its rules: envelope
profile, PSID [RCV-003], generationTime [RCV-004], payload header and its
time [RCV-005], [MSG-013], signer [TRU-001], chain [TRU-002], validity at the
generation time [TRU-003], PSID permission [TRU-004], signature [TRU-005],
payload decode and message rules [RCV-007], station binding [TRU-006] and
SSP [TRU-007].  What needs a receive time or a station's memory (relevance,
replay, sequence, lifecycle, degrade) is left to 'v2v decode --trust', which
runs the whole station: on every frame both judge, both give the same
verdict, reason and rule.

Each frame gets ACCEPT or REJECT with the reason code of v2vproto/reasons.py
and the spec rule; the exit status is 1 when any frame is rejected.
Frames and certificates are read as canonical COER only, in one encoding
each: a non-canonical form (a padding bit set, a length or integer not in
the fewest octets, a DEFAULT sent, trailing octets) is REJECT with the rule
that forbids it [SEC-001], [SEC-002], [SEC-006], [SEC-012], [PKI-004].
Certificates carried by certificate-signed frames whose signature verifies
are remembered for the digest-signed frames that follow [SEC-031], [PKI-020].
"""

EPILOG = """\
examples:
  v2v sign --example beacon --pki ./pki --station 1001 | v2v verify - --pki ./pki
  v2v verify frames.hex --pki ./pki --json

JSON output (--json), one object per frame:
  {"frame": 0, "verdict": "ACCEPT", "reason": "OK", "code": 0, "rule": "RCV-001",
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
    p.add_argument("--psid", type=lambda s: int(s, 0), default=None, help="the protocol's PSID (default the provisional 0x4040) [RCV-003]")
    p.add_argument("--json", action="store_true", help="one JSON object per frame")
    p.set_defaults(func=run, format=None)


def run(args: argparse.Namespace) -> int:
    from ..reasons import Reason
    from ..security import DEFAULT_PSID, TrustStore
    from ..security.errors import SecurityError
    from ..station import ReferenceStation, StationConfig
    from .cmd_decode import iter_frames

    kwargs = {} if args.max_chain_length is None else {"max_chain_length": args.max_chain_length}
    try:
        store = TrustStore.from_pki_dir(args.pki, **kwargs)
    except SecurityError as exc:
        raise CliError(f"{exc.detail} [{exc.rule}]") from None
    except (OSError, KeyError, ValueError) as exc:
        raise CliError(f"{args.pki}: not a usable PKI directory ({exc})") from None
    try:
        station = ReferenceStation(StationConfig(psid=DEFAULT_PSID if args.psid is None else args.psid), store)
    except ValueError as exc:
        raise CliError(f"--psid: {exc}") from None
    data = read_input(args.input)
    rejected = seen = 0
    for frame in iter_frames(data, args.format):
        seen += 1
        record: dict[str, Any] = {"frame": frame.index}
        if frame.data is None:
            bad = Reason.INVALID_INPUT
            record.update(verdict="REJECT", reason=bad.name, code=int(bad), rule="SEC-002", detail=frame.error, signer=None, stationId=None)
        else:
            # the station's checks that need no receive time and no memory [RCV-001]
            v, checked = station.check_frame(frame.data)
            record.update(
                verdict=v.outcome.value,
                reason=v.reason.name,
                code=int(v.reason),
                rule=v.rule,
                detail=v.detail,
                signer=None if v.signer_digest is None else v.signer_digest.hex(),
                stationId=None if checked.cert is None else checked.cert.station_id,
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
        record["error"] = {"path": f"Ieee1609Dot2Data.payload.{exc.path}", "reason": exc.detail, "rule": exc.rule}
        return record
    value = {"protocolVersion": codec.PROTOCOL_VERSION, "message": message}
    record.update(ok=True, type="Ieee1609Dot2Data", message=message[0], envelope=env.describe())
    record["value"] = {"envelope": env.describe(), "payload": codec.to_json("V2vPdu", value)}
    return record
