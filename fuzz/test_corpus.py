"""Replay every file in ``fuzz/corpus/<target>/`` through its decoder.

A file's name says what it must do: ``ok-*`` decodes, ``err-*`` raises
``DecodeError``, ``any-*`` may do either; whatever the prefix, nothing but
``DecodeError`` may escape and no call may hang.  Crashes found by the
atheris harness or by Hypothesis are added here (see fuzz/corpus/README.md),
so every run replays them.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from fuzz.profiles import hard_timeout
from fuzz.targets import CORPUS, decode_targets
from v2vproto.codec import DecodeError


#: Corpus folders replayed elsewhere (``station``: fuzz/test_station_corpus.py).
NOT_DECODERS = {"station"}


def _files() -> list:
    targets = decode_targets()
    out = []
    for folder in sorted(p for p in CORPUS.iterdir() if p.is_dir() and p.name not in NOT_DECODERS):
        for path in sorted(folder.iterdir()):
            if path.name.startswith("."):
                continue
            out.append(pytest.param(folder.name, path, id=f"{folder.name}/{path.name}"))
    assert out, "fuzz/corpus holds no seed files"
    assert {p.values[0] for p in out} <= set(targets), "a corpus folder names no decode target"
    return out


@pytest.mark.rule("ENC-002", "ENC-003", "ENC-005")
@pytest.mark.parametrize(("target", "path"), _files())
def test_corpus_file(target: str, path: Path) -> None:
    decode = decode_targets()[target]
    expect = path.name.split("-", 1)[0]
    assert expect in ("ok", "err", "any"), f"{path.name}: name must start with ok-, err- or any-"
    data = path.read_bytes()
    with hard_timeout(what=f"{target} on {path.name}"):
        try:
            decode(data)
        except DecodeError:
            assert expect != "ok", f"{path.name} must decode"
            return
    assert expect != "err", f"{path.name} must not decode"


def test_every_decode_target_has_seeds() -> None:
    have = {p.name for p in CORPUS.iterdir() if p.is_dir() and any(p.iterdir())}
    assert set(decode_targets()) - {"application.V2vPdu"} <= have
