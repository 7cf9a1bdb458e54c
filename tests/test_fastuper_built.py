"""The UPER fast path's generated code written out at build time
(``v2vproto._fastuper.module_source``, compiled by hatch_build.py into
``v2vproto._fastuper_built``): it is exactly the code generated at run time,
and a function of it is used only for the source it was written from.

Here the written module runs as plain Python (a compiled wheel runs it
compiled; tests/test_compiled_same_verdicts.py compares that one's verdicts)."""

from __future__ import annotations

import random
import types

import pytest

from v2vproto import _fastuper
from v2vproto.codec import APPLICATION_MODULES, Codec, application, encode_pdu
from v2vproto.messages import example_beacon, example_coordination


def _written() -> types.ModuleType:
    text = _fastuper.module_source([application().spec._types["V2vPdu"]])
    module = types.ModuleType("v2vproto_fastuper_built_under_test")
    exec(compile(text, "<_fastuper_built>", "exec"), module.__dict__)  # noqa: S102 -- the module the build writes
    return module


@pytest.fixture
def built(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    module = _written()
    monkeypatch.setattr(_fastuper, "_BUILT", dict(module.FACTORIES))
    return module


def _frames() -> list[bytes]:
    frames = [encode_pdu(example_beacon()), encode_pdu(example_coordination("propose", "yieldPass", participants=[1001, 1002]))]
    rng = random.Random(7)
    for f in list(frames):  # a seeded spread of one-bit flips: values and Fallbacks alike
        for _ in range(300):
            b = bytearray(f)
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
            frames.append(bytes(b))
    return frames


def _outcome(fn, data):  # noqa: ANN001, ANN202
    try:
        return ("value", fn(data))
    except _fastuper.Fallback:
        return ("fallback", None)


@pytest.mark.rule("ENC-001", "ENC-003")
def test_the_written_module_holds_the_decoder_and_encoder_of_the_pdu() -> None:
    module = _written()
    assert len(module.FACTORIES) == 2
    source = _fastuper.module_source([application().spec._types["V2vPdu"]])
    assert "def _fast(data" in source and "def _fast(value" in source
    # written the same way twice: the build is reproducible
    assert source == _fastuper.module_source([application().spec._types["V2vPdu"]])


@pytest.mark.rule("ENC-001", "ENC-003")
def test_a_codec_uses_the_written_functions_and_they_answer_as_the_generated_ones(built: types.ModuleType) -> None:
    fresh = Codec(APPLICATION_MODULES, "uper")
    compiled_type = fresh.spec._types["V2vPdu"]
    dec = _fastuper.build_decoder(compiled_type)
    enc = _fastuper.build_encoder(compiled_type)
    # the functions are the written module's (their closures hold its constants)
    assert dec.__code__.co_filename == "<_fastuper_built>"
    assert enc.__code__.co_filename == "<_fastuper_built>"
    _fastuper._BUILT = {}
    ref_dec = _fastuper.build_decoder(compiled_type)
    ref_enc = _fastuper.build_encoder(compiled_type)
    assert ref_dec.__code__.co_filename.startswith("<fastuper ")
    for data in _frames():
        got, want = _outcome(dec, data), _outcome(ref_dec, data)
        assert got == want, data.hex()
        if want[0] == "value":
            assert enc(want[1]) == ref_enc(want[1]) == data


@pytest.mark.rule("ENC-001")
def test_a_function_is_used_only_for_the_source_it_was_written_from(built: types.ModuleType) -> None:
    """Another generated source (another type, or a changed generator) finds
    no key and is exec'd as before; a constant changed is another key."""
    spec = application().spec._types
    other = next(name for name in ("BeaconMessage", "CoordinationMessage", "Position") if name in spec)
    fn = _fastuper.build_decoder(spec[other])
    assert fn.__code__.co_filename.startswith("<fastuper ")
    key = _fastuper.fingerprint("def _fast(data): pass\n", {"_F": _fastuper.Fallback, "_C1": ("a", "b")})
    assert key != _fastuper.fingerprint("def _fast(data): pass\n", {"_F": _fastuper.Fallback, "_C1": ("a", "c")})
    assert key not in built.FACTORIES
    # a constant without a faithful repr is never written out (no key)
    assert _fastuper.fingerprint("x", {"_F": _fastuper.Fallback, "_C1": object()}) is None


@pytest.mark.rule("ENC-001")
def test_v2v_pure_never_uses_a_built_module(monkeypatch: pytest.MonkeyPatch) -> None:
    from v2vproto import _pure

    monkeypatch.setattr(_pure, "PURE", True)
    assert _fastuper._load_built() == {}
