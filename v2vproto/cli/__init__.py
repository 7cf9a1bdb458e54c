"""The ``v2v`` command line.

Each subcommand lives in its own module ``v2vproto.cli.cmd_<name>`` with a
``register(subparsers)`` function that adds its parser and sets
``func=run`` (a callable taking the parsed arguments and returning an exit
code).  Modules are imported when the parser is built; heavy imports belong
inside ``run``.  Errors reach the user as one line on stderr, never as a
traceback: commands raise :class:`CliError`, and codec errors are caught here.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .. import __version__
from rich.markup import escape

from ._common import CliError, ExitCode, err

#: Subcommand modules, in the order ``v2v --help`` lists them.
COMMANDS = [
    "encode",
    "decode",
    "pki",
    "sign",
    "verify",
    "wireshark",
    "campaign",
    "trace",
    "conformance",
    "iut",
    "spec",
    "bench",
]

#: Modules of the optional ``campaign`` extra; a command that needs one names the extra.
OPTIONAL_MODULES = frozenset({"dask", "distributed", "scipy", "matplotlib", "numpy"})

DESCRIPTION = """\
v2vproto: the specification and conformance toolkit for intent-first aerial
vehicle-to-vehicle (V2V) tactical coordination between drones.

Messages are ASN.1 (asn1/), encoded in UPER and carried in an IEEE 1609.2
style signed envelope.  Every command reads '-' as standard input, writes
pretty output for people and --json for machines, and exits non-zero on
failure with one line naming the field and the spec rule.
"""

EPILOG = """\
examples:
  v2v encode --example beacon | v2v decode -     encode and decode the built-in beacon
  v2v decode --help                              how to read a frame or a capture
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="v2v",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"v2v {__version__}")
    sub = parser.add_subparsers(title="commands", metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f".cmd_{name}", __name__)
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return ExitCode.USAGE
    from ..codec import CodecError

    try:
        return int(args.func(args))
    except CliError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}")
        return int(exc.code)
    except CodecError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}")
        return int(ExitCode.FAILURE)
    except ModuleNotFoundError as exc:
        # The optional [campaign] extra (Dask, SciPy, Matplotlib) is not installed.
        if (exc.name or "").split(".")[0] not in OPTIONAL_MODULES:
            raise
        err.print(
            f"[bold red]error:[/] this command needs {escape(exc.name or 'an optional module')}, "
            + escape("from the campaign extra: pip install 'v2vproto[campaign]'")
        )
        return int(ExitCode.USAGE)
    except KeyboardInterrupt:
        err.print("interrupted")
        return int(ExitCode.INTERRUPTED)
    except BrokenPipeError:
        # Downstream closed the pipe (e.g. `| head`): not an error of ours.
        sys.stderr.close()
        return int(ExitCode.OK)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
