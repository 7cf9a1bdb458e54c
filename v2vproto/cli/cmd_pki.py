"""``v2v pki``: create a deterministic test PKI."""

from __future__ import annotations

import argparse

from ._common import CliError, ExitCode, emit_json, out

HELP = "create a test PKI (root CA, authorization CA, aircraft tickets)"

DESCRIPTION = """\
Create a test PKI in DIR [PKI-030] [PKI-031]: a self-signed root CA, one
authorization CA and N aircraft authorization tickets (explicit IEEE 1609.2
certificates, COER .oer files) with their private keys (PKCS#8 PEM), and a
pki.json manifest listing files, station IDs, HashedId8s and permissions.

Keys are derived from --seed, so the same seed and --start give the same
bytes.  Operators' tickets may assert PRIORITY and CONTINGENCY; the others
may not [PKI-011].  A non-empty DIR is refused unless --force is given.
THE KEYS ARE NOT SECRET: test use only.
"""

EPILOG = """\
examples:
  v2v pki init ./pki                         4 aircraft (1001-1004), 1001 an operator
  v2v pki init ./pki --aircraft 8 --operators 1001,1005
  v2v pki init ./pki --seed lab-7 --start 2026-01-01T00:00:00Z --force
  v2v pki init ./pki --json                  the manifest on standard output
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("pki", help=HELP, description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    psub = p.add_subparsers(title="actions", metavar="ACTION")
    i = psub.add_parser("init", help="create a test PKI in DIR", description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    i.add_argument("dir", metavar="DIR", help="directory to create (must be empty or absent)")
    i.add_argument("--aircraft", type=int, default=4, metavar="N", help="number of aircraft tickets (default 4)")
    i.add_argument("--first-station", type=int, default=1001, metavar="ID", help="station ID of the first aircraft (default 1001)")
    i.add_argument("--operators", default=None, metavar="IDS", help="comma-separated operator station IDs (default: the first aircraft; '' for none)")
    i.add_argument("--seed", default=None, help="key derivation seed (default v2vproto-test-pki)")
    i.add_argument("--start", default=None, metavar="TIME", help="validity start: ISO 8601 UTC or Time32 seconds (default: 1 January this year)")
    i.add_argument("--psid", type=lambda s: int(s, 0), default=None, help="PSID to grant (default the provisional 0x4040)")
    i.add_argument("--force", action="store_true", help="write into a non-empty DIR")
    i.add_argument("--json", action="store_true", help="print the manifest as JSON")
    i.set_defaults(func=run_init)
    p.set_defaults(func=lambda args: (p.print_help(), ExitCode.USAGE)[1])


def run_init(args: argparse.Namespace) -> int:
    from ..security import pki as pki_mod
    from ..security.errors import SecurityError
    from ..security.time import iso_to_time64, time64_to_time32

    if not 1 <= args.aircraft <= 1000:
        raise CliError("--aircraft must be between 1 and 1000")
    ids = [args.first_station + i for i in range(args.aircraft)]
    operators = None
    if args.operators is not None:
        try:
            operators = [int(x, 0) for x in args.operators.split(",") if x.strip()]
        except ValueError:
            raise CliError(f"--operators: not a list of station IDs: {args.operators!r}") from None
    start = None
    if args.start is not None:
        if args.start.isdigit():
            start = int(args.start)
        else:
            try:
                start = time64_to_time32(iso_to_time64(args.start))
            except ValueError as exc:
                raise CliError(f"--start: {exc}") from None
    kwargs = {}
    if args.seed is not None:
        kwargs["seed"] = args.seed
    if args.psid is not None:
        kwargs["psid"] = args.psid
    try:
        info = pki_mod.init_pki(args.dir, station_ids=ids, operators=operators, start=start, force=args.force, **kwargs)
    except SecurityError as exc:
        raise CliError(f"{exc.detail} [{exc.rule}]") from None
    m = info.manifest
    if args.json:
        emit_json(m)
        return ExitCode.OK
    out.print(f"[bold]test PKI[/] in {info.path} (seed {m['seed']!r}, PSID {m['psid']:#x}, start Time32 {m['start']})")
    out.print(f"  root CA   {m['root']['hashedId8']}  {m['root']['certificate']}")
    for ca in m["cas"]:
        out.print(f"  {ca['name']:9} {ca['hashedId8']}  {ca['certificate']}")
    for a in m["aircraft"]:
        role = "operator" if a["operator"] else "aircraft"
        out.print(f"  {a['stationId']:<9} {a['hashedId8']}  {a['certificate']}  {role}, SSP {a['ssp']}")
    return ExitCode.OK
