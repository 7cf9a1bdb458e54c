"""``v2v wireshark``: where the Wireshark plugin is, and installing it."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from ._common import CliError, ExitCode, emit_json, out

HELP = "print the path of the Wireshark plugin, or install it"

DESCRIPTION = """\
The Lua plugin tools/wireshark/v2vproto.lua makes Wireshark and tshark decode
v2vproto frames: WSMP with the v2vproto PSID -> IEEE 1609.2 -> the V2vPdu
message type and first fields [WSM-013].

Without options, print the plugin's path and how to use it.  --install copies
it into Wireshark's personal plugin folder (default
~/.local/lib/wireshark/plugins), where Wireshark loads it on every start.
"""

EPILOG = """\
examples:
  v2v wireshark --path                            the plugin file, one line
  tshark -X lua_script:"$(v2v wireshark --path)" -r drive.pcapng
  v2v wireshark --install                         copy it to ~/.local/lib/wireshark/plugins
  v2v wireshark --install --dir /usr/lib/x86_64-linux-gnu/wireshark/plugins --force
"""

DEFAULT_PLUGIN_DIR = Path("~/.local/lib/wireshark/plugins")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "wireshark",
        help=HELP,
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--path", action="store_true", help="print only the plugin's path")
    p.add_argument("--install", action="store_true", help="copy the plugin into the plugin folder")
    p.add_argument("--dir", default=str(DEFAULT_PLUGIN_DIR), metavar="DIR", help=f"plugin folder for --install (default: {DEFAULT_PLUGIN_DIR})")
    p.add_argument("--force", action="store_true", help="overwrite a different v2vproto.lua already in DIR")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)


def plugin_path() -> Path:
    from .._resources import resource_path

    try:
        return resource_path("tools", "wireshark", "v2vproto.lua")
    except FileNotFoundError as exc:
        raise CliError(str(exc), ExitCode.FAILURE) from None


def run(args: argparse.Namespace) -> int:
    source = plugin_path()
    if args.path and not args.install:
        print(source)
        return ExitCode.OK
    if not args.install:
        if args.json:
            emit_json({"plugin": str(source)})
        else:
            out.print(f"plugin: {source}")
            out.print(f"use once:  tshark -X lua_script:{source} -r CAPTURE")
            out.print(f"install:   v2v wireshark --install   (copies it to {DEFAULT_PLUGIN_DIR}/)")
        return ExitCode.OK
    target_dir = Path(args.dir).expanduser()
    target = target_dir / source.name
    new = source.read_bytes()
    if target.exists() and target.read_bytes() != new and not args.force:
        raise CliError(f"{target}: exists and differs from this version's plugin (use --force to overwrite)")
    try:
        target_dir.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, target)
    except OSError as exc:
        raise CliError(f"{target}: cannot write ({exc.strerror})", ExitCode.FAILURE) from None
    if args.json:
        emit_json({"plugin": str(source), "installed": str(target)})
    else:
        out.print(f"installed {target}")
    return ExitCode.OK
