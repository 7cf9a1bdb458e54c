#!/usr/bin/env python3
"""Rebuild spec/rules.json, the machine-readable index of the spec's rules.

    python tools/spec_index.py           rewrite spec/rules.json
    python tools/spec_index.py --check   exit 1 if spec/rules.json is stale

The index is parsed from spec/*.md by v2vproto.spec_rules (one parser for
tests, tools and the conformance runner).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from v2vproto.spec_rules import parse_spec_dir, rules_json  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="only check that the index is current")
    args = parser.parse_args()
    spec = ROOT / "spec"
    rules = parse_spec_dir(spec)
    text = rules_json(rules)
    target = spec / "rules.json"
    if args.check:
        if not target.exists() or target.read_text(encoding="utf-8") != text:
            print("spec/rules.json is stale: run python tools/spec_index.py", file=sys.stderr)
            return 1
        return 0
    target.write_text(text, encoding="utf-8")
    print(f"wrote {target.relative_to(ROOT)}: {len(rules)} rules")
    return 0


if __name__ == "__main__":
    sys.exit(main())
