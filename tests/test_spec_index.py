"""The spec's rule index: IDs are unique, rules.json is current, and every rule
a test names exists."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from v2vproto.spec_rules import RULE_ID, load_rules, parse_spec_dir, rules_json

ROOT = Path(__file__).resolve().parent.parent


def test_rules_json_is_current():
    expected = rules_json(parse_spec_dir(ROOT / "spec"))
    assert (ROOT / "spec" / "rules.json").read_text(encoding="utf-8") == expected, "run python tools/spec_index.py"


def test_every_rule_has_an_id_of_the_documented_shape_and_text():
    rules = load_rules()
    assert len(rules) >= 20
    for rule in rules.values():
        assert RULE_ID.fullmatch(rule.id)
        assert rule.text and rule.section
        assert rule.level in ("MUST", "SHOULD", "MAY")


def test_duplicate_ids_are_refused(tmp_path):
    (tmp_path / "a.md").write_text("# A\n\n**[XYZ-001]** One MUST.\n")
    (tmp_path / "b.md").write_text("# B\n\n**[XYZ-001]** Two MUST.\n")
    try:
        parse_spec_dir(tmp_path)
    except ValueError as exc:
        assert "XYZ-001" in str(exc)
    else:
        raise AssertionError("duplicate rule ID accepted")


def test_rule_paragraphs_end_at_a_blank_line_or_heading(tmp_path):
    (tmp_path / "a.md").write_text("# Sec\n\n**[ABC-001]** First line\ncontinues.\n\nNot part.\n## Next\n**[ABC-002]** Second MAY.\n")
    rules = parse_spec_dir(tmp_path)
    assert rules["ABC-001"].text == "First line continues."
    assert rules["ABC-002"].section == "Next" and rules["ABC-002"].level == "MAY"


def test_tests_name_only_rules_that_exist():
    result = subprocess.run([sys.executable, str(ROOT / "tools" / "spec_coverage.py"), "--json"], capture_output=True, text=True)
    import json

    report = json.loads(result.stdout)
    assert report["unknown"] == [], f"tests name rules missing from spec/: {report['unknown']}"


def test_whom_a_rule_binds_comes_from_the_readme_table(tmp_path):
    (tmp_path / "README.md").write_text(
        "| prefixes | binds |\n| --- | --- |\n| ABC | toolkit |\n| ABC-002, XYZ | adapter |\n"
    )
    (tmp_path / "a.md").write_text("# A\n\n**[ABC-001]** One MUST.\n\n**[ABC-002]** Two MUST.\n\n**[XYZ-001]** Three.\n\n**[QRS-001]** Four.\n")
    rules = parse_spec_dir(tmp_path)
    assert [rules[r].binds for r in ("ABC-001", "ABC-002", "XYZ-001", "QRS-001")] == ["toolkit", "adapter", "adapter", "implementation"]


def test_every_prefix_of_the_spec_is_in_the_binds_table():
    from v2vproto.spec_rules import parse_binds

    table = parse_binds(ROOT / "spec" / "README.md")
    prefixes = {rid.split("-")[0] for rid in load_rules()}
    assert prefixes <= set(table), f"add {sorted(prefixes - set(table))} to spec/README.md's 'Whom each rule binds'"
