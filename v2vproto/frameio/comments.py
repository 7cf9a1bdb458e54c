"""The trace-in-pcapng comment format [TRC-071]: one definition, both ways.

A pcapng written by ``v2v trace export`` carries, per packet, one comment
``v2v-label `` + JSON: the ground-truth label (TRC-030) with the packet's
``receiver`` and transmit time ``txNs`` (Unix ns); the first packet's first
comment is ``v2v-trace `` + the trace metadata as JSON.

:func:`label_comment` / :func:`metadata_comment` write them;
:func:`read_comments` reads a packet's comments back.  Reading is strict by
default (a comment with our prefix that is not what it must be is a
:class:`CommentError`, as ``v2v trace import`` needs); ``strict=False``
ignores such a comment (what ``v2v decode`` does with a capture someone
edited).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from ..traces.labels import Label

__all__ = [
    "LABEL_PREFIX",
    "META_PREFIX",
    "CommentError",
    "PacketComments",
    "label_comment",
    "metadata_comment",
    "read_comments",
]

LABEL_PREFIX = "v2v-label "
META_PREFIX = "v2v-trace "


class CommentError(ValueError):
    """A ``v2v-label`` / ``v2v-trace`` comment that does not parse."""


@dataclass(slots=True)
class PacketComments:
    """What a packet's comments say (None where they say nothing)."""

    metadata: dict[str, Any] | None = None
    label: Label | None = None
    label_json: dict[str, Any] | None = None  # the label's own keys, as written
    receiver: int | None = None
    tx_ns: int | None = None


def metadata_comment(metadata: dict[str, Any]) -> str:
    return META_PREFIX + json.dumps(metadata, separators=(",", ":"), sort_keys=True)


def label_comment(label: Label, receiver: int, tx_ns: int, seq: int = 0) -> str:
    d = json.loads(label.to_json(seq))
    d["receiver"] = receiver
    d["txNs"] = tx_ns
    return LABEL_PREFIX + json.dumps(d, separators=(",", ":"))


def read_comments(comments: Iterable[str], *, strict: bool = True) -> PacketComments:
    got = PacketComments()
    for c in comments:
        if c.startswith(META_PREFIX):
            try:
                meta = json.loads(c[len(META_PREFIX) :])
                if not isinstance(meta, dict):
                    raise ValueError("not a JSON object")
            except ValueError as exc:
                if strict:
                    raise CommentError(f"the trace metadata comment is not a JSON object ({exc})") from None
                continue
            if got.metadata is None:
                got.metadata = meta
        elif c.startswith(LABEL_PREFIX):
            try:
                d = json.loads(c[len(LABEL_PREFIX) :])
                if not isinstance(d, dict):
                    raise ValueError("not a JSON object")
                receiver = d.pop("receiver", None)
                tx_ns = d.pop("txNs", None)
                if receiver is not None and (not isinstance(receiver, int) or isinstance(receiver, bool)):
                    raise ValueError(f"receiver {receiver!r} is not an integer")
                if tx_ns is not None and (not isinstance(tx_ns, int) or isinstance(tx_ns, bool)):
                    raise ValueError(f"txNs {tx_ns!r} is not an integer")
                _, label = Label.from_json(json.dumps(d))
            except (ValueError, KeyError, TypeError) as exc:
                if strict:
                    raise CommentError(f"bad label comment ({exc})") from None
                continue
            got.label, got.label_json, got.receiver, got.tx_ns = label, d, receiver, tx_ns
    return got
