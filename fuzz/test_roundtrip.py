"""encode -> decode round trip for every named type of every module.

Values come from the schema walker (fuzz/strategies.py), so a type added to
any module is fuzzed here without an edit.  Two properties per value:

* the decoded value is the encoded one (compared in :func:`normalize` form:
  DEFAULTs filled in, named-bit BIT STRINGs as sets of bits);
* re-encoding the decoded value gives the same octets (canonical encodings --
  what a signature over a re-encoded structure relies on).

The application codec is also checked against the asn1tools reference (the
generated UPER fast path off): same octets, same decoded value.
"""

from __future__ import annotations

import pytest
from hypothesis import given

from fuzz.profiles import fuzz_settings, hard_timeout
from fuzz.strategies import Unsupported, normalize, type_names, values_for
from fuzz.targets import codecs, reference_application
from v2vproto.codec import DecodeError

#: (codec label, type) pairs whose round trip fails for a known, reported
#: reason; each has a strict regression in fuzz/test_known_issues.py.
KNOWN = {
    ("zoo-uper", "Ext"): "codec UPER decode of an open type fails (test_known_issues)",
}


def _params() -> list:
    out = []
    for label, codec in codecs().items():
        for name in type_names(codec):
            marks = []
            if (label, name) in KNOWN:
                marks.append(pytest.mark.xfail(reason=KNOWN[(label, name)], strict=True))
            out.append(pytest.param(label, name, id=f"{label}:{name}", marks=marks))
    return out


@pytest.mark.rule("ENC-001", "ENC-004")
@pytest.mark.parametrize(("label", "type_name"), _params())
def test_round_trip(label: str, type_name: str) -> None:
    codec = codecs()[label]
    try:
        strategy = values_for(codec, type_name)
    except Unsupported as exc:
        pytest.skip(f"not generated: {exc}")  # listed and checked in test_strategies
    reference = reference_application() if label == "application" else None

    @fuzz_settings(15)
    @given(strategy)
    def check(value: object) -> None:
        with hard_timeout(what=f"{label} round trip of {type_name}"):
            data = codec.encode(type_name, value)
            if data == b"":
                # An encoding of no octets (OER NULL) is one the codec refuses
                # to decode by policy: empty input is an error [ENC-002].
                with pytest.raises(DecodeError):
                    codec.decode(type_name, data)
                return
            back = codec.decode(type_name, data)
            assert normalize(codec, type_name, back) == normalize(codec, type_name, value)
            assert codec.encode(type_name, back) == data, "re-encoding the decoded value differs"
            if reference is not None:
                assert reference.encode(type_name, value) == data, "fast path and asn1tools encode differently"
                assert reference.decode(type_name, data) == back, "fast path and asn1tools decode differently"

    check()
