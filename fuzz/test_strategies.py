"""The schema walker itself: coverage of every named type, and that the
values honour the constraints they are derived from."""

from __future__ import annotations

import pytest
from hypothesis import find, given
from hypothesis import strategies as st

from fuzz.profiles import fuzz_settings
from fuzz.strategies import Unsupported, coverage, normalize, type_names, values_for
from fuzz.targets import codecs

#: Types of the construct zoo the walker is expected to skip, and why.
ZOO_SKIPPED = {"Param": "parameterized type definition", "When": "time type"}
ZOO_PARTIAL = {"Multi": "union constraint"}


@pytest.mark.parametrize("label", ["application", "security"])
def test_every_protocol_type_is_fully_generated(label: str) -> None:
    cov = coverage(codecs()[label])
    assert cov, "no types found"
    not_full = {n: c.reasons for n, c in cov.items() if c.status != "full"}
    assert not not_full, f"types the walker does not fully generate: {not_full}"


def test_application_type_names_are_the_compiled_types() -> None:
    codec = codecs()["application"]
    assert set(type_names(codec)) == set(codec.types)


@pytest.mark.parametrize("label", ["zoo-uper", "zoo-oer"])
def test_zoo_coverage_is_as_documented(label: str) -> None:
    cov = coverage(codecs()[label])
    for name, c in cov.items():
        if name in ZOO_SKIPPED:
            assert c.status == "skipped" and ZOO_SKIPPED[name] in c.reasons[0], (name, c)
        elif name in ZOO_PARTIAL:
            assert c.status == "partial" and ZOO_PARTIAL[name] in " ".join(c.reasons), (name, c)
        else:
            assert c.status == "full", (name, c)
    with pytest.raises(Unsupported, match="parameterized"):
        values_for(codecs()[label], "Param")


def _zoo() -> object:
    return codecs()["zoo-uper"]


@fuzz_settings(30)
@given(st.data())
def test_constraints_intersect_along_references(data: st.DataObject) -> None:
    zoo = _zoo()
    narrowed = data.draw(values_for(zoo, "Narrowed"))
    assert 10 <= narrowed["v"] <= 20 and 0 <= narrowed["w"] <= 100
    assert data.draw(values_for(zoo, "Data"))["version"] == 3
    assert data.draw(values_for(zoo, "Fixed")) == 7
    assert all(c in "0123456789ABCDEF" for c in data.draw(values_for(zoo, "Hex")))
    assert 1 <= len(data.draw(values_for(zoo, "SeqOf"))) <= 4  # SIZE (1..maxCount), maxCount imported
    assert "b" in data.draw(values_for(zoo, "Constrained"))  # WITH COMPONENTS { b PRESENT }


def _depth(tree: dict) -> int:
    return 1 + max((_depth(c) for c in tree["children"]), default=0)


@pytest.mark.parametrize(
    ("type_name", "predicate", "what"),
    [
        ("Color", lambda v: v == "violet", "an ENUMERATED extension value"),
        ("Ch", lambda v: v[0] == "lateB", "a CHOICE alternative of an extension group"),
        ("Ch", lambda v: v[0] == "n", "a NULL CHOICE alternative"),
        ("Seq", lambda v: "h" in v and "j" in v, "SEQUENCE extension additions of the latest version"),
        ("Seq", lambda v: "g" in v and "j" not in v, "additions of an earlier version"),
        ("Seq", lambda v: "c" not in v, "an absent DEFAULT member"),
        ("NinetyDegreeInt", lambda v: v == 900000001, "a named number ('unknown')"),
        ("Tree", lambda v: _depth(v) >= 3, "a recursive type nested"),
        ("Psid", lambda v: v > 2**32, "a large value of INTEGER (0..MAX)"),
        ("EndEntityType", lambda v: v[1] == 8 and v[0] != b"\x00", "a fixed-size BIT STRING with bits set"),
    ],
)
def test_walker_reaches(type_name: str, predicate: object, what: str) -> None:
    found = find(values_for(_zoo(), type_name), predicate, settings=fuzz_settings(None, max_examples=2000))
    assert predicate(found), what


@fuzz_settings(40)
@given(st.data())
def test_recursion_is_bounded(data: st.DataObject) -> None:
    assert _depth(data.draw(values_for(_zoo(), "Tree"))) <= 4


def test_normalize_fills_defaults_and_ignores_trailing_named_bits() -> None:
    zoo = _zoo()
    assert normalize(zoo, "Seq", {"a": 1}) == normalize(zoo, "Seq", {"a": 1, "c": 1, "e": "red", "f": True})
    assert normalize(zoo, "Seq", {"a": 1}) != normalize(zoo, "Seq", {"a": 1, "c": 2})
    assert normalize(zoo, "Flags", (b"\x80", 8)) == normalize(zoo, "Flags", (b"\x80", 1))
    assert normalize(zoo, "VarBits", (b"\x80", 8)) != normalize(zoo, "VarBits", (b"\x80", 1))
    assert normalize(zoo, "VarBits", (b"\xff", 3)) == normalize(zoo, "VarBits", (b"\xe0", 3))


def test_a_new_type_is_generated_without_edits(tmp_path) -> None:
    from v2vproto.codec import Codec

    module = tmp_path / "Fresh.asn"
    module.write_text(
        "Fresh DEFINITIONS AUTOMATIC TAGS ::= BEGIN\n"
        "Brand ::= SEQUENCE { id INTEGER (5..9), tags SEQUENCE (SIZE (2)) OF IA5String (SIZE (3)), ... }\n"
        "END\n"
    )
    codec = Codec((str(module),), "uper")
    value = find(values_for(codec, "Brand"), lambda v: True)
    assert 5 <= value["id"] <= 9 and len(value["tags"]) == 2 and all(len(t) == 3 for t in value["tags"])
    assert codec.decode("Brand", codec.encode("Brand", value)) == value
