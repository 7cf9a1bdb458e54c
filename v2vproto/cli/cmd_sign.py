"""``v2v sign``: a message in, a signed IEEE 1609.2 frame out."""

from __future__ import annotations

import argparse

from ._common import CliError, ExitCode, emit_json

HELP = "sign a message (JSON) into an IEEE 1609.2 frame"

DESCRIPTION = """\
Encode a message (X.697 JER JSON, as for 'v2v encode', or --example NAME) to
its UPER V2vPdu and wrap it in the signed envelope of spec/security.md
[SEC-002]: a COER Ieee1609Dot2Data signed with ECDSA P-256 by the station's
authorization ticket from a 'v2v pki init' directory [SEC-010].

The signer is the ticket's HashedId8 (--signer digest, the default) or the
ticket itself (--signer certificate) [SEC-020].  Signatures are
deterministic (RFC 6979), so the same input gives the same frame.

The message follows the envelope, so the frame is one the reference station
accepts ('v2v verify' and 'v2v decode --trust' agree on it): its
generationTime is set to the header's (--generation-time, default now) // 1000
[MSG-013], every other time in it (validity window, authority validUntil,
slot, rejoin and release times) moves by the same amount, and its stationId
(beacon) or sender (coordination) is the signing ticket's station [TRU-006].
--as-is signs the message exactly as given instead (a frame whose times or
station disagree is REJECTed: INCONSISTENT_PAYLOAD [MSG-013],
STATION_CERTIFICATE_MISMATCH [TRU-006]).
"""

EPILOG = """\
examples:
  v2v pki init ./pki
  v2v sign --example beacon --pki ./pki --station 1001
  v2v sign msg.json --pki ./pki --station 1002 --signer certificate
  v2v sign --example beacon --pki ./pki --station 1001 \\
      --generation-time 2026-06-01T12:00:00Z --expiry-ms 1000 --binary -o f.bin
  v2v sign --example beacon --pki ./pki --station 1001 | v2v verify - --pki ./pki
  v2v sign --example beacon --pki ./pki --station 1001 | v2v decode - --trust ./pki
  v2v sign msg.json --pki ./pki --station 1001 --as-is   # the JSON exactly as written
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sign", help=HELP, description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input", nargs="?", default=None, help="message JSON file, or - for standard input")
    p.add_argument("--example", metavar="NAME", help="sign a built-in example message instead of INPUT")
    p.add_argument("--pki", required=True, metavar="DIR", help="test PKI directory (v2v pki init)")
    p.add_argument("--station", required=True, type=int, metavar="ID", help="station ID whose ticket signs")
    p.add_argument("--signer", choices=["digest", "certificate"], default="digest", help="signer identifier (default digest)")
    p.add_argument("--generation-time", default="now", metavar="TIME", help="'now' (default), ISO 8601 UTC, or Time64 microseconds")
    p.add_argument("--as-is", action="store_true", help="sign the message exactly as given: its times and station ID are not made to follow the header and the ticket [MSG-013], [TRU-006]")
    p.add_argument("--expiry-ms", type=int, default=None, metavar="MS", help="set expiryTime this many ms after generation")
    p.add_argument("--psid", type=lambda s: int(s, 0), default=None, help="PSID (default the provisional 0x4040)")
    p.add_argument("--binary", action="store_true", help="write raw bytes instead of hex")
    p.add_argument("-o", "--output", default="-", metavar="FILE", help="output file (default: standard output)")
    p.add_argument("--force", action="store_true", help="overwrite OUTPUT if it exists")
    p.add_argument("--json", action="store_true", help="print a JSON record (frame hex and envelope summary)")
    p.set_defaults(func=run)


def parse_time64(text: str) -> int:
    from ..security.time import iso_to_time64, now_time64

    if text == "now":
        return now_time64()
    if text.isdigit():
        return int(text)
    try:
        return iso_to_time64(text)
    except ValueError as exc:
        raise CliError(f"time: {exc}") from None


def run(args: argparse.Namespace) -> int:
    from .. import codec
    from ..messages import retime
    from ..security import DEFAULT_PSID, load_credential, parse_envelope, sign_data
    from ..security.errors import SecurityError
    from .cmd_encode import _load_value, write_encoded

    ns = argparse.Namespace(example=args.example, input=args.input, type="V2vPdu")
    value = _load_value(ns)
    gen = parse_time64(args.generation_time)
    if not args.as_is:
        # MSG-013: the payload's time is the header's // 1000; TRU-006: the sender is the ticket's
        kind, body = retime(value["message"], gen // 1000)
        body["stationId" if kind == "beacon" else "sender"] = args.station
        value = {**value, "message": (kind, body)}
    try:
        payload = codec.application().encode("V2vPdu", value)
    except codec.EncodeError as exc:
        raise CliError(str(exc)) from None
    try:
        cred = load_credential(args.pki, args.station)
    except SecurityError as exc:
        raise CliError(f"{exc.detail} [{exc.rule}]") from None
    if args.expiry_ms is not None and args.expiry_ms <= 0:
        raise CliError("--expiry-ms must be positive [SEC-005]")
    expiry = None if args.expiry_ms is None else gen + args.expiry_ms * 1000
    frame = sign_data(
        payload,
        credential=cred,
        generation_time=gen,
        psid=DEFAULT_PSID if args.psid is None else args.psid,
        expiry_time=expiry,
        signer=args.signer,
    )
    if args.json:
        emit_json({"frame": frame.hex(), "length": len(frame), "envelope": parse_envelope(frame).describe()})
    else:
        write_encoded(args, frame)
    return ExitCode.OK
