"""The index of normative rules in ``spec/``.

A normative rule is a paragraph of a spec file that begins with its ID in
bold brackets, e.g. ``**[ENC-003]** A receiver MUST ...``.  IDs are
``PREFIX-NNN`` and never reused.  This module parses the shipped spec so that
tests, the conformance runner and reports name rules from one source;
``spec/rules.json`` is the same index for tools in other languages, rebuilt by
``python tools/spec_index.py`` and checked by the test suite.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass
from functools import cache
from pathlib import Path

from ._resources import resource_path

__all__ = ["BINDS", "RULE_ID", "Rule", "parse_binds", "load_rules", "parse_spec_dir", "rules_json"]

#: The shape of a rule ID.
RULE_ID = re.compile(r"[A-Z]{2,4}-\d{3}")
_RULE_START = re.compile(r"^\*\*\[(?P<id>[A-Z]{2,4}-\d{3})\]\*\*\s*(?P<text>.*)$")
_HEADING = re.compile(r"^(#{1,6})\s+(.*)$")
_BINDS_ROW = re.compile(r"^\|\s*(?P<prefixes>[A-Z]{2,4}(?:-\d{3})?(?:\s*,\s*[A-Z]{2,4}(?:-\d{3})?)*)\s*\|\s*(?P<binds>implementation|adapter|toolkit)\s*\|\s*$")

#: The parties a rule can bind (spec/README.md, "Whom each rule binds").
BINDS = ("implementation", "adapter", "toolkit")


def parse_binds(readme: Path) -> dict[str, str]:
    """Prefix or rule ID -> party from the table in the spec's README (empty
    if absent)."""
    if not readme.is_file():
        return {}
    table: dict[str, str] = {}
    for line in readme.read_text(encoding="utf-8").splitlines():
        m = _BINDS_ROW.match(line)
        if m:
            for prefix in m.group("prefixes").split(","):
                table[prefix.strip()] = m.group("binds")
    return table


@dataclass(frozen=True)
class Rule:
    id: str
    file: str
    section: str
    text: str
    level: str  # MUST, SHOULD or MAY: the strongest keyword the rule uses
    binds: str = "implementation"  # implementation, adapter or toolkit (spec/README.md)


def _level(text: str) -> str:
    for word in ("MUST", "SHALL", "SHOULD", "MAY"):
        if re.search(rf"\b{word}\b", text):
            return "MUST" if word == "SHALL" else word
    return "MUST"


def parse_spec_dir(spec_dir: Path) -> dict[str, Rule]:
    """Parse every ``*.md`` in ``spec_dir``; duplicate IDs raise ValueError.
    Whom a rule binds comes from the prefix table in ``README.md`` (a prefix
    it does not list binds the implementation)."""
    rules: dict[str, Rule] = {}
    binds = parse_binds(spec_dir / "README.md")
    for path in sorted(spec_dir.glob("*.md")):
        section = ""
        current: tuple[str, list[str]] | None = None
        lines = path.read_text(encoding="utf-8").splitlines() + [""]

        def close() -> None:
            nonlocal current
            if current is None:
                return
            rule_id, parts = current
            text = " ".join(p.strip() for p in parts).strip()
            if rule_id in rules:
                raise ValueError(f"rule {rule_id} defined twice ({rules[rule_id].file} and {path.name})")
            party = binds.get(rule_id) or binds.get(rule_id.split("-")[0], "implementation")
            rules[rule_id] = Rule(rule_id, path.name, section, text, _level(text), party)
            current = None

        for line in lines:
            heading = _HEADING.match(line)
            start = _RULE_START.match(line)
            if heading or start or not line.strip():
                close()
            if heading:
                section = heading.group(2).strip()
            elif start:
                current = (start.group("id"), [start.group("text")])
            elif current is not None:
                current[1].append(line)
    return rules


@cache
def load_rules() -> dict[str, Rule]:
    """The rules of the shipped spec, by ID."""
    return parse_spec_dir(resource_path("spec"))


def rules_json(rules: dict[str, Rule]) -> str:
    """The machine-readable index (``spec/rules.json``) for ``rules``."""
    body = {"version": 1, "rules": [asdict(r) for r in sorted(rules.values(), key=lambda r: r.id)]}
    return json.dumps(body, indent=2, ensure_ascii=False) + "\n"
