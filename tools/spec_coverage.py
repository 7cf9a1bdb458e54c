#!/usr/bin/env python3
"""Which spec rules have a test that names them, and which do not.

    python tools/spec_coverage.py            list untested rules; exit 1 if any
    python tools/spec_coverage.py --matrix   every rule with the tests naming it
    python tools/spec_coverage.py --json     the same as JSON

A test names the rules it checks with ``@pytest.mark.rule("ENC-003", ...)``
on the function or class, or a module-level ``pytestmark``.  The files under
tests/ and fuzz/ are read with ``ast``, nothing is imported or run.
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from v2vproto.spec_rules import parse_spec_dir  # noqa: E402


def _rule_ids(node: ast.AST) -> list[str]:
    """IDs from every ``*.mark.rule(...)`` call inside ``node``."""
    ids = []
    for call in ast.walk(node):
        if (
            isinstance(call, ast.Call)
            and isinstance(call.func, ast.Attribute)
            and call.func.attr == "rule"
            and isinstance(call.func.value, ast.Attribute)
            and call.func.value.attr == "mark"
        ):
            ids += [a.value for a in call.args if isinstance(a, ast.Constant) and isinstance(a.value, str)]
    return ids


def tests_by_rule(roots: list[Path]) -> dict[str, set[str]]:
    found: dict[str, set[str]] = defaultdict(set)
    for root in roots:
        for path in sorted(root.rglob("test_*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            rel = path.relative_to(ROOT)
            module_ids: list[str] = []
            for node in tree.body:
                if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in node.targets):
                    module_ids += _rule_ids(node.value)
            for rule in module_ids:
                found[rule].add(str(rel))
            for node in ast.walk(tree):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    for dec in node.decorator_list:
                        for rule in _rule_ids(dec):
                            found[rule].add(f"{rel}::{node.name}")
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--matrix", action="store_true", help="print every rule with its tests")
    parser.add_argument("--json", action="store_true", help="print the matrix as JSON")
    args = parser.parse_args()
    rules = parse_spec_dir(ROOT / "spec")
    found = tests_by_rule([ROOT / "tests", ROOT / "fuzz"])
    unknown = sorted(set(found) - set(rules))
    untested = sorted(set(rules) - set(found))
    if args.json:
        print(json.dumps({"rules": {r: sorted(found.get(r, ())) for r in sorted(rules)}, "untested": untested, "unknown": unknown}, indent=2))
    elif args.matrix:
        for rule in sorted(rules):
            names = sorted(found.get(rule, ()))
            print(f"{rule}  {len(names):3d}  {', '.join(names[:3])}{' ...' if len(names) > 3 else ''}")
    for rule in unknown:
        print(f"tests name {rule}, which is not in spec/", file=sys.stderr)
    for rule in untested:
        print(f"untested: {rule} ({rules[rule].file}: {rules[rule].text[:70]}...)", file=sys.stderr)
    if not args.json:
        print(f"{len(rules) - len(untested)}/{len(rules)} rules have a test", file=sys.stderr)
    return 1 if untested or unknown else 0


if __name__ == "__main__":
    sys.exit(main())
