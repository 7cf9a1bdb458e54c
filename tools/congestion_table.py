#!/usr/bin/env python3
"""The README's congestion-ablation tables from a results table of the
``congestion`` campaign task (spec/congestion.md, spec/campaigns.md):

    v2v campaign run --example congestion-ablation -o ablation.csv
    python tools/congestion_table.py ablation.csv

Per density and impairment class: the mean of each arm (prioritisation off,
on) over the seeds and the seed-matched paired difference on - off with its
95 % Student-t half-width (the ``d_`` columns, [CMP-005]).
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict

from v2vproto.campaign.results import read_results
from v2vproto.campaign.stats import mean_ci

COORD = (("p95_coord_ms", "coordination latency p95 (ms)", 0), ("miss_coord", "coordination deadline misses", 3))
BEACON = (
    ("p95_beacon_ms", "beacon latency p95 (ms)", 0),
    ("miss_beacon", "beacon deadline misses", 3),
    ("age_mean_ms", "beacon information age, mean (ms)", 0),
    ("prr", "PRR", 3),
)


def _fmt(x: float | None, nd: int) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


def _cell(rows: list[dict], name: str, nd: int) -> str:
    off = mean_ci(r[f"{name}_off"] for r in rows).mean
    on = mean_ci(r[f"{name}_on"] for r in rows).mean
    d = mean_ci(r[f"d_{name}"] for r in rows)
    hw = "" if d.half_width is None else f" ± {_fmt(d.half_width, nd)}"
    sign = "+" if d.mean is not None and d.mean > 0 else ""
    return f"{_fmt(off, nd)} / {_fmt(on, nd)} / {sign}{_fmt(d.mean, nd)}{hw}"


def table(rows: list[dict], figures: tuple[tuple[str, str, int], ...], extra: bool) -> str:
    by: dict[tuple[float, str], list[dict]] = defaultdict(list)
    for r in rows:
        if r.get("status") == "ok" and r.get("task") == "congestion":
            by[(r["density"], r["impairment"])].append(r)
    head = ["veh/km²", "class"] + (["CBR off / on", "beacons sent off / on"] if extra else []) + [f"{label}: off / on / on − off" for _, label, _ in figures]
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join(["---"] * len(head)) + " |"]
    for (d, imp), rs in sorted(by.items()):
        cells = [f"{d:g}", imp]
        if extra:
            cells.append(f"{mean_ci(r['cbr_mean_off'] for r in rs).mean:.2f} / {mean_ci(r['cbr_mean_on'] for r in rs).mean:.2f}")
            cells.append(f"{mean_ci(r['beacons_sent_off'] for r in rs).mean:.0f} / {mean_ci(r['beacons_sent_on'] for r in rs).mean:.0f}")
        cells += [_cell(rs, name, nd) for name, _, nd in figures]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", help="a results table of the congestion task (CSV)")
    args = ap.parse_args()
    _, rows = read_results(args.results)
    if not any(r.get("task") == "congestion" for r in rows):
        print(f"{args.results}: no rows of the congestion task", file=sys.stderr)
        return 1
    print(table(rows, COORD, True))
    print()
    print(table(rows, BEACON, False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
