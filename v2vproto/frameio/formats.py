"""The input formats, their magics and format detection [DEC-001].

One registry: every reader and writer of the package takes its magic from
here, and :func:`detect_format` is the only place that guesses a format.

==========  =====================================================
``pcap``    magic a1b2c3d4 / d4c3b2a1 (µs) or a1b23c4d / 4d3cb2a1 (ns)
``pcapng``  a Section Header Block, 0a0d0d0a
``mcap``    89 4d 43 41 50 30 0d 0a (an MCAP file: a v2vproto trace)
``hex``     printable text whose first line (``#`` comment lines aside)
            starts with two hex digits (after an optional ``0x``): one
            frame per line (spaces, colons, ``0x`` allowed), a line that is
            not hex being that frame's error, named by line and column
``raw``     anything else: the whole input is one frame
==========  =====================================================
"""

from __future__ import annotations

import re

__all__ = [
    "FORMATS",
    "MCAP_MAGIC",
    "PCAPNG_MAGIC",
    "PCAP_MAGICS",
    "PCAP_NANO_MAGICS",
    "detect_format",
    "hex_line",
]

FORMATS = ("pcap", "pcapng", "mcap", "hex", "raw")

#: pcap file magics as they appear on disk: (big-endian, little-endian)
PCAP_MICRO_MAGICS = (b"\xa1\xb2\xc3\xd4", b"\xd4\xc3\xb2\xa1")
PCAP_NANO_MAGICS = (b"\xa1\xb2\x3c\x4d", b"\x4d\x3c\xb2\xa1")
PCAP_MAGICS = PCAP_MICRO_MAGICS + PCAP_NANO_MAGICS
#: the block type of a pcapng Section Header Block (a palindrome: either byte order)
PCAPNG_MAGIC = b"\x0a\x0d\x0d\x0a"
MCAP_MAGIC = b"\x89MCAP0\r\n"

_TEXT = re.compile(rb"^[\x20-\x7e\t\r\n]*$")
_DETECT_WINDOW = 1 << 16
_HEXDIGITS = frozenset(b"0123456789abcdefABCDEF")
_SEPARATORS = frozenset(b" \t:\r\n")


def detect_format(head: bytes) -> str:
    """The format of an input from its first octets (see the module docstring)."""
    if head[:4] in PCAP_MAGICS:
        return "pcap"
    if head[:4] == PCAPNG_MAGIC:
        return "pcapng"
    if head[:8] == MCAP_MAGIC or (5 <= len(head) < 8 and MCAP_MAGIC.startswith(head)):
        return "mcap"
    text = head
    if len(head) == _DETECT_WINDOW:  # the window may cut a character sequence
        text = head[: head.rfind(b"\n") + 1] or head
    if not _TEXT.match(text):
        return "raw"
    # Text that starts like hex is hex lines: a typo further on (``0102zz``)
    # is that line's error, never a reason to read the text as one raw frame.
    for line in text.splitlines():
        s = line.strip()
        if not s or s.startswith(b"#"):
            continue
        if s[:2].lower() == b"0x":
            s = s[2:]
        return "hex" if len(s) >= 2 and s[0] in _HEXDIGITS and s[1] in _HEXDIGITS else "raw"
    return "raw"


def hex_line(line: bytes, lineno: int | None = None) -> bytes | None:
    """The octets of one line of hex input [DEC-001], or None for a blank or
    ``#`` comment line.  Spaces, tabs, colons and a leading ``0x`` are
    allowed; anything else is a ValueError naming the line (when given) and
    the column of the first octet that is not a hex digit."""
    stripped = line.strip()
    if not stripped or stripped.startswith(b"#"):
        return None
    start = len(line) - len(line.lstrip())
    body = stripped
    if body[:2].lower() == b"0x":
        body, start = body[2:], start + 2
    text = body.replace(b":", b"").replace(b" ", b"").replace(b"\t", b"")
    try:
        return bytes.fromhex(text.decode("ascii"))
    except ValueError:  # UnicodeDecodeError included
        pass
    where = f"line {lineno}, " if lineno is not None else ""
    for i, c in enumerate(body):
        if c not in _HEXDIGITS and c not in _SEPARATORS:
            shown = chr(c) if 0x20 <= c < 0x7F else f"\\x{c:02x}"
            raise ValueError(f"{where}column {start + i + 1}: {shown!r} is not a hex digit")
    raise ValueError(f"{where}an odd number of hex digits ({len(text)})")
